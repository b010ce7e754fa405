"""The cell's RGB-D camera: a pinhole model, TinyRenderer frames, and a depth sensor's noise.

PyBullet's TinyRenderer works headless. :func:`capture` returns colour, metric depth and
the instance mask (which body each pixel shows: the stand-in for a trained segmenter);
with a :class:`DepthNoise` the depth is what an industrial RGB-D camera would report:
Gaussian noise growing with the square of the distance, and dropped pixels (NaN).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pybullet as p

from depal.cell.box_fit import convex_overlap, hull

if TYPE_CHECKING:
    from depal.cell.layout import CameraSpec
    from depal.cell.world import Cell

__all__ = ["Camera", "DepthNoise", "RGBDFrame", "capture", "dilate"]


@dataclass(frozen=True, slots=True)
class DepthNoise:
    """Depth noise σ at 2 m (m; σ(d) = sigma_2m · (d / 2 m)²) and the share of pixels dropped."""

    sigma_2m: float = 0.003
    dropout: float = 0.01

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        sigma = self.sigma_2m * (depth / 2.0) ** 2
        noisy = depth + rng.normal(0.0, 1.0, depth.shape) * sigma
        if self.dropout > 0:
            noisy[rng.random(depth.shape) < self.dropout] = np.nan
        return noisy


@dataclass(frozen=True, slots=True)
class Camera:
    """A pinhole camera: pose (eye, target, up) and intrinsics (vertical fov, size, clip)."""

    position: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov_deg: float = 58.0
    width: int = 320
    height: int = 240
    near: float = 0.1
    far: float = 6.0

    @staticmethod
    def from_spec(spec: CameraSpec) -> Camera:
        return Camera(spec.position, spec.target, spec.up, spec.fov_deg, spec.width, spec.height,
                      spec.near, spec.far)

    @property
    def view_matrix(self) -> list[float]:
        return list(p.computeViewMatrix(self.position, self.target, self.up))

    @property
    def projection_matrix(self) -> list[float]:
        return list(p.computeProjectionMatrixFOV(self.fov_deg, self.width / self.height,
                                                 self.near, self.far))

    def _pv(self) -> np.ndarray:
        # PyBullet's matrices are column-major
        view = np.array(self.view_matrix).reshape(4, 4).T
        proj = np.array(self.projection_matrix).reshape(4, 4).T
        return proj @ view

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (u right, v down; pixel centres at integers) and an in-front mask."""
        pts = np.atleast_2d(points)
        clip = np.hstack([pts, np.ones((len(pts), 1))]) @ self._pv().T
        w = clip[:, 3]
        front = w > 1e-9
        ndc = clip[:, :2] / np.where(front, w, 1.0)[:, None]
        u = (ndc[:, 0] + 1) / 2 * self.width - 0.5
        v = (1 - ndc[:, 1]) / 2 * self.height - 0.5
        return np.column_stack([u, v]), front

    def unproject(self, u: np.ndarray, v: np.ndarray, depth_buffer: np.ndarray) -> np.ndarray:
        """World points (n, 3) of pixels from the renderer's [0, 1] depth buffer values."""
        ndc = np.column_stack([
            2 * (u + 0.5) / self.width - 1,
            1 - 2 * (v + 0.5) / self.height,
            2 * depth_buffer - 1,
            np.ones(len(u)),
        ])
        world = ndc @ np.linalg.inv(self._pv()).T
        return world[:, :3] / world[:, 3:4]


    def buffer_of(self, depth: np.ndarray) -> np.ndarray:
        """The renderer's [0, 1] depth buffer value of metric depths (the inverse of capture's)."""
        n, f = self.near, self.far
        return (f - f * n / depth) / (f - n)

    def unproject_depth(self, u: np.ndarray, v: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """World points (n, 3) of pixels from metric depths along the optical axis."""
        return self.unproject(u, v, self.buffer_of(depth))

    def blocks_view(self, parts: Sequence[np.ndarray], regions: Sequence[np.ndarray]) -> bool:
        """Whether any of ``parts`` (each the corners of a solid: a link's collision box)
        may stand between the camera and any of ``regions`` (each the corners of a box the
        camera must see): their outlines in the image overlap, and some of the part is
        nearer than the region's far side. Exact for boxes, up to their convex outlines."""
        shapes = []
        for part in parts:
            d = self.distance_along_axis(part)
            if float(d.max()) <= self.near:
                continue  # behind the camera
            ahead = part[d > self.near]
            if len(ahead) < len(part):
                # what lies behind the near plane is not in the image: the solid (the hull
                # of its corners) cut there, where every pair of corners crosses it
                i, j = np.nonzero((d[:, None] > self.near) & (d[None, :] <= self.near))
                t = (d[i] - self.near) / (d[i] - d[j])
                ahead = np.vstack([ahead, part[i] + (part[j] - part[i]) * t[:, None]])
            shapes.append((float(d.min()), hull(self.project(ahead)[0])))
        for region in regions:
            corners, front = self.project(region)
            if not np.all(front):
                return True
            outline = hull(corners)
            far = float(self.distance_along_axis(region).max())
            if any(near < far and convex_overlap(shape, outline) for near, shape in shapes):
                return True
        return False

    def distance_along_axis(self, points: np.ndarray) -> np.ndarray:
        """Metric depth (distance along the optical axis) of world points."""
        axis = np.asarray(self.target, dtype=float) - np.asarray(self.position, dtype=float)
        axis /= np.linalg.norm(axis)
        return (np.atleast_2d(points) - np.asarray(self.position, dtype=float)) @ axis


@dataclass(frozen=True, slots=True)
class RGBDFrame:
    """One rendering: colour, metric depth (NaN where dropped), and which body each pixel
    shows (−1: none). ``depth_buffer`` is the renderer's exact buffer (for tests only)."""

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    depth_buffer: np.ndarray


def capture(
    cell: Cell, camera: Camera, *, shadow: bool = False, noise: DepthNoise | None = None,
    rng: np.random.Generator | None = None,
) -> RGBDFrame:
    """Render the cell from ``camera`` with TinyRenderer (no display needed), with the
    depth sensor's ``noise`` drawn from ``rng`` when given."""
    w, h = camera.width, camera.height
    img = cell.bc.getCameraImage(w, h, camera.view_matrix, camera.projection_matrix,
                                 renderer=p.ER_TINY_RENDERER, shadow=int(shadow))
    rgb = np.reshape(np.asarray(img[2], dtype=np.uint8), (h, w, 4))[:, :, :3]
    buf = np.reshape(np.asarray(img[3], dtype=np.float64), (h, w))
    seg = np.reshape(np.asarray(img[4], dtype=np.int64), (h, w))
    n, f = camera.near, camera.far
    depth = f * n / (f - (f - n) * buf)
    if noise is not None:
        depth = noise.apply(depth, rng if rng is not None else np.random.default_rng(0))
    return RGBDFrame(rgb, depth, seg, buf)


def dilate(mask: np.ndarray, px: int) -> np.ndarray:
    """``mask`` grown by ``px`` pixels (a square dilation)."""
    out = mask.copy()
    for _ in range(px):
        grown = out.copy()
        grown[1:] |= out[:-1]
        grown[:-1] |= out[1:]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        out = grown
    return out

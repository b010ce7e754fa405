"""The cell's RGB-D camera and what vision makes of it: which cases are detected, which recognised.

The camera (``robots/cell.json``) renders with PyBullet's TinyRenderer, which works
headless. The model, per case, from one frame:

- *detected* (seen, pose known): at least ``min_pixels`` of it are visible, and either at
  least ``min_visible`` of its silhouette (the projected box, as if nothing were in
  front) or its front face as below;
- *recognised* (barcode read by vision): detected, its front face (the one toward the
  robot, where the label is) faces the camera with at least ``min_front`` of it and
  ``min_front_pixels`` pixels visible, and a seeded draw succeeds with ``read_chance``
  (labels can be creased, glossy or turned away).

The perceived set is ``B_rec ∪ B_det``: recognised cases carry their barcode, detected
ones none; poses come from the simulator, with optional seeded noise. Imports PyBullet.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet as p
from matplotlib.path import Path as PolygonPath

from depal.cell.grasps import box_faces, front_face
from depal.selection.cases import Box

if TYPE_CHECKING:
    from depal.cell.layout import CameraSpec
    from depal.cell.world import Cell

__all__ = ["BoxView", "Camera", "Perception", "RGBDFrame", "VisionSystem", "capture"]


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


@dataclass(frozen=True, slots=True)
class RGBDFrame:
    """One rendering: colour, metric depth, and which body each pixel shows (−1: none)."""

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    depth_buffer: np.ndarray


def capture(cell: Cell, camera: Camera, *, shadow: bool = False) -> RGBDFrame:
    """Render the cell from ``camera`` with TinyRenderer (no display needed)."""
    w, h = camera.width, camera.height
    img = cell.bc.getCameraImage(w, h, camera.view_matrix, camera.projection_matrix,
                                 renderer=p.ER_TINY_RENDERER, shadow=int(shadow))
    rgb = np.reshape(np.asarray(img[2], dtype=np.uint8), (h, w, 4))[:, :, :3]
    buf = np.reshape(np.asarray(img[3], dtype=np.float64), (h, w))
    seg = np.reshape(np.asarray(img[4], dtype=np.int64), (h, w))
    n, f = camera.near, camera.far
    depth = f * n / (f - (f - n) * buf)
    return RGBDFrame(rgb, depth, seg, buf)


def _polygon_pixels(poly: np.ndarray, width: int, height: int) -> int:
    """How many pixel centres of the image fall inside a convex polygon (clipped to the image)."""
    lo = np.maximum(np.floor(poly.min(axis=0)).astype(int), 0)
    hi = np.minimum(np.ceil(poly.max(axis=0)).astype(int), [width - 1, height - 1])
    if np.any(hi < lo):
        return 0
    us, vs = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
    grid = np.column_stack([us.ravel(), vs.ravel()])
    return int(PolygonPath(poly).contains_points(grid).sum())


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (monotone chain) of 2-D points, counter-clockwise."""
    pts = sorted(map(tuple, points))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o: tuple[float, ...], a: tuple[float, ...], b: tuple[float, ...]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, ...]] = []
    for pt in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], pt) <= 0:
            lower.pop()
        lower.append(pt)
    upper: list[tuple[float, ...]] = []
    for pt in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], pt) <= 0:
            upper.pop()
        upper.append(pt)
    return np.array(lower[:-1] + upper[:-1])


@dataclass(frozen=True, slots=True)
class BoxView:
    """What the camera saw of one case in one frame."""

    id: str
    pixels: int
    silhouette: int
    """Pixels the case would cover if nothing were in front of it."""
    front_pixels: int
    front_silhouette: int
    detected: bool
    recognised: bool

    @property
    def visible(self) -> float:
        """Visible share of the silhouette (capped at 1: edge pixels round up)."""
        return min(1.0, self.pixels / self.silhouette) if self.silhouette else 0.0

    @property
    def front_visible(self) -> float:
        return min(1.0, self.front_pixels / self.front_silhouette) if self.front_silhouette else 0.0


@dataclass(frozen=True, slots=True)
class Perception:
    """One perception: the perceived cases (``B_rec ∪ B_det``) and the evidence behind them."""

    boxes: list[Box]
    detected: list[str]
    """Ids seen (recognised ones included), sorted."""
    recognised: list[str]
    views: dict[str, BoxView] = field(default_factory=dict)
    frame: RGBDFrame | None = None


class VisionSystem:
    """Detection and recognition from the camera, per the model in this module's docstring.

    Every random draw (reading chance, pose noise) comes from ``seed``: the same frames
    give the same perceptions.
    """

    def __init__(
        self,
        camera: Camera,
        *,
        seed: int = 0,
        min_pixels: int = 40,
        min_visible: float = 0.2,
        min_front: float = 0.6,
        min_front_pixels: int = 30,
        read_chance: float = 0.9,
        position_noise: float = 0.0,
        yaw_noise: float = 0.0,
        face_tol: float = 0.01,
        unreadable: Collection[str] = (),
    ) -> None:
        self.camera = camera
        self.rng = np.random.default_rng(seed)
        self.min_pixels = min_pixels
        self.min_visible = min_visible
        self.min_front = min_front
        self.min_front_pixels = min_front_pixels
        self.read_chance = read_chance
        self.position_noise = position_noise
        self.yaw_noise = yaw_noise
        self.face_tol = face_tol
        self.unreadable = frozenset(unreadable)
        """Cases whose label vision never reads (creased, glossy, printed on the back)."""

    @staticmethod
    def for_cell(cell: Cell, **options: Any) -> VisionSystem:
        return VisionSystem(Camera.from_spec(cell.layout.camera), **options)  # type: ignore[arg-type]

    def perceive(
        self, cell: Cell, *, exclude: Sequence[str] = (), keep_frame: bool = False
    ) -> Perception:
        """Render one frame and interpret it; ``exclude`` (the held case) is never reported."""
        cam = self.camera
        frame = capture(cell, cam)
        seg = frame.segmentation
        ids = sorted(k for k in cell.boxes if k not in set(exclude))
        views: dict[str, BoxView] = {}
        boxes: list[Box] = []
        for box_id in ids:
            body = cell.boxes[box_id]
            state = cell.box_state(box_id)
            mask = seg == body
            pixels = int(mask.sum())
            silhouette = self._silhouette(cell.corners(box_id))
            front_px, front_sil = self._front(state, mask, frame) if pixels else (0, 0)
            front_ok = front_sil > 0 and front_px >= self.min_front_pixels and (
                front_px / front_sil >= self.min_front)
            detected = pixels >= self.min_pixels and (
                front_ok or (silhouette > 0 and pixels / silhouette >= self.min_visible))
            # the draw happens for every candidate, so one case's luck never shifts another's
            lucky = bool(self.rng.random() < self.read_chance) if front_ok else False
            recognised = detected and front_ok and lucky and box_id not in self.unreadable
            views[box_id] = BoxView(box_id, pixels, silhouette, front_px, front_sil, detected,
                                    recognised)
            if detected:
                boxes.append(self._perceived(state, recognised))
        return Perception(
            boxes,
            [k for k in ids if views[k].detected],
            [k for k in ids if views[k].recognised],
            views,
            frame if keep_frame else None,
        )

    def _silhouette(self, corners: np.ndarray) -> int:
        uv, front = self.camera.project(corners)
        if not np.all(front):
            return 0
        return _polygon_pixels(_hull(uv), self.camera.width, self.camera.height)

    def _front(self, box: Box, mask: np.ndarray, frame: RGBDFrame) -> tuple[int, int]:
        """(visible, unoccluded) pixels of the front face; (0, 0) when it faces away."""
        name = front_face(box)
        centre, normal, (hw, hh) = box_faces(box)[name]
        to_cam = np.asarray(self.camera.position) - centre
        if float(to_cam @ normal) <= 0:
            return 0, 0
        up = np.array([0.0, 0.0, 1.0])
        across = np.cross(up, normal)
        quad = np.array([centre + sa * hw * across + sb * hh * up
                         for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        uv, front = self.camera.project(quad)
        if not np.all(front):
            return 0, 0
        expected = _polygon_pixels(_hull(uv), self.camera.width, self.camera.height)
        vs, us = np.nonzero(mask)
        if len(us) == 0:
            return 0, expected
        pts = self.camera.unproject(us.astype(float), vs.astype(float), frame.depth_buffer[vs, us])
        rel = pts - centre
        tol = self.face_tol
        on_face = (
            (np.abs(rel @ normal) < tol)
            & (np.abs(rel @ across) <= hw + tol)
            & (np.abs(rel @ up) <= hh + tol)
        )
        return int(on_face.sum()), expected

    def _perceived(self, state: Box, recognised: bool) -> Box:
        centre = np.asarray(state.center, dtype=float)
        yaw = state.yaw
        if self.position_noise > 0:
            centre = centre + self.rng.normal(0.0, self.position_noise, 3)
        if self.yaw_noise > 0:
            yaw = math.remainder(yaw + float(self.rng.normal(0.0, self.yaw_noise)), 2 * math.pi)
        return state.model_copy(update={
            "center": tuple(float(v) for v in centre),
            "yaw": yaw,
            "barcode": state.barcode if recognised else None,
            "weight": state.weight if recognised else None,
        })

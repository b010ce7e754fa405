"""What one camera's frame shows of a case's barcode label, and of the faces where it is not.

A label is read from the image when enough of it is in view (:func:`label_pixels`); a
face seen whole around its centre with no label there (:func:`bare_faces`) need not be
shown to the barcode reader. Each function looks through one camera; vision asks every
camera of the cell and keeps the best answer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.path import Path as PolygonPath

from depal.cell.box_fit import hull
from depal.cell.camera import Camera, RGBDFrame
from depal.cell.frames import rot_z
from depal.selection.cases import Box, label_patch

if TYPE_CHECKING:
    from depal.cell.world import Cell

__all__ = ["bare_faces", "box_corners", "label_pixels", "polygon_pixels", "silhouette"]


def polygon_pixels(poly: np.ndarray, width: int, height: int) -> int:
    """How many pixel centres of the image fall inside a convex polygon (clipped to the image)."""
    lo = np.maximum(np.floor(poly.min(axis=0)).astype(int), 0)
    hi = np.minimum(np.ceil(poly.max(axis=0)).astype(int), [width - 1, height - 1])
    if np.any(hi < lo):
        return 0
    us, vs = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
    grid = np.column_stack([us.ravel(), vs.ravel()])
    return int(PolygonPath(poly).contains_points(grid).sum())


def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))))


def box_corners(box: Box) -> np.ndarray:
    """The eight corners (8, 3) of a perceived case."""
    c = np.asarray(box.center, dtype=float)
    half = np.asarray(box.size, dtype=float) / 2
    signs = np.array([[sx, sy, s] for sx in (-1, 1) for sy in (-1, 1) for s in (-1, 1)])
    return c + (signs * half) @ rot_z(box.yaw).T


def silhouette(camera: Camera, box: Box) -> int:
    """Pixels ``box`` would cover in ``camera``'s image with nothing in front of it."""
    uv, front = camera.project(box_corners(box))
    if not np.all(front):
        return 0
    return polygon_pixels(hull(uv), camera.width, camera.height)


def label_pixels(cell: Cell, camera: Camera, frame: RGBDFrame, box_id: str,
                 uv: tuple[np.ndarray, np.ndarray]) -> tuple[int, int]:
    """(seen, unoccluded) pixels of the case's label in ``camera``'s frame: those the image
    shows of it (``uv``: the (v, u) of the case's segment; the renderer's exact depth, a
    stand-in for the label's printed pattern, which TinyRenderer does not draw), and those
    it would cover with nothing in front."""
    centre, normal, across, up = cell.label(box_id)
    if float((np.asarray(camera.position) - centre) @ normal) <= 0:
        return 0, 0
    hw, hh = cell.label_half(box_id)
    quad = np.array([centre + sa * hw * across + sb * hh * up
                     for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    quv, front = camera.project(quad)
    if not np.all(front):
        return 0, 0
    expected = polygon_pixels(hull(quv), camera.width, camera.height)
    vs, us = uv
    if len(us) == 0 or expected == 0:
        return 0, expected
    pts = camera.unproject(us.astype(float), vs.astype(float), frame.depth_buffer[vs, us])
    return int(cell.on_label(box_id, pts).sum()), expected


def bare_faces(camera: Camera, box: Box, points: np.ndarray, known: list[np.ndarray],
               min_pixels: int) -> list[np.ndarray]:
    """World normals of the faces of ``box``, not in ``known``, whose central label-sized
    patch ``camera`` shows (80 % of its pixels among ``points``, the case's depth points
    from that camera): no label is there (labels sit centred on a face)."""
    if len(points) == 0:
        return []
    rot = rot_z(box.yaw)
    half = np.array(box.size) / 2
    centre = np.array(box.center)
    eye = np.asarray(camera.position)
    out: list[np.ndarray] = []
    for axis, sign in ((0, -1.0), (0, 1.0), (1, -1.0), (1, 1.0), (2, 1.0)):
        normal = sign * rot[:, axis]
        if any(float(n @ normal) > 0.95 for n in [*known, *out]):
            continue
        face = centre + sign * half[axis] * rot[:, axis]
        if float((eye - face) @ normal) <= 0:
            continue  # faces away from the camera
        up_axis, across_axis, hw, hh = label_patch(box.size, axis)
        across, up = rot[:, across_axis], rot[:, up_axis]
        quad = np.array([face + a * hw * across + b * hh * up
                         for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        uv, front = camera.project(quad)
        if not np.all(front):
            continue
        # its area in pixels, not the pixel centres it covers: a face seen edge-on is a
        # sliver two pixels tall, whose centre count jumps by a row with a millimetre
        expected = _area(hull(uv))
        if expected < min_pixels:
            continue
        rel = points - face
        on = ((np.abs(rel @ normal) < 0.02) & (np.abs(rel @ across) <= hw)
              & (np.abs(rel @ up) <= hh))
        if int(on.sum()) >= 0.8 * expected:
            out.append(normal)
    return out

"""What the depth image shows over the pallet that no perceived case explains, as columns.

A case too hidden to fit, or one fallen where the segmenter sees only a sliver of it,
is still something the arm must not drive through: its depth points become obstacles
in the planning scene, each a square column from the pallet's top up to them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from depal.cell.camera import Camera, RGBDFrame
from depal.cell.frames import Pose
from depal.cell.knowledge import Believed

__all__ = ["unexplained_columns"]

PalletBounds = tuple[tuple[float, float], tuple[float, float], float]
"""((x0, x1), (y0, y1), top z) of the pallet (m)."""


def unexplained_columns(
    cameras: Sequence[Camera], frames: Sequence[RGBDFrame], explained: set[int],
    pallet: PalletBounds | None, size: float = 0.05,
) -> list[Believed]:
    """Columns (``size`` m square) from the pallet's top up to the highest point any
    camera's depth shows there that no body of ``explained`` (perceived cases, the cell's
    furniture, the arm) accounts for; none without a pallet."""
    if pallet is None:
        return []
    found = []
    for cam, frame in zip(cameras, frames, strict=True):
        mask = np.isfinite(frame.depth) & (frame.segmentation >= 0)
        mask &= ~np.isin(frame.segmentation & 0xFFFFFF, list(explained))
        vs, us = np.nonzero(mask)
        found.append(cam.unproject_depth(us.astype(float), vs.astype(float),
                                         frame.depth[vs, us]))
    pts = np.vstack(found)
    if len(pts) == 0:
        return []
    (x0, x1), (y0, y1), top = pallet
    m = 0.1
    keep = ((pts[:, 0] > x0 - m) & (pts[:, 0] < x1 + m) & (pts[:, 1] > y0 - m)
            & (pts[:, 1] < y1 + m) & (pts[:, 2] > top + 0.02))
    pts = pts[keep]
    if len(pts) < 3:
        return []
    keys = np.floor(pts[:, :2] / size).astype(np.int64)
    cells: dict[tuple[int, int], list[float]] = {}
    for (i, j), z in zip(map(tuple, keys), pts[:, 2], strict=True):
        cells.setdefault((i, j), []).append(float(z))
    out = []
    for (i, j), zs in sorted(cells.items()):
        if len(zs) < 3:  # a stray pixel or two is noise
            continue
        z = float(np.percentile(zs, 90))
        centre = np.array([(i + 0.5) * size, (j + 0.5) * size, (top + z) / 2])
        out.append(Believed((size, size, z - top), Pose(np.eye(3), centre)))
    return out

"""A case's pose and size from the 3-D points of its image segment: top face, then what is under it.

Pure numpy, no simulator. The perception module back-projects each segment's depth
pixels to robot-frame points; this module turns them into a box:

1. **Top face.** The points within a band under the segment's highest dense level are
   the top face; its height is their median z (cases stand upright on a level pallet, so
   the plane is horizontal; the band absorbs the depth noise).
2. **Oriented rectangle.** A minimum-area rectangle of the top points gives a first yaw;
   it is refined by fitting a straight line to the outermost point of each row of points
   along each of the four sides, and the sides are placed at the median of those
   outermost points plus half the sampling step (pixel centres lie inside the face).
3. **Occluded sides.** A side whose neighbourhood in the image is covered by something
   nearer the camera (another case standing higher) gives only a lower bound on the
   footprint; once the case is recognised its size from the manifest is laid from the
   sides that were seen.
4. **Height.** The depth image never shows a case's bottom when something stands in
   front of it; a case rests on the highest surface under its footprint that is below
   every point seen of it — the pallet, or the top of a case seen under it.

A segment that shows no top face (a case under another, seen only from the front) is
fitted from its front face: the face plane gives the yaw and the front, the points'
extent the width and height; its depth is unknown until recognised.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "BoxFit",
    "bottom_edge",
    "canonical",
    "convex_overlap",
    "dominant_plane",
    "face_tilt",
    "fit_front",
    "fit_top",
    "hull",
    "lay_footprint",
    "min_area_rect",
    "overlap_share",
    "rect_corners",
]

HIDDEN_SHARE = 0.3
"""A side is hidden when something nearer the camera covers this share of the samples
just outside it: a case standing on part of the top ends the top seen there, so the
edge fitted across it lies short of the real one (half, and a case on a third of the
side left the side "seen", and the case under it was lifted with it)."""

MAX_TURN_DEG = 8.0
"""How far (degrees) the refined yaw may turn from the min-area rectangle's."""


@dataclass(frozen=True, slots=True)
class BoxFit:
    """What one segment says about its case (robot frame, m, rad)."""

    center_xy: np.ndarray
    yaw: float
    """Of the footprint's first axis, in (−π/4, π/4] (a rectangle has no other meaning);
    for a front-only fit, its +x points into the front face."""
    footprint: np.ndarray
    """Extents along the yaw's x and y axes."""
    top_z: float
    lowest_z: float
    """The lowest point seen of the case: its bottom is no higher."""
    top_points: int
    front_only: bool = False
    occluded: tuple[bool, bool, bool, bool] = (False, False, False, False)
    """Sides whose extent is a lower bound: (−x, +x, −y, +y) of the fitted frame."""
    step: float = 0.0
    """The sampling step on the face (m per pixel)."""
    bottom_seen: bool = False
    """Whether ``lowest_z`` is the case's bottom edge (nothing in front hides it)."""


def hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (monotone chain) of 2-D points, counter-clockwise."""
    pts = np.unique(np.asarray(points, dtype=float), axis=0)
    if len(pts) <= 2:
        return pts
    order = np.lexsort((pts[:, 1], pts[:, 0]))
    pts = pts[order]

    def chain(seq: np.ndarray) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for pt in seq:
            while len(out) >= 2 and (
                (out[-1][0] - out[-2][0]) * (pt[1] - out[-2][1])
                - (out[-1][1] - out[-2][1]) * (pt[0] - out[-2][0])
            ) <= 0:
                out.pop()
            out.append(pt)
        return out

    lower, upper = chain(pts), chain(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def convex_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two convex 2-D polygons (vertices in order, either sense) share area: no
    edge of either separates them (touching edges do not count)."""
    if len(a) < 3 or len(b) < 3:
        return False
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.column_stack([-edges[:, 1], edges[:, 0]])
        pa, pb = a @ normals.T, b @ normals.T
        if np.any((pa.max(axis=0) <= pb.min(axis=0)) | (pb.max(axis=0) <= pa.min(axis=0))):
            return False
    return True


def _outline(points: np.ndarray, bins: int = 64) -> np.ndarray:
    """The points that can be on the hull: per column and per row of a grid, the extremes."""
    pts = np.asarray(points, dtype=float)
    if len(pts) < 4 * bins:
        return pts
    keep = np.zeros(len(pts), dtype=bool)
    for axis in (0, 1):
        other = pts[:, 1 - axis]
        span = float(np.ptp(other)) or 1.0
        rows = np.minimum((other - other.min()) / span * bins, bins - 1).astype(np.int64)
        order = np.lexsort((pts[:, axis], rows))
        r = rows[order]
        first = np.flatnonzero(np.r_[True, r[1:] != r[:-1]])
        last = np.r_[first[1:], len(order)] - 1
        keep[order[first]] = True
        keep[order[last]] = True
    return pts[keep]


def min_area_rect(points: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """(centre, yaw, extents) of the smallest rectangle around 2-D points (rotating calipers)."""
    h = hull(_outline(points))
    if len(h) < 3:
        lo, hi = points.min(axis=0), points.max(axis=0)
        return (lo + hi) / 2, 0.0, hi - lo
    best: tuple[float, float, np.ndarray, np.ndarray] | None = None
    edges = np.roll(h, -1, axis=0) - h
    for ex, ey in edges:
        yaw = math.atan2(ey, ex)
        c, s = math.cos(yaw), math.sin(yaw)
        local = h @ np.array([[c, -s], [s, c]])
        lo, hi = local.min(axis=0), local.max(axis=0)
        area = float(np.prod(hi - lo))
        if best is None or area < best[0]:
            best = (area, yaw, lo, hi)
    assert best is not None
    _, yaw, lo, hi = best
    c, s = math.cos(yaw), math.sin(yaw)
    centre = np.array([[c, -s], [s, c]]) @ ((lo + hi) / 2)
    return centre, yaw, hi - lo


def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def canonical(yaw: float, ext: np.ndarray) -> tuple[float, np.ndarray]:
    """The same rectangle (yaw, extents along its axes) with its yaw in (−π/4, π/4]."""
    ext = np.asarray(ext, dtype=float)
    while yaw > math.pi / 4:
        yaw -= math.pi / 2
        ext = ext[::-1]
    while yaw <= -math.pi / 4:
        yaw += math.pi / 2
        ext = ext[::-1]
    return yaw, ext


def _row_extremes(local: np.ndarray, axis: int, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Per row across ``axis`` (rows ``step`` wide), the least and greatest coordinate along
    ``axis``: the face's two boundaries in that row. Corner rows are left out."""
    other = local[:, 1 - axis]
    rows = np.floor((other - other.min()) / step).astype(np.int64)
    n = int(rows.max()) + 1
    lo = np.full(n, np.inf)
    hi = np.full(n, -np.inf)
    np.minimum.at(lo, rows, local[:, axis])
    np.maximum.at(hi, rows, local[:, axis])
    keep = np.isfinite(lo)
    lo, hi = lo[keep], hi[keep]
    trim = max(1, len(lo) // 12)  # at the corners the outermost point is on the next side
    return (lo[trim:-trim], hi[trim:-trim]) if len(lo) > 2 * trim + 2 else (lo, hi)


def _edge_support(local: np.ndarray, step: float) -> tuple[float, np.ndarray]:
    """How well the rows' outermost points lie on four straight sides — the count within
    half a step of each side's median, less their mean deviation in steps — and the
    sides' positions ((low, high) per axis)."""
    score = 0.0
    sides = np.zeros((2, 2))
    for axis in (0, 1):
        for j, ends in enumerate(_row_extremes(local, axis, 2 * step)):
            if len(ends) == 0:
                continue
            mid = float(np.median(ends))
            sides[axis, j] = mid
            dev = np.abs(ends - mid) / step
            near = dev <= 0.5
            score += float(near.sum()) - float(dev[near].sum()) / max(int(near.sum()), 1)
    return score, sides


def _refine(top: np.ndarray, centre: np.ndarray, yaw: float, step: float
            ) -> tuple[np.ndarray, float, np.ndarray]:
    """The yaw whose four sides hold the most rows' outermost points, then the sides at
    their medians. A partly hidden face has a slanted or ragged boundary where it is
    hidden; the sides that were seen are straight, and they win the vote."""
    best: tuple[float, float, np.ndarray] | None = None
    for grid in (np.radians(np.arange(-MAX_TURN_DEG, MAX_TURN_DEG + 1e-9, 1.0)),
                 np.radians(np.arange(-1.0, 1.0 + 1e-9, 0.2))):
        base = yaw if best is None else best[1]
        for d in grid:
            local = (top - centre) @ _rot(base + d)
            count, sides = _edge_support(local, step)
            if best is None or count > best[0]:
                best = (count, base + d, sides)
    assert best is not None
    _, yaw, sides = best
    centre = centre + _rot(yaw) @ sides.mean(axis=1)
    return centre, yaw, sides[:, 1] - sides[:, 0] + step  # pixel centres lie inside


def fit_top(
    points: np.ndarray,
    *,
    band: float = 0.02,
    min_top: int = 30,
    min_side: float = 0.08,
    min_fill: float = 0.5,
    occluded: Callable[[np.ndarray, float], np.ndarray] | None = None,
) -> BoxFit | None:
    """The box seen from above, or None when too little of a top face shows.

    ``points`` are the segment's robot-frame points (n, 3). ``occluded(samples, top_z)``,
    given 2-D points just outside a side, says for each whether the image shows
    something nearer the camera there (the side is hidden, not an edge). The top points
    must cover ``min_fill`` of their rectangle: a face's rim and a line of it seen through
    a gap between the cases on it make an L whose rectangle is a box that is not there.
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) < min_top:
        return None
    z = pts[:, 2]
    # the highest level holding a tenth of the points (a few stray high points are noise)
    z_sorted = np.sort(z)[::-1]
    level = z_sorted[min(len(z_sorted) - 1, max(min_top // 3, len(z_sorted) // 50))]
    top_mask = np.abs(z - level) < band
    top = pts[top_mask]
    if len(top) < min_top:
        return None
    top_z = float(np.median(top[:, 2]))
    top_mask = np.abs(z - top_z) < band
    top = pts[top_mask]
    xy = top[:, :2]
    centre, yaw, ext = min_area_rect(xy)
    if _fill(xy, centre, yaw, ext) < min_fill:
        return None  # lines of a face, not a face
    area = max(float(np.prod(ext)), 1e-6)
    step = math.sqrt(area / len(xy))
    centre, yaw, ext = _refine(xy, centre, yaw, step)
    yaw, ext = canonical(yaw, ext)
    if min(ext) < min_side:
        return None  # a sliver of a top face: the front tells more
    hidden = (False, False, False, False)
    if occluded is not None:
        hidden = _hidden_sides(centre, yaw, ext, step, top_z, occluded)
    lowest = float(np.percentile(z, 0.5)) - step / 2
    return BoxFit(centre, yaw, ext, top_z, lowest, len(top), False, hidden, step)


def _fill(xy: np.ndarray, centre: np.ndarray, yaw: float, ext: np.ndarray,
          cell: float = 0.025) -> float:
    """The share of ``cell``-sized squares of the rectangle that hold a point (a camera
    2 m away puts a dozen pixels in each square of a face it sees)."""
    n = np.maximum(np.floor(np.asarray(ext) / cell).astype(int), 1)
    local = (xy - centre) @ _rot(yaw) + np.asarray(ext) / 2
    ij = np.clip(np.floor(local / (np.asarray(ext) / n)).astype(int), 0, n - 1)
    return len(np.unique(ij[:, 0] * n[1] + ij[:, 1])) / float(n[0] * n[1])


def _hidden_sides(
    centre: np.ndarray, yaw: float, ext: np.ndarray, step: float, top_z: float,
    occluded: Callable[[np.ndarray, float], np.ndarray],
) -> tuple[bool, bool, bool, bool]:
    rot = _rot(yaw)
    out = []
    for axis in (0, 1):
        for sign in (-1.0, 1.0):
            other = 1 - axis
            along = np.linspace(-0.35, 0.35, 7) * ext[other]
            local = np.zeros((len(along), 2))
            local[:, axis] = sign * (ext[axis] / 2 + 2.5 * step + 0.005)
            local[:, other] = along
            samples = centre + local @ rot.T
            out.append(bool(np.mean(occluded(samples, top_z)) >= HIDDEN_SHARE))
    return (out[0], out[1], out[2], out[3])


def dominant_plane(points: np.ndarray, *, tol: float = 0.01, tries: int = 64,
                   upward: float | None = None, sample: int = 600
                   ) -> tuple[np.ndarray, np.ndarray] | None:
    """The plane (within ``tol`` m) the most ``points`` lie on: its unit normal (pointing
    up, or along +x for a plumb one) and which points lie on it; None if none is found.

    Candidates are ``tries`` planes through three points drawn with a fixed seed from at
    most ``sample`` of them; ``upward`` (a cosine) keeps only planes whose normal is that
    near vertical. The winner is refitted to all its points.
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) < 3:
        return None
    rng = np.random.default_rng(0)
    few = pts if len(pts) <= sample else pts[rng.choice(len(pts), sample, replace=False)]
    best: np.ndarray | None = None
    anchor = few[0]
    count = 0
    for _ in range(tries):
        a, b, c = few[rng.choice(len(few), 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = float(np.linalg.norm(n))
        if norm < 1e-9:
            continue
        n = n / norm
        if upward is not None and abs(float(n[2])) < upward:
            continue
        on = np.abs((few - a) @ n) < tol
        if int(on.sum()) > count:
            count, best = int(on.sum()), n * (1.0 if n[2] >= 0 else -1.0)
            anchor = a
    if best is None or count < 3:
        return None
    on = np.abs((pts - anchor) @ best) < tol
    face = pts[on]
    normal = np.linalg.svd(face - face.mean(axis=0), full_matrices=False)[2][-1]
    if normal[2] < 0 or (normal[2] == 0 and normal[0] < 0):
        normal = -normal
    on = np.abs((pts - face.mean(axis=0)) @ normal) < tol
    return normal, on


def face_tilt(points: np.ndarray, *, tol: float = 0.01, tries: int = 64,
              min_points: int = 30) -> float | None:
    """How far (degrees) the largest flat face among a segment's ``points`` is from level
    or plumb: about 0 for a case standing upright (its top level, its sides plumb), more
    for one lying tilted on what it fell on; None for too few points.

    The face is :func:`dominant_plane`'s.
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) < min_points:
        return None
    plane = dominant_plane(pts, tol=tol, tries=tries)
    if plane is None or int(plane[1].sum()) < 3:
        return None
    from_vertical = math.degrees(math.acos(min(1.0, abs(float(plane[0][2])))))
    return min(from_vertical, 90.0 - from_vertical)


def fit_front(points: np.ndarray, *, min_points: int = 30, facing: float = -1.0
              ) -> BoxFit | None:
    """The box seen only from the side: its face toward ``facing`` × x (−1: the face toward
    the robot; +1: the face a camera across the pallet sees), its plane, width and height.

    ``center_xy`` is then that face's centre, not the box's (its depth is unknown).
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) < min_points:
        return None
    xy = pts[:, :2]
    # the face toward the camera: the points nearest it, then the inliers of their line
    ahead = -facing * xy[:, 0]
    face = xy[ahead <= np.percentile(ahead, 10) + 0.03]
    for _ in range(2):
        mean = face.mean(axis=0)
        _, _, vt = np.linalg.svd(face - mean, full_matrices=False)
        along = vt[0]
        normal = np.array([-along[1], along[0]])
        if normal[0] * facing < 0:
            normal = -normal  # outward, toward the camera
        dist = (xy - mean) @ normal
        face = xy[np.abs(dist) < 0.01]
        if len(face) < min_points // 2:
            return None
    offsets = (face - mean) @ along
    lo, hi = float(offsets.min()), float(offsets.max())
    height = float(np.ptp(pts[:, 2]))
    step = math.sqrt(max((hi - lo) * height, 1e-6) / len(face))
    centre = mean + along * (lo + hi) / 2
    yaw = math.atan2(-normal[1], -normal[0])  # the fitted frame's +x points into the face
    # pixel centres lie half a step inside the bottom edge (the top edge often shows a rim)
    top, low = (float(v) for v in np.percentile(pts[:, 2], [99.5, 0.5]))
    return BoxFit(centre, yaw, np.array([0.0, hi - lo + step]), top,
                  low - step / 2, 0, True, (False, False, False, False), step)


def overlap_share(a: np.ndarray, b: np.ndarray, n: int = 12) -> float:
    """The share of quadrilateral ``a`` (4, 2) inside quadrilateral ``b`` (sampled)."""
    s, t = np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n)
    s, t = s.ravel()[:, None], t.ravel()[:, None]
    pts = a[0] + s * (a[1] - a[0]) + t * (a[3] - a[0])
    inside = np.ones(len(pts), dtype=bool)
    for k in range(4):
        edge = b[(k + 1) % 4] - b[k]
        rel = pts - b[k]
        inside &= (edge[0] * rel[:, 1] - edge[1] * rel[:, 0]) >= 0
    if not inside.any():  # the other winding
        inside = np.ones(len(pts), dtype=bool)
        for k in range(4):
            edge = b[(k + 1) % 4] - b[k]
            rel = pts - b[k]
            inside &= (edge[0] * rel[:, 1] - edge[1] * rel[:, 0]) <= 0
    return float(inside.mean())


def rect_corners(centre: np.ndarray, yaw: float, ext: np.ndarray) -> np.ndarray:
    """The four corners (4, 2) of a rectangle."""
    half = np.asarray(ext) / 2
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
    return np.asarray(centre) + local @ _rot(yaw).T


def lay_footprint(
    seen: np.ndarray, hidden: tuple[bool, bool, bool, bool], known: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """A known footprint laid over one seen in part: (extents, shift of the centre), both
    along the seen rectangle's axes.

    Of the two ways to turn the known footprint, the one that fits what was seen: an
    extent seen whole must match, one with a hidden side is only a lower bound. A short
    extent grows away from the side that was seen (centred when both or neither hid).
    """
    mx, my = (float(v) for v in seen)
    part = (hidden[0] or hidden[1], hidden[2] or hidden[3])

    def misfit(ax: float, ay: float) -> float:
        out = 0.0
        for side, got, partial in ((ax, mx, part[0]), (ay, my, part[1])):
            out += 10 * max(0.0, got - side - 0.02)
            out += (0.1 if partial else 1.0) * abs(side - got)
        return out

    kx, ky = known
    ext = np.array([ky, kx] if misfit(ky, kx) < misfit(kx, ky) else [kx, ky], dtype=float)
    shift = np.zeros(2)
    for axis in (0, 1):
        short = ext[axis] - (mx, my)[axis]
        if short <= 0.01:
            continue
        neg, pos = hidden[2 * axis], hidden[2 * axis + 1]
        if neg and not pos:
            shift[axis] = -short / 2
        elif pos and not neg:
            shift[axis] = short / 2
    return ext, shift


def bottom_edge(pts: np.ndarray, us: np.ndarray, vs: np.ndarray, shape: tuple[int, ...]
                ) -> float:
    """The height of a segment's bottom edge (its points ``pts`` at pixels ``us``, ``vs`` of
    an image of ``shape``): its lowest row of points less half the height one image row
    spans there (on a side face seen at a slant, several cm)."""
    z = pts[:, 2]
    low = float(np.percentile(z, 0.5))
    zimg = np.full(shape, np.nan)
    zimg[vs, us] = z
    pick = (z < low + 0.01) & (vs > 0)
    gaps = zimg[vs[pick] - 1, us[pick]] - z[pick]
    gaps = gaps[np.isfinite(gaps) & (gaps > 0)]
    gap = float(np.clip(np.median(gaps), 0.0, 0.06)) if len(gaps) else 0.0
    return low - gap / 2

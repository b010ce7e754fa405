"""What vision makes of the camera's frames: each case's pose and size from depth, and its label.

Per frame (:meth:`VisionSystem.perceive`):

1. The instance mask (the stand-in for a trained segmenter and tracker) gives each
   segment's pixels; nothing else is taken from the simulator.
2. The segment's depth pixels, noisy and with dropouts as the sensor reports them, are
   back-projected to robot-frame points; segments whose points do not stand over the
   pallet are not pallet cases.
3. :mod:`depal.cell.box_fit` fits the top face (or, for a case under another, the front
   face); heights come from what the case rests on (the pallet, or a case seen under it).
4. *Recognised* (barcode read by vision): detected, at least ``min_label_pixels`` pixels
   of its label in view and at least ``min_label_share`` of those it would cover with
   nothing in front (occlusion included), and the label is readable;
   ``read_chance`` (default 1: no coin flip) can model labels a scanner misreads. A
   recognised case's size and weight then come from the manifest, its footprint laid
   from the sides the camera saw.

The perceived set is ``B_rec ∪ B_det``: recognised cases carry their barcode, detected
ones none. Imports PyBullet (through the camera).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.path import Path as PolygonPath

from depal.cell.box_fit import (
    BoxFit,
    canonical,
    face_tilt,
    fit_front,
    fit_top,
    hull,
    lay_footprint,
    rect_corners,
)
from depal.cell.camera import Camera, DepthNoise, RGBDFrame, capture
from depal.cell.frames import Pose, rot_z
from depal.cell.knowledge import Believed, Knowledge, products
from depal.cell.world import label_patch
from depal.selection.cases import Box

if TYPE_CHECKING:
    from depal.cell.world import Cell

__all__ = ["BoxView", "Camera", "Perception", "RGBDFrame", "VisionSystem", "capture"]

MIN_CASE_HEIGHT = 0.05
"""No case is thinner (m): a surface less far under a top is that case's own side."""

SNAP = 0.03
"""A bottom seen this close (m) over a surface under it stands on that surface."""

MIN_SUPPORT = 0.15
"""The share of a case's footprint another case's top must cover to be what it stands on
(less is a neighbour whose perceived edge overlaps by noise)."""


def _polygon_pixels(poly: np.ndarray, width: int, height: int) -> int:
    """How many pixel centres of the image fall inside a convex polygon (clipped to the image)."""
    lo = np.maximum(np.floor(poly.min(axis=0)).astype(int), 0)
    hi = np.minimum(np.ceil(poly.max(axis=0)).astype(int), [width - 1, height - 1])
    if np.any(hi < lo):
        return 0
    us, vs = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
    grid = np.column_stack([us.ravel(), vs.ravel()])
    return int(PolygonPath(poly).contains_points(grid).sum())


def _overlap_share(a: np.ndarray, b: np.ndarray, n: int = 12) -> float:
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


@dataclass(frozen=True, slots=True)
class BoxView:
    """What the camera saw of one case in one frame."""

    id: str
    pixels: int
    silhouette: int
    """Pixels the perceived case would cover if nothing were in front of it."""
    label_pixels: int
    """Pixels of its barcode label in view (what a label detector finds in the image)."""
    label_expected: int
    """Pixels its label would cover unoccluded (0: it faces away from the camera)."""
    detected: bool
    recognised: bool
    fit: str = "none"
    """``top`` (its top face was fitted), ``front`` (only its front), ``none``."""
    hidden: tuple[bool, bool, bool, bool] = (False, False, False, False)
    """Sides of the perceived footprint (−x, +x, −y, +y of the case) the image did not
    show whole: there the case may reach further."""
    by_arm: bool = False
    """The arm stands in front of part of it: look again from out of the arm's way."""
    tilt_deg: float | None = None
    """:func:`~depal.cell.box_fit.face_tilt` of its points, when asked for (else None)."""

    @property
    def visible(self) -> float:
        """Visible share of the silhouette (capped at 1: edge pixels round up)."""
        return min(1.0, self.pixels / self.silhouette) if self.silhouette else 0.0



@dataclass(frozen=True, slots=True)
class Perception:
    """One perception: the perceived cases (``B_rec ∪ B_det``) and the evidence behind them."""

    boxes: list[Box]
    detected: list[str]
    """Ids seen (recognised ones included), sorted."""
    recognised: list[str]
    views: dict[str, BoxView] = field(default_factory=dict)
    frame: RGBDFrame | None = None
    unexplained: list[Believed] = field(default_factory=list)
    """Height-field columns over the pallet where the depth shows something no perceived
    case explains."""


@dataclass(slots=True)
class _Segment:
    id: str
    pixels: int
    points: np.ndarray
    fit: BoxFit | None
    by_arm: bool = False
    pixel_uv: tuple[np.ndarray, np.ndarray] = (np.zeros(0, int), np.zeros(0, int))
    """(v, u) of every pixel of the segment (dropped depth readings included)."""


class VisionSystem:
    """Cases from the camera's depth and instance mask, per this module's docstring.

    Every random draw (depth noise, reading chance) comes from ``seed``: the same scene
    gives the same perceptions. ``manifest`` is the pallet's list of cases (barcode, size,
    weight): what vision learns of a case once it has read its barcode.
    """

    def __init__(
        self,
        camera: Camera,
        *,
        seed: int = 0,
        noise: DepthNoise | None = None,
        manifest: Iterable[Box] = (),
        pallet: tuple[tuple[float, float], tuple[float, float], float] | None = None,
        min_pixels: int = 40,
        min_label_pixels: int = 10,
        min_label_share: float = 0.6,
        read_chance: float = 1.0,
        max_depth: float = 0.2,
        column_size: float = 0.05,
        unreadable: Collection[str] = (),
    ) -> None:
        self.camera = camera
        self.rng = np.random.default_rng(seed)
        self.noise = noise
        listed = list(manifest)
        self.sizes = products(listed)
        """Barcode → the manifest's case (size, weight)."""
        self.tallest = max((b.size[2] for b in listed), default=None)
        """The manifest's tallest case: no case seen is taller (None: no manifest)."""
        self.pallet = pallet
        """The pallet's footprint ((x lo, x hi), (y lo, y hi)) and top z; None: anywhere, z 0."""
        self.min_pixels = min_pixels
        self.min_label_pixels = min_label_pixels
        """The fewest pixels of a label in view for it to be decoded from the image."""
        self.min_label_share = min_label_share
        """The share of those the image must show (the rest hidden by what is in front)."""
        self.read_chance = read_chance
        self.max_depth = max_depth
        """How deep a case seen only from the front is taken to be (m), until its barcode
        is read: shallow, so that what stands behind it is not thought to rest on it."""
        self.column_size = column_size
        """The side (m) of the height field's columns over what no perceived case explains."""
        self.unreadable = frozenset(unreadable)
        """Cases whose label vision never reads (creased, glossy, printed on the back)."""
        self.read: dict[str, str | None] = {}
        """Case → the barcode vision read on it (once read, known in every later frame)."""
        self.bare: dict[str, list[np.ndarray]] = {}
        """Case → world normals of its faces seen whole around their centre, no label read
        there (labels sit centred on a face): the reader need not be shown those."""
        self.labels: dict[str, np.ndarray] = {}
        """Case → world normal of the face where the image shows its label, which did not
        decode (creased, glossy, a bad read): the face to show the reader first."""
        self.frames = 0
        self.fitted = 0
        """Frames interpreted and segment pixels fitted so far: the work compute.py prices."""

    @staticmethod
    def for_cell(cell: Cell, **options: Any) -> VisionSystem:
        spec = cell.layout.camera
        options.setdefault("noise", DepthNoise(spec.depth_noise, spec.dropout))
        pal = cell.layout.pallet
        (cx, cy, cz), (sx, sy, sz) = pal.center, pal.size
        options.setdefault("pallet", ((cx - sx / 2, cx + sx / 2), (cy - sy / 2, cy + sy / 2),
                                      cz + sz / 2))
        return VisionSystem(Camera.from_spec(spec), **options)

    # -- one frame ---------------------------------------------------------------------------

    def update(self, cell: Cell, knowledge: Knowledge, exclude: Sequence[str] = (),
               tilt_of: Collection[str] = ()) -> Perception:
        """Perceive, and make ``knowledge``'s pallet what the frame shows (the held case
        and the cases placed are not looked for)."""
        skip = set(exclude) | set(knowledge.placed)
        if knowledge.held is not None:
            skip.add(knowledge.held.box.id)
        per = self.perceive(cell, exclude=sorted(skip), tilt_of=tilt_of)
        if knowledge.heights:
            per = replace(per, boxes=[knowledge.measured(b) for b in per.boxes])
        knowledge.bare = {k: list(v) for k, v in self.bare.items()}
        knowledge.labels = dict(self.labels)
        knowledge.observe(per.boxes, per.unexplained, {k: v.hidden for k, v in per.views.items()})
        return per

    def perceive(
        self, cell: Cell, *, exclude: Sequence[str] = (), keep_frame: bool = False,
        tilt_of: Collection[str] = (),
    ) -> Perception:
        """Render one frame and interpret it; ``exclude`` (the held case) is never reported;
        the cases in ``tilt_of`` have their tilt measured (``BoxView.tilt_deg``)."""
        cam = self.camera
        frame = capture(cell, cam, noise=self.noise, rng=self.rng)
        skip = set(exclude)
        arm = _grow(np.isin(frame.segmentation, [cell.robot.body]
                            + [cell.boxes[k] for k in skip if k in cell.boxes]), 2)
        segments = [self._segment(frame, box_id, body, arm) for box_id, body in
                    sorted(cell.boxes.items()) if box_id not in skip]
        self.frames += 1
        self.fitted += sum(s.pixels for s in segments)
        fits = self._front_tops({s.id: s.fit for s in segments if s.fit is not None})
        for seg in segments:
            seg.fit = fits.get(seg.id, seg.fit)
        views: dict[str, BoxView] = {}
        boxes: list[Box] = []
        for seg in segments:
            box = self._box(seg, fits) if seg.fit is not None else None
            detected = box is not None and seg.pixels >= self.min_pixels
            label_px, label_all = (self._label_pixels(cell, frame, seg) if seg.pixels
                                   else (0, 0))
            silhouette = 0
            recognised = False
            if box is not None:
                silhouette = self._silhouette(box)
                seen = (label_px >= self.min_label_pixels
                        and label_px >= self.min_label_share * label_all)
                # the draw happens for every candidate, so one case's luck never shifts another's
                lucky = bool(self.rng.random() < self.read_chance) if seen else False
                read = (detected and seen and lucky and seg.id not in self.unreadable
                        and cell.specs[seg.id].label_readable)
                if read and seg.id not in self.read:
                    self.read[seg.id] = cell.specs[seg.id].barcode
                # a label read once stays read: the tracker keeps the case's identity
                recognised = detected and seg.id in self.read
                if recognised:
                    box = self._recognised(box, seg, self.read[seg.id])
                elif detected and seen:  # a label in view that would not decode
                    self.labels[seg.id] = cell.label(seg.id)[1]
                elif detected:
                    self._note_bare(box, seg)
            views[seg.id] = BoxView(seg.id, seg.pixels, silhouette, label_px,
                                    label_all, detected, recognised,
                                    "none" if seg.fit is None else
                                    ("front" if seg.fit.front_only else "top"),
                                    _hidden_sides(seg.fit, box), seg.by_arm,
                                    face_tilt(seg.points) if seg.id in tilt_of else None)
            if detected and box is not None:
                boxes.append(box)
        # front-only cases keep their bottoms: their own tops are what the rest stand on
        boxes = _stand_on(boxes, set(self.read) | {k for k, f in fits.items() if f.front_only})
        explained = {cell.boxes[k] for k, v in views.items() if v.detected}
        explained |= {cell.boxes[k] for k in skip if k in cell.boxes}
        explained |= set(cell.static.bodies) | {cell.robot.body}
        return Perception(
            boxes,
            [k for k, v in views.items() if v.detected],
            [k for k, v in views.items() if v.recognised],
            views,
            frame if keep_frame else None,
            self._height_field(frame, explained),
        )

    def _height_field(self, frame: RGBDFrame, explained: set[int]) -> list[Believed]:
        """Columns (``cell`` m square) from the pallet's top up to the highest point the depth
        image shows there that no perceived case, cell furniture or the arm explains."""
        if self.pallet is None:
            return []
        mask = np.isfinite(frame.depth) & (frame.segmentation >= 0)
        mask &= ~np.isin(frame.segmentation & 0xFFFFFF, list(explained))
        vs, us = np.nonzero(mask)
        if len(us) == 0:
            return []
        pts = self.camera.unproject_depth(us.astype(float), vs.astype(float), frame.depth[vs, us])
        (x0, x1), (y0, y1), top = self.pallet
        m = 0.1
        keep = ((pts[:, 0] > x0 - m) & (pts[:, 0] < x1 + m) & (pts[:, 1] > y0 - m)
                & (pts[:, 1] < y1 + m) & (pts[:, 2] > top + 0.02))
        pts = pts[keep]
        if len(pts) < 3:
            return []
        cell = self.column_size
        keys = np.floor(pts[:, :2] / cell).astype(np.int64)
        cells: dict[tuple[int, int], list[float]] = {}
        for (i, j), z in zip(map(tuple, keys), pts[:, 2], strict=True):
            cells.setdefault((i, j), []).append(float(z))
        out = []
        for (i, j), zs in sorted(cells.items()):
            if len(zs) < 3:  # a stray pixel or two is noise
                continue
            z = float(np.percentile(zs, 90))
            centre = np.array([(i + 0.5) * cell, (j + 0.5) * cell, (top + z) / 2])
            out.append(Believed((cell, cell, z - top), Pose(np.eye(3), centre)))
        return out

    def _segment(self, frame: RGBDFrame, box_id: str, body: int, arm: np.ndarray) -> _Segment:
        mask = frame.segmentation == body
        pixels = int(mask.sum())
        by_arm = bool(np.any(mask & arm))
        every = np.nonzero(mask)
        valid = np.isfinite(frame.depth[every])
        vs, us = every[0][valid], every[1][valid]
        if len(us) == 0:
            return _Segment(box_id, pixels, np.zeros((0, 3)), None, by_arm, every)
        pts = self.camera.unproject_depth(us.astype(float), vs.astype(float), frame.depth[vs, us])
        if not self._over_pallet(pts):
            return _Segment(box_id, pixels, pts, None, by_arm, every)

        def occluded(samples: np.ndarray, top_z: float) -> np.ndarray:
            return self._occluded(frame, samples, top_z)

        fit = fit_top(pts, occluded=occluded) or fit_front(pts)
        if fit is not None and self._bottom_seen(frame, pts, fit.lowest_z, body):
            fit = replace(fit, bottom_seen=True, lowest_z=_bottom_edge(pts, us, vs, frame))
        return _Segment(box_id, pixels, pts, fit, by_arm, every)

    def _bottom_seen(self, frame: RGBDFrame, pts: np.ndarray, lowest: float,
                     body: int) -> bool:
        """Whether the case's lowest points are its bottom edge: just under them in the
        image lies something lower (the pallet, the case under it), not the top of a case
        in front whose edge hides the rest."""
        low = pts[pts[:, 2] < lowest + 0.01]
        if len(low) < 5:
            return False
        cam = self.camera
        # where the image shows what lies 2 cm under each of them (straight down in the
        # world: on a side face the image's own "down" runs along the face)
        uv, _ = cam.project(low - np.array([0.0, 0.0, 0.02]))
        ui = np.rint(uv[:, 0]).astype(int)
        vi = np.rint(uv[:, 1]).astype(int)
        inside = (ui >= 0) & (ui < cam.width) & (vi >= 0) & (vi < cam.height)
        ui, vi = ui[inside], vi[inside]
        other = frame.segmentation[vi, ui] != body
        depth = frame.depth[vi, ui]
        ok = other & np.isfinite(depth)
        if ok.sum() < 3:
            return False
        under = cam.unproject_depth(ui[ok].astype(float), vi[ok].astype(float), depth[ok])
        # a support or the face of a case under it lies lower than the last row seen; the
        # top of a case in front, whose edge cut the view, lies higher
        return bool(np.mean(under[:, 2] < lowest - 0.003) >= 0.7)

    def _over_pallet(self, pts: np.ndarray) -> bool:
        if self.pallet is None:
            return True
        (x0, x1), (y0, y1), _ = self.pallet
        x, y = np.median(pts[:, 0]), np.median(pts[:, 1])
        return bool(x0 - 0.1 <= x <= x1 + 0.1 and y0 - 0.1 <= y <= y1 + 0.1)

    def _occluded(self, frame: RGBDFrame, samples: np.ndarray, top_z: float) -> np.ndarray:
        """For 2-D points at height ``top_z``: does the image show something nearer there?"""
        cam = self.camera
        pts = np.column_stack([samples, np.full(len(samples), top_z)])
        uv, front = cam.project(pts)
        ui, vi = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
        inside = front & (ui >= 0) & (ui < cam.width) & (vi >= 0) & (vi < cam.height)
        out = ~inside  # outside the image: unknown, so not an edge
        seen = frame.depth[vi[inside], ui[inside]]
        expected = cam.distance_along_axis(pts[inside])
        with np.errstate(invalid="ignore"):
            out[inside] = seen < expected - 0.015
        return out

    # -- the perceived case ------------------------------------------------------------------

    def _support(self, box_id: str, fit: BoxFit, corners: np.ndarray,
                 fits: dict[str, BoxFit]) -> float:
        """Where the case's bottom is: on the highest surface seen under its footprint (the
        pallet, a case's top, several at one height that it bridges) below every point seen
        of it, snapped to when its bottom edge was seen within 3 cm: no gap G would miss."""
        best = self.pallet[2] if self.pallet is not None else 0.0
        tops: list[tuple[float, float]] = []  # (top, share of the footprint it covers)
        for other, f in fits.items():
            if other == box_id:
                continue
            if not (best < f.top_z < fit.top_z - MIN_CASE_HEIGHT
                    and f.top_z <= fit.lowest_z + SNAP):
                continue
            if f.front_only:  # its depth is a guess: only the strip behind its face is sure
                into = np.array([math.cos(f.yaw), math.sin(f.yaw)])
                theirs = rect_corners(f.center_xy + into * 0.025, f.yaw,
                                      np.array([0.05, max(float(f.footprint[1]) - 0.02, 0.0)]))
                if _overlap_share(corners, theirs) >= 0.02:
                    best = max(best, f.top_z)
                continue
            theirs = rect_corners(f.center_xy, f.yaw, np.maximum(f.footprint - 0.02, 0.0))
            tops.append((f.top_z, _overlap_share(corners, theirs)))
        for top, _ in tops:  # bridging several at one height, it stands on them together
            if top > best and sum(a for z, a in tops
                                  if abs(z - top) <= 0.02 and a >= 0.03) >= MIN_SUPPORT:
                best = top
        if fit.bottom_seen and best + SNAP < fit.lowest_z < fit.top_z - MIN_CASE_HEIGHT:
            return fit.lowest_z  # it stands on something the camera does not see
        return best

    @staticmethod
    def _front_tops(fits: dict[str, BoxFit]) -> dict[str, BoxFit]:
        """A case seen only from the front has a case on it, whose front may overhang and
        hide the top of its face: its top is where the bottom edge of the case on it was
        seen, when that is higher than the top of its own face seen."""
        out = dict(fits)
        for key, f in fits.items():
            if not f.front_only:
                continue
            into = np.array([math.cos(f.yaw), math.sin(f.yaw)])
            strip = rect_corners(f.center_xy + into * 0.025, f.yaw,
                                 np.array([0.05, max(float(f.footprint[1]) - 0.02, 0.0)]))
            above = [c.lowest_z for k, c in fits.items()
                     if k != key and not c.front_only and c.bottom_seen
                     and f.top_z < c.lowest_z <= f.top_z + 0.1
                     and _overlap_share(strip, rect_corners(c.center_xy, c.yaw, c.footprint))
                     >= 0.3]
            if above:
                out[key] = replace(f, top_z=min(above))
        return out

    def _box(self, seg: _Segment, fits: dict[str, BoxFit]) -> Box:
        fit = seg.fit
        assert fit is not None
        if fit.front_only:
            width = float(fit.footprint[1])
            into = np.array([math.cos(fit.yaw), math.sin(fit.yaw)])
            depth = self.max_depth
            if self.pallet is not None:  # no deeper than the pallet behind its face
                far = self.pallet[0][1]
                depth = float(np.clip((far - fit.center_xy[0]) / max(into[0], 0.1),
                                      0.1, self.max_depth))
            centre_xy = fit.center_xy + into * depth / 2
            yaw, ext = fit.yaw, np.array([depth, width])
        else:
            centre_xy, yaw, ext = fit.center_xy, fit.yaw, fit.footprint
        corners = rect_corners(centre_xy, yaw, np.maximum(ext - 0.02, 0.0))
        bottom = self._support(seg.id, fit, corners, fits)
        height = max(fit.top_z - bottom, MIN_CASE_HEIGHT)
        if self.tallest is not None:  # no case of this pallet is taller
            height = min(height, self.tallest)
        yaw, ext = canonical(yaw, ext)
        return Box(id=seg.id, size=(float(ext[0]), float(ext[1]), height),
                   center=(float(centre_xy[0]), float(centre_xy[1]), fit.top_z - height / 2),
                   yaw=yaw)

    def _recognised(self, box: Box, seg: _Segment, barcode: str | None) -> Box:
        """The perceived case with what the manifest says of its product."""
        known = self.sizes.get(barcode) if barcode else None
        fit = seg.fit
        if known is None or fit is None:
            return box.model_copy(update={"barcode": barcode})
        kx, ky, kz = known.size
        top = box.center[2] + box.size[2] / 2
        if fit.front_only:
            # the side along the face is the one nearer the width seen
            width = float(fit.footprint[1])
            along, depth = (ky, kx) if abs(ky - width) <= abs(kx - width) else (kx, ky)
            into = np.array([math.cos(fit.yaw), math.sin(fit.yaw)])
            centre = fit.center_xy + into * depth / 2
            yaw, ext = canonical(fit.yaw, np.array([depth, along]))
        else:
            ext, shift = lay_footprint(fit.footprint, fit.occluded, (kx, ky))
            yaw = fit.yaw
            c, s_ = math.cos(yaw), math.sin(yaw)
            centre = fit.center_xy + shift[0] * np.array([c, s_]) + shift[1] * np.array([-s_, c])
        return box.model_copy(update={
            "barcode": barcode,
            "weight": known.weight,
            "size": (float(ext[0]), float(ext[1]), float(kz)),
            "center": (float(centre[0]), float(centre[1]), top - kz / 2),
            "yaw": float(yaw),
        })

    def _silhouette(self, box: Box) -> int:
        corners = _box_corners(box)
        uv, front = self.camera.project(corners)
        if not np.all(front):
            return 0
        return _polygon_pixels(hull(uv), self.camera.width, self.camera.height)

    def _note_bare(self, box: Box, seg: _Segment) -> None:
        """Remember the faces of ``box`` whose central, label-sized patch the frame shows
        (80 % of its pixels, from the depth points): no label is there."""
        rot = rot_z(box.yaw)
        half = np.array(box.size) / 2
        centre = np.array(box.center)
        known = self.bare.setdefault(box.id, [])
        cam = np.asarray(self.camera.position)
        for axis, sign in ((0, -1.0), (0, 1.0), (1, -1.0), (1, 1.0), (2, 1.0)):
            normal = sign * rot[:, axis]
            if any(float(n @ normal) > 0.95 for n in known):
                continue
            face = centre + sign * half[axis] * rot[:, axis]
            if float((cam - face) @ normal) <= 0:
                continue  # faces away from the camera
            up_axis, across_axis, hw, hh = label_patch(box.size, axis)
            across, up = rot[:, across_axis], rot[:, up_axis]
            quad = np.array([face + a * hw * across + b * hh * up
                             for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
            uv, front = self.camera.project(quad)
            if not np.all(front):
                continue
            expected = _polygon_pixels(hull(uv), self.camera.width, self.camera.height)
            if expected < self.min_label_pixels or len(seg.points) == 0:
                continue
            rel = seg.points - face
            on = ((np.abs(rel @ normal) < 0.02) & (np.abs(rel @ across) <= hw)
                  & (np.abs(rel @ up) <= hh))
            if int(on.sum()) >= 0.8 * expected:
                known.append(normal)

    def _label_pixels(self, cell: Cell, frame: RGBDFrame, seg: _Segment) -> tuple[int, int]:
        """(seen, unoccluded) pixels of the case's label: those the image shows of it (the
        renderer's exact depth, a stand-in for the label's printed pattern, which
        TinyRenderer does not draw), and those it would cover with nothing in front."""
        box_id = seg.id
        centre, normal, across, up = cell.label(box_id)
        to_cam = np.asarray(self.camera.position) - centre
        if float(to_cam @ normal) <= 0:
            return 0, 0
        hw, hh = cell.label_half(box_id)
        quad = np.array([centre + sa * hw * across + sb * hh * up
                         for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        uv, front = self.camera.project(quad)
        if not np.all(front):
            return 0, 0
        expected = _polygon_pixels(hull(uv), self.camera.width, self.camera.height)
        vs, us = seg.pixel_uv
        if len(us) == 0 or expected == 0:
            return 0, expected
        pts = self.camera.unproject(us.astype(float), vs.astype(float),
                                    frame.depth_buffer[vs, us])
        return int(cell.on_label(box_id, pts).sum()), expected


def _stand_on(boxes: list[Box], keep: set[str]) -> list[Box]:
    """No perceived case reaches down into another: one whose bottom was only bounded
    stands on the highest perceived top under it (the rest-on relation the dependency
    graph needs, for what is not read yet). Those in ``keep`` (read: the manifest's
    height) stay as they are."""
    rects = {b.id: rect_corners(np.array(b.center[:2]), b.yaw, np.array(b.size[:2]))
             for b in boxes}
    tops = {b.id: b.center[2] + b.size[2] / 2 for b in boxes}
    out = []
    for b in boxes:
        top, bottom = tops[b.id], b.center[2] - b.size[2] / 2
        if b.id not in keep:
            mine = rect_corners(np.array(b.center[:2]), b.yaw,
                                np.maximum(np.array(b.size[:2]) - 0.02, 0.0))
            under = [tops[o.id] for o in boxes if o.id != b.id
                     and bottom + 0.01 < tops[o.id] < top - MIN_CASE_HEIGHT
                     and _overlap_share(mine, rects[o.id]) >= MIN_SUPPORT]
            if under:
                bottom = max(under)
                b = b.model_copy(update={
                    "size": (b.size[0], b.size[1], top - bottom),
                    "center": (b.center[0], b.center[1], (top + bottom) / 2)})
        out.append(b)
    return out


def _grow(mask: np.ndarray, px: int) -> np.ndarray:
    """The mask grown by ``px`` pixels (a square dilation)."""
    out = mask.copy()
    for _ in range(px):
        grown = out.copy()
        grown[1:] |= out[:-1]
        grown[:-1] |= out[1:]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        out = grown
    return out


def _hidden_sides(fit: BoxFit | None, box: Box | None) -> tuple[bool, bool, bool, bool]:
    """The fit's hidden sides in the perceived case's frame (its depth, for a case seen
    only from the front: the back is never seen)."""
    if fit is None or box is None:
        return (False, False, False, False)
    if fit.front_only:
        # the fitted frame's x runs into the face; the perceived case's may be turned
        turned = abs(math.remainder(box.yaw - fit.yaw, math.pi)) > math.pi / 4
        return (False, False, True, True) if turned else (True, True, False, False)
    if abs(math.remainder(box.yaw - fit.yaw, math.pi / 2)) > 1e-6:
        return (False, False, False, False)
    turns = round((box.yaw - fit.yaw) / (math.pi / 2)) % 4
    h = fit.occluded
    if turns % 2 == 0:
        return h
    return (h[2], h[3], h[0], h[1])


def _bottom_edge(pts: np.ndarray, us: np.ndarray, vs: np.ndarray, frame: RGBDFrame) -> float:
    """The height of a segment's bottom edge: its lowest row of points less half the
    height one image row spans there (on a side face seen at a slant, several cm)."""
    z = pts[:, 2]
    low = float(np.percentile(z, 0.5))
    zimg = np.full(frame.depth.shape, np.nan)
    zimg[vs, us] = z
    pick = (z < low + 0.01) & (vs > 0)
    gaps = zimg[vs[pick] - 1, us[pick]] - z[pick]
    gaps = gaps[np.isfinite(gaps) & (gaps > 0)]
    gap = float(np.clip(np.median(gaps), 0.0, 0.06)) if len(gaps) else 0.0
    return low - gap / 2


def _box_corners(box: Box) -> np.ndarray:
    c = np.asarray(box.center, dtype=float)
    half = np.asarray(box.size, dtype=float) / 2
    cz, sz = math.cos(box.yaw), math.sin(box.yaw)
    rot = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    signs = np.array([[sx, sy, s] for sx in (-1, 1) for sy in (-1, 1) for s in (-1, 1)])
    return c + (signs * half) @ rot.T

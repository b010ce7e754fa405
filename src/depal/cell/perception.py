"""What vision makes of the cameras' frames: each case's pose and size from depth, and its label.

Per frame (:meth:`VisionSystem.perceive`), one image from each camera of the cell:

1. The instance mask (the stand-in for a trained segmenter and tracker) gives each
   segment's pixels; nothing else is taken from the simulator.
2. The segment's depth pixels, noisy and with dropouts as the sensor reports them, are
   back-projected to robot-frame points, every camera's together; segments whose points
   do not stand over the pallet are not pallet cases. A side is hidden only where every
   camera shows something nearer; a case under another seen from its front by one camera
   and its back by the other has its depth measured.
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

from depal.cell import label_reading
from depal.cell.box_fit import (
    BoxFit,
    bottom_edge,
    canonical,
    face_tilt,
    fit_front,
    fit_top,
    lay_footprint,
    overlap_share,
    rect_corners,
)
from depal.cell.camera import Camera, DepthNoise, RGBDFrame, capture, dilate
from depal.cell.height_field import unexplained_columns
from depal.cell.knowledge import Believed, Knowledge, products
from depal.cell.tilted import TiltedTop, tilted_top
from depal.selection.cases import Box
from depal.selection.limits import MAX_HEIGHT, MAX_SIDE, MIN_SIDE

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
    """The arm stands in front of part of it in the main camera (or of all of it, what the
    others see of it behind the arm there): look again from out of the arm's way."""
    tilt_deg: float | None = None
    """:func:`~depal.cell.box_fit.face_tilt` of its points, when asked for (else None)."""
    tilted: TiltedTop | None = None
    """Its top face, when it lies tilted (the perceived box is then widened to hold it)."""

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
class _Look:
    """One camera's share of a segment."""

    camera: Camera
    frame: RGBDFrame
    points: np.ndarray
    pixel_uv: tuple[np.ndarray, np.ndarray]
    """(v, u) of every pixel of the segment (dropped depth readings included)."""
    valid_uv: tuple[np.ndarray, np.ndarray]
    """(v, u) of the pixels behind ``points``."""


@dataclass(slots=True)
class _Segment:
    id: str
    looks: list[_Look]
    fit: BoxFit | None
    by_arm: bool = False

    @property
    def pixels(self) -> int:
        return sum(len(look.pixel_uv[0]) for look in self.looks)

    @property
    def points(self) -> np.ndarray:
        return np.vstack([look.points for look in self.looks])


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
        others: Sequence[Camera] = (),
        seed: int = 0,
        noise: DepthNoise | None = None,
        manifest: Iterable[Box] = (),
        pallet: tuple[tuple[float, float], tuple[float, float], float] | None = None,
        floor_z: float | None = None,
        min_pixels: int = 40,
        min_label_pixels: int = 10,
        min_label_share: float = 0.6,
        read_chance: float = 1.0,
        max_depth: float = 0.2,
        column_size: float = 0.05,
        unreadable: Collection[str] = (),
    ) -> None:
        self.camera = camera
        """The main camera: the one the arm keeps out of the way of before a frame."""
        self.cameras = [camera, *others]
        """Every camera; each frame fuses their images."""
        self.rng = np.random.default_rng(seed)
        self.noise = noise
        listed = list(manifest)
        self.sizes = products(listed)
        """Barcode → the manifest's case (size, weight)."""
        self.tallest = max((b.size[2] for b in listed), default=None)
        """The manifest's tallest case: no case seen is taller (None: no manifest)."""
        self.pallet = pallet
        """The pallet's footprint ((x lo, x hi), (y lo, y hi)) and top z; None: anywhere, z 0."""
        self.floor_z = floor_z
        """The floor's height: what a case beside the pallet (fallen off) stands on; None: the
        pallet's top is under every case."""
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
        self._tops: dict[str, tuple[np.ndarray, TiltedTop | None]] = {}
        """Per case, its fit (top, centre, footprint) and its tilted top when last fitted."""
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
        options.setdefault("others", [Camera.from_spec(c) for c in cell.layout.extra_cameras])
        pal = cell.layout.pallet
        (cx, cy, cz), (sx, sy, sz) = pal.center, pal.size
        options.setdefault("pallet", ((cx - sx / 2, cx + sx / 2), (cy - sy / 2, cy + sy / 2),
                                      cz + sz / 2))
        options.setdefault("floor_z", cell.layout.floor_z)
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
        knowledge.observe(per.boxes, per.unexplained, {k: v.hidden for k, v in per.views.items()},
                          {k: v.tilted for k, v in per.views.items() if v.tilted is not None},
                          [k for k, v in per.views.items() if v.fit == "front"])
        # a side hidden now but seen whole before, the case not moved: what was seen holds
        views = {k: replace(v, hidden=knowledge.hidden.get(k, v.hidden))
                 for k, v in per.views.items()}
        return replace(per, boxes=[knowledge.pallet.get(b.id, b) for b in per.boxes],
                       views=views)

    def perceive(
        self, cell: Cell, *, exclude: Sequence[str] = (), keep_frame: bool = False,
        tilt_of: Collection[str] = (),
    ) -> Perception:
        """Render one frame and interpret it; ``exclude`` (the held case) is never reported;
        the cases in ``tilt_of`` have their tilt measured (``BoxView.tilt_deg``)."""
        frames = [capture(cell, cam, noise=self.noise, rng=self.rng) for cam in self.cameras]
        frame = frames[0]
        skip = set(exclude)
        arm = dilate(np.isin(frame.segmentation, [cell.robot.body]
                            + [cell.boxes[k] for k in skip if k in cell.boxes]), 2)
        segments = [self._segment(frames, box_id, body, arm) for box_id, body in
                    sorted(cell.boxes.items()) if box_id not in skip]
        self.frames += len(frames)
        self.fitted += sum(s.pixels for s in segments)
        fits = self._front_tops({s.id: s.fit for s in segments if s.fit is not None})
        for seg in segments:
            seg.fit = fits.get(seg.id, seg.fit)
        views: dict[str, BoxView] = {}
        boxes: list[Box] = []
        for seg in segments:
            box = self._box(seg, fits) if seg.fit is not None else None
            tilted = None
            if box is not None and seg.fit is not None and not seg.fit.front_only:
                # a case leaning on what it fell on: the fit saw its top's upper strip
                tilted = self._tilted(seg.id, seg.fit, seg.points)
                if tilted is not None:
                    box = tilted.upright(box)
            detected = box is not None and seg.pixels >= self.min_pixels
            label_px, label_all = self._label_seen(cell, seg) if seg.pixels else (0, 0)
            silhouette = 0
            recognised = False
            if box is not None:
                silhouette = label_reading.silhouette(self.camera, box)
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
                if recognised and tilted is not None:  # the points say more than the manifest
                    box = box.model_copy(update={"barcode": self.read[seg.id]})
                elif recognised:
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
                                    face_tilt(seg.points) if seg.id in tilt_of else None,
                                    tilted)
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
            unexplained_columns(self.cameras, frames, explained, self.pallet,
                                self.column_size),
        )

    def _tilted(self, box_id: str, fit: BoxFit, points: np.ndarray) -> TiltedTop | None:
        """:func:`~depal.cell.tilted.tilted_top`, fitted again only when the case's fit
        moved (by 5 mm or more): most cases stand still from one perception to the next."""
        key = np.concatenate([[fit.top_z], fit.center_xy, fit.footprint])
        last = self._tops.get(box_id)
        if last is not None and np.all(np.abs(last[0] - key) < 0.005):
            return last[1]
        tilted = tilted_top(points)
        self._tops[box_id] = (key, tilted)
        return tilted

    def _segment(self, frames: Sequence[RGBDFrame], box_id: str, body: int,
                 arm: np.ndarray) -> _Segment:
        """The case's pixels in every camera's frame, fitted together: each camera's points
        are in the robot frame, and a side is hidden only where every camera is blocked."""
        looks = []
        by_arm = False
        for cam, frame in zip(self.cameras, frames, strict=True):
            mask = frame.segmentation == body
            if not looks:  # the arm is kept out of the main camera's way
                by_arm = bool(np.any(mask & arm))
            every = np.nonzero(mask)
            valid = np.isfinite(frame.depth[every])
            vs, us = every[0][valid], every[1][valid]
            pts = cam.unproject_depth(us.astype(float), vs.astype(float), frame.depth[vs, us])
            looks.append(_Look(cam, frame, pts, every, (vs, us)))
        if not by_arm and len(looks) > 1:
            # the arm over all of it in the main camera: what the others see of it lies
            # behind the arm there (seed 19's b21, just put back, believed 13 cm off)
            by_arm = any(_behind(looks[0].camera, arm, look.points) for look in looks[1:])
        seg = _Segment(box_id, looks, None, by_arm)
        pts = seg.points
        if len(pts) == 0 or not self._over_pallet(pts):
            return seg

        def occluded(samples: np.ndarray, top_z: float) -> np.ndarray:
            out = np.ones(len(samples), dtype=bool)
            for look in looks:
                out &= self._occluded(look.camera, look.frame, samples, top_z)
            return out

        fit = fit_top(pts, occluded=occluded) or self._fit_faces(looks)
        if fit is not None:
            for look in looks:
                if len(look.points) and self._bottom_seen(look, fit.lowest_z, body):
                    fit = replace(fit, bottom_seen=True,
                                  lowest_z=bottom_edge(look.points, *look.valid_uv[::-1],
                                                       look.frame.depth.shape))
                    break
        seg.fit = fit
        return seg

    @staticmethod
    def _fit_faces(looks: Sequence[_Look]) -> BoxFit | None:
        """A case under another, fitted from the side faces the cameras see: each camera's
        nearest face; a face seen by one camera and the opposite face by another give the
        case's depth (``footprint[0]``; else 0, unknown)."""
        faces = []
        for look in looks:
            if len(look.points) == 0:
                continue
            facing = 1.0 if look.camera.position[0] > float(np.median(look.points[:, 0])) else -1.0
            f = fit_front(look.points, facing=facing)
            if f is not None:
                faces.append(f)
        if not faces:
            return None
        first = faces[0]
        into = np.array([math.cos(first.yaw), math.sin(first.yaw)])
        for other in faces[1:]:
            back = np.array([math.cos(other.yaw), math.sin(other.yaw)])
            depth = float((other.center_xy - first.center_xy) @ into)
            if float(into @ back) < -0.95 and MIN_CASE_HEIGHT <= depth <= 1.2:
                return replace(first, footprint=np.array([depth, max(first.footprint[1],
                                                                     other.footprint[1])]),
                               top_z=max(first.top_z, other.top_z),
                               lowest_z=min(first.lowest_z, other.lowest_z))
        return first

    def _bottom_seen(self, look: _Look, lowest: float, body: int) -> bool:
        """Whether the case's lowest points are its bottom edge: just under them in the
        image lies something lower (the pallet, the case under it), not the top of a case
        in front whose edge hides the rest."""
        frame = look.frame
        low = look.points[look.points[:, 2] < lowest + 0.01]
        if len(low) < 5:
            return False
        cam = look.camera
        # where the image shows what lies 2 cm under each (straight down in the world)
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

    @staticmethod
    def _occluded(cam: Camera, frame: RGBDFrame, samples: np.ndarray, top_z: float
                  ) -> np.ndarray:
        """For 2-D points at height ``top_z``: does ``cam``'s image show something nearer
        there?"""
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
        best = self._ground(corners)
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
                if overlap_share(corners, theirs) >= 0.02:
                    best = max(best, f.top_z)
                continue
            theirs = rect_corners(f.center_xy, f.yaw, np.maximum(f.footprint - 0.02, 0.0))
            tops.append((f.top_z, overlap_share(corners, theirs)))
        for top, _ in tops:  # bridging several at one height, it stands on them together
            if top > best and sum(a for z, a in tops
                                  if abs(z - top) <= 0.02 and a >= 0.03) >= MIN_SUPPORT:
                best = top
        if fit.bottom_seen and best + SNAP < fit.lowest_z < fit.top_z - MIN_CASE_HEIGHT:
            return fit.lowest_z  # it stands on something the camera does not see
        return best

    def _ground(self, corners: np.ndarray) -> float:
        """The pallet's top under a footprint over its deck; the floor under one beside it
        (a case fallen off: the pallet is a solid block, nothing stands half in it)."""
        if self.pallet is None:
            return 0.0
        (x0, x1), (y0, y1), top = self.pallet
        if self.floor_z is None:
            return top
        deck = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
        return top if overlap_share(corners, deck) >= MIN_SUPPORT else self.floor_z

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
                     and overlap_share(strip, rect_corners(c.center_xy, c.yaw, c.footprint))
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
            depth = float(fit.footprint[0])  # both faces seen
            if depth <= 0:
                depth = self.max_depth
                if self.pallet is not None:  # no deeper than the pallet behind its face
                    (near, far), _, _ = self.pallet
                    room = (far - fit.center_xy[0] if into[0] >= 0
                            else fit.center_xy[0] - near)
                    depth = float(np.clip(room / max(abs(into[0]), 0.1), 0.1, self.max_depth))
            centre_xy = fit.center_xy + into * depth / 2
            yaw, ext = fit.yaw, np.array([depth, width])
        else:
            centre_xy, yaw, ext = fit.center_xy, fit.yaw, fit.footprint
        corners = rect_corners(centre_xy, yaw, np.maximum(ext - 0.02, 0.0))
        bottom = self._support(seg.id, fit, corners, fits)
        tallest = MAX_HEIGHT if self.tallest is None else self.tallest  # none is taller
        height = min(max(fit.top_z - bottom, MIN_CASE_HEIGHT), tallest, MAX_HEIGHT)
        yaw, ext = canonical(yaw, ext)
        ext = np.clip(ext, MIN_SIDE, MAX_SIDE)  # a sliver, or cases seen as one: a case's bounds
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

    def _note_bare(self, box: Box, seg: _Segment) -> None:
        """Remember the faces of ``box`` some camera shows bare around their centre."""
        known = self.bare.setdefault(box.id, [])
        for look in seg.looks:
            known += label_reading.bare_faces(look.camera, box, look.points, known,
                                              self.min_label_pixels)

    def _label_seen(self, cell: Cell, seg: _Segment) -> tuple[int, int]:
        """(seen, unoccluded) pixels of the case's label in the camera that shows most of it
        (:func:`~depal.cell.label_reading.label_pixels`)."""
        best = (0, 0)
        for look in seg.looks:
            px, expected = label_reading.label_pixels(cell, look.camera, look.frame, seg.id,
                                                      look.pixel_uv)
            enough = px >= self.min_label_pixels and px >= self.min_label_share * expected
            if enough:
                return px, expected
            if px > best[0] or best == (0, 0):
                best = (px, expected)
        return best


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
                     and overlap_share(mine, rects[o.id]) >= MIN_SUPPORT]
            if under:
                bottom = max(under)
                b = b.model_copy(update={
                    "size": (b.size[0], b.size[1], top - bottom),
                    "center": (b.center[0], b.center[1], (top + bottom) / 2)})
        out.append(b)
    return out


def _behind(camera: Camera, arm: np.ndarray, points: np.ndarray) -> bool:
    """Whether any of ``points`` (some 500 of them) falls on ``arm`` (a mask of
    ``camera``'s image): seen by another camera, hidden from this one by the arm."""
    if len(points) == 0:
        return False
    uv, front = camera.project(points[:: max(1, len(points) // 500)])
    u, v = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
    inside = front & (u >= 0) & (u < arm.shape[1]) & (v >= 0) & (v < arm.shape[0])
    return bool(np.any(arm[v[inside], u[inside]]))


def _hidden_sides(fit: BoxFit | None, box: Box | None) -> tuple[bool, bool, bool, bool]:
    """The fit's hidden sides in the perceived case's frame (its depth, for a case seen
    only from one side: its back was not seen)."""
    if fit is None or box is None or (fit.front_only and fit.footprint[0] > 0):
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

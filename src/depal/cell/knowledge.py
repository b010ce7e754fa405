"""What the cell believes is where: the cases its camera perceived, the cases it placed, the case
it holds, and what the depth image shows that no perceived case explains.

The planning scene, the grasp, lift and place decisions read this, never the simulator:

- *on the pallet*: the last perception's cases (pose and size as vision fitted them);
- *held*: from the grasp on, the case's believed pose in the TCP frame (the perceived
  pose against the TCP pose the joint encoders give); its size is refined when the
  manifest is read for its barcode;
- *placed*: where the cell let a case go (the TCP pose at release, times the held pose);
  a trolley exchanged takes its cases with it;
- *unexplained*: columns of a coarse height field over whatever the depth image showed
  that no perceived case explains (a case too hidden to fit, something fallen), as
  obstacles.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from depal.cell.box_fit import lay_footprint
from depal.cell.frames import Pose, rot_z
from depal.cell.tilted import TiltedTop, levelled
from depal.selection.cases import Box, GraspMode

__all__ = ["Believed", "Knowledge", "products"]

BodySpec = tuple[Sequence[float], Sequence[float], Sequence[float]]

HANG_TRUST = 0.02
"""How far (m) the wrist may put a held case's centre of mass from where vision put its
centre before the cell believes the wrist (vision's footprint is good to 1.4 cm at p95)."""

TIPPED = 0.05
"""How far (m) a case put back may be seen from where its top was let go before the cell
takes it to have tipped onto another face."""

_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


def products(manifest: Iterable[Box]) -> dict[str, Box]:
    """Barcode → the manifest's case for it, for every barcode whose cases agree in size
    (a barcode names a product, and a product one size; where the manifest disagrees,
    a read barcode tells nothing of the size)."""
    out: dict[str, Box] = {}
    mixed: set[str] = set()
    for b in manifest:
        if not b.barcode or b.barcode in mixed:
            continue
        have = out.get(b.barcode)
        if have is None:
            out[b.barcode] = b
        elif not np.allclose(sorted(have.size[:2]), sorted(b.size[:2]), atol=0.01) or abs(
                have.size[2] - b.size[2]) > 0.01:
            mixed.add(b.barcode)
            del out[b.barcode]
    return out


@dataclass(frozen=True, slots=True)
class Believed:
    """A case as the cell believes it: its size and pose (robot frame)."""

    size: tuple[float, float, float]
    pose: Pose

    @staticmethod
    def of(box: Box) -> Believed:
        return Believed(tuple(box.size), Pose(rot_z(box.yaw), np.asarray(box.center, float)))

    def corners(self) -> np.ndarray:
        half = np.asarray(self.size, dtype=float) / 2
        return self.pose.translation + (_SIGNS * half) @ self.pose.rotation.T

    def spec(self) -> BodySpec:
        return (self.size, tuple(float(v) for v in self.pose.translation),
                tuple(float(v) for v in self.pose.quaternion))

    def as_box(self, box_id: str, **fields: object) -> Box:
        """As a pallet case (upright: the yaw of its rotation about z)."""
        rot = self.pose.rotation
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        return Box(id=box_id, size=self.size,
                   center=tuple(float(v) for v in self.pose.translation), yaw=yaw,
                   **fields)  # type: ignore[arg-type]


@dataclass(slots=True)
class HeldBelief:
    box: Box
    """As perceived when taken (barcode and weight once known)."""
    mode: GraspMode
    tcp_to_box: Pose
    size: tuple[float, float, float]
    hidden: tuple[bool, bool, bool, bool] = (False, False, False, False)
    """Sides (−x, +x, −y, +y of the case) vision did not see whole."""
    bare: tuple[tuple[float, float, float], ...] = ()
    """Outward normals, in the case's own frame, of faces vision saw without a label."""
    label: tuple[float, float, float] | None = None
    """The outward normal, in the case's own frame, of the face vision saw its label on."""
    weighed: float | None = None
    """The wrist's reading (kg), once lifted and still."""
    lever: float | None = None
    """How far (m) the wrist's torque puts the case's centre of mass from the pad centre,
    its uncertainty added: measured once lifted, for a case held from above (whose pad
    plane is the horizontal plane the moment of its weight measures)."""


class Knowledge:
    """The cell's beliefs, per this module's docstring."""

    def __init__(self) -> None:
        self.pallet: dict[str, Box] = {}
        self.hidden: dict[str, tuple[bool, bool, bool, bool]] = {}
        """Per perceived case, the sides of its footprint the camera did not see whole."""
        self.tilted: dict[str, TiltedTop] = {}
        """The cases on the pallet lying tilted, by their top face (the pad takes it)."""
        self.set_down: dict[str, float] = {}
        """Cases put back on the pallet, by where their top was let go (m): one seen more
        than :data:`TIPPED` from it lies on another face."""
        self.front_only: set[str] = set()
        """The cases on the pallet believed as a face showed them (their depth a guess)."""
        self.bare: dict[str, list[np.ndarray]] = {}
        """Per case, the world normals of its faces vision saw whole without a label."""
        self.labels: dict[str, np.ndarray] = {}
        """Per case, the world normal of the face vision saw its label on (not decoded)."""
        self.placed: dict[str, Believed] = {}
        self.felt = 0
        """Obstacles felt in compartments so far (each a placed entry ``felt/<n>``)."""
        self.held: HeldBelief | None = None
        self.columns: list[Believed] = []
        self.observations = 0
        self.recentred = 0
        """Held cases recentred where the wrist's torque put them (:meth:`learn_hang`)."""
        self.manifest: dict[str, Box] = {}
        """Barcode → the manifest's case: what a barcode read tells of the held case."""
        self.counts: Counter[str] = Counter()
        """Barcode → how many cases of it the manifest lists."""
        self.heights: dict[str, float] = {}
        """Case → its height as measured at the reader (for a case the manifest gives no
        size): kept for a case put back, which the camera may not see whole again."""

    # -- from the camera ---------------------------------------------------------------------

    def measured(self, box: Box) -> Box:
        """``box`` as perceived, with its height as measured at the reader if it was (its
        top where the camera saw it)."""
        height = self.heights.get(box.id)
        top = box.center[2] + box.size[2] / 2
        if (set_down := self.set_down.pop(box.id, None)) is not None and abs(
                top - set_down) > TIPPED:
            # set down on the pallet, its top is not where the pad left it: it tipped over
            # onto another face, and what was measured of it is another side
            self.heights.pop(box.id, None)
            return box
        if height is None or abs(height - box.size[2]) < 1e-6:
            return box
        return box.model_copy(update={"size": (box.size[0], box.size[1], height),
                                      "center": (box.center[0], box.center[1],
                                                 top - height / 2)})

    def observe(
        self, boxes: Iterable[Box], columns: Iterable[Believed] = (),
        hidden: Mapping[str, tuple[bool, bool, bool, bool]] | None = None,
        tilted: Mapping[str, TiltedTop] | None = None,
        front_only: Iterable[str] = (),
    ) -> None:
        """A new perception: the pallet is what it shows (held and placed cases aside).

        ``front_only``: the cases seen only by a side face (their depth a guess)."""
        skip = set(self.placed) | ({self.held.box.id} if self.held is not None else set())
        before, hidden_before = self.pallet, self.hidden
        front_before, self.front_only = self.front_only, set(front_only)
        self.pallet = {b.id: b for b in boxes if b.id not in skip}
        # in place: the grasp checks read this very dict
        self.tilted.clear()
        self.tilted.update({k: v for k, v in (tilted or {}).items() if k in self.pallet})
        self.hidden = {k: v for k, v in (hidden or {}).items() if k in self.pallet}
        for k, b in self.pallet.items():  # what is hidden now was seen before
            old = before.get(k)
            now_hidden = self.hidden.get(k, (False,) * 4)
            if old is None or not _within(b, old):
                continue
            if k in front_before and k not in self.front_only:
                continue  # its top is seen now: that says more than a face's guessed depth
            # a case does not shrink: one seen smaller inside where it was seen, its top
            # and yaw the same, is the same case seen less (the arm or a neighbour in the
            # way, though no side of what is seen borders on what hides it)
            shrunk = b.size[0] * b.size[1] < 0.85 * old.size[0] * old.size[1]
            if shrunk or (any(now_hidden)
                          and sum(hidden_before.get(k, (False,) * 4)) < sum(now_hidden)):
                self.pallet[k] = b.model_copy(update={
                    "size": old.size, "center": old.center, "yaw": old.yaw})
                self.hidden[k] = hidden_before.get(k, (False,) * 4)
                if k in front_before:
                    self.front_only.add(k)
        self.columns = list(columns)
        self.observations += 1

    # -- from the arm's own actions ------------------------------------------------------------

    def as_held(self, box: Box, tcp: Pose, mode: GraspMode | str) -> tuple[Box, Pose]:
        """The case and TCP a pad of ``mode`` at ``tcp`` holds ``box`` (as perceived) by, as
        the held belief takes them: a tilted case taken from above as it will hang once
        the wrist turns the pad down (:func:`~depal.cell.tilted.levelled`)."""
        tilted = self.tilted.get(box.id)
        if tilted is None or GraspMode(mode) is not GraspMode.VERTICAL:
            return box, tcp
        return levelled(tilted, tcp, box)

    def hold(self, box: Box, tcp: Pose, mode: GraspMode) -> None:
        """The pad of ``mode`` holds ``box`` (as perceived when approached), its TCP at ``tcp``."""
        self.pallet.pop(box.id, None)
        self.tilted.pop(box.id, None)
        pose = Believed.of(box).pose
        def local(n: np.ndarray) -> tuple[float, float, float]:
            x, y, z = (float(v) for v in pose.rotation.T @ n)
            return x, y, z

        label = self.labels.get(box.id)
        self.held = HeldBelief(box, GraspMode(mode), tcp.inverse() @ pose, tuple(box.size),
                               self.hidden.pop(box.id, (False, False, False, False)),
                               tuple(local(n) for n in self.bare.get(box.id, [])),
                               None if label is None else local(label))
        if box.barcode is not None and box.barcode in self.manifest:
            # vision read its label: the manifest knows its true size and weight, which
            # a case seen in part (neighbours hiding its far sides) is larger than it looks
            self.learn_barcode(box.barcode)

    def learn_weight(self, kg: float, lever: float | None = None) -> None:
        """The wrist's force sensor weighed the held case (its barcode's weight, when
        known, is the manifest's: that stays) and, held from above, measured how far its
        centre of mass hangs from the pad (``lever``, m, its uncertainty added)."""
        h = self.held
        if h is not None:
            h.weighed = kg
            if lever is not None and h.mode == "vertical":
                h.lever = lever
        if h is not None and h.box.weight is None:
            h.box = h.box.model_copy(update={"weight": round(kg, 2)})

    def learn_hang(self, tcp: Pose, hang: np.ndarray, noise: float) -> None:
        """Where the wrist's torque puts the centre of mass of a case held from above
        (``hang``: world x, y from the TCP at ``tcp``, ``noise`` its 3 σ): a case seen
        whole is believed centred there — as a case of even density is — when that is
        more than :data:`HANG_TRUST` (or ``noise``) from where vision put it. Vision
        misjudges the pose of a case it sees little of by up to 12 cm; placed by that
        belief, such a case met a neighbour high above its spot and fell beside it."""
        h = self.held
        if h is None or h.mode != "vertical" or any(h.hidden):
            return
        centre = (tcp @ h.tcp_to_box).translation
        off = tcp.translation[:2] + np.asarray(hang, dtype=float)[:2] - centre[:2]
        if float(np.hypot(*off)) <= max(HANG_TRUST, noise):
            return
        move = tcp.rotation.T @ np.array([off[0], off[1], 0.0])
        h.tcp_to_box = Pose(h.tcp_to_box.rotation, h.tcp_to_box.translation + move)
        self.recentred += 1

    def identify(self, left: Mapping[str, int], *, side_tol: float = 0.025,
                 height_tol: float = 0.03, weight_tol: float = 0.04) -> str | None:
        """The one product of the manifest the held case can be, by its measured size and
        weight, or None.

        Only a case the camera saw whole (no side hidden) and the wrist weighed is
        matched, and only against the products with cases ``left`` (barcode → cases not
        stored yet). Each side within ``side_tol`` (m; vision measures a free case's
        footprint to 1.4 cm at p95), the height within ``height_tol``, the weight within
        ``weight_tol`` of the manifest's (the sensor's noise is 1 %). Two products that
        fit are two answers: the reader decides.
        """
        h = self.held
        if h is None or h.weighed is None or any(h.hidden) or h.box.barcode is not None:
            return None
        seen = sorted(h.size[:2])
        fits = [code for code, b in self.manifest.items()
                if left.get(code, 0) > 0 and b.weight is not None
                and all(abs(a - m) <= side_tol for a, m in zip(seen, sorted(b.size[:2]),
                                                               strict=True))
                and abs(h.size[2] - b.size[2]) <= height_tol
                and abs(h.weighed - b.weight) <= weight_tol * b.weight]
        return fits[0] if len(fits) == 1 else None

    def learn_barcode(self, barcode: str) -> None:
        """The reader read the held case's barcode: the manifest tells its size and weight."""
        h = self.held
        known = self.manifest.get(barcode)
        if h is None:
            return
        h.box = h.box.model_copy(update={
            "barcode": barcode, "weight": known.weight if known else h.box.weight})
        if known is not None:
            self.learn_size(known.size)

    def learn_bottom(self, bottom_z: float, tcp: Pose) -> None:
        """The held case's lowest point was measured at ``bottom_z``: its height follows
        (its top, held by the pad or seen by the camera, stays where it is)."""
        h = self.held
        if h is None or (h.box.barcode is not None and h.box.barcode in self.manifest):
            return  # the manifest's size is better
        now = self.held_at(tcp)
        top = float(now.corners()[:, 2].max())
        height = max(top - bottom_z, 0.05)
        self.heights[h.box.id] = height
        rot = now.pose.rotation
        vertical = int(np.argmax(np.abs(rot[2, :])))  # the case axis nearest the world z
        size = list(h.size)
        size[vertical] = height
        self.learn_size(size)

    def learn_face(self, turn: int, distance: float, tcp: Pose, window: Sequence[float],
                   looks: Sequence[float]) -> None:
        """The reader station measured the held case's side ``turn`` (0–3: its −x, −y, +x,
        +y), turned square to the window at ``window`` (x, y) that looks along ``looks``,
        ``distance`` in front of it: that side stands there, the opposite one where it
        was. A case vision saw only in part (neighbours hid its far sides) gets its true
        footprint this way, whether a label is read or not."""
        h = self.held
        if h is None or (h.box.barcode is not None and h.box.barcode in self.manifest):
            return  # the manifest's size is better
        axis, sign = ((0, -1.0), (1, -1.0), (0, 1.0), (1, 1.0))[turn % 4]
        hidden = list(h.hidden)  # (−x, +x, −y, +y): that side is known now
        hidden[2 * axis + (sign > 0)] = False
        h.hidden = (hidden[0], hidden[1], hidden[2], hidden[3])
        corners = self.held_at(tcp).corners()[:, :2]
        believed = float(((corners - np.asarray(window)) @ np.asarray(looks)).min())
        size = list(h.size)
        new = max(size[axis] + believed - distance, 0.05)
        grow = new - size[axis]
        if abs(grow) < 0.005:  # within the sensor's noise
            return
        size[axis] = new
        rot = h.tcp_to_box.rotation
        shift = np.zeros(3)
        shift[axis] = sign * grow / 2
        h.tcp_to_box = Pose(rot, h.tcp_to_box.translation + rot @ shift)
        h.size = (float(size[0]), float(size[1]), float(size[2]))

    def learn_size(self, size: Sequence[float]) -> None:
        """The held case's true size (from the manifest, its barcode read).

        The face the pad holds stays where it is (the case grows away from it), its top
        stays where it is, and a footprint side seen short grows away from the side the
        camera saw whole.
        """
        h = self.held
        if h is None:
            return
        rot = h.tcp_to_box.rotation  # the case's axes in the TCP frame
        into = rot.T @ np.array([0.0, 0.0, 1.0])  # the approach, in the case's axes
        along = int(np.argmax(np.abs(into)))
        old = np.asarray(h.size, dtype=float)
        ext, lay = lay_footprint(old[:2], h.hidden, (float(size[0]), float(size[1])))
        new = np.array([ext[0], ext[1], float(size[2])])
        shift = np.zeros(3)
        for axis in range(3):
            grow = new[axis] - old[axis]
            if axis == along:  # away from the pad when it grows, towards it when not
                shift[axis] = grow / 2 * math.copysign(1.0, into[axis])
            elif axis == 2:
                shift[axis] = -grow / 2
            else:
                shift[axis] = lay[axis]
        h.tcp_to_box = Pose(rot, h.tcp_to_box.translation + rot @ shift)
        h.size = (float(new[0]), float(new[1]), float(new[2]))
        h.hidden = (False, False, False, False)  # its size is known

    def held_offset(self) -> float:
        """How far (m, in the pad's plane) the held case's centre of mass may be from the
        pad centre. Where the cell believes it — but a case with footprint sides the
        cameras did not see whole, its size not known yet, may reach past them as far as
        the manifest's longest case (0.6 m without a manifest): its centre may then lie
        that much further off, and the pad must hold that moment. Once the wrist has
        measured it (:attr:`HeldBelief.lever`), what it measured: the moment itself."""
        h = self.held
        if h is None:
            return 0.0
        if h.lever is not None:
            return h.lever
        centre = h.tcp_to_box.translation
        if not any(h.hidden):
            return float(np.hypot(*centre[:2]))
        longest = max((max(b.size[:2]) for b in self.manifest.values()), default=0.6)
        rot = h.tcp_to_box.rotation
        moves = []
        for axis in (0, 1):
            grow = max(0.0, longest - h.size[axis]) / 2
            moves.append([0.0] + [sign * grow for k, sign in ((0, -1.0), (1, 1.0))
                                  if h.hidden[2 * axis + k]])
        return max(float(np.hypot(*(centre + rot @ np.array([dx, dy, 0.0]))[:2]))
                   for dx in moves[0] for dy in moves[1])

    def held_at(self, tcp: Pose) -> Believed:
        """The held case as the cell believes it, the TCP at ``tcp``."""
        assert self.held is not None
        return Believed(self.held.size, tcp @ self.held.tcp_to_box)

    def place(self, tcp: Pose) -> None:
        """The held case is let go with the TCP at ``tcp``: it stands there now."""
        h = self.held
        if h is None:
            return
        self.placed[h.box.id] = Believed(h.size, tcp @ h.tcp_to_box)
        self.held = None

    def put_back(self, tcp: Pose) -> None:
        """The held case is set down on the pallet again (the next perception will say where)."""
        h = self.held
        if h is None:
            return
        down = Believed(h.size, tcp @ h.tcp_to_box)
        self.pallet[h.box.id] = down.as_box(h.box.id, barcode=h.box.barcode,
                                            weight=h.box.weight)
        self.set_down[h.box.id] = float(down.corners()[:, 2].max())
        self.held = None

    def let_go(self) -> None:
        """The case fell: where it lies, only the camera can tell (on which face, too: its
        measured height is forgotten)."""
        if self.held is not None:
            self.heights.pop(self.held.box.id, None)
        self.held = None

    def feel(self, under: np.ndarray, floor_z: float) -> str:
        """The force guard stopped a case going down into a compartment: something stands
        under its footprint (``under``, its corners) up to their lowest point, above the
        floor at ``floor_z``, wherever the cell believed the cases it placed there. It is
        an obstacle until the trolley leaves (a placed entry: :meth:`forget` takes it)."""
        lo, hi = under.min(axis=0), under.max(axis=0)
        top = float(lo[2])
        size = (float(hi[0] - lo[0]), float(hi[1] - lo[1]), max(top - floor_z, 0.01))
        centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, top - size[2] / 2])
        felt = f"felt/{self.felt}"
        self.felt += 1
        self.placed[felt] = Believed(size, Pose(np.eye(3), centre))
        return felt

    def forget(self, box_ids: Iterable[str]) -> None:
        """Cases that left the cell (a trolley exchanged)."""
        for b in box_ids:
            self.placed.pop(b, None)
            self.pallet.pop(b, None)

    # -- what the planner reads ------------------------------------------------------------

    def believed(self, box_id: str) -> Believed | None:
        """The case as it lies: a tilted one as its top face says, not its upright model."""
        if (tilted := self.tilted.get(box_id)) is not None:
            return Believed(tilted.size(), tilted.pose())
        if box_id in self.pallet:
            return Believed.of(self.pallet[box_id])
        return self.placed.get(box_id)

    def corners(self, box_id: str) -> np.ndarray:
        b = self.believed(box_id)
        if b is None:
            raise KeyError(f"{box_id} is not known")
        return b.corners()

    def ids(self) -> list[str]:
        """Every case believed to stand somewhere (pallet and placed)."""
        return list(self.pallet) + list(self.placed)

    def body_specs(self) -> dict[str, BodySpec]:
        """Every obstacle believed (the held case aside), for a collision scene."""
        out = {k: self.tilted[k].spec() if k in self.tilted else Believed.of(b).spec()
               for k, b in self.pallet.items()}
        out.update({k: b.spec() for k, b in self.placed.items()})
        out.update({f"~depth{k}": c.spec() for k, c in enumerate(self.columns)})
        return out

    def beside(self, box_id: str, corners: np.ndarray, overlap: float = 0.01) -> list[str]:
        """The cases whose footprints overlap this one's (``corners``) by less than
        ``overlap`` (m) in x or y: side by side, so a vertical move of it passes them."""
        lo, hi = corners.min(axis=0)[:2], corners.max(axis=0)[:2]
        out = []
        for other in self.ids():
            if other == box_id:
                continue
            oc = self.corners(other)
            olo, ohi = oc.min(axis=0)[:2], oc.max(axis=0)[:2]
            if np.any(np.minimum(hi, ohi) - np.maximum(lo, olo) < overlap):
                out.append(other)
        return out

    def clearance(self, box_id: str, corners: np.ndarray) -> float:
        """How far to lift a case (``corners``): above the tops of its neighbours, 5 cm at
        least, 60 cm at most."""
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        top = lo[2]
        for other in self.ids():
            if other == box_id:
                continue
            oc = self.corners(other)
            olo, ohi = oc.min(axis=0), oc.max(axis=0)
            if np.all(olo[:2] < hi[:2] + 0.05) and np.all(ohi[:2] > lo[:2] - 0.05):
                top = max(top, float(ohi[2]))
        return float(min(0.6, max(0.05, top - lo[2] + 0.03)))


def _within(now: Box, before: Box, tol: float = 0.015) -> bool:
    """Whether ``now`` (a case seen in part) lies inside ``before`` (as it was seen), its
    top and yaw the same: the case has not moved, the cameras see less of it."""
    top_now, top_before = (b.center[2] + b.size[2] / 2 for b in (now, before))
    if abs(top_now - top_before) > 0.01:
        return False
    if abs(math.remainder(now.yaw - before.yaw, math.pi / 2)) > math.radians(2):
        return False
    rot = rot_z(before.yaw)[:2, :2]
    half = np.asarray(before.size[:2]) / 2 + tol
    signs = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)])
    corners = signs * np.asarray(now.size[:2]) / 2
    pts = corners @ rot_z(now.yaw)[:2, :2].T + np.asarray(now.center[:2])
    local = (pts - np.asarray(before.center[:2])) @ rot
    return bool(np.all(np.abs(local) <= half))


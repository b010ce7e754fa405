"""Where a case goes in a trolley or shelf compartment: the free spots, best first.

Pure geometry over a :class:`~depal.cell.layout.Compartment` and the corners of the
cases around it; no simulator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from depal.cell.frames import Pose, rot_z
from depal.cell.layout import Compartment, ReaderSpec
from depal.selection.cases import GraspMode

__all__ = ["OPEN_TOP_RISE", "facing_the_reader", "place_spots", "upright_orientations"]

OPEN_TOP_RISE = 0.1
"""How far (m) a stack in an open-top compartment may rise above the unit's top."""


def place_spots(
    comp: Compartment, ext: np.ndarray, cases: Sequence[np.ndarray], *, from_top: bool,
    front_inset: float,
) -> list[tuple[np.ndarray, float]]:
    """Where in ``comp`` a case of extents ``ext`` (unit axes) can go, best first.

    ``cases`` are the corners (8, 3) of the cases that may be in or near it. Each spot is
    (world centre, the height its way in must clear). Trolleys and shelves are filled
    horizontally: on the compartment floor first, from the unit's −x side across and from
    the back forwards, each case 2 cm from its neighbours; then on top of a case, centred
    over it as far as the walls allow (as a person would stack them). Coming in from the
    side (``from_top`` false), a case is set ``front_inset`` behind the opening.
    """
    half = comp.size / 2
    room = half[:2] - ext[:2] / 2 - 0.01
    if np.any(room < 0):
        return []
    floor = -half[2]
    gap = 0.02
    others: list[tuple[np.ndarray, np.ndarray]] = []  # local (lo, hi) of cases inside
    for corners in cases:
        loc = comp.local(corners)
        lo, hi = loc.min(axis=0), loc.max(axis=0)
        centre = (lo + hi) / 2
        if np.all(np.abs(centre[:2]) <= half[:2] + 0.02) and hi[2] > floor - 0.02 and (
            comp.open_top or lo[2] < half[2]
        ):
            others.append((lo, hi))
    clear_z = max([comp.wall_top] + [float(comp.center[2] + hi[2]) for _, hi in others])
    front_y = -half[1] + front_inset + ext[1] / 2
    xs = {0.0, -float(room[0]), float(room[0])}
    ys = {0.0, -float(room[1]), float(room[1])} if from_top else {front_y}
    for lo, hi in others:  # right beside each case already there
        xs |= {float(hi[0]) + gap + ext[0] / 2, float(lo[0]) - gap - ext[0] / 2}
        if from_top:
            ys |= {float(hi[1]) + gap + ext[1] / 2, float(lo[1]) - gap - ext[1] / 2}
    xs = {x for x in xs if abs(x) <= room[0] + 1e-9}
    ys = {y for y in ys if abs(y) <= room[1] + 1e-9}
    # an open top still bounds a stack: what rises far above the unit falls off in transit
    # and stands in the arm's way to the pallet's low far corners
    top = half[2] + OPEN_TOP_RISE if comp.open_top else half[2] - 0.02

    def overlapping(x: float, y: float) -> list[tuple[np.ndarray, np.ndarray]]:
        lo = np.array([x - ext[0] / 2, y - ext[1] / 2]) - 0.005
        hi = np.array([x + ext[0] / 2, y + ext[1] / 2]) + 0.005
        return [(olo, ohi) for olo, ohi in others
                if np.all(olo[:2] < hi) and np.all(ohi[:2] > lo)]

    def world(x: float, y: float, support: float) -> np.ndarray:
        local = np.array([x, y, support + ext[2] / 2 + 0.01])
        return comp.center + comp.rotation @ local

    on_floor = [(x, y) for x in xs for y in ys if not overlapping(x, y)]
    on_floor.sort(key=lambda xy: (round(xy[0], 4), -xy[1]))
    # a case on the floor of an open-top compartment is held by its walls, however tall
    out = [(world(x, y, floor), clear_z) for x, y in on_floor
           if comp.open_top or floor + ext[2] <= top][:8]
    stacked = []
    for lo, hi in others if from_top else []:
        # centred over the case, or shifted away from the walls as far as its centre
        # stays 3 cm inside the top it rests on
        mid, reach = (lo[:2] + hi[:2]) / 2, (hi[:2] - lo[:2]) / 2 - 0.03
        x, y = (float(v) for v in np.clip(mid, -room, room))
        support = float(hi[2])
        if np.any(np.abs(np.array([x, y]) - mid) > reach) or support + ext[2] > top:
            continue
        under = overlapping(x, y)
        # it rests on this case alone: nothing under it reaches as high
        if any(ohi[2] > support + 1e-3 for _, ohi in under) or sum(
                ohi[2] > support - 0.02 for _, ohi in under) != 1:
            continue
        stacked.append((support, x, -y, world(x, y, support)))
    stacked.sort(key=lambda c: (round(c[0], 4), round(c[1], 4), c[2]))
    return out + [(centre, clear_z) for *_, centre in stacked[:4]]


def upright_orientations(
    mode: GraspMode, tcp_to_box: Pose, box_now: Pose, comp: Compartment,
    size: np.ndarray,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Upright rotations for a case held so, placed in ``comp``, best first, each with the
    case's extents in the unit's axes: quarter turns about z nearest its yaw now for a case
    held from above; for one held from the side, the one that points the pad into the unit
    (the case is pushed in through the opening)."""
    rot_c = comp.rotation
    # the case's current yaw relative to the unit, snapped to quarter turns (upright)
    x_axis = box_now.rotation[:, 0]
    rel = math.atan2(float(x_axis @ rot_c[:, 1]), float(x_axis @ rot_c[:, 0]))
    if mode is GraspMode.VERTICAL:
        yaws = [rel + k * math.pi / 2 for k in (0, 1, -1, 2)]
        snapped = [round(y / (math.pi / 2)) * (math.pi / 2) for y in yaws]
        order = sorted(set(snapped), key=lambda y: abs(math.remainder(y - rel, 2 * math.pi)))
    else:
        # the pad normal (in the case frame) must point into the unit
        n_case = box_now.rotation.T @ (box_now @ tcp_to_box.inverse()).rotation[:, 2]
        ang_n = math.atan2(n_case[1], n_case[0])
        order = [-ang_n + math.pi / 2]  # unit +y is at angle π/2 in the unit's axes
    out = []
    for yaw in order:
        rot = rot_c @ rot_z(yaw)
        ext = np.abs(rot_z(yaw)) @ size
        out.append((rot, ext))
    return out


def facing_the_reader(
    rot: np.ndarray, size: Sequence[float], turn: int, reader: ReaderSpec, stand: float = 0.12
) -> tuple[np.ndarray, np.ndarray]:
    """(rotation, centre) of a held case (``rot``, ``size``) with its side face number
    ``turn`` (0–3: its −x, −y, +x, +y) square in front of the reader's window, ``stand``
    metres from it: the case turned about z only."""
    n = reader.normal
    axis, sign = ((0, -1.0), (1, -1.0), (0, 1.0), (1, 1.0))[turn % 4]
    normal = sign * rot[:, axis]
    yaw = math.atan2(-n[1], -n[0]) - math.atan2(normal[1], normal[0])
    window = np.array([reader.center[0], reader.center[1], reader.window_z])
    centre = window + np.array([n[0], n[1], 0.0]) * (stand + float(size[axis]) / 2)
    return rot_z(yaw) @ rot, centre

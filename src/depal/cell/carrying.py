"""Carrying a case on suction: the load a motion puts on the pad, slowing a motion to within
what the pad holds, and when a pad that does not hold lets go.

The load (:func:`~depal.cell.suction.load_n`) is the case's mass times its acceleration
less gravity, plus the moment of the centre of mass's offset from the pad. The cell plans
with what it believes (the manifest's weight once the barcode is read, the heaviest case
the arm may lift before; the offset of the perceived centre), and slows a motion until
its predicted load stays within ``margin`` of the hold. The physics then decides with the
truth (the case's real mass and where the pad really sits): a motion whose load exceeds
the hold slips at the first moment it does.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from depal.cell.kinematics import KR60, TCP_FRAMES
from depal.cell.knowledge import Knowledge
from depal.cell.layout import GripperSpec
from depal.cell.suction import hold_n, load_n
from depal.cell.timing import Trajectory, time_parameterise
from depal.cell.world import Cell
from depal.selection.cases import GraspMode

__all__ = ["accelerations", "believed_carry", "believed_hold", "slip_time", "true_slip",
           "within_hold"]


def accelerations(traj: Trajectory, kr60: KR60, frame: str, dt: float = 0.02
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(times, TCP accelerations (n, 3)) along ``traj``, by finite differences."""
    n = max(2, int(np.ceil(traj.duration / dt)))
    times = np.linspace(0.0, traj.duration, n + 1)
    step = times[1] - times[0] if n else dt
    pos = np.array([kr60.fk(traj.sample(float(t))[0], frame).translation for t in times])
    acc = np.zeros_like(pos)
    if len(pos) >= 3 and step > 0:
        acc[1:-1] = (pos[2:] - 2 * pos[1:-1] + pos[:-2]) / step**2
    return times, acc


def _loads(traj: Trajectory, kr60: KR60, frame: str, spec: GripperSpec, mass: float,
           offset: float) -> tuple[np.ndarray, np.ndarray]:
    times, acc = accelerations(traj, kr60, frame)
    return times, np.array([load_n(spec, mass, offset, a) for a in acc])


def within_hold(
    retime: Callable[[float], Trajectory], speed: float, kr60: KR60, frame: str,
    spec: GripperSpec, mode: GraspMode, mass: float, offset: float, margin: float = 0.8,
) -> Trajectory:
    """The motion ``retime(speed)``, slowed (speed × 0.8 at a time, down to 5 %) until the
    load predicted with ``mass`` and ``offset`` stays within ``margin`` × the hold."""
    hold = hold_n(spec, mode) * margin
    traj = retime(speed)
    while speed > 0.05:
        _, loads = _loads(traj, kr60, frame, spec, mass, offset)
        if loads.max(initial=0.0) <= hold:
            break
        speed *= 0.8
        traj = retime(speed)
    return traj


def slip_time(traj: Trajectory, kr60: KR60, frame: str, spec: GripperSpec, mode: GraspMode,
              mass: float, offset: float) -> tuple[float, float, float] | None:
    """(time, load, hold) of the first moment the true load exceeds the hold, or None."""
    hold = hold_n(spec, mode)
    times, loads = _loads(traj, kr60, frame, spec, mass, offset)
    over = np.flatnonzero(loads > hold)
    if len(over) == 0:
        return None
    k = int(over[0])
    return float(times[k]), float(loads[k]), hold


def believed_carry(path: np.ndarray, knowledge: Knowledge, cell: Cell, kr60: KR60,
                   speed: float, amax: np.ndarray) -> Trajectory:
    """A free motion along ``path`` (joint accelerations ``amax``), with the case the cell
    believes it holds slowed to what the pad holds (:func:`believed_hold`)."""
    return believed_hold(lambda v: time_parameterise([path], kr60.vmax, v, amax=amax),
                         knowledge, cell, kr60, speed)


def believed_hold(retime: Callable[[float], Trajectory], knowledge: Knowledge, cell: Cell,
                  kr60: KR60, speed: float) -> Trajectory:
    """The motion ``retime(speed)``, slowed to what the pad holds of the case the cell
    believes it holds: the manifest's weight, else the heaviest case the arm may lift; its
    centre where it may be (:meth:`~depal.cell.knowledge.Knowledge.held_offset`). With
    nothing held, just the motion."""
    h = knowledge.held
    if h is None:
        return retime(speed)
    mass = h.box.weight or cell.layout.robot.payload_kg - cell.tool_mass
    return within_hold(retime, speed, kr60, TCP_FRAMES[h.mode], cell.layout.gripper, h.mode,
                       mass, knowledge.held_offset())


def true_slip(traj: Trajectory | None, cell: Cell, kr60: KR60
              ) -> tuple[float, float, float] | None:
    """Whether the case really on the pad slips on ``traj`` (None: held still):
    (when, what load, what hold), or None. Physics: the real mass and pad position."""
    held = cell.held
    assert held is not None
    mass = cell.bc.getDynamicsInfo(cell.boxes[held.box], -1)[0]
    offset = float(np.hypot(*held.tcp_to_box.translation[:2]))
    spec = cell.layout.gripper
    if traj is None:
        load, hold = load_n(spec, mass, offset, np.zeros(3)), hold_n(spec, held.mode)
        return (0.0, load, hold) if load > hold else None
    return slip_time(traj, kr60, TCP_FRAMES[held.mode], spec, held.mode, mass, offset)

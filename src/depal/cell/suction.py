"""The gripper's two suction modules: whether a pad holds the case it touches, and letting go.

A pad holds only on the right face (vertical: the top; horizontal: a side), aligned with
it and close to it; holding is a fixed PyBullet constraint between the pad and the case at
their relative pose, which :class:`~depal.cell.world.Cell` then carries along.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from depal.cell.frames import Pose
from depal.cell.layout import GripperSpec
from depal.cell.world import Cell, GraspAttempt, Held, quat_matrix
from depal.selection.cases import GraspMode

__all__ = ["GRAVITY", "GRIPPER_LINKS", "PAD_LINKS", "grasp", "hold_n", "load_n", "release"]

GRAVITY = np.array([0.0, 0.0, -9.81])

PAD_LINKS = {GraspMode.VERTICAL: "pad_vertical", GraspMode.HORIZONTAL: "pad_horizontal"}
MAX_TOP_TILT_DEG = 50.0
"""The vertical pad holds a case's top face tilted up to this far from level (a case lying
tilted on what it fell on); the horizontal pad holds a side within ``max_angle_deg`` of
plumb."""

GRIPPER_LINKS = ("flange", "gripper", "pad_vertical", "pad_horizontal", "tcp_vertical",
                 "tcp_horizontal")
"""The gripper's links: a held case rests on them, so their contacts with it are off."""


def grasp(cell: Cell, box_id: str, mode: GraspMode | str, *, max_gap: float = 0.015,
          max_angle_deg: float = 10.0) -> GraspAttempt:
    """Switch on the ``mode`` pad: it holds ``box_id`` if it lies on the right face.

    Vertical must be on the top face (level, or tilted up to :data:`MAX_TOP_TILT_DEG`),
    horizontal on a side face; the pad normal within
    ``max_angle_deg`` of the face's inward normal, the pad centre within ``max_gap`` of
    the face plane and inside the face. Holding is a fixed constraint at the current
    relative pose of the two centre-of-mass frames, strong enough for 60 kg.
    """
    mode = GraspMode(mode)
    if cell.held is not None:
        return GraspAttempt(False, f"already holding {cell.held.box}")
    if box_id not in cell.boxes:
        return GraspAttempt(False, f"no case {box_id}")
    tcp = cell.tcp_pose(mode)
    normal = tcp.rotation[:, 2]
    pos, quat = cell.box_pose(box_id)
    rot = quat_matrix(quat)
    half = np.array(cell.specs[box_id].size) / 2
    # the face whose outward normal opposes the pad normal
    best = None
    for axis in range(3):
        for sign in (1, -1):
            n_out = sign * rot[:, axis]
            score = -float(n_out @ normal)
            if best is None or score > best[0]:
                best = (score, axis, sign, n_out)
    assert best is not None
    score, axis, sign, n_out = best
    if score < math.cos(math.radians(max_angle_deg)):
        return GraspAttempt(False, "pad not aligned with a face")
    if mode is GraspMode.VERTICAL and n_out[2] < math.cos(math.radians(MAX_TOP_TILT_DEG)):
        return GraspAttempt(False, "vertical pad must be on the top face")
    side_tol = math.sin(math.radians(max_angle_deg))
    if mode is GraspMode.HORIZONTAL and abs(float(n_out[2])) > side_tol:
        return GraspAttempt(False, "horizontal pad must be on a side face")
    centre = pos + sign * half[axis] * rot[:, axis]
    rel = tcp.translation - centre
    gap = float(rel @ n_out)
    if not -0.005 <= gap <= max_gap:
        return GraspAttempt(False, f"pad {gap * 1000:.0f} mm from the face")
    for other in range(3):
        if other != axis and abs(float(rel @ rot[:, other])) > half[other]:
            return GraspAttempt(False, "pad centre off the face")
    c = cell.bc
    pad = cell.links[PAD_LINKS[mode]]
    ls = c.getLinkState(cell.robot.body, pad, computeForwardKinematics=1)
    inv_pos, inv_orn = c.invertTransform(ls[0], ls[1])
    rel_pos, rel_orn = c.multiplyTransforms(inv_pos, inv_orn, list(pos), list(quat))
    body = cell.boxes[box_id]
    cid = c.createConstraint(cell.robot.body, pad, body, -1, p.JOINT_FIXED, [0, 0, 0],
                             rel_pos, [0, 0, 0], rel_orn, [0, 0, 0, 1])
    c.changeConstraint(cid, maxForce=20000.0)
    cell.grip(body)
    for name in GRIPPER_LINKS:  # the case rests on the pad: no contact fight
        c.setCollisionFilterPair(cell.robot.body, body, cell.links[name], -1, 0)
    tcp_to_box = tcp.inverse() @ Pose.from_quaternion(pos, quat)
    cell.held = Held(box_id, mode, PAD_LINKS[mode], cid, tcp_to_box, (rel_pos, rel_orn))
    return GraspAttempt(True)


def hold_n(spec: GripperSpec, mode: GraspMode | str) -> float:
    """What a pad holds (N): vacuum × area × efficiency; on a side face, the case's weight
    runs along the face and friction holds it."""
    force = spec.vacuum_kpa * 1000.0 * spec.pad[0] * spec.pad[1] * spec.efficiency
    return force if GraspMode(mode) is GraspMode.VERTICAL else force * spec.friction


def load_n(spec: GripperSpec, mass: float, offset: float, accel: np.ndarray) -> float:
    """What the pad must hold (N) for a case of ``mass`` whose centre of mass lies
    ``offset`` metres from the pad's centre along the face, accelerated by ``accel``:
    the force m (a − g), and the moment of the offset taken by the pad's nearer edge."""
    force = mass * float(np.linalg.norm(np.asarray(accel, dtype=float) - GRAVITY))
    lever = min(spec.pad) / 2
    return force * (1.0 + offset / lever)


def release(cell: Cell) -> str | None:
    """Switch the suction off; returns the case let go (None when nothing was held)."""
    if cell.held is None:
        return None
    cell.collide_when_apart(cell.boxes[cell.held.box],
                            [cell.links[name] for name in GRIPPER_LINKS])
    return cell.detach()

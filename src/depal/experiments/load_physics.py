"""A pallet's load in PyBullet, taken apart case by case: what stays standing, and how firmly.

The stability measure of ``depal experiment stability`` (docs/results.md, "Stability in
physics"). The cases are dynamic bodies on the pallet's top (a plane at z = 0, friction
0.6 as in the cell); there is no arm, so what moves, moves because of what was taken.
After each removal:

- **collapses**: the load settles under gravity; every case that moved more than 2 cm or
  turned more than 5° since before the removal is a collapse (as in ``depal run``);
- **fragile** (when asked: it costs four short simulations per removal): a jolt test. From
  the settled state, the pallet is accelerated sideways
  at :data:`JOLT_G` g for :data:`JOLT_S` s — in each of the four horizontal directions in
  turn, each from the same saved state — which is what a forklift's stop, a trolley
  pushed against the pallet or an arm brushing a column does. Every case that moves
  more than 2 cm or turns more than 5° relative to the pallet in any of the four is
  fragile. A compact load shrugs it off; a free-standing pillar of cases tips;
- **underhung**: cases resting on less than half of their footprint.

The jolt is applied as an inertial force (gravity tilted by atan(JOLT_G)), exact for a
rigid pallet, and the world is restored after it: it measures, it does not disturb.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as p

from depal.cell.bullet_client import BoundClient
from depal.selection.cases import Box

__all__ = ["JOLT_G", "JOLT_S", "LoadPhysics", "RemovalReport"]

JOLT_G = 0.4
"""Sideways acceleration of the jolt, in g: the strongest a whole load survives in this
physics (at 0.45 g cases slide on one another: PyBullet multiplies the two frictions), so
what it moves is what stands worse than the load as a block — a column less than 0.8
times as wide as its centre of mass is high."""
JOLT_S = 0.2
"""How long the jolt lasts (s)."""
MOVED_M = 0.02
TURNED_DEG = 5.0
FRICTION = 0.6
DENSITY = 200.0
STEP = 1.0 / 240.0


@dataclass(frozen=True, slots=True)
class RemovalReport:
    collapsed: tuple[str, ...]
    """Cases that moved or turned while the load settled after the removal."""
    fragile: tuple[str, ...]
    """Cases the jolt test moves or turns (relative to the pallet)."""
    underhung: tuple[str, ...]
    """Cases resting on less than half their footprint."""


class LoadPhysics:
    """The load of ``boxes`` in a PyBullet world of its own (DIRECT, deterministic)."""

    def __init__(self, boxes: Sequence[Box]) -> None:
        self.bc = c = BoundClient(connection_mode=p.DIRECT)
        c.setGravity(0, 0, -9.81)
        c.setTimeStep(STEP)
        plane = c.createCollisionShape(p.GEOM_PLANE)
        self.floor = c.createMultiBody(0, plane, -1, [0, 0, 0])
        c.changeDynamics(self.floor, -1, lateralFriction=FRICTION, restitution=0.0)
        self.bodies: dict[str, int] = {}
        self.sizes: dict[str, np.ndarray] = {}
        for box in boxes:
            half = [s / 2 for s in box.size]
            mass = box.weight or DENSITY * box.size[0] * box.size[1] * box.size[2]
            shape = c.createCollisionShape(p.GEOM_BOX, halfExtents=half)
            yaw = box.yaw / 2
            body = c.createMultiBody(mass, shape, -1, list(box.center),
                                     [0, 0, math.sin(yaw), math.cos(yaw)])
            c.changeDynamics(body, -1, lateralFriction=FRICTION, restitution=0.0,
                             activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING)
            self.bodies[box.id] = body
            self.sizes[box.id] = np.array(box.size, dtype=float)
        self.settle()

    def close(self) -> None:
        self.bc.disconnect()

    def __enter__(self) -> LoadPhysics:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- physics ---------------------------------------------------------------------------

    def settle(self, max_s: float = 2.0, min_s: float = 0.1) -> None:
        c = self.bc
        t = 0.0
        while t < max_s:
            for _ in range(12):
                c.stepSimulation()
            t += 12 * STEP
            if t >= min_s and self._still():
                return

    def _still(self, lin: float = 0.005, ang: float = 0.05) -> bool:
        for body in self.bodies.values():
            v, w = self.bc.getBaseVelocity(body)
            if np.linalg.norm(v) > lin or np.linalg.norm(w) > ang:
                return False
        return True

    def poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        get = self.bc.getBasePositionAndOrientation
        return {k: tuple(np.array(v) for v in get(b)) for k, b in self.bodies.items()}

    @staticmethod
    def _moved(before: dict[str, tuple[np.ndarray, np.ndarray]],
               after: dict[str, tuple[np.ndarray, np.ndarray]],
               shift: np.ndarray | None = None) -> list[str]:
        cos_tol = math.cos(math.radians(TURNED_DEG) / 2)
        out = []
        for k, (pos0, quat0) in before.items():
            if k not in after:
                continue
            pos, quat = after[k]
            offset = pos - pos0 - (shift if shift is not None else 0.0)
            if np.linalg.norm(offset) > MOVED_M or abs(float(np.dot(quat, quat0))) < cos_tol:
                out.append(k)
        return sorted(out)

    def jolt(self, g_lateral: float = JOLT_G) -> list[str]:
        """Cases the jolt test moves (relative to the pallet), the world left as it was."""
        c = self.bc
        before = self.poses()
        state = c.saveState()
        hit: set[str] = set()
        g = 9.81
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            c.restoreState(state)
            # the pallet accelerates by +a: in its frame every case feels −a
            c.setGravity(-dx * g_lateral * g, -dy * g_lateral * g, -g)
            for _ in range(round(JOLT_S / STEP)):
                c.stepSimulation()
            c.setGravity(0, 0, -g)
            self.settle(max_s=0.5, min_s=0.05)
            hit.update(self._moved(before, self.poses()))
        c.restoreState(state)
        c.removeState(state)
        return sorted(hit)

    def underhung(self) -> list[str]:
        """Cases (upright, above the floor) whose support covers less than half their
        footprint: the overlap of their bottom with the tops just under them."""
        poses = self.poses()
        lo, hi, ids = [], [], []
        for k, (pos, quat) in poses.items():
            rot = np.array(self.bc.getMatrixFromQuaternion(quat)).reshape(3, 3)
            half = np.abs(rot) @ (self.sizes[k] / 2)
            lo.append(pos - half)
            hi.append(pos + half)
            ids.append(k)
        if not ids:
            return []
        lo_a, hi_a = np.array(lo), np.array(hi)
        out = []
        for i, k in enumerate(ids):
            if lo_a[i, 2] < 0.01:
                continue  # on the pallet
            area = (hi_a[i, 0] - lo_a[i, 0]) * (hi_a[i, 1] - lo_a[i, 1])
            under = np.abs(hi_a[:, 2] - lo_a[i, 2]) < 0.015
            under[i] = False
            ox = np.clip(np.minimum(hi_a[:, 0], hi_a[i, 0]) - np.maximum(lo_a[:, 0], lo_a[i, 0]),
                         0, None)
            oy = np.clip(np.minimum(hi_a[:, 1], hi_a[i, 1]) - np.maximum(lo_a[:, 1], lo_a[i, 1]),
                         0, None)
            if float(np.sum((ox * oy)[under])) < 0.5 * area:
                out.append(k)
        return sorted(out)

    def remove(self, box_id: str, *, jolt: float | None = None) -> RemovalReport:
        """Take ``box_id`` away (straight up, out of the world), let the rest settle, and
        measure: collapses, fragile cases (the jolt test at ``jolt`` g, when given),
        underhung cases."""
        before = self.poses()
        before.pop(box_id, None)
        self.bc.removeBody(self.bodies.pop(box_id))
        self.sizes.pop(box_id)
        self.settle()
        collapsed = self._moved(before, self.poses())
        fragile = self.jolt(jolt) if jolt else []
        return RemovalReport(tuple(collapsed), tuple(fragile), tuple(self.underhung()))

"""The cell's physics world in PyBullet: the cases as dynamic bodies, stepping, collapses.

:class:`Cell` holds the arm (driven kinematically: its joints are set, never simulated),
the static furniture and the cases; physics is stepped only where contacts matter
(lifting, placing, settling), which keeps a run faster than real time. A case the
suction holds (:mod:`depal.cell.suction`) is carried along with its pad. The poses it
reports are the simulator's truth: for scoring and tests, never for the cell's decisions.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet as p

from depal.cell import sleeping as bullet_sleep
from depal.cell.bullet_client import BoundClient
from depal.cell.frames import Pose
from depal.cell.kinematics import TCP_FRAMES
from depal.cell.layout import CellLayout, Compartment, load_layout
from depal.cell.planning import BodySpec
from depal.cell.scene import build_static, link_boxes, load_robot
from depal.cell.timing import Trajectory
from depal.selection.cases import LABEL_FACES, Box, GraspMode, LabelFace, label_patch
from depal.selection.pallet import Pallet

__all__ = [
    "BOX_DENSITY",
    "TORQUE_SIGMA_NM",
    "Cell",
    "GraspAttempt",
    "Held",
    "quat_matrix",
]

TOOL_LINKS = frozenset(
    {"flange", "gripper", "pad_vertical", "pad_horizontal", "tcp_vertical", "tcp_horizontal"})
"""The links of the gripper (in robots/kr60.urdf): what the payload carries besides the case."""


BOX_DENSITY = 200.0
"""kg/m³ assumed for a case without a weight (a packed cardboard case)."""

TORQUE_SIGMA_NM = 0.2
"""The wrist force-torque sensor's noise on each torque axis (N·m), at rest."""


GUARD_BACK_STEPS = 10
"""Physics steps of its path the arm goes back when the force guard stops it."""

SOLVER_ITERATIONS = 50
"""Bullet's constraint-solver iterations per step (its default). 20 or 30 step a full load
faster but change what it does when a case slides out from between its neighbours: they
stored 787 and 788 cases of 828 on the 20 full pallets against 807 and 819."""


@dataclass(slots=True)
class Held:
    """The case on a pad: which, by which module, and where it sits relative to the pad."""

    box: str
    mode: GraspMode
    link: str
    """The pad link the case is fixed to."""
    constraint: int
    tcp_to_box: Pose
    """The case's pose in the TCP frame, fixed at grasp time."""
    com_offset: tuple[Any, Any]
    """The case's pose in the pad link's centre-of-mass frame (the constraint's frame)."""


@dataclass(frozen=True, slots=True)
class GraspAttempt:
    """Whether the suction holds, and why not (the pad off the face, the wrong face...)."""

    ok: bool
    reason: str | None = None


def quat_matrix(quat: Sequence[float]) -> np.ndarray:
    return np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)


class Cell:
    """The cell in a PyBullet world of its own: arm, static furniture, cases as dynamic bodies.

    ``time`` is simulated seconds. The arm is kinematic: its joints are set, never
    simulated, so physics is spent only on the cases. The same seed and the same calls
    give the same world (PyBullet is deterministic; ``rng`` is the only randomness).

    Friction is Bullet's pyramid unless ``cone_friction`` (the pyramid steps a full load
    1.6 × faster); with ``sleeping``, cases at rest away from the gripper are not stepped
    (:mod:`depal.cell.sleeping`).
    """

    def __init__(
        self,
        layout: CellLayout | None = None,
        *,
        seed: int = 0,
        gui: bool = False,
        time_step: float = 1.0 / 240.0,
        friction: float = 0.6,
        solver_iterations: int = SOLVER_ITERATIONS,
        sleeping: bool = True,
        cone_friction: bool = False,
    ) -> None:
        self.layout = layout or load_layout()
        self.bc = BoundClient(connection_mode=p.GUI if gui else p.DIRECT)
        c = self.bc
        c.setGravity(0, 0, -9.81)
        c.setTimeStep(time_step)
        c.setPhysicsEngineParameter(numSolverIterations=solver_iterations,
                                    enableConeFriction=int(cone_friction))
        self.time_step = time_step
        self.friction = friction
        self.static = build_static(c, self.layout)
        self.robot = load_robot(c, self.layout, self.static)
        self.joints = self.robot.joints
        self.links = self.robot.links
        self.sleeping = sleeping
        bullet_sleep.keep_awake(c, self.robot.body, self.links.values())
        self.tool_mass = float(sum(c.getDynamicsInfo(self.robot.body, idx)[0]
                                   for name, idx in self.links.items() if name in TOOL_LINKS))
        """The gripper's mass (kg): what the payload carries besides the case."""
        self.rng = np.random.default_rng(seed)
        self.seed = seed
        self.labels: dict[str, LabelFace] = {}
        """Case → the face its label is on (its own frame): the manifest's, or drawn."""
        self.time = 0.0
        self.boxes: dict[str, int] = {}
        self.specs: dict[str, Box] = {}
        self._apart: dict[int, tuple[int, ...]] = {}
        """Case body → gripper links whose contacts with it come back once they are apart
        (see :meth:`collide_when_apart`)."""
        self.held: Held | None = None
        self._snapshot: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.robot_contacts = 0
        """Physics steps in which the arm touched a case it does not hold."""
        self.tripped: tuple[float, str] | None = None
        """What stopped the last guarded drive: the force (N) and what it came from."""
        self._compartments = self.layout.compartments()
        self._stepping = False
        self._forces = [1e6] * len(self.joints)
        self._q_cmd: list[float] = []
        self._qd_cmd: list[float] = []
        self.set_arm(self.layout.home)

    def close(self) -> None:
        self.bc.disconnect()

    # -- cases -----------------------------------------------------------------------------

    def load_pallet(self, pallet: Pallet | Iterable[Box]) -> None:
        """Add the cases as dynamic bodies (mass from ``weight``, else 200 kg/m³)."""
        c = self.bc
        for box in pallet.boxes if isinstance(pallet, Pallet) else pallet:
            half = [s / 2 for s in box.size]
            mass = box.weight or BOX_DENSITY * box.size[0] * box.size[1] * box.size[2]
            tint = (zlib.crc32(box.id.encode()) % 1000) / 1000.0
            colour = (0.72 + 0.12 * tint, 0.56 + 0.1 * tint, 0.36 + 0.08 * (1 - tint), 1.0)
            shape = c.createCollisionShape(p.GEOM_BOX, halfExtents=half)
            vis = c.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=colour)
            half_yaw = box.yaw / 2
            body = int(c.createMultiBody(mass, shape, vis, list(box.center),
                                         [0, 0, math.sin(half_yaw), math.cos(half_yaw)]))
            c.changeDynamics(body, -1, lateralFriction=self.friction, restitution=0.0,
                             activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING
                             if self.sleeping else p.ACTIVATION_STATE_DISABLE_SLEEPING,
                             sleepThreshold=bullet_sleep.SLEEP_MOTION)
            self.boxes[box.id] = body
            self.specs[box.id] = box
            self.labels[box.id] = box.label_face or LABEL_FACES[
                zlib.crc32(f"{self.seed}/{box.id}".encode()) % len(LABEL_FACES)]

    def remove_box(self, box_id: str) -> None:
        if self.held is not None and self.held.box == box_id:
            self.detach()
        body = self.boxes.pop(box_id)
        self._apart.pop(body, None)
        # a filter pair outlives its body and would pass to the next body given its id
        for link in self.links.values():
            self.bc.setCollisionFilterPair(self.robot.body, body, link, -1, 1)
        self.bc.removeBody(body)
        self.specs.pop(box_id)
        self._snapshot.pop(box_id, None)
        self.wake()  # what rested on it feels it gone

    def wake(self, box_ids: Iterable[str] | None = None) -> None:
        """Wake the cases (all by default; see :mod:`depal.cell.sleeping`)."""
        ids = self.boxes if box_ids is None else box_ids
        bullet_sleep.wake(self.bc, [self.boxes[b] for b in ids])

    def box_pose(self, box_id: str) -> tuple[np.ndarray, np.ndarray]:
        pos, quat = self.bc.getBasePositionAndOrientation(self.boxes[box_id])
        return np.array(pos), np.array(quat)

    def box_state(self, box_id: str) -> Box:
        """The case as a depal Box at its simulated pose: upright, turned by a yaw.

        The case axis nearest the vertical is the Box's z: a case that fell on its side
        is a Box with its sizes swapped. What tilt remains is dropped (:meth:`tilt` says
        how much).
        """
        pos, quat = self.box_pose(box_id)
        rot = quat_matrix(quat)
        spec = self.specs[box_id]
        up = int(np.argmax(np.abs(rot[2, :])))
        size = spec.size
        if up != 2:
            across = (up + 1) % 3, (up + 2) % 3
            size = (spec.size[across[0]], spec.size[across[1]], spec.size[up])
            x_axis = rot[:, across[0]]
        else:
            x_axis = rot[:, 0]
        yaw = math.atan2(x_axis[1], x_axis[0])
        return spec.model_copy(update={"center": tuple(float(v) for v in pos), "yaw": yaw,
                                       "size": size})

    def tilt(self, box_id: str) -> float:
        """Degrees between the vertical and the case axis nearest it (0: standing on a face)."""
        rot = quat_matrix(self.box_pose(box_id)[1])
        return math.degrees(math.acos(min(1.0, float(np.max(np.abs(rot[2, :]))))))

    def corners(self, box_id: str) -> np.ndarray:
        pos, quat = self.box_pose(box_id)
        half = np.array(self.specs[box_id].size) / 2
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return pos + (signs * half) @ quat_matrix(quat).T

    def body_specs(self, exclude: Iterable[str] = ()) -> dict[str, BodySpec]:
        """Every case's (size, position, quaternion), for a :class:`CollisionScene`."""
        skip = set(exclude)
        out: dict[str, BodySpec] = {}
        for box_id in self.boxes:
            if box_id not in skip:
                pos, quat = self.box_pose(box_id)
                out[box_id] = (self.specs[box_id].size, tuple(pos), tuple(quat))
        return out

    # -- settling and collapses ---------------------------------------------------------------

    def step(self, seconds: float) -> None:
        """Run physics for ``seconds`` with the arm where it is."""
        for _ in range(max(0, round(seconds / self.time_step))):
            self._step()

    def _step(self) -> None:
        """One physics step with the arm held exactly at its commanded joints (kinematic)."""
        c = self.bc
        body, joints = self.robot.body, self.joints
        c.resetJointStatesMultiDof(body, joints, [[v] for v in self._q_cmd],
                                   [[v] for v in self._qd_cmd])
        c.setJointMotorControlArray(body, joints, p.POSITION_CONTROL,
                                    targetPositions=self._q_cmd, targetVelocities=self._qd_cmd,
                                    forces=self._forces)
        c.stepSimulation()
        self.time += self.time_step
        if self._apart:
            self._rejoin()

    def collide_when_apart(self, body: int, links: Iterable[int]) -> None:
        """Let ``links`` collide with ``body`` again as soon as nothing of them touches it.

        A case let go may still lie on the pad or a few millimetres into it (a grasp
        presses the pad on); turning their contacts on then would push them apart with
        kilonewtons. ``grip`` (a new grasp of it) cancels the wait."""
        self._apart[body] = tuple(links)
        self._rejoin()

    def grip(self, body: int) -> None:
        """The pad takes ``body``: no pending :meth:`collide_when_apart` for it."""
        self._apart.pop(body, None)
        bullet_sleep.wake(self.bc, [body])

    def _rejoin(self) -> None:
        c, robot = self.bc, self.robot.body
        for body, links in list(self._apart.items()):
            if any(c.getClosestPoints(robot, body, 0.002, linkIndexA=li) for li in links):
                continue
            for li in links:
                c.setCollisionFilterPair(robot, body, li, -1, 1)
            del self._apart[body]

    def settle(
        self, max_s: float = 3.0, min_s: float = 0.2, lin: float = 0.005, ang: float = 0.05
    ) -> float:
        """Step until every case is slower than ``lin`` m/s and ``ang`` rad/s; returns seconds."""
        t0 = self.time
        every = max(1, round(0.05 / self.time_step))
        while self.time - t0 < max_s:
            for _ in range(every):
                self._step()
            if self.time - t0 < min_s:
                continue
            if self.at_rest(lin, ang):
                break
        return self.time - t0

    def doze(self) -> None:
        """Put the cases at rest away from the gripper to sleep (:mod:`depal.cell.sleeping`)."""
        if self.sleeping:
            held = self.boxes.get(self.held.box) if self.held is not None else None
            bullet_sleep.doze(self.bc, [b for b in self.boxes.values() if b != held],
                              self.link_pose("flange").translation)

    def at_rest(self, lin: float = 0.005, ang: float = 0.05) -> bool:
        """Whether every case but the held one is slower than ``lin`` m/s and ``ang`` rad/s."""
        c = self.bc
        held = self.boxes.get(self.held.box) if self.held is not None else None
        for body in self.boxes.values():
            if body == held:
                continue
            v, w = c.getBaseVelocity(body)
            if np.linalg.norm(v) > lin or np.linalg.norm(w) > ang:
                return False
        return True

    def snapshot(self) -> None:
        """Remember every case's pose: the reference for :meth:`moved_boxes`."""
        self._snapshot = {k: self.box_pose(k) for k in self.boxes}

    def moved_boxes(
        self, exclude: Iterable[str] = (), pos_tol: float = 0.02, rot_tol_deg: float = 5.0
    ) -> list[str]:
        """Cases that moved more than 2 cm or turned more than 5° since :meth:`snapshot`.

        Whatever a case's history: only the held case and those in ``exclude`` (the
        caller's: stored cases, the case it just handled) are left out.
        """
        held = self.held.box if self.held is not None else None
        skip = set(exclude)
        out = []
        cos_tol = math.cos(math.radians(rot_tol_deg) / 2)
        for box_id, (pos0, quat0) in self._snapshot.items():
            if box_id in skip or box_id == held or box_id not in self.boxes:
                continue
            pos, quat = self.box_pose(box_id)
            dot = abs(float(np.dot(quat, quat0)))  # cos(half the rotation angle)
            if np.linalg.norm(pos - pos0) > pos_tol or dot < cos_tol:
                out.append(box_id)
        return sorted(out)

    # -- the arm ----------------------------------------------------------------------------

    def set_arm(self, q: Sequence[float], qd: Sequence[float] | None = None) -> None:
        """Command the joints (and put them there); physics steps keep them there."""
        self._q_cmd = [float(v) for v in q]
        self._qd_cmd = [0.0] * len(self.joints) if qd is None else [float(v) for v in qd]
        self.bc.resetJointStatesMultiDof(self.robot.body, self.joints, [[v] for v in self._q_cmd],
                                         [[v] for v in self._qd_cmd])
        if self.held is not None and not self._stepping:
            self._carry()

    def arm(self) -> np.ndarray:
        """The commanded configuration (the arm is kinematic: it is also the actual one)."""
        return np.array(self._q_cmd)

    def arm_parts(self) -> list[np.ndarray]:
        """The corners (8, 3) of each arm link's collision box, from the arm's own model at
        its joints (see :func:`~depal.cell.scene.link_boxes`)."""
        return link_boxes(self.bc, self.robot.body)

    def link_pose(self, link: str) -> Pose:
        """The URDF frame of ``link`` (not its centre of mass)."""
        ls = self.bc.getLinkState(self.robot.body, self.links[link], computeForwardKinematics=1)
        return Pose.from_quaternion(ls[4], ls[5])

    def tcp_pose(self, mode: GraspMode | str) -> Pose:
        return self.link_pose(TCP_FRAMES[GraspMode(mode)])

    def _carry(self) -> None:
        """Put the held case where its constraint wants it (used when not stepping physics)."""
        assert self.held is not None
        c = self.bc
        ls = c.getLinkState(self.robot.body, self.links[self.held.link],
                            computeForwardKinematics=1)
        pos, orn = c.multiplyTransforms(ls[0], ls[1], *self.held.com_offset)
        body = self.boxes[self.held.box]
        c.resetBasePositionAndOrientation(body, pos, orn)
        c.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0])

    def drive(self, traj: Trajectory, *, physics: bool, kinematic_dt: float = 0.1) -> None:
        """Move the arm along ``traj``; simulated time advances by its duration.

        With ``physics`` every time step sets the joints (position and velocity) and steps
        the world, so a held case is carried by its constraint and pushes what it meets.
        Without, the arm jumps every ``kinematic_dt`` and a held case is carried along
        directly: for free motions, where nothing touches.
        """
        for _ in self.drive_steps(traj, physics=physics, kinematic_dt=kinematic_dt):
            pass

    def drive_steps(
        self,
        traj: Trajectory,
        *,
        physics: bool,
        kinematic_dt: float = 0.1,
        slice_s: float = math.inf,
        stop_at: float | None = None,
        guard: bool = False,
    ) -> Iterator[float]:
        """:meth:`drive` in slices of at most ``slice_s`` simulated seconds.

        Yields the seconds each slice took, so that a caller (an executive primitive) can
        let the same time pass on its clock, and can stop between slices: the arm is then
        where the trajectory is at that moment, still moving (see :meth:`brake`). With
        ``stop_at`` the drive ends at that moment of the trajectory (rounded up to a step).
        The slices do exactly what one :meth:`drive` does. With ``guard`` (physics on), a
        contact force above the layout's ``force_guard_n`` stops the arm, backed off
        :data:`GUARD_BACK_STEPS` along the path (:attr:`tripped` says what it felt).
        """
        self.tripped = None
        dur = traj.duration
        end_t = dur if stop_at is None else min(dur, max(0.0, stop_at))
        c = self.bc
        step = self.time_step if physics else kinematic_dt
        n = max(1, math.ceil(dur / step - 1e-9))
        n_end = n if end_t >= dur else min(n, max(1, math.ceil(end_t / step - 1e-9)))
        per = n if math.isinf(slice_s) else max(1, round(slice_s / step))
        if physics:
            self.doze()
        k = 0
        while k < n_end:
            k1 = min(n_end, k + per)
            t0 = self.time
            if physics:
                held_body = self.boxes[self.held.box] if self.held is not None else None
                bodies = self._box_bodies()
                self._stepping = True
                try:
                    for j in range(k + 1, k1 + 1):
                        q, qd = traj.sample(min(j * step, dur))
                        self._q_cmd, self._qd_cmd = q.tolist(), qd.tolist()
                        self._step()
                        touching = c.getContactPoints(bodyA=self.robot.body)
                        if any(pt[2] in bodies and pt[2] != held_body for pt in touching):
                            self.robot_contacts += 1
                        if guard and (felt := self._felt(touching, held_body)) is not None:
                            # stop, and back off along the path by what the last 40 ms
                            # brought (a robot's collision reaction): no pressing on
                            self.tripped = felt
                            back = traj.sample(max(0.0, (j - GUARD_BACK_STEPS) * step))[0]
                            self._q_cmd = back.tolist()
                            self._qd_cmd = [0.0] * len(self.joints)
                            self._step()
                            break
                finally:
                    self._stepping = False
                if self.tripped is not None:
                    yield self.time - t0
                    return
                if k1 == n:
                    self._q_cmd, self._qd_cmd = traj.end.tolist(), [0.0] * len(self.joints)
            else:
                for j in range(k + 1, k1 + 1):
                    self.set_arm(traj.sample(min(j * step, dur))[0])
                if k1 == n:
                    self.set_arm(traj.end)
                self.time += min(k1 * step, dur) - min(k * step, dur)
            k = k1
            yield self.time - t0

    def _felt(self, touching: Sequence[Any], held_body: int | None
              ) -> tuple[float, str] | None:
        """The largest contact force (N) on the arm (its contact points ``touching``) or the
        held case from one body, and that body's name, when it is above the guard; None
        below it."""
        c, robot = self.bc, self.robot.body
        skip = {self.static.floor, self.static.pedestal, robot}
        forces: dict[int, float] = {}
        for pt in touching:
            if pt[2] not in skip and pt[2] != held_body:
                forces[pt[2]] = forces.get(pt[2], 0.0) + pt[9]
        if held_body is not None:
            for pt in c.getContactPoints(bodyA=held_body):
                if pt[2] != robot:
                    forces[pt[2]] = forces.get(pt[2], 0.0) + pt[9]
        if not forces:
            return None
        body = max(forces, key=lambda b: forces[b])
        if forces[body] <= self.layout.robot.force_guard_n:
            return None
        names = {v: k for k, v in self.boxes.items()}
        return forces[body], names.get(body) or self.static.names.get(body, f"body {body}")

    def brake(
        self, traj: Trajectory, t: float, *, physics: bool, ramp: float = 0.3,
        kinematic_dt: float = 0.1,
    ) -> float:
        """Bring the arm, moving along ``traj`` at its moment ``t``, to rest; returns seconds.

        The arm stays on the trajectory's path (which was checked free of collisions) and
        slows down evenly over ``ramp`` seconds, the time the joints take to reach full
        speed: a safe stop, not a jump. A held case stays held.
        """
        dur = traj.duration
        _, qd0 = traj.sample(min(t, dur))
        if t >= dur or not np.any(np.abs(qd0) > 1e-9):
            self._qd_cmd = [0.0] * len(self.joints)
            return 0.0
        t_start = self.time

        def warp(s: float) -> tuple[np.ndarray, np.ndarray]:
            tau = min(dur, t + s - s * s / (2 * ramp))
            q, qd = traj.sample(tau)
            return q, qd * max(0.0, 1.0 - s / ramp)

        step = self.time_step if physics else kinematic_dt
        n = max(1, math.ceil(ramp / step - 1e-9))
        if physics:
            self._stepping = True
            try:
                for j in range(1, n + 1):
                    q, qd = warp(min(j * step, ramp))
                    self._q_cmd, self._qd_cmd = q.tolist(), qd.tolist()
                    self._step()
            finally:
                self._stepping = False
        else:
            for j in range(1, n + 1):
                self.set_arm(warp(min(j * step, ramp))[0])
            self.time += ramp
        self.set_arm(warp(ramp)[0])
        return self.time - t_start

    def _box_bodies(self) -> set[int]:
        return set(self.boxes.values())

    def detach(self) -> str | None:
        """Remove the held case's constraint (the gripper's part of letting go is in
        :mod:`depal.cell.suction`); returns the case, None when nothing was held."""
        if self.held is None:
            return None
        self.bc.removeConstraint(self.held.constraint)
        box_id = self.held.box
        self.held = None
        return box_id

    # -- places -----------------------------------------------------------------------------

    @property
    def compartments(self) -> dict[str, Compartment]:
        return self._compartments

    def in_compartment(self, box_id: str, compartment: str, tol: float = 0.005) -> bool:
        return self._compartments[compartment].contains(self.corners(box_id), tol)

    def compartment_of(self, box_id: str) -> str | None:
        corners = self.corners(box_id)
        return next((k for k, v in self._compartments.items() if v.contains(corners)), None)

    def label(self, box_id: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The case's label now: (centre, outward normal, across, up) in the world; the label
        is ``LABEL_SIZE`` (or 80 % of its face, when smaller) centred on its face."""
        pos, quat = self.box_pose(box_id)
        rot = quat_matrix(quat)
        half = np.array(self.specs[box_id].size) / 2
        face = self.labels[box_id]
        axis = "xyz".index(face[1])
        sign = 1.0 if face[0] == "+" else -1.0
        normal = sign * rot[:, axis]
        centre = pos + sign * half[axis] * rot[:, axis]
        others = [a for a in range(3) if a != axis]
        # "up" on the label: the case's z for a side face, its y on the top
        up_axis = 2 if axis != 2 else 1
        across_axis = next(a for a in others if a != up_axis)
        return centre, normal, rot[:, across_axis], rot[:, up_axis]

    def label_half(self, box_id: str) -> tuple[float, float]:
        """Half the label's width and height on its face."""
        _, _, hw, hh = label_patch(self.specs[box_id].size, "xyz".index(self.labels[box_id][1]))
        return hw, hh

    def on_label(self, box_id: str, points: np.ndarray, tol: float = 0.015) -> np.ndarray:
        """Which world points lie on the case's label (what a renderer would draw of it)."""
        centre, normal, across, up = self.label(box_id)
        hw, hh = self.label_half(box_id)
        rel = np.atleast_2d(points) - centre
        return ((np.abs(rel @ normal) < tol) & (np.abs(rel @ across) <= hw)
                & (np.abs(rel @ up) <= hh))

    def measure_bottom(self, box_id: str) -> float:
        """The reader station's height sensor: how high the held case's lowest point is
        (a laser under the window's side looking up; ±2 mm noise)."""
        return float(self.corners(box_id)[:, 2].min() + self.rng.normal(0.0, 0.002))

    def measure_face(self, box_id: str) -> float:
        """The reader station's distance sensor: how far (m) in front of the window's plane
        the held case's nearest point is, along the way the window looks (±2 mm noise)."""
        r = self.layout.reader
        window = np.array([r.center[0], r.center[1]])
        ahead = (self.corners(box_id)[:, :2] - window) @ np.asarray(r.normal, dtype=float)
        return float(ahead.min() + self.rng.normal(0.0, 0.002))

    def weigh_held(self) -> float | None:
        """The wrist's force sensor: the mass (kg) hanging on the pad, the case lifted and
        at rest (±1 % noise); None when the pad holds nothing."""
        if self.held is None:
            return None
        mass = self.bc.getDynamicsInfo(self.boxes[self.held.box], -1)[0]
        return float(mass * (1.0 + self.rng.normal(0.0, 0.01)))

    def lever_held(self, about: np.ndarray, torque_sigma: float = TORQUE_SIGMA_NM
                   ) -> float | None:
        """The wrist's force-torque sensor, the case lifted and still: how far (m,
        horizontally) the held case's centre of mass hangs from the world point ``about``
        (the TCP), from the moment of its weight about that point (±``torque_sigma`` N·m
        of noise on each axis); None when the pad holds nothing."""
        hang = self.hang_held(about, torque_sigma)
        return None if hang is None else float(np.hypot(*hang))

    def hang_held(self, about: np.ndarray, torque_sigma: float = TORQUE_SIGMA_NM
                  ) -> np.ndarray | None:
        """:meth:`lever_held` with its direction: the held case's centre of mass less
        ``about``, horizontally (x, y in the world, m), from the two horizontal components
        of its weight's moment (±``torque_sigma`` N·m each)."""
        if self.held is None:
            return None
        body = self.boxes[self.held.box]
        mass = self.bc.getDynamicsInfo(body, -1)[0]
        com = np.asarray(self.bc.getBasePositionAndOrientation(body)[0], dtype=float)
        weight = mass * 9.81
        moment = (com[:2] - np.asarray(about, dtype=float)[:2]) * weight
        moment = moment + self.rng.normal(0.0, torque_sigma, 2)
        return moment / weight

    def reader_reads(self, box_id: str) -> bool:
        """Whether the reader reads the case's label: readable, facing the window (within
        30°), within the reader's range of it and inside the window's extent."""
        if not self.specs[box_id].label_readable:
            return False
        r = self.layout.reader
        n = r.normal
        centre, normal, _, _ = self.label(box_id)
        window = np.array([r.center[0], r.center[1], r.window_z])
        if float(-normal[:2] @ n) < math.cos(math.radians(30)) or abs(float(normal[2])) > 0.5:
            return False
        rel = centre - window
        lo, hi = r.range
        distance = float(rel[:2] @ n)
        across = float(rel[:2] @ np.array([-n[1], n[0]]))
        return bool(lo <= distance <= hi and abs(across) <= r.window[0] / 2
                    and abs(float(rel[2])) <= r.window[1] / 2)

"""KR60 kinematics with Pinocchio: forward kinematics, suction-pad IK, grasp targets, reachability.

The arm comes from ``robots/kr60.urdf`` (DESIGN §6.1). IK is damped least squares on a pad's
``tcp_*`` frame; a suction pad does not care how it is turned about its own axis, so the
default task is 5-D, which converges faster and more often than a full pose. Every random
choice (restart seeds) takes an explicit seed. Imports Pinocchio and numpy; PyBullet and
OMPL only inside :class:`KR60GraspCheck`, which also needs a collision scene.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from depal.models import Box, GraspMode

if TYPE_CHECKING:
    from depal.graph import DependencyGraph
    from depal.planning import CollisionScene

__all__ = [
    "JOINTS",
    "KR60",
    "ROBOTS_DIR",
    "TCP_FRAMES",
    "GraspSolution",
    "GraspTarget",
    "KR60GraspCheck",
    "Pose",
    "box_faces",
    "frame_with_z",
    "front_face",
    "grasp_poses",
    "kr60_grasp_check",
    "rot_z",
]

ROBOTS_DIR = Path(__file__).resolve().parents[2] / "robots"
"""The repository's ``robots/`` folder: the URDF and the cell layout are data, not code."""

JOINTS = ("A1", "A2", "A3", "A4", "A5", "A6")
TCP_FRAMES = {GraspMode.VERTICAL: "tcp_vertical", GraspMode.HORIZONTAL: "tcp_horizontal"}
"""The suction surface of each module; each frame's z axis is the pad's approach direction."""

WRAPPED = (3, 5)
"""A4 and A6 turn ±350°: IK answers are folded into (−π, π] so that motions never unwind."""

STANDOFF = 0.15
"""Distance (m) of the pre-grasp pose from the face, along the approach direction."""
CONTACT_GAP = 0.002
"""The grasp pose stops this far (m) off the face: the pad touches without penetrating."""


@dataclass(frozen=True, slots=True)
class Pose:
    """A rigid transform (rotation matrix + translation) in the robot frame unless stated."""

    rotation: np.ndarray
    translation: np.ndarray

    @staticmethod
    def from_matrix(m: np.ndarray) -> Pose:
        return Pose(np.array(m[:3, :3], dtype=float), np.array(m[:3, 3], dtype=float))

    @staticmethod
    def from_quaternion(position: Sequence[float], quat_xyzw: Sequence[float]) -> Pose:
        x, y, z, w = quat_xyzw
        q = pin.Quaternion(w, x, y, z)
        q.normalize()
        return Pose(np.array(q.matrix()), np.array(position, dtype=float))

    @property
    def matrix(self) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = self.rotation, self.translation
        return m

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """(x, y, z, w), PyBullet's order."""
        q = pin.Quaternion(self.rotation)
        return (float(q.x), float(q.y), float(q.z), float(q.w))

    def __matmul__(self, other: Pose) -> Pose:
        rot = self.rotation
        return Pose(rot @ other.rotation, rot @ other.translation + self.translation)

    def inverse(self) -> Pose:
        rt = self.rotation.T
        return Pose(rt, -rt @ self.translation)

    def translated(self, offset: Sequence[float]) -> Pose:
        """The same rotation, moved by ``offset`` in the parent frame."""
        return Pose(self.rotation, self.translation + np.asarray(offset, dtype=float))

    def to_se3(self) -> pin.SE3:
        return pin.SE3(self.rotation, self.translation)


def rot_z(yaw: float) -> np.ndarray:
    """Rotation about z by ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def frame_with_z(z: Sequence[float], x_hint: Sequence[float] = (1.0, 0.0, 0.0)) -> np.ndarray:
    """A rotation whose z axis is ``z`` and whose x axis is as near ``x_hint`` as possible."""
    zz = np.asarray(z, dtype=float)
    zz = zz / np.linalg.norm(zz)
    hint = np.asarray(x_hint, dtype=float)
    if abs(float(hint @ zz)) > 0.99:
        hint = np.array([0.0, 1.0, 0.0]) if abs(zz[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = hint - (hint @ zz) * zz
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(zz, x), zz])


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector a onto unit vector b."""
    return np.array(pin.Quaternion.FromTwoVectors(a, b).matrix())


class KR60:
    """The arm model: joint limits, speed limits, FK and IK of its frames.

    One instance holds one Pinocchio ``Data``: it is not thread-safe, and it is cheap to
    make another.
    """

    def __init__(self, urdf: str | Path | None = None) -> None:
        path = Path(urdf) if urdf is not None else ROBOTS_DIR / "kr60.urdf"
        self.urdf = path
        self.model = pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        names = [self.model.names[i] for i in range(1, self.model.njoints)]
        if tuple(names) != JOINTS:
            raise ValueError(f"{path}: expected joints {JOINTS}, found {tuple(names)}")
        self.lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self.upper = np.array(self.model.upperPositionLimit, dtype=float)
        self.vmax = np.array(self.model.velocityLimit, dtype=float)
        """Maximum joint speeds (rad/s), the KR 60-3 table."""
        self._fids = {f.name: i for i, f in enumerate(self.model.frames)}

    # -- basics ----------------------------------------------------------------------------

    def frame_id(self, frame: str) -> int:
        try:
            return self._fids[frame]
        except KeyError:
            raise ValueError(f"no frame {frame!r} in {self.urdf.name}") from None

    def fk(self, q: Sequence[float], frame: str = "tcp_vertical") -> Pose:
        """The pose of ``frame`` in the robot frame at configuration ``q``."""
        qa = np.asarray(q, dtype=float)
        pin.framesForwardKinematics(self.model, self.data, qa)
        m = self.data.oMf[self.frame_id(frame)]
        return Pose(np.array(m.rotation), np.array(m.translation))

    def within_limits(self, q: Sequence[float], tol: float = 1e-9) -> bool:
        qa = np.asarray(q, dtype=float)
        return bool(np.all(qa >= self.lower - tol) and np.all(qa <= self.upper + tol))

    def clip(self, q: np.ndarray) -> np.ndarray:
        return np.clip(q, self.lower, self.upper)

    def wrap(self, q: np.ndarray) -> np.ndarray:
        """Fold A4 and A6 into (−π, π]: the same pose, no needless unwinding."""
        out = np.array(q, dtype=float)
        for i in WRAPPED:
            out[i] = math.remainder(out[i], 2 * math.pi)
        return out

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """Uniform within the limits, A4/A6 within ±π (see :data:`WRAPPED`)."""
        lo, hi = self.lower.copy(), self.upper.copy()
        for i in WRAPPED:
            lo[i], hi[i] = max(lo[i], -math.pi), min(hi[i], math.pi)
        return rng.uniform(lo, hi)

    # -- inverse kinematics ------------------------------------------------------------------

    def ik(
        self,
        target: Pose,
        frame: str = "tcp_vertical",
        *,
        q0: Sequence[float] | None = None,
        axis_free: bool = True,
        seed: int = 0,
        restarts: int = 10,
        max_iter: int = 100,
        tol_pos: float = 1e-4,
        tol_rot: float = 1e-3,
    ) -> np.ndarray | None:
        """A configuration putting ``frame`` at ``target``, or None when none is found.

        With ``axis_free`` only the frame's z axis must match the target's (the 5-D task of a
        suction pad). The first attempt starts at ``q0`` (the current arm, so answers stay
        near it), then up to ``restarts`` random configurations drawn from ``seed``.
        """
        fid = self.frame_id(frame)
        rng: np.random.Generator | None = None
        starts = 1 + max(0, restarts)
        for attempt in range(starts):
            if attempt == 0 and q0 is not None:
                q = self.clip(np.asarray(q0, dtype=float))
            else:
                if rng is None:
                    rng = np.random.default_rng(seed)
                q = self.random_configuration(rng)
            sol = self._dls(q, fid, target, axis_free, max_iter, tol_pos, tol_rot)
            if sol is not None:
                return self.wrap(sol)
        return None

    def _dls(
        self,
        q: np.ndarray,
        fid: int,
        target: Pose,
        axis_free: bool,
        max_iter: int,
        tol_pos: float,
        tol_rot: float,
    ) -> np.ndarray | None:
        """Levenberg–Marquardt-damped Gauss–Newton steps on log6, clipped to the limits.

        Gives up early when the error stops falling: a restart from elsewhere is cheaper
        than grinding against a joint limit.
        """
        model, data = self.model, self.data
        lower, upper = self.lower, self.upper
        z_des = target.rotation[:, 2]
        rows = 5 if axis_free else 6
        damping = np.eye(rows)
        des = target.to_se3()
        lam = 1e-3
        best = math.inf
        stalled = 0
        for _ in range(max_iter):
            pin.framesForwardKinematics(model, data, q)
            cur = data.oMf[fid]
            if axis_free:
                # the target turned about its axis to match the current frame: no z-spin error
                rot = _align(cur.rotation[:, 2], z_des) @ cur.rotation
                des = pin.SE3(rot, target.translation)
            err_m = cur.actInv(des)
            err = pin.log6(err_m).vector
            pos_err = math.sqrt(err[0] ** 2 + err[1] ** 2 + err[2] ** 2)
            rot_err = math.sqrt(err[3] ** 2 + err[4] ** 2 + (err[5] ** 2 if rows == 6 else 0.0))
            if pos_err < tol_pos and rot_err < tol_rot:
                return q
            norm = pos_err + rot_err
            if norm < best * 0.98:
                best, stalled = norm, 0
                lam = max(lam * 0.5, 1e-6)
            else:
                stalled += 1
                lam = min(lam * 4.0, 1.0)
                if stalled >= 8:
                    return None
            jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
            jac = (pin.Jlog6(err_m.inverse()) @ jac)[:rows]
            dq = jac.T @ np.linalg.solve(jac @ jac.T + lam * damping, err[:rows])
            step = float(np.max(np.abs(dq)))
            if step > 0.5:  # keep each step inside the region where the model is linear
                dq *= 0.5 / step
            q = np.minimum(np.maximum(pin.integrate(model, q, dq), lower), upper)
        return None

    def cartesian_path(
        self,
        q_start: Sequence[float],
        frame: str,
        goal: Pose,
        *,
        step: float = 0.01,
        max_joint_jump: float = 0.15,
    ) -> np.ndarray | None:
        """Joint waypoints moving ``frame`` on a straight line (fixed orientation) to ``goal``.

        Each point is a 6-D IK seeded by the previous one, so the arm does not flip between
        solutions; None if a point fails or two neighbours jump more than ``max_joint_jump``.
        """
        q = np.asarray(q_start, dtype=float)
        start = self.fk(q, frame)
        dist = float(np.linalg.norm(goal.translation - start.translation))
        n = max(1, math.ceil(dist / step))
        out = [q]
        fid = self.frame_id(frame)
        for k in range(1, n + 1):
            t = k / n
            p = start.translation + t * (goal.translation - start.translation)
            nxt = self._dls(out[-1].copy(), fid, Pose(goal.rotation, p), False, 60, 1e-4, 1e-3)
            if nxt is None or float(np.max(np.abs(nxt - out[-1]))) > max_joint_jump:
                return None
            out.append(nxt)
        return np.array(out)


# -- grasp targets ---------------------------------------------------------------------------


def box_faces(box: Box) -> dict[str, tuple[np.ndarray, np.ndarray, tuple[float, float]]]:
    """The box's faces: name → (centre, outward normal, (half width, half height)).

    Names are in the box frame (``+x``, ``-x``, ``+y``, ``-y``, ``top``, ``bottom``); yaw
    turns them into the robot frame.
    """
    c = np.asarray(box.center, dtype=float)
    hx, hy, hz = (s / 2 for s in box.size)
    rot = rot_z(box.yaw)
    ex, ey = rot[:, 0], rot[:, 1]
    ez = np.array([0.0, 0.0, 1.0])
    return {
        "+x": (c + hx * ex, ex, (hy, hz)),
        "-x": (c - hx * ex, -ex, (hy, hz)),
        "+y": (c + hy * ey, ey, (hx, hz)),
        "-y": (c - hy * ey, -ey, (hx, hz)),
        "top": (c + hz * ez, ez, (hx, hy)),
        "bottom": (c - hz * ez, -ez, (hx, hy)),
    }


def front_face(box: Box) -> str:
    """The side face that looks most towards the robot (smallest normal x): the −x face at yaw 0."""
    faces = box_faces(box)
    return min(("+x", "-x", "+y", "-y"), key=lambda k: (float(faces[k][1][0]), k))


@dataclass(frozen=True, slots=True)
class GraspTarget:
    """Where a pad goes to take a box: the grasp pose, the pre-grasp, and the frame to move."""

    mode: GraspMode
    frame: str
    """The URDF frame that must reach ``grasp`` (``tcp_vertical`` or ``tcp_horizontal``)."""
    face: str
    grasp: Pose
    """On the face centre (``CONTACT_GAP`` off it), z axis into the face."""
    pregrasp: Pose
    """``STANDOFF`` back along the approach direction: where planned motions end."""

    @property
    def approach(self) -> np.ndarray:
        return self.grasp.rotation[:, 2]


def grasp_poses(box: Box, mode: GraspMode | str, standoff: float = STANDOFF) -> GraspTarget:
    """The grasp target of ``box`` in ``mode``.

    Vertical: the top face's centre, pad normal down. Horizontal: the front face's centre
    (the −x face at yaw 0, the one toward the robot), pad normal into it (+x at yaw 0).
    The spin about the normal is a preference (x along the box's x for vertical grasps; for
    horizontal ones x up, which points the flange down); the IK may turn it.
    """
    mode = GraspMode(mode)
    faces = box_faces(box)
    if mode is GraspMode.VERTICAL:
        face = "top"
        centre, normal, _ = faces[face]
        hint = rot_z(box.yaw)[:, 0]
    else:
        face = front_face(box)
        centre, normal, _ = faces[face]
        hint = np.array([0.0, 0.0, 1.0])  # tcp_horizontal x up: the flange points down
    approach = -normal
    rot = frame_with_z(approach, hint)
    grasp = Pose(rot, centre - CONTACT_GAP * approach)
    return GraspTarget(mode, TCP_FRAMES[mode], face, grasp, grasp.translated(-standoff * approach))


# -- reachability as a GraspCheck -------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class GraspSolution:
    """A reachable, collision-free grasp: the configurations at the pre-grasp and on the face."""

    target: GraspTarget
    q_pregrasp: np.ndarray
    q_grasp: np.ndarray


class KR60GraspCheck:
    """A :class:`~depal.grasping.GraspCheck` backed by the arm: geometry, then IK, then collisions.

    It first asks :func:`~depal.grasping.geometric_grasp`'s questions (never a supporting
    box; vertical when nothing covers the top, horizontal when nothing is in front), then for
    each allowed mode, vertical first, looks for an IK solution at the grasp and pre-grasp
    poses whose arm collides with nothing in ``scene`` (the other boxes are copied into it;
    the box itself may touch the pad) and whose joint move between them is clean.
    """

    def __init__(
        self,
        robot: KR60 | None = None,
        scene: CollisionScene | None = None,
        *,
        seed: int = 0,
        restarts: int = 10,
        attempts: int = 8,
        q_ref: Sequence[float] | None = None,
    ) -> None:
        self.robot = robot or KR60()
        self.attempts = attempts
        self._scene = scene
        self.seed = seed
        self.restarts = restarts
        self.q_ref = None if q_ref is None else np.asarray(q_ref, dtype=float)

    @property
    def scene(self) -> CollisionScene:
        if self._scene is None:
            from depal.cell import planning_scene

            self._scene = planning_scene(robot=self.robot)
        return self._scene

    def modes(self, box: Box, graph: DependencyGraph) -> list[GraspMode]:
        """The modes the geometry allows, preferred first."""
        if graph.supports_another(box.id):
            return []
        out = []
        if not graph.covered_from_above(box.id):
            out.append(GraspMode.VERTICAL)
        if not graph.occluded(box.id):
            out.append(GraspMode.HORIZONTAL)
        return out

    def solve(
        self,
        box: Box,
        mode: GraspMode,
        boxes: Sequence[Box] | None = None,
        q_ref: Sequence[float] | None = None,
    ) -> GraspSolution | None:
        """IK + collision check for one mode, first IK seed ``q_ref`` (the arm now).

        ``boxes``, when given, become the scene's cases; otherwise the scene is used as is.
        """
        scene = self.scene
        if boxes is not None:
            scene.set_boxes(boxes)
        target = grasp_poses(box, mode)
        if q_ref is None:
            q_ref = self.q_ref if self.q_ref is not None else scene.home
        robot, frame = self.robot, target.frame
        seed = self.seed + (zlib.crc32(f"{box.id}/{mode}".encode()) & 0xFFFF)
        first = robot.ik(target.grasp, frame, q0=q_ref, seed=seed, restarts=self.restarts)
        if first is None:
            return None  # the 5-D task failed from every start: out of reach
        ignore = scene.box_bodies([box.id])
        for q_g in self._candidates(target, first, q_ref, seed):
            if scene.in_collision(q_g, ignore=ignore):
                continue
            # keep the spin the IK reached for the pre-grasp and the straight approach, so
            # that they are pure translations
            reached = robot.fk(q_g, frame).rotation
            actual = replace(
                target,
                grasp=Pose(reached, target.grasp.translation),
                pregrasp=Pose(reached, target.pregrasp.translation),
            )
            q_p = robot.ik(actual.pregrasp, frame, q0=q_g, axis_free=False, restarts=0)
            if q_p is None or scene.in_collision(q_p):
                continue
            if not scene.motion_free(q_p, q_g, ignore=ignore):
                continue
            return GraspSolution(actual, q_p, q_g)
        return None

    def _candidates(
        self, target: GraspTarget, first: np.ndarray, q_ref: Sequence[float], seed: int
    ) -> Iterator[np.ndarray]:
        """IK answers to try, preferred first.

        The pad's spin decides what the wrist hits: first the four quarter turns of the
        target frame (box-aligned for vertical grasps, flange down first for horizontal
        ones), then the 5-D answer found, then more 5-D answers from other random starts.
        """
        robot, frame = self.robot, target.frame
        for k, spin in enumerate((0.0, math.pi / 2, -math.pi / 2, math.pi)):
            pose = Pose(target.grasp.rotation @ rot_z(spin), target.grasp.translation)
            q = robot.ik(pose, frame, q0=q_ref, axis_free=False, seed=seed + k, restarts=3)
            if q is not None:
                yield q
        yield first
        for k in range(1, self.attempts):
            q = robot.ik(target.grasp, frame, seed=seed + 7919 * k, restarts=self.restarts)
            if q is not None:
                yield q

    def __call__(self, box: Box, boxes: Sequence[Box], graph: DependencyGraph) -> GraspMode | None:
        modes = self.modes(box, graph)
        if not modes:
            return None
        self.scene.set_boxes(boxes)
        for mode in modes:
            if self.solve(box, mode) is not None:
                return mode
        return None


_DEFAULT_CHECK: KR60GraspCheck | None = None


def kr60_grasp_check(box: Box, boxes: Sequence[Box], graph: DependencyGraph) -> GraspMode | None:
    """:class:`KR60GraspCheck` on the default cell (``robots/cell.json``), built on first use."""
    global _DEFAULT_CHECK
    if _DEFAULT_CHECK is None:
        _DEFAULT_CHECK = KR60GraspCheck()
    return _DEFAULT_CHECK(box, boxes, graph)

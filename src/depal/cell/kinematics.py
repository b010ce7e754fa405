"""KR60 kinematics with Pinocchio: forward kinematics and suction-pad IK.

The arm comes from ``robots/kr60.urdf``. IK is damped least squares on a pad's ``tcp_*``
frame; a suction pad does not care how it is turned about its own axis, so the default
task is 5-D, which converges faster and more often than a full pose. Every random choice
(restart seeds) takes an explicit seed. Imports Pinocchio and numpy only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from depal.cell.frames import Pose
from depal.cell.layout import ROBOTS_DIR
from depal.selection.cases import GraspMode

__all__ = [
    "CONTACT_GAP",
    "JOINTS",
    "KR60",
    "STANDOFF",
    "TCP_FRAMES",
    "WRAPPED",
]


JOINTS = ("A1", "A2", "A3", "A4", "A5", "A6")
TCP_FRAMES = {GraspMode.VERTICAL: "tcp_vertical", GraspMode.HORIZONTAL: "tcp_horizontal"}
"""The suction surface of each module; each frame's z axis is the pad's approach direction."""

WRAPPED = (3, 5)
UNWRAP_LIMIT = 1.5 * math.pi
"""How far A4/A6 are turned to stay near the arm's configuration (the planner's bound:
room for a straight move beyond it within the joints' ±350°)."""
"""A4 and A6 turn ±350°: IK answers are folded into (−π, π] so that motions never unwind."""

STANDOFF = 0.15
"""Distance (m) of the pre-grasp pose from the face, along the approach direction."""
CONTACT_GAP = 0.002
"""The grasp pose stops this far (m) off the face: the pad touches without penetrating."""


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
        self.ik_steps = 0
        """IK iterations done so far: what the cell's computer is charged for (compute.py)."""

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

    def unwrap(self, q: np.ndarray, near: Sequence[float]) -> np.ndarray:
        """A4 and A6 turned by whole turns to be nearest ``near`` (within ±1.5 π and the
        limits): the same pose, reached without swinging the wrist round."""
        out = np.array(q, dtype=float)
        for i in WRAPPED:
            lo, hi = max(self.lower[i], -UNWRAP_LIMIT), min(self.upper[i], UNWRAP_LIMIT)
            turns = np.round((near[i] - out[i]) / (2 * math.pi))
            for k in (turns, turns - 1, turns + 1, 0.0):
                v = out[i] + 2 * math.pi * k
                if lo <= v <= hi:
                    out[i] = v
                    break
        return out

    def travel_time(self, qa: Sequence[float], qb: Sequence[float]) -> float:
        """Seconds the slowest joint needs from ``qa`` to ``qb`` at full speed (no ramps)."""
        return float(np.max(np.abs(np.asarray(qb) - np.asarray(qa)) / self.vmax))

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
        near: Sequence[float] | None = None,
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
        near it), then up to ``restarts`` random configurations drawn from ``seed``. A4 and
        A6 are then turned nearest ``near`` (default ``q0``; with neither, into (−π, π]).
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
                ref = near if near is not None else q0
                return self.wrap(sol) if ref is None else self.unwrap(sol, ref)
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
            self.ik_steps += 1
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
        turn_step: float = 0.03,
    ) -> np.ndarray | None:
        """Joint waypoints moving ``frame`` on a straight line to ``goal``, turning evenly
        from its orientation now to the goal's (about one axis, ``turn_step`` rad a point).

        Each point is a 6-D IK seeded by the previous one, so the arm does not flip between
        solutions; None if a point fails or two neighbours jump more than ``max_joint_jump``.
        """
        q = np.asarray(q_start, dtype=float)
        start = self.fk(q, frame)
        dist = float(np.linalg.norm(goal.translation - start.translation))
        turn = pin.log3(start.rotation.T @ goal.rotation)
        angle = float(np.linalg.norm(turn))
        n = max(1, math.ceil(dist / step), math.ceil(angle / turn_step))
        out = [q]
        fid = self.frame_id(frame)
        for k in range(1, n + 1):
            t = k / n
            p = start.translation + t * (goal.translation - start.translation)
            rot = goal.rotation if k == n or angle < 1e-3 else start.rotation @ pin.exp3(t * turn)
            nxt = self._dls(out[-1].copy(), fid, Pose(rot, p), False, 60, 1e-4, 1e-3)
            if nxt is None or float(np.max(np.abs(nxt - out[-1]))) > max_joint_jump:
                return None
            out.append(nxt)
        return np.array(out)

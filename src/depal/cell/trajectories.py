"""The arm's motions as the cell times them: free paths blended through their corners inside
the checked corridor, straight moves slowed only near contact, accelerations reduced with
the load.

- :func:`blended`: a planner path with its corners rounded (:func:`~depal.cell.timing.
  blend_corners`), each blend checked in the planning scene at the planner's resolution;
  a blend that is not free is made tighter, and at last the corner stays sharp (taken at
  rest). The timed motion follows the returned polyline exactly.
- :func:`joined`: a free path and the straight move after it as one motion, blended where
  they meet (the arm does not stop at the pre-grasp).
- :func:`contact_caps`: the largest path speed at each point of a straight move so that
  the TCP moves at most ``speed`` m/s within ``zone`` m of where it touches a case (the
  pad onto a face, a case onto its spot), and as fast as the joints allow elsewhere.
- :func:`straight_chain`: a chain of straight moves (a lift: up, then out) that is free.
- :func:`accelerations`: the KR60's joint accelerations with a case of ``mass`` kg on the
  pad: full speed in ``ramp_s`` seconds with the gripper alone, half the acceleration at
  the heaviest case it may lift (a KUKA's load data lowers its accelerations the same way).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from depal.cell.frames import Pose
from depal.cell.kinematics import KR60
from depal.cell.planning import CollisionScene
from depal.cell.timing import Trajectory, blend_corners, parabolic_blend, time_parameterise

__all__ = ["BLEND_RADIUS", "CONTACT_SPEED", "CONTACT_ZONE", "accelerations", "blended",
           "contact_caps", "into_line", "joined", "straight_chain"]

BLEND_RADIUS = 0.3
"""How far (rad, joint space) before and after a corner its blend starts and ends."""
CONTACT_SPEED = 0.25
"""TCP speed (m/s) near contact."""
CONTACT_ZONE = 0.05
"""How near contact (m of TCP travel) the contact speed holds."""
RAMP_S = 0.3
"""Seconds from rest to full speed, the gripper mounted and no case on it."""

Touch = Literal["start", "end", "all"]


def blended(path: np.ndarray, scene: CollisionScene, ignore: frozenset[int] = frozenset(),
            *, radius: float = BLEND_RADIUS, step: float = 0.01) -> np.ndarray:
    """``path`` with its corners blended where the blend is collision-free (see module)."""
    if len(path) < 3 or radius <= 0:
        return np.asarray(path, dtype=float)
    radii = [radius] * (len(path) - 2)
    while True:
        pts, curves = blend_corners(path, radii, step=step)
        bad = [k for k, curve in enumerate(curves)
               if curve is not None and not scene.path_free(curve, step=step, ignore=ignore)]
        if not bad:
            return pts
        for k in bad:  # tighter, then sharp
            radii[k] = radii[k] / 4 if radii[k] > radius / 10 else 0.0


def joined(path: np.ndarray, line: np.ndarray, scene: CollisionScene,
           ignore: frozenset[int] = frozenset(), *, lead: int = 8,
           radius: float = BLEND_RADIUS, step: float = 0.01) -> tuple[np.ndarray, int]:
    """A free path and the straight move that follows it (``line``, from the path's end)
    as one polyline: the arm does not stop where they meet. The free path is
    :func:`blended`; its end is blended into the line's point ``lead`` (a straight move's
    points are 1 cm of TCP travel apart: the last ``len(line) - lead`` cm stay exactly on
    the line) where that blend is free, else the arm stops there. Returns the polyline and
    the index of its first point on the line."""
    free = blended(path, scene, ignore, radius=radius, step=step)
    p = free[-1]
    if len(line) > lead + 1 and len(free) >= 2:
        l_in = float(np.linalg.norm(p - free[-2]))
        b = line[lead]
        r = min(radius, 0.45 * l_in, float(np.linalg.norm(b - p)))
        if r > 1e-6:
            curve = parabolic_blend(p - r * (p - free[-2]) / l_in, p, b, step)
            if scene.path_free(curve, step=step, ignore=ignore):
                out = np.vstack([free[:-1], curve, line[lead + 1:]])
                return out, len(free) - 1 + len(curve) - 1
    return np.vstack([free, line[1:]]), len(free) - 1


def into_line(kr60: KR60, scene: CollisionScene, path: np.ndarray, line: np.ndarray,
              frame: str, ignore: frozenset[int], speed: float, contact_speed: float,
              amax: np.ndarray, step: float = 0.01) -> tuple[Trajectory, float]:
    """The timed motion along ``path`` and on into ``line`` (:func:`joined`), the TCP at
    most ``contact_speed`` near the line's end; and when it reaches the line's straight
    part (for the report's phases)."""
    out, k = joined(path, line, scene, ignore, step=step)
    caps = np.full(len(out), np.inf)
    caps[k:] = contact_caps(kr60, out[k:], frame, "end", contact_speed)
    traj = time_parameterise([out], kr60.vmax, speed, amax=amax, caps=[caps])
    piece = traj.pieces[0]
    at = int(np.argmin(np.linalg.norm(piece.points - out[k], axis=1)))
    return traj, float(piece.times[at])


def contact_caps(kr60: KR60, line: np.ndarray, frame: str, touch: Touch,
                 speed: float = CONTACT_SPEED, zone: float = CONTACT_ZONE) -> np.ndarray:
    """Per point of ``line`` the largest path speed (rad/s, L2) keeping the TCP of ``frame``
    at most ``speed`` m/s within ``zone`` m of the end that touches (``all``: everywhere)."""
    tcp = np.array([kr60.fk(q, frame).translation for q in line])
    dp = np.linalg.norm(np.diff(tcp, axis=0), axis=1)
    dq = np.linalg.norm(np.diff(line, axis=0), axis=1)
    ratio = np.where(dq > 1e-12, dp / np.maximum(dq, 1e-12), 0.0)  # m per rad on each edge
    at_point = np.maximum(np.concatenate([ratio[:1], ratio]), np.concatenate([ratio, ratio[-1:]]))
    along = np.concatenate([[0.0], np.cumsum(dp)])
    if touch == "all":
        near = np.ones(len(line), dtype=bool)
    else:
        gap = along if touch == "start" else along[-1] - along
        near = gap <= zone + 1e-9
        # the edge that crosses into the zone: its far point too
        idx = np.flatnonzero(near)
        if len(idx) and touch == "end" and idx[0] > 0:
            near[idx[0] - 1] = True
        if len(idx) and touch == "start" and idx[-1] < len(line) - 1:
            near[idx[-1] + 1] = True
    with np.errstate(divide="ignore"):
        caps = np.where(near & (at_point > 1e-12), speed / np.maximum(at_point, 1e-12), np.inf)
    return caps


def straight_chain(kr60: KR60, scene: CollisionScene, q: np.ndarray, frame: str,
                   options: Sequence[Sequence[Pose]], ignore: frozenset[int] = frozenset(),
                   escape: frozenset[int] = frozenset()) -> list[np.ndarray] | None:
    """The first of ``options`` (each a chain of TCP goals, reached by straight moves of
    ``frame`` one after another from ``q``) the arm can follow without collision: its
    joint polylines; None when none can be followed. The bodies of ``escape`` (overlapped
    at ``q``) may be overlapped along the first move only, which must end clear of them."""
    for goals in options:
        lines, qa = [], q
        for k, goal in enumerate(goals):
            line = kr60.cartesian_path(qa, frame, goal)
            first = escape if k == 0 else frozenset()
            if line is None or not scene.path_free(line, ignore=ignore | first):
                break
            if first and scene.in_collision(line[-1], ignore):
                break
            lines.append(line)
            qa = line[-1]
        else:
            return lines
    return None


def accelerations(kr60: KR60, mass: float, liftable: float,
                  ramp_s: float = RAMP_S) -> np.ndarray:
    """Joint accelerations (rad/s²) carrying ``mass`` kg, ``liftable`` the heaviest case."""
    share = min(max(mass / liftable, 0.0), 1.0) if liftable > 0 else 0.0
    return np.asarray(kr60.vmax, dtype=float) / ramp_s * (1.0 - 0.5 * share)

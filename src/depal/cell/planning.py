"""Joint-space motion planning for the KR60: collision checks in PyBullet, RRTConnect in OMPL.

A :class:`CollisionScene` is a PyBullet DIRECT world used only for checks: the arm, the
static cell and boxes as static copies (from the simulator or from perception), plus a
held case that follows the TCP during checks (constraints act only in ``stepSimulation``,
so a check must move it itself). :class:`JointPlanner` runs RRTConnect with a validity
resolution fine enough not to graze obstacles (0.01 rad), simplifies within a
time cap and is seeded per query. :func:`time_parameterise` turns joint paths into
trajectories within the joint speed limits scaled by a ``speed`` fraction.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet as p

from depal.cell.bullet_client import BoundClient
from depal.cell.kinematics import KR60
from depal.cell.layout import CellLayout, load_layout
from depal.cell.scene import build_static, link_boxes, load_robot
from depal.errors import DepalError
from depal.selection.cases import Box

__all__ = [
    "CollisionScene",
    "JointPlanner",
    "MotionPlan",
    "PlannerSettings",
    "PlanningError",
    "box_pose",
    "planning_scene",
]


class PlanningError(DepalError):
    """A motion could not be planned (start in collision, no path, unreachable goal)."""


def box_pose(box: Box) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """PyBullet (position, quaternion xyzw) of a depal box: its centre and yaw about z."""
    half = box.yaw / 2
    return tuple(box.center), (0.0, 0.0, math.sin(half), math.cos(half))  # type: ignore[return-value]


BodySpec = tuple[Sequence[float], Sequence[float], Sequence[float]]
"""(size xyz, position, quaternion xyzw) of a box body."""


class CollisionScene:
    """The arm among obstacles, for validity checks only (never stepped).

    ``static`` are the cell's bodies; boxes come and go with :meth:`set_boxes` or
    :meth:`set_bodies`. A check is a penetration test (PyBullet reports box–box contacts
    only once they overlap), so the clearance ``margin`` is built into the obstacles: box
    copies are made ``margin`` larger on every side, as the static bodies should be (see
    :func:`depal.cell.planning_scene`). Self-collision uses the arm's own shapes.
    """

    def __init__(
        self,
        client: Any,
        robot: int,
        joints: Sequence[int],
        links: Mapping[str, int],
        static: Iterable[int],
        *,
        home: Sequence[float],
        margin: float = 0.005,
        gripper_links: Iterable[str] = ("gripper", "pad_vertical", "pad_horizontal",
                                        "tcp_vertical", "tcp_horizontal", "flange"),
    ) -> None:
        self.client = client
        self.robot = robot
        self.joints = list(joints)
        self.links = dict(links)
        self.static = list(static)
        self.home = np.asarray(home, dtype=float)
        self.margin = margin
        self.gripper_links = {self.links[n] for n in gripper_links if n in self.links}
        self._boxes: dict[str, tuple[int, tuple[float, ...]]] = {}
        """id → (body, size): copies of cases, inflated by ``margin``."""
        self._held: int | None = None
        self._held_link = -1
        self._held_offset: tuple[Any, Any] | None = None
        self._zero = [[0.0]] * len(self.joints)
        self.checks = 0
        """Validity checks done so far (for benchmarks)."""

    # -- boxes -------------------------------------------------------------------------------

    def set_boxes(self, boxes: Iterable[Box]) -> None:
        """Make the box copies exactly ``boxes`` (created, moved or removed as needed)."""
        self.set_bodies({b.id: (b.size, *box_pose(b)) for b in boxes})

    def set_bodies(self, specs: Mapping[str, BodySpec]) -> None:
        c = self.client
        for box_id in [k for k in self._boxes if k not in specs]:
            c.removeBody(self._boxes.pop(box_id)[0])
        for box_id, (size, pos, quat) in specs.items():
            key = tuple(round(float(s), 5) for s in size)
            have = self._boxes.get(box_id)
            if have is not None and have[1] != key:
                c.removeBody(have[0])
                have = None
            if have is None:
                half = [s / 2 + self.margin for s in key]
                shape = c.createCollisionShape(p.GEOM_BOX, halfExtents=half)
                body = c.createMultiBody(0.0, shape, -1, list(pos), list(quat))
                self._boxes[box_id] = (body, key)
            else:
                c.resetBasePositionAndOrientation(have[0], list(pos), list(quat))

    def box_bodies(self, ids: Iterable[str]) -> frozenset[int]:
        """Body ids of the named box copies (for ``ignore``)."""
        return frozenset(self._boxes[i][0] for i in ids if i in self._boxes)

    def box_ids(self) -> list[str]:
        return list(self._boxes)

    # -- held case ---------------------------------------------------------------------------

    def set_held(self, size: Sequence[float], link: str, offset: tuple[Any, Any]) -> None:
        """A case carried at ``offset`` = (position, quaternion) in ``link``'s frame."""
        self.clear_held()
        c = self.client
        shape = c.createCollisionShape(p.GEOM_BOX, halfExtents=[s / 2 for s in size])
        # not static: Bullet never tests static against static (the box copies); the world
        # is never stepped, so the mass only makes it collide
        self._held = c.createMultiBody(1.0, shape, -1, [0, 0, -10], [0, 0, 0, 1])
        self._held_link = self.links[link]
        self._held_offset = (list(offset[0]), list(offset[1]))
        for li in self.gripper_links:  # the case lies on its pad: not a collision
            c.setCollisionFilterPair(self.robot, self._held, li, -1, 0)

    def clear_held(self) -> None:
        if self._held is not None:
            # PyBullet keeps a filter pair after its body is gone and hands the body's id
            # to the next body made: a box copy would inherit "the pad never hits it"
            for li in self.gripper_links:
                self.client.setCollisionFilterPair(self.robot, self._held, li, -1, 1)
            self.client.removeBody(self._held)
        self._held = None
        self._held_offset = None

    @property
    def holding(self) -> bool:
        return self._held is not None

    # -- checks ------------------------------------------------------------------------------

    def set_configuration(self, q: Sequence[float]) -> None:
        c = self.client
        c.resetJointStatesMultiDof(self.robot, self.joints, [[float(v)] for v in q], self._zero)
        if self._held is not None and self._held_offset is not None:
            ls = c.getLinkState(self.robot, self._held_link, computeForwardKinematics=1)
            pos, orn = c.multiplyTransforms(ls[4], ls[5], *self._held_offset)
            c.resetBasePositionAndOrientation(self._held, pos, orn)

    def arm_parts(self, q: Sequence[float]) -> list[np.ndarray]:
        """The corners of the arm's link boxes, and of the held case, at ``q``: what the
        arm would hide from a camera there."""
        self.set_configuration(q)
        parts = link_boxes(self.client, self.robot)
        if self._held is not None:
            parts += link_boxes(self.client, self._held)
        return parts

    def in_collision(self, q: Sequence[float], ignore: frozenset[int] = frozenset()) -> bool:
        """Whether the arm (or the held case) at ``q`` hits anything not in ``ignore``."""
        self.checks += 1
        c = self.client
        self.set_configuration(q)
        c.performCollisionDetection()
        robot, held = self.robot, self._held
        for pt in c.getContactPoints(bodyA=robot):
            other = pt[2]
            if pt[8] >= 0.0 or other in ignore:
                continue
            if other != held or pt[3] not in self.gripper_links:
                return True
        if self._held is not None:
            for pt in c.getContactPoints(bodyA=self._held):
                if pt[2] != robot and pt[2] not in ignore and pt[8] < 0.0:
                    return True
        return False

    def penetration(self, q: Sequence[float], ignore: frozenset[int] = frozenset()) -> float:
        """How deep (m, summed over contacts) the arm and the held case are in what
        :meth:`in_collision` counts: 0 exactly when ``q`` is free. What an escape lowers."""
        self.checks += 1
        c = self.client
        self.set_configuration(q)
        c.performCollisionDetection()
        robot, held = self.robot, self._held
        depth = 0.0
        for pt in c.getContactPoints(bodyA=robot):
            if pt[8] < 0.0 and pt[2] not in ignore and (
                    pt[2] != held or pt[3] not in self.gripper_links):
                depth -= pt[8]
        if held is not None:
            for pt in c.getContactPoints(bodyA=held):
                if pt[2] != robot and pt[2] not in ignore and pt[8] < 0.0:
                    depth -= pt[8]
        return depth

    def held_contacts(self, q: Sequence[float], static_below: float | None = None
                      ) -> frozenset[int]:
        """Bodies the held case overlaps at ``q``: at a grasp, its support and neighbours.
        With ``static_below`` (a height), the cell's furniture counts only where it touches
        the case lower than that: a shelf over a case's corner is in the way of a rise."""
        points = self._held_overlaps(q)
        above = ({b for b, _ in self._furniture(points, static_below)}
                 if static_below is not None else set())
        return frozenset(b for b, _ in points if b != self.robot and b not in above)

    def furniture_over(self, q: Sequence[float], z: float | None) -> list[tuple[int, np.ndarray]]:
        """(body, point on the held case) where the cell's furniture overlaps the held case
        at ``q`` higher than ``z`` (every overlap for None)."""
        return self._furniture(self._held_overlaps(q), z)

    def _held_overlaps(self, q: Sequence[float]) -> list[tuple[int, np.ndarray]]:
        """(body, point on the held case) of every overlap of the held case at ``q``."""
        if self._held is None:
            return []
        self.set_configuration(q)
        self.client.performCollisionDetection()
        return [(pt[2], np.asarray(pt[5], dtype=float))
                for pt in self.client.getContactPoints(bodyA=self._held) if pt[8] < 0.0]

    def _furniture(self, points: list[tuple[int, np.ndarray]], z: float | None
                   ) -> list[tuple[int, np.ndarray]]:
        static = set(self.static)
        return [(b, p) for b, p in points if b in static and (z is None or p[2] >= z)]

    def motion_free(
        self,
        qa: Sequence[float],
        qb: Sequence[float],
        *,
        step: float = 0.01,
        ignore: frozenset[int] = frozenset(),
    ) -> bool:
        """Whether the joint-space segment qa → qb is free, checked every ``step`` rad (L2)."""
        a, b = np.asarray(qa, dtype=float), np.asarray(qb, dtype=float)
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
        return not any(self.in_collision(a + (b - a) * (k / n), ignore) for k in range(n + 1))

    def path_free(
        self,
        path: np.ndarray,
        *,
        step: float = 0.01,
        ignore: frozenset[int] = frozenset(),
    ) -> bool:
        """Whether every edge of a joint polyline is free at ``step`` resolution."""
        return all(
            self.motion_free(path[k], path[k + 1], step=step, ignore=ignore)
            for k in range(len(path) - 1)
        )

    def contacts(self, q: Sequence[float]) -> list[tuple[int, int, float]]:
        """(robot link, other body, depth) of each penetration at ``q``: for diagnostics."""
        self.set_configuration(q)
        self.client.performCollisionDetection()
        return [(pt[3], pt[2], pt[8]) for pt in self.client.getContactPoints(bodyA=self.robot)
                if pt[8] < 0.0]


# -- planning -------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class PlannerSettings:
    """RRTConnect settings; the defaults are measured ones (docs/cell.md, "Planner settings")."""

    max_checks: int = 100_000
    """Validity checks RRTConnect may make before giving up (about 3 s on a 2-core machine).
    A budget of work, not of seconds: a query gives the same answer on any machine, busy
    or idle, so a run with the same seed gives the same event log."""
    simplify_rounds: int = 4
    """Passes of vertex reduction + shortcuts + collapsing (fewer when a pass changes nothing)."""
    simplify_checks: int = 20_000
    """Validity checks after which no further simplification pass starts (checked between
    passes: a pass can cost more than the solve)."""
    resolution: float = 0.01
    """Joint step (rad, L2 over the six joints) between validity checks along a motion."""
    range: float = 0.0
    """RRTConnect's extension length (rad); 0 keeps OMPL's default (a fifth of the extent)."""


@dataclass(slots=True)
class MotionPlan:
    """The result of one query: the joint waypoints and what they cost to find."""

    ok: bool
    path: np.ndarray
    """(k, 6) waypoints from start to goal; empty when ``ok`` is false."""
    solve_s: float = 0.0
    simplify_s: float = 0.0
    reason: str | None = None
    checks: int = 0

    @property
    def plan_s(self) -> float:
        return self.solve_s + self.simplify_s


_LOG_SET = False


def _quiet_ompl() -> None:
    global _LOG_SET
    if not _LOG_SET:
        from ompl import util as ou

        ou.setLogLevel(ou.LOG_WARN)
        _LOG_SET = True


class JointPlanner:
    """RRTConnect from one configuration to another in ``scene``, within ``lower``/``upper``.

    OMPL objects are made per query and dropped with it (nanobind reports objects still
    alive at exit as leaks).
    """

    def __init__(
        self,
        scene: CollisionScene,
        lower: Sequence[float],
        upper: Sequence[float],
        settings: PlannerSettings | None = None,
        limits: tuple[Sequence[float], Sequence[float]] | None = None,
    ) -> None:
        self.scene = scene
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        lo, hi = limits if limits is not None else (lower, upper)
        self.limits = (np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
        """The joints' own ranges (``lower``/``upper`` may be narrower: where plans go)."""
        self.settings = settings or PlannerSettings()
        self.searches = 0
        """RRTConnect searches run so far (a direct move needs none)."""

    def plan(
        self,
        q_start: Sequence[float],
        q_goal: Sequence[float],
        *,
        seed: int = 0,
        ignore: frozenset[int] = frozenset(),
    ) -> MotionPlan:
        """A collision-free joint path (simplified), or ``ok=False`` with the reason."""
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou

        _quiet_ompl()
        s = self.settings
        scene = self.scene
        qa, qb = np.asarray(q_start, dtype=float), np.asarray(q_goal, dtype=float)
        empty = np.zeros((0, len(qa)))
        # where the arm stands it may be (a straight move can take a wrist joint past the
        # planning bounds, within the joint's own range): plans may start from there
        hard_lo, hard_hi = self.limits
        inside = np.clip(qa, hard_lo, hard_hi)
        lower, upper = np.minimum(self.lower, inside), np.maximum(self.upper, inside)
        for name, q in (("start", qa), ("goal", qb)):
            bound_lo, bound_hi = (hard_lo, hard_hi) if name == "start" else (lower, upper)
            if np.any(q < bound_lo - 1e-9) or np.any(q > bound_hi + 1e-9):
                return MotionPlan(False, empty, reason=f"{name} outside the joint limits")
            if scene.in_collision(q, ignore):
                return MotionPlan(False, empty, reason=f"{name} in collision")
        # within the tolerance above, but OMPL's own bounds check has none
        qa, qb = np.clip(qa, lower, upper), np.clip(qb, lower, upper)
        checks0 = scene.checks
        if scene.motion_free(qa, qb, step=s.resolution, ignore=ignore):
            # the direct move is free: no search needed (and no detour from a random tree)
            return MotionPlan(True, np.array([qa, qb]), checks=scene.checks - checks0)

        # OMPL's RNG is global: reseeding per query (with its "already started" message
        # silenced) makes each query reproducible whatever ran before it
        self.searches += 1
        ou.setLogLevel(ou.LOG_NONE)
        ou.RNG.setSeed(int(seed) % 2_000_000_000 + 1)
        ou.setLogLevel(ou.LOG_WARN)

        n = len(qa)
        space = ob.RealVectorStateSpace(n)
        bounds = ob.RealVectorBounds(n)
        for i in range(n):
            bounds.setLow(i, float(lower[i]))
            bounds.setHigh(i, float(upper[i]))
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)

        def valid(state: Any) -> bool:
            return not scene.in_collision(state[0:n], ignore)

        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(s.resolution / space.getMaximumExtent())
        planner = og.RRTConnect(si)
        if s.range > 0:
            planner.setRange(s.range)
        ss.setPlanner(planner)
        start, goal = space.allocState(), space.allocState()
        start[0:n] = [float(v) for v in qa]
        goal[0:n] = [float(v) for v in qb]
        ss.setStartAndGoalStates(start, goal)
        t0 = time.perf_counter()
        budget = scene.checks + s.max_checks
        status = ss.solve(ob.PlannerTerminationCondition(lambda: scene.checks >= budget))
        solve_s = time.perf_counter() - t0
        if status != ob.PlannerStatus.EXACT_SOLUTION:
            return MotionPlan(False, empty, solve_s,
                              reason=f"no path in {s.max_checks:,} checks",
                              checks=scene.checks - checks0)
        path = ss.getSolutionPath()
        t1 = time.perf_counter()
        # fixed passes rather than ss.simplifySolution(t): a time budget makes the result
        # depend on the machine's speed; the check cap only stops passes in a pathological case
        simplifier = og.PathSimplifier(si)
        cap = scene.checks + s.simplify_checks
        for _ in range(s.simplify_rounds):
            changed = simplifier.reduceVertices(path)
            changed = simplifier.partialShortcutPath(path) or changed
            changed = simplifier.collapseCloseVertices(path) or changed
            if not changed or scene.checks > cap:
                break
        simplify_s = time.perf_counter() - t1
        pts = np.array([path.getState(k)[0:n] for k in range(path.getStateCount())], dtype=float)
        pts[0], pts[-1] = qa, qb
        return MotionPlan(True, pts, solve_s, simplify_s, checks=scene.checks - checks0)


def planning_scene(
    layout: CellLayout | None = None, *, robot: KR60 | None = None, margin: float = 0.005
) -> CollisionScene:
    """A fresh DIRECT world with the arm and the static cell (collision shapes only).

    Every obstacle is ``margin`` larger than in the cell: the clearance planned motions keep.
    """
    layout = layout or load_layout()
    c = BoundClient(connection_mode=p.DIRECT)
    statics = build_static(c, layout, visual=False, inflate=margin)
    handle = load_robot(c, layout, statics)
    return CollisionScene(c, handle.body, handle.joints, handle.links, statics.bodies,
                          home=layout.home, margin=margin)

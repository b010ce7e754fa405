"""The arm's skills: approach, grasp, to the reader, transfer, release, put back.

:class:`CellRobot` is what the store task's ``kr60_*`` primitives call. Each skill plans
its free motions with OMPL in a collision scene of its own and its moves near cases as
straight Cartesian lines, then drives the cell; every skill is a generator of simulated
seconds (``*_steps``) so that an executive can interleave it with other work and stop it
safely between slices.

What the skills know of the cases is :attr:`CellRobot.knowledge`
(:class:`~depal.cell.knowledge.Knowledge`): the last perception, the cases the arm
placed, the case it holds. The simulator's bodies are physics only: the arm's joints
(its encoders) and the vacuum (whether the pad holds) are all it reads of them.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from depal.cell import suction
from depal.cell.carrying import believed_carry, believed_hold, true_slip
from depal.cell.compute import ComputeClock
from depal.cell.escape import escape_path
from depal.cell.frames import Pose, frame_with_z
from depal.cell.grasps import GraspSolution, KR60GraspCheck
from depal.cell.kinematics import KR60, TCP_FRAMES
from depal.cell.knowledge import Knowledge
from depal.cell.motion import MotionReport, Steps, complete, timed
from depal.cell.placement import facing_the_reader
from depal.cell.placing import PlacePlanner
from depal.cell.planning import JointPlanner, PlannerSettings, planning_scene
from depal.cell.timing import Trajectory, time_parameterise
from depal.cell.trajectories import (
    Touch,
    accelerations,
    blended,
    contact_caps,
    into_line,
    straight_chain,
)
from depal.cell.world import TORQUE_SIGMA_NM, Cell
from depal.selection.cases import Box, GraspMode

__all__ = ["CellRobot"]


@dataclass(slots=True)
class _Motion:
    """The trajectory being driven and how far it got: what a safe stop brakes along."""

    traj: Trajectory
    t: float
    physics: bool


@dataclass(frozen=True, slots=True)
class _Took:
    """How the held case was taken: the way back, to put it down where it was."""

    box: str
    frame: str
    pregrasp: Pose
    lines: tuple[np.ndarray, ...]


class CellRobot:
    """The KR60's skills in a :class:`Cell`: the motions behind the ``kr60_*`` primitives.

    Each skill plans in its own :class:`CollisionScene` (synced with :attr:`knowledge`
    before each plan), drives the result in the cell, and reports simulated and planning
    time. Every motion is timed within ``speed`` × the joint limits
    (:mod:`depal.cell.timing`); near contact the TCP moves at most ``fine_speed`` × ``speed``
    m/s. Seeds: every IK restart and OMPL query draws from ``seed`` and a query counter,
    so the same calls give the same motions.

    Every skill comes twice: ``approach(...)`` does it at once and returns the report;
    ``approach_steps(...)`` drives in slices of at most ``slice_s`` simulated seconds,
    yielding each, so that an executive can share the time and stop it between slices.
    """

    VACUUM_LEAD_M = 0.01
    """The vacuum valve opens this far (m) before the pad touches."""
    CREEP_M = 0.03
    """How far (m) the pad feels on along its approach when it found no face to seal on."""
    LET_GO_SHORT_M = 0.03
    """A case stopped by the force guard this far (m) or more short of its spot in an open
    compartment is not let go there (it would fall into what stopped it): it comes out
    again and goes to another spot."""
    FELT_RETRIES = 2
    """How often a transfer comes out again and tries another spot."""
    PUT_BACK_SHORT_M = 0.05
    """A put-back stopped by the force guard this far (m) or more above where the case was
    taken (its way back the lift reversed) is not let go there: it would fall."""
    SEEN_IN_ARM_M = 0.02
    """A case believed this far (m) or more inside the arm, as the arm stands, was seen
    wrong (around the arm): stepping out of the cameras' way ignores it."""

    def __init__(
        self,
        cell: Cell,
        *,
        speed: float = 1.0,
        fine_speed: float = 0.25,
        seed: int = 0,
        settings: PlannerSettings | None = None,
        robot: KR60 | None = None,
        slice_s: float = 0.5,
    ) -> None:
        self.cell = cell
        self.kr60 = robot or KR60(cell.layout.urdf_path)
        self.scene = planning_scene(cell.layout, robot=self.kr60)
        lower, upper = self.kr60.lower.copy(), self.kr60.upper.copy()
        for i in (3, 5):  # IK folds A4/A6 into ±π; leave room for straight moves around it
            lower[i], upper[i] = max(lower[i], -1.5 * math.pi), min(upper[i], 1.5 * math.pi)
        self.planner = JointPlanner(self.scene, lower, upper, settings,
                                    limits=(self.kr60.lower, self.kr60.upper))
        self.grasps = KR60GraspCheck(self.kr60, self.scene, seed=seed)
        self.knowledge = Knowledge()
        self.grasps.tilted = self.knowledge.tilted
        self.placing = PlacePlanner(cell, self.kr60, self.scene, self.grasps, self.knowledge,
                                    seed=seed, sync=self._sync)
        self.speed = speed
        self.fine_speed = fine_speed
        self.seed = seed
        self.slice_s = slice_s
        self.compute = ComputeClock(cell.layout.compute, self.scene, self.kr60)
        """The cell computer's work: the arm waits for what it owes before it moves."""
        self.phases: Counter[str] = Counter()
        """Simulated seconds so far by phase (see :class:`MotionReport`)."""
        self._unsettled = False
        """A case let go may still move: motions simulate physics until the world is still."""
        self.on_clear_view: Callable[[], object] | None = None
        """Called when a case has been let go in its compartment, the arm about to back
        out (far from the pallet: the camera sees it clear)."""
        self.trips: list[tuple[float, str, float]] = []
        """(time, what, newtons) of every move the force guard stopped."""
        self.queries = 0
        self.motion: _Motion | None = None
        """The motion under way between two slices (None at rest)."""
        self._pending: tuple[str, GraspSolution] | None = None
        self._target: Box | None = None
        """The case approached, as perceived then."""
        self._approached: tuple[str, GraspSolution] | None = None
        self._took: _Took | None = None
        self._insert: tuple[np.ndarray, str] | None = None
        self._last_line: np.ndarray | None = None
        """The last straight move driven (joint polyline): the way back out of a collision."""
        self.escapes = 0
        """How often the arm had to escape from a collision."""
        self.creeps = 0
        """How often the pad felt on along its approach for a face to seal on."""
        self.levelled = 0
        """How many cases lying tilted were taken along their top and turned level."""
        self.felt = 0
        """How often an insert was stopped short of its spot and came out again."""
        self.dropped_at: np.ndarray | None = None
        """Where the held case was (its centre, as the encoders put it) when it last fell."""

    def _next_seed(self) -> int:
        self.queries += 1
        return self.seed * 100_003 + self.queries

    def _sync(self) -> None:
        """The planning scene from what the cell believes (and the vacuum: a case lost)."""
        know = self.knowledge
        if self.cell.held is None and know.held is not None:
            know.let_go()  # the vacuum says the pad holds nothing
        self.scene.set_bodies(know.body_specs())
        held = know.held
        if held is None:
            self.scene.clear_held()
        elif not self.scene.holding:
            off = held.tcp_to_box
            self.scene.set_held(held.size, TCP_FRAMES[held.mode],
                                (off.translation, off.quaternion))

    def _tcp(self, mode: GraspMode) -> Pose:
        """The TCP's pose from the joint encoders."""
        return self.kr60.fk(self.cell.arm(), TCP_FRAMES[mode])

    def tcp_now(self) -> Pose:
        """The held pad's TCP pose, from the joint encoders."""
        return self._tcp(self.knowledge.held.mode)  # type: ignore[union-attr]

    def _let_go_here(self, onto_pallet: bool) -> None:
        """The pad lets go: the case stands where the TCP held it (on the pallet, or placed)."""
        if (h := self.knowledge.held) is not None:
            (self.knowledge.put_back if onto_pallet else self.knowledge.place)(self._tcp(h.mode))

    def _corners(self, box_id: str) -> np.ndarray:
        h, know = self.knowledge.held, self.knowledge
        held = h is not None and h.box.id == box_id
        return know.held_at(self.tcp_now()).corners() if held else know.corners(box_id)

    def _amax(self) -> np.ndarray:
        """Joint accelerations now: lower with a case on the pad (its manifest weight, the
        heaviest liftable before it is known)."""
        liftable = self.cell.layout.robot.payload_kg - self.cell.tool_mass
        held = self.knowledge.held
        mass = 0.0 if held is None else (held.box.weight or liftable)
        return accelerations(self.kr60, mass, liftable)

    def _fine(self, line: np.ndarray, frame: str, touch: Touch) -> Trajectory:
        """A straight move: full speed, but ``fine_speed`` m/s near where it touches; with a
        case held, no faster than the pad holds it (a lift beyond its first centimetres
        accelerates as hard as the joints allow)."""
        caps = contact_caps(self.kr60, line, frame, touch, self.fine_speed * self.speed)
        amax = self._amax()
        return believed_hold(
            lambda v: time_parameterise([line], self.kr60.vmax, v, amax=amax, caps=[caps],
                                        sharp=False),
            self.knowledge, self.cell, self.kr60, self.speed)

    # -- where time passes: every slice is yielded ---------------------------------------------

    @property
    def time(self) -> float:
        return self.cell.time

    def _think(self) -> Iterator[float]:
        """The arm stands still for the computing it owes (see :mod:`depal.cell.compute`)."""
        owed = self.compute.settle(self.cell.time)
        self.phases["plan"] += owed.plan_s
        self.phases["perceive"] += owed.perceive_s
        yield from self._still(owed.total)

    def _drive(
        self, report: MotionReport, traj: Trajectory, physics: bool, stop_at: float | None = None,
        phase: str = "move", split: tuple[float, str] | None = None, guard: bool = False,
        decided: bool = False,
    ) -> Iterator[float]:
        """Drive ``traj`` in slices. ``decided``: what the arm does after this motion, and
        from where, is settled now, so its planning runs while this motion does
        (:meth:`ComputeClock.overlap_from`)."""
        yield from self._think()
        self.compute.overlap_from(self.cell.time if decided else None)
        # a case just let go may still move: simulate the world until it is still (nothing
        # is held then: the arm moves on while the case settles in its compartment)
        physics = physics or self._unsettled
        motion = _Motion(traj, 0.0, physics)
        self.motion = motion
        slices = self.cell.drive_steps(traj, physics=physics, slice_s=self.slice_s,
                                       stop_at=stop_at, guard=guard and physics)
        at, later = split if split is not None else (math.inf, phase)
        for dt in slices:
            before = min(dt, max(0.0, at - motion.t))  # the time before ``at`` is ``phase``'s
            motion.t += dt
            self.phases[phase] += before
            self.phases[later] += dt - before
            yield dt
            if self._unsettled and self.cell.at_rest():
                self._unsettled = False
        if self.cell.tripped is not None:
            self.motion = None  # stopped where it felt the force
            self.compute.overlap_from(None)  # what was planned for after it is not wanted
            force, what = self.cell.tripped
            self.trips.append((self.cell.time, what, force))
            report.fail(f"stopped by the force guard: {force:.0f} N from {what}")
        elif stop_at is None or motion.t >= traj.duration - 1e-9:
            self.motion = None  # arrived; otherwise still moving, for a brake
        report.trajectories.append(traj)

    def _wait(self, seconds: float, phase: str) -> Iterator[float]:
        """Let ``seconds`` pass with the arm still (physics on: the vacuum, the reader)."""
        yield from self._think()
        before = self.cell.time
        yield from self._still(seconds)
        self.phases[phase] += self.cell.time - before

    def _still(self, seconds: float) -> Iterator[float]:
        left = max(0, round(seconds / self.cell.time_step))
        per = max(1, round(self.slice_s / self.cell.time_step))
        while left > 0:
            n = min(left, per)
            t0 = self.cell.time
            for _ in range(n):
                self.cell._step()
            left -= n
            yield self.cell.time - t0

    def _settle(self, max_s: float, phase: str = "settle") -> Iterator[float]:
        dt = self.cell.settle(max_s=max_s)
        self.phases[phase] += dt
        yield dt

    def _move(
        self, report: MotionReport, q_goal: Sequence[float],
        ignore: frozenset[int] = frozenset(), stop_fraction: float | None = None,
        phase: str = "move", then: tuple[np.ndarray, str, str] | None = None,
        decided: bool = False,
    ) -> Iterator[float]:
        """Plan from the arm's configuration to ``q_goal`` and drive there (no physics).

        ``then`` (a straight move from ``q_goal``, its frame and its phase; nothing held)
        goes on into it without stopping (:func:`~depal.cell.trajectories.joined`). An
        arm that starts in collision (a back-off that could not be made, a case that moved
        against it) first escapes (:meth:`_escape`)."""
        self._sync()
        if self.scene.in_collision(self.cell.arm(), ignore):
            yield from self._escape(report, ignore)
            if not report.ok:
                return
        plan = self.planner.plan(self.cell.arm(), q_goal, seed=self._next_seed(), ignore=ignore)
        if not plan.ok:
            report.fail(f"no motion: {plan.reason}")
            return
        step = self.planner.settings.resolution
        if then is not None:
            line, frame, phase2 = then
            traj, split = into_line(self.kr60, self.scene, plan.path, line, frame, ignore,
                                    self.speed, self.fine_speed * self.speed, self._amax(), step)
            yield from self._drive(report, traj, physics=False, phase=phase,
                                   split=(split, phase2), decided=decided)
            return
        path = blended(plan.path, self.scene, ignore, step=step)
        traj = believed_carry(path, self.knowledge, self.cell, self.kr60, self.speed,
                              self._amax())
        stop_at = None if stop_fraction is None else stop_fraction * traj.duration
        slip = true_slip(traj, self.cell, self.kr60) if self.cell.held is not None else None
        if slip is not None and (stop_at is None or slip[0] < stop_at):
            yield from self._drive(report, traj, physics=False, stop_at=slip[0],
                                   phase=phase)
            yield from self._drop(report)
            report.reason = f"slipped: {slip[1]:.0f} N on a pad holding {slip[2]:.0f} N"
            return
        yield from self._drive(report, traj, physics=False, stop_at=stop_at, phase=phase,
                               decided=decided)

    def _escape(self, report: MotionReport, ignore: frozenset[int] = frozenset()
                ) -> Iterator[float]:
        """Out of a collision along :func:`~depal.cell.escape.escape_path` (slowly, physics
        on); nothing to do when the arm is free."""
        q = self.cell.arm()
        if self.scene.penetration(q, ignore) == 0.0:
            return
        last = self._last_line
        back = last if last is not None and np.allclose(last[-1], q, atol=1e-6) else None
        path = escape_path(self.scene, q, self.kr60.lower, self.kr60.upper, back, ignore)
        if path is None:
            report.fail("stuck in collision: no escape lowers the penetration")
            return
        self.escapes += 1
        self._last_line = None
        if len(path) > 1:
            yield from self._drive(report, self._fine(path, "tcp_vertical", "all"), physics=True,
                                   phase="escape")
        self._sync()

    # -- a safe stop ---------------------------------------------------------------------------

    def stop(self) -> float:
        """Bring the arm to rest after an interrupted skill; a held case stays held.

        The arm brakes along the path it was on (see :meth:`Cell.brake`); the next skill
        starts from where it stops. Returns the simulated seconds braking took.
        """
        motion, self.motion = self.motion, None
        self._pending = None  # an interrupted approach is not an approach
        self.compute.overlap_from(None)
        if motion is None:
            return 0.0
        dt = self.cell.brake(motion.traj, motion.t, physics=motion.physics)
        self.phases["brake"] += dt
        return dt

    # -- moving about --------------------------------------------------------------------------

    @timed
    def move_to_steps(self, q_goal: Sequence[float], ignore: frozenset[int] = frozenset()) -> Steps:
        """Plan from the arm's configuration to ``q_goal`` and drive there (no physics)."""
        report = MotionReport(True)
        yield from self._move(report, q_goal, ignore)
        return report

    def move_to(self, q_goal: Sequence[float], ignore: frozenset[int] = frozenset()
                ) -> MotionReport:
        return complete(self.move_to_steps(q_goal, ignore))

    def home_steps(self) -> Steps:
        return self.move_to_steps(self.cell.layout.home)

    VIEW_HEADINGS = (math.pi / 2, -math.pi / 2, 2.2, -2.2)
    """A1 angles (rad) the arm may turn to, besides its own, to be out of the cameras' way."""

    def clear_view_pose(self, hides: Callable[[list[np.ndarray]], bool]) -> np.ndarray | None:
        """The configuration soonest reached where the arm hides nothing (``hides``: whether
        link boxes (and the held case) given as corner arrays stand in a camera's way): the
        arm raised as at home, the wrist as it is, at its own heading or facing a side; else
        home. None: none is free."""
        q = self.cell.arm()
        self._sync()
        candidates = []
        home = np.asarray(self.cell.layout.home, dtype=float)
        for a1 in (q[0], *self.VIEW_HEADINGS):
            c = q.copy()  # the wrist as it is, the arm raised as at home
            c[:3] = (a1, home[1], home[2])
            for i in (3, 5):  # a wrist past the planning bounds turns a full turn back
                lo, hi = self.planner.lower[i], self.planner.upper[i]
                c[i] += 2 * math.pi * (float(c[i] < lo) - float(c[i] > hi))
            candidates.append(c)
        candidates.append(np.array(self.cell.layout.home, dtype=float))
        candidates.sort(key=lambda c: float(np.max(np.abs(c - q) / self.kr60.vmax)))
        for c in candidates:
            if not self.scene.in_collision(c) and not hides(self.scene.arm_parts(c)):
                return c
        return None

    @timed
    def clear_view_steps(self, hides: Callable[[list[np.ndarray]], bool]) -> Steps:
        """Out of the cameras' way, to :meth:`clear_view_pose` (home when none is free or
        the way there is not)."""
        report = MotionReport(True)
        # the frame the arm spoiled may show a case where the arm stands, seen around it
        # (seed 17's b20, 8 cm into the arm's base link): deeper than the pad ever presses
        # into a case, it is not there, and no escape from it is needed
        self._sync()
        cases = self.scene.box_bodies(self.scene.box_ids())
        seen_in_arm = frozenset(b for _, b, depth in self.scene.contacts(self.cell.arm())
                                if b in cases and depth < -self.SEEN_IN_ARM_M)
        q = self.clear_view_pose(hides)
        if q is not None:
            yield from self._move(report, q, ignore=seen_in_arm)
            if report.ok:
                return report
            report.ok, report.reason = True, None
        yield from self._move(report, self.cell.layout.home, ignore=seen_in_arm)
        return report

    def clear_view(self, hides: Callable[[list[np.ndarray]], bool]) -> MotionReport:
        return complete(self.clear_view_steps(hides))

    def home(self) -> MotionReport:
        return complete(self.home_steps())

    # -- kr60_approach -----------------------------------------------------------------------

    @timed
    def approach_steps(self, box_id: str, mode: GraspMode | str | None = None) -> Steps:
        """Move to the pre-grasp of ``box_id`` and straight onto its face (vertical first)."""
        report = MotionReport(True)
        if self.cell.held is not None:
            return report.fail(f"holding {self.cell.held.box}")
        self._sync()
        box: Box | None = self.knowledge.pallet.get(box_id)
        if box is None:
            return report.fail(f"{box_id} is not perceived")
        self._target = box
        modes = [GraspMode(mode)] if mode is not None else list(GraspMode)
        q_now = self.cell.arm()
        sol = None
        for m in modes:
            sol = self.grasps.solve(box, m, q_ref=q_now)
            if sol is not None:
                break
        if sol is None:
            return report.fail("no reachable collision-free grasp")
        ignore = self.scene.box_bodies([box_id])
        line = self.kr60.cartesian_path(sol.q_pregrasp, sol.target.frame, sol.target.grasp)
        if line is None or not self.scene.path_free(line, ignore=ignore):
            return report.fail("approach line blocked")
        # to the pre-grasp and on, straight onto the face, without stopping between
        # the lift is planned while the arm approaches (for a grasp that holds)
        yield from self._move(report, sol.q_pregrasp, phase="approach",
                              then=(line, sol.target.frame, "descend"), decided=True)
        # no way found from where the arm stands (a corner the planner does not get out
        # of): from 10–30 cm higher, straight up; else from home, where approaches start
        def stuck(r: MotionReport) -> bool:
            return not r.ok and (r.reason or "").startswith("no motion: no path")

        for way_out in ("rise", "home"):
            if not stuck(report):
                break
            if way_out == "rise" and (rise := self._rise()) is None:
                continue
            report = MotionReport(True)
            if way_out == "rise":
                yield from self._drive(report, self._fine(rise, "tcp_vertical", "start"),
                                       physics=False, phase="approach")
            else:
                yield from self._move(report, self.cell.layout.home, phase="approach")
            if report.ok:
                yield from self._move(report, sol.q_pregrasp, phase="approach",
                                      then=(line, sol.target.frame, "descend"), decided=True)
        if not report.ok:
            return report
        self._approached = (box_id, sol)
        self._last_line = line
        self._pending = (box_id, sol)
        return report

    def _rise(self) -> np.ndarray | None:
        """A free straight move of the pad 10, 20 or 30 cm up, or None."""
        q = self.cell.arm()
        tcp = self.kr60.fk(q, "tcp_vertical")
        for r in (0.1, 0.2, 0.3):
            line = self.kr60.cartesian_path(q, "tcp_vertical", tcp.translated((0.0, 0.0, r)))
            if line is not None and self.scene.path_free(line):
                return line
        return None

    def approach(self, box_id: str, mode: GraspMode | str | None = None) -> MotionReport:
        return complete(self.approach_steps(box_id, mode))

    # -- kr60_grasp --------------------------------------------------------------------------

    @timed
    def grasp_steps(self, lift: float | None = None) -> Steps:
        """Suction on, then lift the case clear of its neighbours (physics on), and settle.

        When the lift is blocked the case stays held where it was: the caller decides
        (:meth:`back_off` lets it go and backs away).
        """
        report = MotionReport(True)
        if self._pending is None:
            return report.fail("no approach done")
        box_id, sol = self._pending
        attempt = suction.grasp(self.cell, box_id, sol.target.mode)
        if not attempt.ok:
            # no seal: the face may lie further than vision put it; feel forward along
            # the approach, slowly, until the force guard meets it, and try once more
            yield from self._creep(sol)
            attempt = suction.grasp(self.cell, box_id, sol.target.mode)
        if not attempt.ok:
            return report.fail(attempt.reason or "grasp failed")
        self._pending = None
        if (slips := true_slip(None, self.cell, self.kr60)) is not None:  # the vacuum breaks
            suction.release(self.cell)
            return report.fail(f"slips: {slips[1]:.0f} N on a pad holding {slips[2]:.0f} N")
        # what the pad holds is the case as perceived, at the TCP the encoders give
        assert self._target is not None and self._target.id == box_id
        tilted = (self.knowledge.tilted.get(box_id) if sol.target.mode is GraspMode.VERTICAL
                  else None)
        # believed as it will hang (a tilted case once the wrist turns down)
        self.knowledge.hold(*self.knowledge.as_held(self._target, self._tcp(sol.target.mode),
                                                    sol.target.mode), sol.target.mode)
        lead = self.VACUUM_LEAD_M / (self.fine_speed * self.speed)
        yield from self._wait(max(0.0, self.cell.layout.gripper.vacuum_s - lead), "grasp")
        # the case starts on its support, maybe against neighbours (within the scene's
        # margin): sliding along them while lifting is not a collision
        self._sync()
        q = self.cell.arm()
        frame = sol.target.frame
        tcp = self.kr60.fk(q, frame)
        if sol.target.mode is GraspMode.VERTICAL:
            # a straight rise cannot hit a case standing beside this one, however close:
            # only the scene's safety margin would say so; furniture over it (a trolley's
            # shelf above a corner standing out of the pallet) it can
            corners = self._corners(box_id)
            low = float(corners[:, 2].min()) + 0.03
            ignore = self.scene.held_contacts(q, static_below=low)
            ignore = ignore | self.scene.box_bodies(self.knowledge.beside(box_id, corners))
            rise = self.knowledge.clearance(box_id, corners) if lift is None else lift
            # clear of the neighbours' tops; less where the arm cannot rise that far (the
            # free motion that follows keeps clear of them anyway)
            rises = [rise] + [r for r in (0.15, 0.05) if r < rise] if lift is None else [rise]
            options = [[tcp.translated((0, 0, r))] for r in rises]
            lines = straight_chain(self.kr60, self.scene, q, frame, options, ignore)
            if lines is None and (over := self.scene.furniture_over(q, low)):
                # under a piece of furniture: out from under it first, just off the
                # support, then up
                away = corners[:, :2].mean(axis=0) - np.mean([p[:2] for _, p in over], axis=0)
                axis = np.where(np.abs(away) >= np.abs(away).max(), np.sign(away), 0.0)
                ways = [np.append(w / max(float(np.linalg.norm(w)), 1e-9), 0.0)
                        for w in (away, axis)]
                slides = [[tcp.translated(w * d + (0, 0, 0.015)),
                           tcp.translated(w * d + (0, 0, r))]
                          for r in rises for w in ways for d in (0.05, 0.1)]
                lines = straight_chain(self.kr60, self.scene, q, frame, slides, ignore,
                                       escape=frozenset(b for b, _ in over))
        else:
            # a case over this one's edge by a sliver (under 2 cm of its footprint, seen
            # from above: within what vision makes of an edge) is not in the way, however
            # close: it slides past it (seed 5's b2, under a 4 mm sliver of a case 1.6 cm
            # over its top, was left after nine tries); more overlap may rest on it
            corners = self._corners(box_id)
            ignore = self.scene.held_contacts(q) | self.scene.box_bodies(
                self.knowledge.beside(box_id, corners, overlap=0.02))
            # off the support, then out of the row: its whole depth and 5 cm more, so that
            # nothing overhanging is in the way; less when the arm cannot fold that far
            depth = float(np.ptp(corners @ sol.target.approach))
            up = np.array([0.0, 0.0, 0.015])
            pulls = [depth + 0.05, 0.2, 0.12] if lift is None else [lift]
            # out of the row, then up where that is free: a case pulled from under an
            # overhang leaves the arm folded low, where free paths are hard to find
            rises = (0.25, 0.1, 0.0) if lift is None else (0.0,)
            options = [[tcp.translated(up), tcp.translated(up - sol.target.approach * d)]
                       + ([tcp.translated(up - sol.target.approach * d + (0, 0, r))] if r else [])
                       for d in pulls for r in rises]
            lines = straight_chain(self.kr60, self.scene, q, frame, options, ignore)
        if lines is None:
            return report.fail("lift blocked")
        if tilted is not None:
            # clear of the neighbours, the wrist turns the pad down: the case hangs level
            self._sync()
            turn = self._level_turn(lines[-1][-1], frame)
            if turn is None:
                return report.fail("lift blocked (no room to turn the tilted case level)")
            lines += turn
            self.levelled += 1
        self._took = _Took(box_id, frame, sol.target.pregrasp, tuple(lines))
        for line in lines:  # what follows (the reader or the transfer) is planned meanwhile
            # slow all the way: the case slides along neighbours it may touch (a fast
            # lift beyond its first 5 cm doubled the collapses over 20 full pallets)
            yield from self._drive(report, self._fine(line, frame, "all"), physics=True,
                                   phase="lift", guard=True, decided=True)
            if not report.ok:  # it pulls on something: the caller lets it go, backs off
                report.reason = f"lift blocked ({report.reason})"
                return report
        yield from self._settle(1.5)
        if (kg := self.cell.weigh_held()) is not None:  # lifted and still: weigh it
            # and, held from above, where its weight hangs: what the pad must hold on the
            # way, which vision may have misjudged (3 σ of the torque's noise added)
            tcp = self.tcp_now()
            hang = self.cell.hang_held(tcp.translation)
            noise = 3 * TORQUE_SIGMA_NM / (kg * 9.81)
            self.knowledge.learn_weight(kg, None if hang is None
                                        else float(np.hypot(*hang)) + noise)
            if hang is not None:
                self.knowledge.learn_hang(tcp, hang, noise)
        return report

    def grasp(self, lift: float | None = None) -> MotionReport:
        return complete(self.grasp_steps(lift))

    def _creep(self, sol: GraspSolution) -> Iterator[float]:
        """Up to :attr:`CREEP_M` further along the approach, guarded: where the pad found no
        face to seal on."""
        frame = sol.target.frame
        q = self.cell.arm()
        tcp = self.kr60.fk(q, frame)
        on = tcp.translated(self.CREEP_M * sol.target.approach)
        line = self.kr60.cartesian_path(q, frame, on)
        if line is None:
            return
        self.creeps += 1
        felt = MotionReport(True)
        yield from self._drive(felt, self._fine(line, frame, "all"), physics=True,
                               phase="descend", guard=True)

    def _level_turn(self, q: np.ndarray, frame: str) -> list[np.ndarray] | None:
        """From ``q`` (a tilted case lifted clear), the pad turned down, where that is free,
        else first 10 or 20 cm higher: the joint lines, or None.

        The turn is a joint-space line to the level pose's IK answer nearest ``q``: mostly
        A5, and the wrist may pass its singularity (A5 = 0), where a Cartesian line's IK
        twists A4 against A6."""
        tcp = self.kr60.fk(q, frame)
        level = Pose(frame_with_z((0.0, 0.0, -1.0), tcp.rotation[:, 0]), tcp.translation)
        ignore = self.scene.held_contacts(q)
        for rise in (0.0, 0.1, 0.2):
            lines = []
            qa = q
            if rise:
                up = self.kr60.cartesian_path(q, frame, tcp.translated((0, 0, rise)))
                if up is None or not self.scene.path_free(up, ignore=ignore):
                    continue
                lines.append(up)
                qa = up[-1]
            q_level = self.kr60.ik(level.translated((0, 0, rise)), frame, q0=qa,
                                   axis_free=False, restarts=0)
            if q_level is None:
                continue
            steps = max(2, math.ceil(float(np.max(np.abs(q_level - qa))) / 0.02) + 1)
            turn = np.linspace(qa, q_level, steps)
            if self.scene.path_free(turn, ignore=ignore):
                return [*lines, turn]
        return None

    # -- after a failed grasp: let go and back away ---------------------------------------------

    @timed
    def back_off_steps(self) -> Steps:
        """Suction off (if on) and straight back to the pre-grasp: after a grasp that failed.

        The case stays where it is (a blocked lift has not moved it).
        """
        report = MotionReport(True)
        approached, self._approached = self._approached, None
        self._pending = None
        self._took = None
        if self.cell.held is not None:
            self._let_go_here(onto_pallet=True)
            suction.release(self.cell)
            self.scene.clear_held()
            yield from self._wait(self.cell.layout.gripper.vent_s, "vent")
        if approached is None:
            return report
        box_id, sol = approached
        self._sync()
        line = self.kr60.cartesian_path(self.cell.arm(), sol.target.frame, sol.target.pregrasp)
        ignore = self.scene.box_bodies([box_id])
        if line is None or not self.scene.path_free(line, ignore=ignore):
            # no straight way back (the case moved, the arm is against it): escape
            yield from self._escape(report)
            return report
        yield from self._drive(report, self._fine(line, sol.target.frame, "start"),
                               physics=False, phase="retreat")
        self._last_line = None
        return report

    def back_off(self) -> MotionReport:
        return complete(self.back_off_steps())

    # -- kr60_to_reader ----------------------------------------------------------------------

    @timed
    def to_reader_steps(self, turn: int = 0) -> Steps:
        """Hold the case's side face number ``turn`` (0–3: its −x, −y, +x, +y, the label's
        place unknown) square in front of the reader's window, as the arm allows."""
        report = MotionReport(True)
        held = self.cell.held
        if held is None:
            return report.fail("nothing held")
        self._sync()
        believed = self.knowledge.held_at(self.tcp_now())
        case_rot, centre = facing_the_reader(believed.pose.rotation, believed.size, turn,
                                             self.cell.layout.reader)
        frame = TCP_FRAMES[held.mode]
        q_now = self.cell.arm()
        tcp_to_box = self.knowledge.held.tcp_to_box  # type: ignore[union-attr]
        for k, lift in enumerate((0.0, 0.05, -0.05)):
            case = Pose(case_rot, centre + np.array([0.0, 0.0, lift]))
            tcp = case @ tcp_to_box.inverse()
            for q in self.placing.ik_answers(tcp, frame, q_now, self.seed + 17 * k, tries=3):
                yield from self._move(report, q, phase="reader")
                if report.ok:
                    yield from self._wait(self.cell.layout.reader.dwell_s, "reader")
                    return report
                report.ok, report.reason = True, None
        return report.fail(f"reader out of reach with face {turn % 4} toward it")

    def to_reader(self, turn: int = 0) -> MotionReport:
        return complete(self.to_reader_steps(turn))

    # -- kr60_transfer -----------------------------------------------------------------------

    @timed
    def transfer_steps(self, compartment: str, drop_at: float | None = None) -> Steps:
        """Carry the held case into ``compartment``: a planned move, then straight in (physics on).

        A vertically held case goes in from above when the compartment is open on top; a
        horizontally held case goes in from the front, pad facing into the unit, until its
        front face is just inside the opening. The case is turned about z by quarter turns
        to fit and goes where there is room (:meth:`spots`: on the floor beside the cases
        already there, else on top of one); it stops 1 cm above what it will stand on.

        ``drop_at`` (a fraction of the planned move) makes the suction fail on the way: the
        case is let go there, the arm brakes and the case falls (``report.dropped``).
        """
        report = MotionReport(True)
        held = self.cell.held
        if held is None:
            return report.fail("nothing held")
        comp = self.cell.compartments.get(compartment)
        if comp is None:
            return report.fail(f"no compartment {compartment}")
        fitted = False
        for _attempt in range(1 + self.FELT_RETRIES):
            self._sync()
            believed = self.knowledge.held_at(self.tcp_now())
            tcp_to_box = self.knowledge.held.tcp_to_box  # type: ignore[union-attr]
            options = self.placing.options(held.mode, tcp_to_box, believed.pose,
                                          np.array(believed.size), comp, held.box)
            came_out = False
            for option in options:
                fitted = True
                if option is None:  # a spot exists: the case fits, the arm may not get there
                    continue
                q_pre, line = option
                if drop_at is not None:
                    yield from self._move(report, q_pre, stop_fraction=drop_at,
                                          phase="transfer")
                    if report.ok:
                        yield from self._drop(report)
                        return report
                else:
                    yield from self._move(report, q_pre, phase="transfer")
                if report.dropped:
                    return report  # it slipped on the way
                if not report.ok:
                    report.ok, report.reason = True, None
                    continue
                # the way in was checked free at the planner's resolution and the case
                # follows the pad: only its last centimetres, where it comes to what it will
                # stand on or against, are slow
                frame = TCP_FRAMES[held.mode]
                yield from self._drive(report, self._fine(line, frame, "end"),
                                       physics=True, phase="insert", guard=True)
                if not report.ok:
                    report.ok, report.reason = True, None
                    short = float(np.linalg.norm(self.kr60.fk(line[-1], frame).translation
                                                 - self.tcp_now().translation))
                    line = self._line_to_here(line)
                    if short > self.LET_GO_SHORT_M and comp.open_top:
                        # stopped well above its spot: something the cell did not know of
                        # stands there (a case it placed that moved). Out again the way it
                        # came, and another spot with that obstacle known
                        self.knowledge.feel(self.knowledge.held_at(self.tcp_now()).corners(),
                                            comp.center[2] - comp.size[2] / 2)
                        self.felt += 1
                        yield from self._drive(report, self._fine(line[::-1], frame, "start"),
                                               physics=True, phase="insert", guard=True)
                        if not report.ok:
                            return report
                        came_out = True
                        break
                    # it pushes on what is in the compartment by its last centimetres: it is
                    # let go where it stopped, and the arm backs out the way it came
                self._insert = (line, frame)
                self._last_line = line
                return report
            if not came_out:
                break
        if not fitted:
            return report.fail(f"no room for the case in {compartment}")
        return report.fail(f"cannot place in {compartment}")

    def transfer(self, compartment: str, drop_at: float | None = None) -> MotionReport:
        return complete(self.transfer_steps(compartment, drop_at))

    def _line_to_here(self, line: np.ndarray) -> np.ndarray:
        """The part of a straight move the arm went along before it stopped, ending where
        it is."""
        q = self.cell.arm()
        k = int(np.argmin(np.linalg.norm(line - q, axis=1)))
        return np.vstack([line[:k + 1], q[None, :]])

    def _drop(self, report: MotionReport) -> Iterator[float]:
        """The suction fails: the case falls from where it is, the arm brakes, all settles."""
        if (held := self.knowledge.held) is not None:
            self.dropped_at = self.knowledge.held_at(self._tcp(held.mode)).pose.translation
        suction.release(self.cell)
        self.knowledge.let_go()
        self.scene.clear_held()
        self._took = None
        self._approached = None
        self.compute.overlap_from(None)
        motion, self.motion = self.motion, None
        if motion is not None:
            dt = self.cell.brake(motion.traj, motion.t, physics=True)
            self.phases["brake"] += dt
            yield dt
        yield from self._settle(3.0)
        report.dropped = True
        report.fail("dropped in transit")

    # -- kr60_release ------------------------------------------------------------------------

    @timed
    def release_steps(self) -> Steps:
        """Suction off, let the case settle (the pad still over it or in front of it), and
        back out the way the case came in."""
        report = MotionReport(True)
        if self.cell.held is None:
            return report.fail("nothing held")
        self._let_go_here(onto_pallet=False)
        suction.release(self.cell)
        self.scene.clear_held()
        self._took = self._approached = None
        yield from self._wait(self.cell.layout.gripper.vent_s, "release")
        # the case settles with the pad still over it (a case let go onto an uneven
        # support tips over when the pad leaves at once: measured, 1 of 40 cases)
        yield from self._settle(1.5)
        if self.on_clear_view is not None:
            self.on_clear_view()  # a frame of the pallet, interpreted while the arm backs out
        self._unsettled = True  # the case settles while the arm backs out
        if self._insert is not None:
            (line, frame), self._insert = self._insert, None
            # the next case is chosen and approached from the frame taken as it backs out
            yield from self._drive(report, self._fine(line[::-1], frame, "start"),
                                   physics=False, phase="retreat", decided=True)
        return report

    def release(self) -> MotionReport:
        return complete(self.release_steps())

    # -- after a store that failed with a case held: put it back -------------------------------

    @timed
    def put_back_steps(self, let_go: bool = True) -> Steps:
        """Put the held case down where it was taken from, and back away.

        For a store that cannot go on (the reader cannot read it, it has no target, its
        compartment is full): the way back is the lift reversed. When there is no way back
        the case is let go where it is (``let_go``; else it stays held) and the report
        says so.
        """
        report = MotionReport(True)
        held = self.cell.held
        if held is None:
            return report
        took = self._took
        self._approached = None
        self._insert = None
        if took is not None and took.box == held.box and took.lines:
            lines = list(took.lines)
            if not np.allclose(self.cell.arm(), lines[-1][-1], atol=1e-3):
                yield from self._move(report, lines[-1][-1], phase="put_back")
            # else the arm is where the lift ended (what followed it stopped before moving):
            # the way back is the lift reversed, with no plan (nor an escape: the case held
            # may seem to be inside the cases it lifted, which the camera saw before)
            onto = False
            if not report.ok and (down := self._down_onto(lines[-1][-1], took.frame)) is not None:
                # the load changed while the case was away (what the camera saw since
                # says its way back is taken): come down onto it from above, and let the
                # force guard say where it rests
                report.ok, report.reason = True, None
                yield from self._move(report, down[0], phase="put_back")
                lines.append(down[::-1])
                onto = True
            if report.ok:
                grasped = self.kr60.fk(took.lines[0][0], took.frame).translation
                for line in reversed(lines):
                    yield from self._drive(report, self._fine(line[::-1], took.frame, "all"),
                                           physics=True, phase="put_back", guard=True)
                    if report.ok:
                        continue
                    high = float(self.tcp_now().translation[2] - grasped[2])
                    if not let_go and not onto and high >= self.PUT_BACK_SHORT_M:
                        # stopped on something in its way down, well above where it was
                        # taken: let go, it would fall (seed 12's b24, 30 cm up on b21,
                        # off the pallet); held, it goes elsewhere (the caller decides)
                        return report.fail(f"stopped {high * 100:.0f} cm above where it "
                                           f"was taken ({report.reason})")
                    report.ok, report.reason = True, None  # it rests on something: there
                    break
                self._took = None
                self._let_go_here(onto_pallet=True)
                suction.release(self.cell)
                self.scene.clear_held()
                yield from self._wait(self.cell.layout.gripper.vent_s, "release")
                yield from self._settle(1.5)
                self._sync()
                # off the face the pad let go of, as far as the approach came onto it:
                # from where the case came to rest, which is higher than where it was
                # taken when it stopped on something (a straight line to the pre-grasp
                # would then drive the pad down through the case)
                off = took.pregrasp.translation - grasped
                here = self.kr60.fk(self.cell.arm(), took.frame)
                back = self.kr60.cartesian_path(self.cell.arm(), took.frame,
                                                Pose(took.pregrasp.rotation,
                                                     here.translation + off))
                ignore = self.scene.box_bodies([held.box])
                if back is not None and self.scene.path_free(back, ignore=ignore):
                    yield from self._drive(report, self._fine(back, took.frame, "start"),
                                           physics=False, phase="retreat")
                return report
        if not let_go:  # the way back is kept: a later put-back may find it free
            return report.fail("no way back to where it was taken")
        self._took = None
        suction.release(self.cell)
        self.knowledge.let_go()
        self.scene.clear_held()
        yield from self._wait(self.cell.layout.gripper.vent_s, "release")
        yield from self._settle(3.0)
        return report.fail("no way back: the case was let go where it was")

    def _down_onto(self, q_top: np.ndarray, frame: str) -> np.ndarray | None:
        """A straight line down onto ``q_top`` (the lift's end) from a free configuration
        10–30 cm above it, or None. Only its start is checked free: the way down is felt."""
        tcp = self.kr60.fk(q_top, frame)
        for rise in (0.1, 0.2, 0.3):
            q = self.kr60.ik(tcp.translated(np.array([0.0, 0.0, rise])), frame, q0=q_top,
                             axis_free=False, restarts=0)
            if q is None or self.scene.in_collision(q):
                continue
            line = self.kr60.cartesian_path(q, frame, tcp)
            if line is not None and np.allclose(line[-1], q_top, atol=0.05):
                line[-1] = q_top  # the same pose: end exactly where the lift ended
                return line
        return None

    def put_back(self) -> MotionReport:
        return complete(self.put_back_steps())

"""The cell's computing as simulated time: what the arm waits for while the computer thinks.

A simulated run must give the same event log for the same seed, so the wall time the
machine running the simulation happens to take cannot set the simulated clock. Instead
each kind of work the cell does is counted where it is done — collision checks, IK
iterations, camera frames and the segment pixels fitted — and priced from costs measured
on a 2-core machine (:class:`~depal.cell.layout.ComputeSpec`; ``benchmarks/bench_compute.py``
measures them and how well they predict the wall time).

The computer is one worker that does its jobs in order. The arm, before its next motion,
stands still until the work that motion needs is done (:meth:`ComputeClock.settle`). Work
need not start when it is wanted:

- a frame processed while the arm is moving elsewhere (:meth:`ComputeClock.in_parallel`)
  runs from its capture; a plan made after it waits for it, a motion that needs no new
  plan does not;
- a plan whose inputs were settled before the motion under way began — where the arm will
  be, what it is to do next, what the cell knows — runs from then
  (:meth:`ComputeClock.overlap_from`): the transfer is planned while the case is lifted,
  the lift while the arm approaches, the next approach while it backs out of a
  compartment. A plan that turns out not to be wanted (the lift was blocked) is dropped;
  what the arm does instead is planned from when that is known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from depal.cell.layout import ComputeSpec

__all__ = ["ComputeClock", "Owed"]


@dataclass(frozen=True, slots=True)
class Owed:
    """Simulated seconds the arm waits for its computer: planning and perceiving."""

    plan_s: float = 0.0
    perceive_s: float = 0.0

    @property
    def total(self) -> float:
        return self.plan_s + self.perceive_s


class ComputeClock:
    """Counts the work of the objects it watches and prices it with ``spec``.

    A watched object contributes whichever counters it has: ``checks`` (collision
    scenes), ``ik_steps`` (the arm model), ``frames`` and ``fitted`` (vision).
    """

    def __init__(self, spec: ComputeSpec | None = None, *watched: object) -> None:
        self.spec = spec or ComputeSpec()
        self.watched: list[object] = []
        self._plan_mark = 0.0
        self._perceive_mark = 0.0
        self._busy_until = -math.inf
        """When the computer finishes the work handed to it so far."""
        self._view_until = -math.inf
        """When the last frame processed in parallel is interpreted."""
        self._since: float | None = None
        """The earliest the work owed could have started (None: when it is wanted)."""
        self.plan_total = 0.0
        self.perceive_total = 0.0
        """Simulated seconds waited so far (on the critical path)."""
        for w in watched:
            self.watch(w)

    def watch(self, obj: object) -> None:
        """Count ``obj``'s work from now on (what it did before is not owed)."""
        if any(w is obj for w in self.watched):
            return
        plan, perceive = self._work()
        self.watched.append(obj)
        new_plan, new_perceive = self._work()
        self._plan_mark += new_plan - plan
        self._perceive_mark += new_perceive - perceive

    def _work(self) -> tuple[float, float]:
        s = self.spec
        plan = perceive = 0.0
        for w in self.watched:
            plan += getattr(w, "checks", 0) * s.check_s + getattr(w, "ik_steps", 0) * s.ik_step_s
            perceive += getattr(w, "frames", 0) * s.frame_s + getattr(w, "fitted", 0) * s.pixel_s
        return plan, perceive

    def overlap_from(self, t: float | None) -> None:
        """The next plan's inputs are settled from simulated time ``t`` on (a motion whose
        outcome decides nothing starts then); ``None``: the plan waits for what happens."""
        self._since = t

    def _schedule(self, now: float) -> tuple[Owed, float, float, float]:
        """(what the arm waits at ``now``, plan work, perceive work, when the computer is
        done)."""
        plan, perceive = self._work()
        plan_w = max(0.0, plan - self._plan_mark)
        perc_w = max(0.0, perceive - self._perceive_mark)
        if plan_w == 0.0 and perc_w == 0.0:
            return Owed(), 0.0, 0.0, self._busy_until  # nothing new: nothing to wait for
        # a frame taken now is interpreted from now; a plan from when its inputs were
        # settled; either after whatever the computer was doing
        start = now if self._since is None or perc_w > 0.0 else self._since
        seen = max(start, self._busy_until) + perc_w
        done = seen + plan_w
        wait = max(0.0, done - now)
        waiting_to_see = min(wait, max(0.0, max(seen if perc_w else -math.inf,
                                                self._view_until) - now))
        return Owed(wait - waiting_to_see, waiting_to_see), plan_w, perc_w, done

    def owed(self, now: float) -> Owed:
        """What a wait at simulated time ``now`` would take."""
        return self._schedule(now)[0]

    def settle(self, now: float) -> Owed:
        """The work owed at ``now``, now waited for (the caller lets that time pass)."""
        owed, plan_w, perc_w, done = self._schedule(now)
        if plan_w or perc_w:
            self._plan_mark, self._perceive_mark = self._work()
            self._busy_until = done
            self._since = None
        self.plan_total += owed.plan_s
        self.perceive_total += owed.perceive_s
        return owed

    def in_parallel(self, now: float) -> float:
        """The perceiving done since the last settle ran beside a motion, from ``now``: its
        result is ready that much later (after what the computer was doing), and only what
        remains then is waited for, by a plan made after it. Returns the seconds it takes."""
        _plan, perceive = self._work()
        took = max(0.0, perceive - self._perceive_mark)
        self._perceive_mark = perceive
        self._view_until = max(now, self._busy_until) + took
        self._busy_until = self._view_until
        return took

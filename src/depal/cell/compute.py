"""The cell's computing as simulated time: what the arm waits for while the computer thinks.

A simulated run must give the same event log for the same seed, so the wall time the
machine running the simulation happens to take cannot set the simulated clock. Instead
each kind of work the cell does is counted where it is done — collision checks, IK
iterations, camera frames and the segment pixels fitted — and priced from costs measured
on a 2-core machine (:class:`~depal.cell.layout.ComputeSpec`; ``benchmarks/bench_compute.py``
measures them and how well they predict the wall time).

The work is owed until something waits for it: the arm, before its next motion, stands
still for what it owes (:meth:`ComputeClock.settle`). A frame processed while the arm is
moving elsewhere (:meth:`ComputeClock.in_parallel`) costs only what is left of it when its
result is wanted.
"""

from __future__ import annotations

from dataclasses import dataclass

from depal.cell.layout import ComputeSpec

__all__ = ["ComputeClock", "Owed"]


@dataclass(frozen=True, slots=True)
class Owed:
    """Simulated seconds of computing not yet waited for: planning and perceiving."""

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
        self._ready_at: float | None = None
        self.plan_total = 0.0
        self.perceive_total = 0.0
        """Simulated seconds charged so far (on the critical path)."""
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

    def owed(self, now: float) -> Owed:
        """What a wait at simulated time ``now`` would take."""
        plan, perceive = self._work()
        left = 0.0 if self._ready_at is None else max(0.0, self._ready_at - now)
        return Owed(max(0.0, plan - self._plan_mark),
                    max(0.0, perceive - self._perceive_mark) + left)

    def settle(self, now: float) -> Owed:
        """The work owed at ``now``, now waited for (the caller lets that time pass)."""
        owed = self.owed(now)
        self._plan_mark, self._perceive_mark = self._work()
        self._ready_at = None
        self.plan_total += owed.plan_s
        self.perceive_total += owed.perceive_s
        return owed

    def in_parallel(self, now: float) -> float:
        """The perceiving done since the last settle ran beside a motion, from ``now``: its
        result is ready that much later, and only what remains then is waited for.
        Returns the seconds it takes."""
        _plan, perceive = self._work()
        took = max(0.0, perceive - self._perceive_mark)
        self._perceive_mark = perceive
        self._ready_at = max(self._ready_at or now, now + took)
        return took

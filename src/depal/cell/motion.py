"""What a skill of the arm reports, and skills as steps of simulated time.

A skill is a generator (:data:`Steps`) that yields the simulated seconds each slice of
motion took and returns its :class:`MotionReport`; an executive primitive yields the same
seconds on its clock, and :func:`complete` runs one to its end at once.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, field

from depal.cell.planning import Trajectory

__all__ = ["MotionReport", "Steps", "complete"]


@dataclass(slots=True)
class MotionReport:
    """What one skill did: success, simulated seconds, planning seconds, why not."""

    ok: bool
    sim_s: float = 0.0
    plan_s: float = 0.0
    """Wall seconds spent working the motion out (IK, collision checks, OMPL)."""
    reason: str | None = None
    trajectories: list[Trajectory] = field(default_factory=list)
    dropped: bool = False
    """The case fell off the pad on the way (a transfer told to drop it, ``--fault-drop``)."""

    def fail(self, reason: str) -> MotionReport:
        self.ok, self.reason = False, reason
        return self


Steps = Generator[float, None, MotionReport]
"""A skill as steps: it yields the simulated seconds each slice of motion took and returns
its :class:`MotionReport`. An executive primitive yields the same seconds on its clock."""

def complete(steps: Steps) -> MotionReport:
    """Run a skill's steps to their end at once (nobody shares the time) and report."""
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value  # type: ignore[no-any-return]

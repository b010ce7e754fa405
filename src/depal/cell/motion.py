"""What a skill of the arm reports, and skills as steps of simulated time.

A skill is a generator (:data:`Steps`) that yields the simulated seconds each slice of
motion took and returns its :class:`MotionReport`; an executive primitive yields the same
seconds on its clock, and :func:`complete` runs one to its end at once.
"""

from __future__ import annotations

import functools
from collections import Counter
from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from typing import Concatenate, ParamSpec, Protocol, TypeVar

from depal.cell.timing import Trajectory

__all__ = ["MotionReport", "Steps", "complete", "timed"]


@dataclass(slots=True)
class MotionReport:
    """What one skill did: success, simulated seconds, planning seconds, why not."""

    ok: bool
    sim_s: float = 0.0
    phases: Counter[str] = field(default_factory=Counter)
    """Simulated seconds by phase (``approach``, ``descend``, ``plan``, ...; docs/run.md)."""
    reason: str | None = None
    trajectories: list[Trajectory] = field(default_factory=list)
    dropped: bool = False
    """The case fell off the pad on the way (a transfer told to drop it, ``--fault-drop``)."""

    def fail(self, reason: str) -> MotionReport:
        self.ok, self.reason = False, reason
        return self

    @property
    def plan_s(self) -> float:
        """Simulated seconds the arm stood still while its motions were worked out."""
        return self.phases["plan"]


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


class _Timed(Protocol):
    @property
    def time(self) -> float: ...

    @property
    def phases(self) -> Counter[str]: ...


_P = ParamSpec("_P")
_R = TypeVar("_R", bound=_Timed)


def timed(steps: Callable[Concatenate[_R, _P], Steps]) -> Callable[Concatenate[_R, _P], Steps]:
    """Set the report's ``sim_s`` (the simulated time the whole skill took) and ``phases``
    (how that time divides, from the owner's running ``phases``)."""

    @functools.wraps(steps)
    def run(self: _R, *args: _P.args, **kwargs: _P.kwargs) -> Steps:
        t0, before = self.time, Counter(self.phases)
        report: MotionReport = yield from steps(self, *args, **kwargs)
        report.sim_s = self.time - t0
        report.phases = Counter(self.phases)
        report.phases.subtract(before)
        report.phases = +report.phases
        return report

    return run

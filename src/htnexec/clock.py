"""Where the executive reads time: the wall, or a simulation.

A simulated clock makes runs faster than real time and reproducible: when every
running primitive is waiting for a moment in the future, the executive jumps
the clock there instead of sleeping.
"""

from __future__ import annotations

import time
from typing import Protocol

__all__ = ["Clock", "SimClock", "WallClock"]


class Clock(Protocol):
    simulated: bool

    def now(self) -> float: ...

    def advance(self, dt: float) -> None:
        """Let ``dt`` seconds pass (sleep on the wall, jump in a simulation)."""


class WallClock:
    """Seconds since the clock was made, from ``time.monotonic``."""

    simulated = False

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0

    def advance(self, dt: float) -> None:
        if dt > 0:
            time.sleep(dt)


class SimClock:
    """Simulated seconds; ``step`` is how far one tick moves it."""

    simulated = True

    def __init__(self, start: float = 0.0, step: float = 0.0) -> None:
        self.t = float(start)
        self.step = float(step)

    def now(self) -> float:
        return self.t

    def advance(self, dt: float) -> None:
        if dt > 0:
            self.t += dt

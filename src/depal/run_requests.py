"""How a run takes in the requests: from its schedule, its database and its broker.

:class:`RunRequests` is the run's side of the requests table: each tick (the
depalletizing loop's sensor, and again just before Algorithm 1) it makes the scheduled
requests that are due, stamps those made outside the run with the simulated time it first
saw them, and mirrors the open ones into the world (``box.requested = p``), taking back
those met.

Requests made outside the run reach its world within milliseconds, not at the next tick.
The executive's sensors read the database once a tick, and a tick can hold the run's
thread for a motion slice, a perception or a plan (0.1–1 s of wall time). A request made
meanwhile — ``depal request`` in another process, the API, a message on the site's
broker — would wait for it. :class:`RequestWatch` is a thread that every ``period`` wall
seconds takes the broker's requests into the database and writes the open requests the
world does not hold yet into it (:meth:`World.set <htnexec.world.World.set>` is
thread-safe and wakes a sleeping executive); Algorithm 1 reads them from the world at its
next run. The sensor still reconciles every tick under the same lock — stamps the requests
seen, takes back those met — so a run whose requests all come from inside it (a schedule,
``--request``) is the same run, event for event, with the thread or without.

While the thread runs, the interpreter's switch interval is 1 ms instead of 5 ms: each
database call releases the GIL, and getting it back from the run's thread (in a physics
step, a plan, a render) costs up to one interval — four or five of them per look made a
request wait 15–100 ms in the thread. Only a thread that waits for the GIL is affected,
and this one wants it 50 times a second for well under a millisecond.
"""

from __future__ import annotations

import logging
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from depal.logistics.errors import LogisticsError

if TYPE_CHECKING:
    from depal.logistics.database import LogisticsDB
    from htnexec.world import World

__all__ = ["RequestWatch", "RunRequests", "ScheduledRequest"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class ScheduledRequest:
    """A request that arrives during the run, at simulated ``time`` (through the database)."""

    time: float
    box: str
    """A case id or a barcode, as ``depal request`` takes."""
    priority: float


class RunRequests:
    """The requests table as the run's world shows it; :meth:`sense` on the run's thread,
    :meth:`push` from any."""

    def __init__(self, db: LogisticsDB, schedule: Sequence[ScheduledRequest] = (), *,
                 warn: Callable[[str], Any] = log.warning) -> None:
        self.db = db
        self.schedule = sorted(schedule, key=lambda r: r.time)
        self.warn = warn
        self.requested: dict[str, float] = {}
        """The open requests as the world holds them since the last :meth:`sense`."""
        self._lock = threading.Lock()
        self._pushed: set[str] = set()
        """Cases :meth:`push` marked requested since :meth:`sense` last reconciled."""

    def sense(self, world: World, now: float) -> float | None:
        """Make the scheduled requests due by ``now``, and mirror the open ones into
        ``world``; the time of the next scheduled one (a wake time), or None."""
        with self._lock:
            while self.schedule and self.schedule[0].time <= now + 1e-9:
                r = self.schedule.pop(0)
                try:
                    self.db.request(r.box, r.priority, made=r.time, source="cli")
                except LogisticsError as exc:
                    self.warn(f"request at {r.time:g} s: {exc}")
            open_now = self.db.open_requests()
            if any(box not in self.requested for box in open_now):
                self.db.stamp_requests(now)
            for box, p in open_now.items():
                world.set(box, "requested", p)
            for box in (self.requested.keys() | self._pushed) - open_now.keys():
                world.unset(box, "requested")
            self.requested = open_now
            self._pushed.clear()
        return self.schedule[0].time if self.schedule else None

    def push(self, world: World, source: LogisticsDB | None = None) -> None:
        """The open requests into ``world`` at once, read through ``source`` (a connection
        of the calling thread's own; None: the run's): only what :meth:`sense` has not put
        there, so a run whose requests all come from inside it is not changed; the next
        :meth:`sense` stamps them and takes back those met."""
        with self._lock:
            for box, p in (source or self.db).open_requests().items():
                if self.requested.get(box) != p:
                    world.set(box, "requested", p)
                    self._pushed.add(box)


class RequestWatch:
    """A daemon thread calling each of ``steps`` every ``period`` wall seconds until
    :meth:`stop`. A step that raises is tried again next period (a database busy for a
    moment); the error is logged at debug level only, since the sensor, which reads the
    same database every tick, is what reports a real problem."""

    def __init__(self, steps: Sequence[Callable[[], object]], period: float = 0.02,
                 switch_interval: float | None = 0.001) -> None:
        if not period > 0:
            raise ValueError(f"period must be positive, not {period!r}")
        self.steps = list(steps)
        self.period = period
        self.passes = 0
        self.switch_interval = switch_interval
        self._interval_before: float | None = None
        self.errors = 0
        self._stop = threading.Event()
        self._poked = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="depal-request-watch",
                                        daemon=True)

    def start(self) -> RequestWatch:
        if self.switch_interval is not None:
            self._interval_before = sys.getswitchinterval()
            sys.setswitchinterval(min(self.switch_interval, self._interval_before))
        self._thread.start()
        return self

    def poke(self) -> None:
        """Look now, not at the end of the period (a request has arrived); any thread."""
        self._poked.set()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        self._poked.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        if self._interval_before is not None:
            sys.setswitchinterval(self._interval_before)
            self._interval_before = None

    def _loop(self) -> None:
        while True:
            self._poked.wait(self.period)
            self._poked.clear()
            if self._stop.is_set():
                return
            for step in self.steps:
                if self._stop.is_set():
                    return
                try:
                    step()
                except Exception as exc:  # the sensor reads the same: it reports it
                    self.errors += 1
                    log.debug("request watch: %s failed: %s", step, exc)
            self.passes += 1

"""What a run tells its site, and how the site's requests enter the run.

:class:`SiteReporter` stands between a :class:`~depal.run.DepalletizingRun` and its
:class:`~depal.site.link.BrokerLink`. As a sensor of the executive (and from the run's
:class:`~depal.run_requests.RequestWatch` thread, within milliseconds) it moves the
requests the link received into the cell's database (source ``broker``), where the depalletizing
loop reads them like any other; the database refuses what it cannot make (a case not on
the pallet, one already stored) and the reporter answers with ``request_rejected``. The run
calls :meth:`started`, :meth:`stored` and :meth:`ended`; the database's notices and the
executive's world changes (a case given up) become ``location_full``, ``exchanged`` and
``fault`` events.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

from depal.logistics.errors import LogisticsError
from htnexec.events import Event, EventKind

if TYPE_CHECKING:
    from depal.logistics.database import LogisticsDB
    from depal.primitives import BoxRecord
    from depal.site.link import BrokerLink
    from htnexec import Executive

__all__ = ["SiteReporter"]

NOTICE_EVENTS = {"location_full": "location_full", "exchanged": "exchanged"}
"""Database notices with an event of their own; every other notice is a ``fault``."""


class SiteReporter:
    """The run's reports to the broker and the broker's requests to the run."""

    def __init__(self, link: BrokerLink, db: LogisticsDB) -> None:
        self.link = link
        self.db = db
        self.accepted = 0
        self.rejected = 0
        self._taking = threading.Lock()
        db.on_notice = self.notice

    # -- requests in (the executive's thread) --------------------------------------------------

    def sense(self, ex: Executive) -> float | None:
        """Make the requests the link received; no wake time of its own (polled each tick)."""
        self.take(ex.clock.now())
        return None

    def take(self, now: float) -> None:
        """Make the requests the link received, at simulated time ``now``; from any thread
        (the run's sensor, or its :class:`~depal.run_requests.RequestWatch`)."""
        with self._taking:  # a request delivered twice, taken by two threads: made once
            for request in self.link.take_requests():
                if request.id is not None and self.db.requested_as(request.id) is not None:
                    continue  # delivered again (QoS 1 is at least once): made already
                try:
                    box = self.db.request(request.asked, request.priority, made=now,
                                          source="broker", ref=request.id)
                except LogisticsError as exc:
                    self.rejected += 1
                    self.link.reject(str(exc), request)
                    continue
                self.accepted += 1
                self.link.event("request_accepted", box=box, priority=request.priority,
                                asked=request.asked, id=request.id,
                                **({"from": request.from_} if request.from_ else {}))

    # -- events out ----------------------------------------------------------------------------

    def started(self, *, pallet: str, boxes: int) -> None:
        self.link.event("started", pallet=pallet, boxes=boxes)
        self.link.status("running", pallet=pallet, boxes=boxes, stored=0)
        self._pallet, self._boxes, self._stored = pallet, boxes, 0

    def stored(self, record: BoxRecord) -> None:
        self._stored += 1
        self.link.event("stored", box=record.id, location=record.target, barcode=record.barcode,
                        cycle_s=None if record.cycle_s is None else round(record.cycle_s, 3))
        when = record.stored_at
        for row in self.db.request_log(record.id):
            if row["met"] is not None and when is not None and abs(row["met"] - when) < 1e-6:
                self.link.event("request_met", box=record.id, priority=row["priority"],
                                source=row["source"], made_s=row["made"], met_s=row["met"])
        self.link.status("running", pallet=self._pallet, boxes=self._boxes, stored=self._stored)

    def notice(self, kind: str, time: float, *, location: str | None = None,
               box: str | None = None, detail: str = "") -> None:
        name = NOTICE_EVENTS.get(kind, "fault")
        extra = {} if name != "fault" else {"fault": kind}
        self.link.event(name, box=box, location=location, detail=detail or None, **extra)

    def on_event(self, event: Event) -> None:
        """The executive's events: a case given up is a fault."""
        if event.kind is not EventKind.WORLD or not event.data:
            return
        for entity, attr, old, new in event.data.get("changes", ()):
            if attr == "given_up" and new and not old:
                self.link.event("fault", fault="given_up", box=str(entity), detail=str(new))

    def ended(self, summary: dict[str, Any], stopped: str | None) -> None:
        self.link.event("ended", stored=summary["stored"], boxes=summary["boxes"],
                        failed=[f["id"] for f in summary["failed"]],
                        collapses=summary["collapses"], exchanges=summary["exchanges"],
                        detail=stopped)
        self.link.status("idle" if stopped is None else "stopped",
                         pallet=self._pallet, boxes=self._boxes, stored=summary["stored"])

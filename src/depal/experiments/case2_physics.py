"""Case study 2 in the simulated KR60 cell: the line stored on one trolley, b1 requested.

:func:`run_case2` gives the order Algorithm 1 predicts on the exact poses; this module runs
the whole cell (:class:`depal.run.DepalletizingRun`: physics, cameras, the barcode reader,
the executive) on the same pallet with w = 0.2 and the request made at the start, at one
or more speed fractions, so that the paper's times (19'56'' to the requested case, 2'28''
per case at 4 % speed) and its "two actions earlier" can be set beside the cell's.

Every case goes to one trolley through a catalogue built here (docs/logistics.md, "The
catalogue rule"): each barcode is a product line of its own, spread over the trolley's
reachable compartments. In ``robots/cell.json`` a trolley has one (its top level), which
holds one to three of these cases: the cell then reports it full and has it exchanged
(docs/run.md, "Full locations are exchanged"); the exchanges are counted and listed.
"""

from __future__ import annotations

import contextlib
import json
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from depal.errors import DataError
from depal.experiments.case2 import Case2Result, run_case2
from depal.experiments.episode import Modality
from depal.logistics.database import Catalogue, Product

if TYPE_CHECKING:
    from depal.cell.layout import CellLayout
    from depal.primitives import BoxRecord
    from depal.run import DepalletizingRun, RunSummary
    from depal.selection.pallet import Pallet

__all__ = [
    "DEFAULT_EXCHANGE_TIME",
    "DEFAULT_LABELS",
    "DEFAULT_TROLLEY",
    "LABELS",
    "PAPER_ACTIONS_EARLIER",
    "PAPER_MEAN_CYCLE_S",
    "PAPER_SPEED",
    "PAPER_TIME_TO_REQUEST_S",
    "Case2PhysicsResult",
    "CellRun",
    "one_trolley_catalogue",
    "run_case2_physics",
    "trolley_locations",
    "with_labels",
]

PAPER_SPEED = 0.04
"""The paper's robot ran at 4 % of its maximum speed "for safety reasons"."""
PAPER_TIME_TO_REQUEST_S = 19 * 60 + 56.0
"""19'56'': the paper's system to store the requested case b1."""
PAPER_MEAN_CYCLE_S = 2 * 60 + 28.0
"""2'28'': the paper's average storing task per case."""
PAPER_ACTIONS_EARLIER = 2
"""b1 is last by h alone and stored two actions earlier with the request."""
DEFAULT_TROLLEY = "trolley4"
"""The paper's "first on the right": the robot faces +x, so its right is −y, and trolley4
is the −y trolley nearest the pallet."""
LABELS = ("front", "seeded")
"""Where the labels of cases the pallet gives none are: on the face toward the robot (−x),
or on faces drawn from the run's seed (``depal run``'s rule)."""
DEFAULT_LABELS = "front"
"""The paper's Fig. 10 shows b1's request in the scores before the first store: the frontal
camera recognised b1, which it only does when b1's label faces it (a request steers only
recognised cases). Drawn from the seed, b1's label may face away until the arm takes it."""
DEFAULT_EXCHANGE_TIME = 0.0
"""A full trolley is swapped at once: the paper's trolley held all ten cases, ours holds
one to three, and a wait for staff would be time the paper's run never spent."""

_MAX_PREFIX = 14  # a catalogue prefix is 1–14 digits; the database matches that much


def trolley_locations(layout: CellLayout, unit: str) -> list[str]:
    """The compartments of trolley ``unit`` the arm can fill, bottom first; a unit that is
    no trolley of the cell, or has none reachable, is a :class:`DataError`."""
    trolleys = [s.id for s in layout.storage if s.kind == "trolley"]
    if unit not in trolleys:
        raise DataError(f"trolley {unit!r}: no such trolley in the cell (one of "
                        f"{', '.join(trolleys)})")
    out = [loc for loc in layout.locations() if loc.partition("/")[0] == unit]
    if not out:
        raise DataError(f"trolley {unit}: every compartment is marked unreachable")
    return out


def with_labels(pallet: Pallet, labels: str) -> Pallet:
    """``pallet`` with the label of every case that has none on the face toward the robot
    (``front``), or as it is (``seeded``: the run draws the faces)."""
    if labels not in LABELS:
        raise DataError(f"labels {labels!r}: one of {', '.join(LABELS)}")
    if labels == "seeded":
        return pallet
    boxes = [b if b.label_face is not None else b.model_copy(update={"label_face": "-x"})
             for b in pallet.boxes]
    return pallet.model_copy(update={"boxes": boxes})


def one_trolley_catalogue(pallet: Pallet, locations: Sequence[str]) -> Catalogue:
    """A product line per barcode, the cases dealt over ``locations`` in manifest order, so
    that the logistics side sends every case to the one trolley."""
    products: dict[str, Product] = {}
    problems = []
    for box in pallet.boxes:
        code = str(box.barcode or "")
        prefix = code[:_MAX_PREFIX]
        if not prefix.isdigit() or not prefix.isascii():
            problems.append(f"{box.id}: barcode {code or 'missing'}: the catalogue needs a "
                            "numeric barcode to route the case to the trolley")
            continue
        if prefix not in products:
            location = locations[len(products) % len(locations)]
            products[prefix] = Product(barcode_prefix=prefix, name=f"case study 2 {box.id}",
                                       location=location)
    if problems:
        raise DataError(problems)
    return Catalogue(comment="case study 2: every case to one trolley",
                     products=list(products.values()))


@dataclass
class CellRun:
    """One run of the cell at one speed: its SUMMARY and what case study 2 asks of it."""

    speed: float
    summary: RunSummary
    stored_s: dict[str, float]
    """Simulated time (from the start of the run) at which each case was stored."""
    let_go_in: dict[str, bool]
    """Per case, whether the arm let it go inside its compartment (``let_go_in`` when it
    was stored: what the cell knows)."""
    misplaced: dict[str, str]
    """Cases that the simulator says came to rest outside their compartment (its truth)."""

    @property
    def order(self) -> list[str]:
        return [r.id for r in self.summary.per_box]

    @property
    def targets(self) -> dict[str, str | None]:
        return {r.id: r.target for r in self.summary.per_box}

    @property
    def per_case_s(self) -> float | None:
        """Simulated time over the cases stored: the paper's average if it timed the run."""
        return self.summary.sim_time_s / self.summary.stored if self.summary.stored else None


@dataclass
class Case2PhysicsResult:
    """Case study 2 in the cell: Algorithm 1's prediction and one :class:`CellRun` per speed."""

    w: float
    requests: dict[str, float]
    trolley: str
    locations: list[str]
    exchange_time: float
    seed: int
    pallet: str
    labels: str
    predicted: Case2Result
    runs: list[CellRun] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Every case of every run stored, inside the trolley."""
        return all(self.all_in_trolley(run) and run.summary.ok for run in self.runs)

    def in_trolley(self, run: CellRun) -> list[str]:
        """The cases stored in the trolley: sent there, let go inside it, at rest inside."""
        targets = run.targets
        return [b for b in run.order if targets.get(b) in self.locations
                and run.let_go_in.get(b, False) and b not in run.misplaced]

    def all_in_trolley(self, run: CellRun) -> bool:
        return len(self.in_trolley(run)) == len(self.predicted.order(Modality.H_ONLY))

    def requested(self, run: CellRun) -> list[dict[str, Any]]:
        """Per requested case: when and where it was stored, against both predictions."""
        h_only = self.predicted.order(Modality.H_ONLY)
        h_plus_l = self.predicted.order(Modality.H_PLUS_L)
        out = []
        for box, priority in self.requests.items():
            place = run.order.index(box) + 1 if box in run.order else None
            base = h_only.index(box) + 1
            stored = run.stored_s.get(box)
            out.append({
                "box": box,
                "priority": priority,
                "stored_s": _r(stored),
                "per_store_s": _r(stored / place if stored is not None and place else None),
                "place": place,
                "place_h_only": base,
                "place_predicted": h_plus_l.index(box) + 1,
                "actions_earlier": None if place is None else base - place,
                "as_in_paper": place is not None and base - place == PAPER_ACTIONS_EARLIER,
            })
        return out

    def to_json(self) -> dict[str, Any]:
        """``depal experiment case2 --physics --json``: documented in docs/results.md."""
        return {
            "w": self.w,
            "requests": dict(self.requests),
            "pallet": self.pallet,
            "trolley": self.trolley,
            "locations": list(self.locations),
            "exchange_time_s": self.exchange_time,
            "seed": self.seed,
            "labels": self.labels,
            "paper": {"speed": PAPER_SPEED, "time_to_request_s": PAPER_TIME_TO_REQUEST_S,
                      "mean_cycle_s": PAPER_MEAN_CYCLE_S,
                      "actions_earlier": PAPER_ACTIONS_EARLIER},
            "predicted": {m.value: self.predicted.order(m) for m in Modality},
            "runs": [self._run_json(run) for run in self.runs],
        }

    def _run_json(self, run: CellRun) -> dict[str, Any]:
        s = run.summary
        return {
            "speed": run.speed,
            "order": run.order,
            "requested": self.requested(run),
            "mean_cycle_s": _r(s.mean_cycle_s),
            "per_case_s": _r(run.per_case_s),
            "sim_time_s": _r(s.sim_time_s),
            "wall_time_s": _r(s.wall_time_s),
            "stored": s.stored,
            "all_in_trolley": self.all_in_trolley(run),
            "cases": [{"id": r.id, "target": r.target, "stored_s": _r(run.stored_s.get(r.id)),
                       "cycle_s": _r(r.cycle_s), "let_go_in": run.let_go_in.get(r.id, False),
                       "recognised_by": r.recognised_by} for r in s.per_box],
            "misplaced": dict(run.misplaced),
            "exchanges": len(s.exchanges),
            "summary": s.to_json(),
        }


def _r(value: float | None) -> float | None:
    return None if value is None else round(value, 3)


def run_case2_physics(
    pallet: Pallet,
    speeds: Sequence[float] = (PAPER_SPEED,),
    *,
    w: float = 0.2,
    requests: Mapping[str, float] | None = None,
    trolley: str = DEFAULT_TROLLEY,
    exchange_time: float = DEFAULT_EXCHANGE_TIME,
    seed: int = 0,
    labels: str = DEFAULT_LABELS,
    pallet_source: str = "case2.json",
    on_stored: Callable[[float, BoxRecord, DepalletizingRun], Any] | None = None,
    on_start: Callable[[float, DepalletizingRun], Any] | None = None,
    building: Callable[[], contextlib.AbstractContextManager[Any]] = contextlib.nullcontext,
) -> Case2PhysicsResult:
    """Run the cell on ``pallet`` once per speed, every case to ``trolley``.

    The requests are made at simulated time 0, as in the paper (b1 is requested before the
    first case is taken); ``labels``: :func:`with_labels`. ``on_stored(speed, record, run)``
    is called as each case is stored, ``on_start(speed, run)`` before each run; ``building``
    wraps the simulator's start (the CLI hides what PyBullet's C code prints there).
    """
    predicted = run_case2(pallet, w, requests)  # checks the requests against the pallet
    pallet = with_labels(pallet, labels)
    with building():
        from depal.cell.layout import load_layout
        from depal.depalletizer import ScheduledRequest
        from depal.run import DepalletizingRun, RunConfig

        layout = load_layout()
    locations = trolley_locations(layout, trolley)
    catalogue = one_trolley_catalogue(pallet, locations)
    result = Case2PhysicsResult(w=w, requests=dict(predicted.requests), trolley=trolley,
                                locations=locations, exchange_time=exchange_time, seed=seed,
                                pallet=pallet_source, labels=labels, predicted=predicted)
    scheduled = tuple(ScheduledRequest(time=0.0, box=box, priority=p)
                      for box, p in predicted.requests.items())
    with tempfile.TemporaryDirectory(prefix="depal-case2-") as tmp:
        path = Path(tmp) / "products.json"
        path.write_text(json.dumps(catalogue.model_dump(by_alias=True, exclude_none=True)),
                        encoding="utf-8")
        for speed in speeds:
            config = RunConfig(pallet=pallet, pallet_source=pallet_source, seed=seed,
                               speed=speed, w=w, requests=scheduled, layout=layout,
                               exchange_time=exchange_time, catalogue=path)
            stored_s: dict[str, float] = {}
            inside: dict[str, bool] = {}

            def stored(rec: BoxRecord, job: DepalletizingRun, speed: float = speed,
                       stored_s: dict[str, float] = stored_s,
                       inside: dict[str, bool] = inside) -> None:
                # now, before an exchange makes the cell forget what stood in the trolley
                stored_s[rec.id] = (rec.stored_at or job.clock.now()) - job.start_time
                inside[rec.id] = rec.target is not None and job.backend.let_go_in(
                    rec.id, rec.target)
                if on_stored is not None:
                    on_stored(speed, rec, job)

            with building():
                job = DepalletizingRun(config, on_stored=stored, warn=lambda _text: None)
            try:
                if on_start is not None:
                    on_start(speed, job)
                summary = job.run()
            finally:
                job.close()
            result.runs.append(CellRun(speed=speed, summary=summary, stored_s=stored_s,
                                       let_go_in=inside, misplaced=dict(job.backend.misplaced)))
    return result

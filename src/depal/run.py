"""``depal run``: the simulated KR60 cell depalletizes a pallet through htnexec's executive.

:class:`DepalletizingRun` builds the cell (PyBullet), the arm's skills, the camera, the
logistics database and an :class:`~htnexec.Executive` on ``tasks/`` with a simulated
clock, allocates ``depalletize(pallet)`` and runs it to the end. :class:`Depalletizer` is
the loop's side of it (:mod:`depal.depalletizer`): Algorithm 1 as a primitive and the
run's sensor. The store task's primitives are :class:`~depal.primitives.KR60Backend`'s.
:class:`RunSummary` is SUMMARY.json (docs/run.md). Imports PyBullet, Pinocchio and OMPL.
"""

from __future__ import annotations

import logging
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from depal.cell.grasps import KR60GraspCheck
from depal.cell.knowledge import Believed, products
from depal.cell.layout import CellLayout, load_layout
from depal.cell.perception import VisionSystem
from depal.cell.placement import place_spots
from depal.cell.placing import FRONT_INSET
from depal.cell.planning import planning_scene
from depal.cell.robot import CellRobot
from depal.cell.world import Cell
from depal.depalletizer import PALLET_ENTITY, Depalletizer, Exchange
from depal.errors import DataError, DepalError
from depal.logistics.database import DatabaseInUse, LeaseLost, LogisticsDB, LogisticsError
from depal.primitives import BoxRecord, KR60Backend
from depal.run_config import (
    DEFAULT_BOXES,
    DEFAULT_SEED,
    RUN_PALLET,
    RunConfig,
    builtin_pallet,
)
from depal.run_requests import RequestWatch, ScheduledRequest
from depal.selection.pallet import Pallet
from htnexec import Event, Executive, Repository, SimClock

if TYPE_CHECKING:
    from depal.site.reporting import SiteReporter

__all__ = [
    "DEFAULT_BOXES",
    "DEFAULT_SEED",
    "RUN_PALLET",
    "Depalletizer",
    "DepalletizingRun",
    "RunConfig",
    "RunError",
    "RunSummary",
    "ScheduledRequest",
    "builtin_pallet",
    "run",
]

log = logging.getLogger(__name__)

class RunError(DepalError):
    """A run that cannot start as asked (nothing to resume, contradicting options)."""


@dataclass(slots=True)
class RunSummary:
    """What a run did; :meth:`to_json` is SUMMARY.json (docs/run.md)."""

    boxes: int
    stored: int
    failed: list[tuple[str, str]]
    speed: float
    sim_time_s: float
    wall_time_s: float
    collapses: int
    per_box: list[BoxRecord]
    stored_before: int = 0
    """Cases already stored when a resumed run started (not on its pallet)."""
    stopped: str | None = None
    """Why the run stopped before the pallet was done (``max_stores``...), or None."""
    warnings: list[str] = field(default_factory=list)
    collapsed: list[str] = field(default_factory=list)
    collapse_times: dict[str, float] = field(default_factory=dict)
    exchanges: list[Exchange] = field(default_factory=list)
    requests: list[dict[str, Any]] = field(default_factory=list)
    """The database's requests (:meth:`LogisticsDB.request_log`)."""

    @property
    def ok(self) -> bool:
        """Every case of the run's pallet stored."""
        return self.stored == self.boxes and not self.failed

    @property
    def mean_cycle_s(self) -> float | None:
        cycles = [r.cycle_s for r in self.per_box if r.cycle_s is not None]
        return sum(cycles) / len(cycles) if cycles else None

    def to_json(self) -> dict[str, Any]:
        return {
            "boxes": self.boxes,
            "stored": self.stored,
            "failed": [{"id": box, "reason": reason} for box, reason in self.failed],
            "speed": self.speed,
            "sim_time_s": round(self.sim_time_s, 3),
            "wall_time_s": round(self.wall_time_s, 3),
            "collapses": self.collapses,
            "collapsed": [{"id": box, "time_s": round(self.collapse_times.get(box, 0.0), 3)}
                          for box in self.collapsed],
            "exchanges": len(self.exchanges),
            "exchange_log": [e.to_json() for e in self.exchanges],
            "requests": [{"box": r["box"], "priority": r["priority"], "source": r["source"],
                          "made_s": _rounded(r["made"]), "met_s": _rounded(r["met"])}
                         for r in self.requests],
            "per_box": [r.to_json() for r in self.per_box],
        }


def _rounded(value: float | None) -> float | None:
    return None if value is None else round(value, 3)


# -- the run ----------------------------------------------------------------------------------


class DepalletizingRun:
    """One ``depal run``: build everything for ``config``, :meth:`run`, :meth:`close`.

    ``on_stored(record, run)`` is called as each case is stored, ``on_event(event)`` for
    every executive event (the live view and the tests use it), ``warn(text)`` for
    problems that do not stop the run (a manifest barcode with no product...).
    """

    def __init__(
        self,
        config: RunConfig | None = None,
        *,
        on_stored: Callable[[BoxRecord, DepalletizingRun], Any] | None = None,
        on_event: Callable[[Event], Any] | None = None,
        warn: Callable[[str], Any] | None = None,
    ) -> None:
        self.config = cfg = config or RunConfig()
        self._wall0 = time.perf_counter()
        self.on_stored = on_stored
        self.warnings: list[str] = []
        self.warn_fn = warn
        self.db = self._open_db()
        self.site: SiteReporter | None = None
        """The site's broker link (``config.broker``), or None."""
        self.watch: RequestWatch | None = None
        """The request thread while :meth:`run` runs (``config.request_watch_s``)."""
        self._watch_reader: LogisticsDB | None = None
        self._ended = False
        try:
            self._setup(cfg, on_event)
        except BaseException as exc:
            if self.site is not None:
                self.site.link.close(0.0)
            self.db.close()
            if cfg.db is not None and isinstance(exc, LogisticsError) and not isinstance(
                    exc, DatabaseInUse | LeaseLost):  # the database failed: name the file
                raise RunError(f"{cfg.db}: {exc}") from None
            raise

    def _warn(self, text: str) -> None:
        self.warnings.append(text)
        if self.warn_fn is not None:
            self.warn_fn(text)
        else:
            log.warning("%s", text)

    def _open_db(self) -> LogisticsDB:
        """The run's database, held for this run alone (docs/logistics.md, "One run per
        database"): a file is opened (made, when missing or empty, unless resuming), then
        its lease taken before anything is written; a live run holding it raises
        :class:`~depal.logistics.database.DatabaseInUse`."""
        cfg = self.config
        if cfg.db is None:
            if cfg.resume:
                raise RunError("--resume needs --db FILE: the database the run was recorded in")
            return LogisticsDB()  # in memory: no other process can open it
        if cfg.resume and not Path(cfg.db).is_file():
            raise RunError(f"{cfg.db}: no such database, nothing to resume")
        try:
            db = LogisticsDB(cfg.db, mode="existing" if cfg.resume else "create")
        except LogisticsError as exc:
            raise RunError(f"{cfg.db}: {exc}") from None
        try:
            taken = db.acquire_lease("depal run")
        except DatabaseInUse:
            db.close()
            raise
        except LogisticsError as exc:
            db.close()
            raise RunError(f"{cfg.db}: {exc}") from None
        except BaseException:
            db.close()
            raise
        if taken is not None:
            self._warn(f"{cfg.db}: took over from {taken.describe()}, which ended without "
                       f"releasing the database ({taken.stale()})")
        db.on_busy = lambda waited: self._warn(
            f"{cfg.db}: waiting for the database: another process has kept it locked for "
            f"{waited:.0f} s (a run waits up to {db.patience:.0f} s)")
        return db

    def _check_rows(self, resume: bool) -> None:
        """Damaged rows (docs/logistics.md, "Bad rows"): a run refuses what it cannot go on
        safely without (the catalogue; on --resume the manifest, where a stored case went,
        the recorded settings it reuses), naming each row; other rows are skipped, each
        with a warning."""
        cfg = self.config
        needed = {"seed", "w", "read_chance", "sim_time", "pallet"}
        if cfg.speed is None:
            needed.add("speed")
        if cfg.fault_drop is None:
            needed.add("fault_drop")
        refuse, skip = [], []
        for problem in self.db.problems():
            if problem.table == "products" or (resume and (
                    problem.table == "manifest"
                    or (problem.table == "stored" and {"box", "location"} & set(problem.columns))
                    or (problem.table == "run" and problem.key.strip("'") in needed))):
                refuse.append(problem)
            else:
                skip.append(problem)
        if refuse:
            what = "resume" if resume else "run"
            raise DataError([f"{cfg.db}: {p}" for p in refuse] + [
                f"{cfg.db}: cannot {what} safely with these rows damaged (fix or delete them, "
                "or use a new database)"])
        for problem in skip:
            self._warn(f"{cfg.db}: {problem} (skipped)")

    def _setup(self, cfg: RunConfig, on_event: Callable[[Event], Any] | None) -> None:
        db = self.db
        if cfg.db is not None:
            self._check_rows(cfg.resume)
        if db.product_count() == 0:
            db.load_catalogue(cfg.catalogue)
        stored_before = db.stored_ids() if db.has_manifest() else set()
        if cfg.resume:
            if cfg.pallet is not None:
                raise RunError("--resume continues the recorded pallet: give no other pallet")
            if not db.has_manifest():
                raise RunError(f"{cfg.db}: no pallet recorded, nothing to resume")
            manifest = self._recorded_manifest()
            info = db.run_info(problems=[])  # damaged rows it needs were refused above
            cfg.seed = int(info.get("seed", cfg.seed))
            cfg.w = float(info.get("w", cfg.w))
            cfg.read_chance = float(info.get("read_chance", cfg.read_chance))
            self.speed = float(cfg.speed if cfg.speed is not None else info.get("speed", 1.0))
            self.fault_drop = float(cfg.fault_drop if cfg.fault_drop is not None
                                    else info.get("fault_drop", 0.0))
            self.strategy = str(cfg.strategy or info.get("strategy", "h_plus_l"))
            cfg.pallet_source = str(info.get("pallet", cfg.db))
            self.start_time = float(info.get("sim_time", 0.0))
        else:
            self.speed = 1.0 if cfg.speed is None else float(cfg.speed)
            self.fault_drop = 0.0 if cfg.fault_drop is None else float(cfg.fault_drop)
            if stored_before:
                raise RunError(
                    f"{cfg.db}: {len(stored_before)} cases of the recorded pallet are stored "
                    "already: continue it with --resume, or use a new database"
                )
            if cfg.pallet is None and db.has_manifest():
                manifest = self._recorded_manifest()  # imported with `depal db import-manifest`
                cfg.pallet_source = cfg.pallet_source or f"the manifest in {cfg.db}"
            else:
                manifest = cfg.pallet or builtin_pallet(cfg.seed, cfg.boxes)
                if cfg.pallet is None:
                    cfg.pallet_source = f"built-in pallet (seed {cfg.seed})"
                for w in db.import_manifest(manifest):
                    self._warn(w)
                stored_before = db.stored_ids()
            self.start_time = 0.0
            self.strategy = cfg.strategy or "h_plus_l"
            db.set_run(pallet=cfg.pallet_source or "given", seed=cfg.seed, speed=self.speed,
                       w=cfg.w, fault_drop=self.fault_drop, read_chance=cfg.read_chance,
                       boxes=len(manifest.boxes), sim_time=0.0, strategy=self.strategy)
        from depal.selection.strategies import Strategy

        if self.strategy not in {x.value for x in Strategy}:
            raise RunError(f"strategy {self.strategy!r}: one of "
                           f"{', '.join(x.value for x in Strategy)}")
        self.manifest = manifest
        self.stored_before = [b.id for b in manifest.boxes if b.id in stored_before]
        self.pallet = Pallet.model_construct(
            boxes=[b for b in manifest.boxes if b.id not in stored_before])

        layout = cfg.layout or load_layout()
        self._check_catalogue(layout)
        cell = self.cell = Cell(layout, seed=cfg.seed, gui=cfg.gui)
        cell.load_pallet(self.pallet)
        self.robot = robot = CellRobot(cell, speed=self.speed, seed=cfg.seed,
                                       slice_s=0.1 if cfg.gui else cfg.slice_s)
        unreachable = [loc for loc in layout.locations() if not robot.placing.can_reach(loc)]
        if unreachable:
            cell.close()
            raise DataError([
                f"{layout.source or 'cell layout'}: {loc} is out of the arm's reach; mark it "
                f"unreachable in its unit (\"unreachable\": [{loc.rpartition('/')[2]}])"
                for loc in unreachable])
        self._restore_stored(manifest)
        cell.settle()
        cell.time = self.start_time  # the pallet arrives at rest; the run's clock starts
        cell.snapshot()
        vision = VisionSystem.for_cell(cell, seed=cfg.seed, read_chance=cfg.read_chance,
                                       unreadable=cfg.unreadable, manifest=manifest.boxes)
        robot.knowledge.manifest = products(manifest.boxes)
        robot.knowledge.counts = Counter(b.barcode for b in manifest.boxes if b.barcode)
        check = KR60GraspCheck(robot.kr60, planning_scene(cell.layout, robot=robot.kr60),
                               seed=cfg.seed)
        check.tilted = robot.knowledge.tilted
        robot.compute.watch(check.scene)  # Algorithm 1's grasp checks: the arm waits for them
        robot.compute.watch(vision)
        self.backend = KR60Backend(robot, db, fault_drop=self.fault_drop, seed=cfg.seed,
                                   on_stored=self._stored, warn=self._warn)
        self.backend.stored_before = set(self.stored_before)
        self.backend.recognise_by_size = cfg.recognise_by_size
        self.loop = Depalletizer(self.backend, vision, check, db, w=cfg.w, strategy=self.strategy,
                                 requests=cfg.requests, exclude=self.stored_before,
                                 warn=self._warn, exchange_time=cfg.exchange_time)
        from depal.task_files import default_tasks

        repo = Repository.load(cfg.tasks or default_tasks())
        self.clock = SimClock(start=self.start_time)
        self.site = self._site(cfg)
        backends: list[Any] = [self.backend, self.loop]
        if self.site is not None:  # its requests reach the database before the loop reads it
            backends.insert(1, self.site)
        self.executive = Executive(repo, backends=backends, clock=self.clock, seed=cfg.seed)
        if on_event is not None:
            self.executive.subscribe(on_event)
        if self.site is not None:
            self.executive.subscribe(self.site.on_event)

    def _site(self, cfg: RunConfig) -> SiteReporter | None:
        """The link to the site's broker, connected (or still trying) before the run starts."""
        if cfg.broker is None:
            if cfg.cell is not None:
                raise RunError("--cell names the cell on a broker: give --broker HOST:PORT too")
            return None
        from depal.site.link import BrokerError, BrokerLink, parse_broker
        from depal.site.messages import MessageError
        from depal.site.reporting import SiteReporter

        if cfg.cell is None:
            raise RunError("--broker needs --cell ID: the cell's name on the broker "
                           "(its topics are depal/ID/requests, events and status)")
        try:
            address = parse_broker(cfg.broker)
            link = BrokerLink(address, cfg.cell, clock=self.clock.now, warn=self._warn)
            connected = link.start(cfg.broker_wait)
        except (BrokerError, MessageError) as exc:
            raise RunError(str(exc)) from None
        if not connected:
            self._warn(f"broker {address}: not reachable within {cfg.broker_wait:g} s; the "
                       "cell works on and sends its events when the broker is back")
        return SiteReporter(link, self.db)

    def _recorded_manifest(self) -> Pallet:
        """The pallet recorded in the database; a damaged manifest row is refused, named."""
        try:
            return self.db.manifest()
        except LogisticsError as exc:
            raise RunError(f"{self.config.db}: {exc}") from None

    def _check_catalogue(self, layout: CellLayout) -> None:
        """Every location the catalogue names is a compartment the arm can fill."""
        known, usable = layout.compartments(), layout.locations()
        problems = []
        for location in sorted(self.db.locations()):
            if location not in known:
                problems.append(f"catalogue: location {location} is no compartment of this "
                                f"cell (one of {', '.join(known)})")
            elif location not in usable:
                problems.append(f"catalogue: location {location} is marked unreachable in "
                                "the cell layout")
        if problems:
            raise DataError(problems)

    def _restore_stored(self, manifest: Pallet) -> None:
        """Cases stored before a resumed run stand in their compartments again.

        The database keeps where each case went, not its exact pose: it is put where
        the cell would put it now, so that the compartment is as full as it really is.
        """
        if not self.stored_before:
            return
        where = {row["id"]: row["location"] for row in self.db.show()["stored"]}
        by_id = {b.id: b for b in manifest.boxes}
        for box_id in self.stored_before:
            comp = self.cell.compartments.get(where.get(box_id, ""))
            if comp is None:
                continue
            spec = by_id[box_id]
            for quarter in (0.0, math.pi / 2):
                ext = np.abs(np.array([[math.cos(quarter), math.sin(quarter), 0],
                                       [math.sin(quarter), math.cos(quarter), 0],
                                       [0, 0, 1]])) @ np.array(spec.size)
                around = [self.cell.corners(b) for b in self.cell.boxes]
                spots = place_spots(comp, ext, around, from_top=True,
                                    front_inset=FRONT_INSET)
                if spots:
                    centre = spots[0][0] - np.array([0.0, 0.0, 0.01])
                    placed = spec.model_copy(update={
                        "center": tuple(float(v) for v in centre),
                        "yaw": float(comp.yaw + quarter)})
                    self.cell.load_pallet([placed])
                    self.robot.knowledge.placed[box_id] = Believed.of(placed)
                    break

    def _stored(self, rec: BoxRecord) -> None:
        self.db.set_run(sim_time=round(self.cell.time, 6))
        if self.site is not None:
            self.site.stored(rec)
        if self.on_stored is not None:
            self.on_stored(rec, self)

    # -- running ---------------------------------------------------------------------------

    def run(self) -> RunSummary:
        """Depalletize until nothing more can be taken (or a configured stop); summarise."""
        cfg = self.config
        ex = self.executive
        backend = self.backend
        self.db.set_run(status="running")
        task = f"depalletize({PALLET_ENTITY})"
        if not any(t.task == task for t in ex.trees.values()):  # not when run again
            ex.allocate(task)
        if self.site is not None:
            self.site.started(pallet=cfg.pallet_source or "given", boxes=len(self.pallet.boxes))
        wall0 = time.perf_counter()
        stopped: list[str] = []
        self._watch_requests()

        def until() -> bool:
            if self.db.lease_lost or self.db.write_failed:  # write no more
                return True
            if cfg.gui:  # pace the window to real time
                ahead = (self.clock.now() - self.start_time) - (time.perf_counter() - wall0)
                if ahead > 0:
                    time.sleep(min(ahead, 0.5))
            if cfg.max_stores is not None and len(backend.stored) >= cfg.max_stores:
                stopped.append(f"stopped after {len(backend.stored)} stores (max_stores)")
                return True
            if cfg.max_sim_s is not None and self.clock.now() >= cfg.max_sim_s:
                stopped.append(f"stopped at {self.clock.now():.1f} s (max_sim_s)")
                return True
            return False

        try:
            if cfg.live:
                from htnexec.view import LiveView

                with LiveView(ex, title="depal run"):
                    result = ex.run(until=until)
            else:
                result = ex.run(until=until)
        except KeyboardInterrupt:
            self._stop_watch()
            self.db.set_run(status="interrupted", sim_time=round(self.clock.now(), 6))
            raise
        finally:
            self._stop_watch()
        if self.db.lease_lost:
            raise RunError(f"{cfg.db}: stopped: this run no longer holds the database "
                           f"({self.db.lease_lost}); what it stored is recorded")
        if self.db.write_failed:  # a record the run could not write: stop, and say which
            raise RunError(f"{cfg.db}: stopped: {self.db.write_failed}; what it recorded "
                           "before is kept")
        if result.stalled and ex.trees:
            stopped.append("the executive stalled")
            self._warn("the executive stalled with tasks left: " + ", ".join(result.remaining))
        summary = self._summary(stopped[0] if stopped else None)
        if self.site is not None:
            self.site.ended(summary.to_json(), summary.stopped)
            self._ended = True
        return summary

    def _watch_requests(self) -> None:
        """Start the request thread when another process can make requests: with a
        database file it reads through a connection of its own, and only when another
        connection committed since its last look (``PRAGMA data_version``)."""
        cfg = self.config
        if cfg.request_watch_s is None or (cfg.db is None and self.site is None) \
                or self.watch is not None:
            return
        world, clock, site, loop = self.executive.world, self.clock, self.site, self.loop
        steps: list[Callable[[], object]] = []
        if site is not None:
            steps.append(lambda: site.take(clock.now()))
        if cfg.db is None:
            steps.append(lambda: loop.requests.push(world))
        else:
            reader = self._watch_reader = LogisticsDB(cfg.db, mode="read")
            last = [-1]

            def look() -> None:
                version = reader.data_version()
                if version != last[0]:
                    loop.requests.push(world, reader)
                    last[0] = version

            steps.append(look)
        self.watch = RequestWatch(steps, period=cfg.request_watch_s).start()
        if site is not None:
            site.link.on_request = self.watch.poke

    def _stop_watch(self) -> None:
        if self.site is not None:
            self.site.link.on_request = None
        if self.watch is not None:
            self.watch.stop()
            self.watch = None
        if self._watch_reader is not None:
            self._watch_reader.close()
            self._watch_reader = None

    def _summary(self, stopped: str | None) -> RunSummary:
        backend, loop = self.backend, self.loop
        failed = list(loop.failures.items())
        if stopped is None:
            failed += self._leftovers({box for box, _ in failed})
        now = self.clock.now()
        self.db.set_run(status="stopped" if stopped else "done", sim_time=round(now, 6))
        return RunSummary(
            boxes=len(self.pallet.boxes),
            stored=len(backend.stored),
            failed=failed,
            speed=self.speed,
            sim_time_s=now - self.start_time,
            wall_time_s=time.perf_counter() - self._wall0,
            collapses=len(backend.collapsed),
            per_box=[backend.records[b] for b in backend.stored],
            stored_before=len(self.stored_before),
            stopped=stopped,
            warnings=list(self.warnings),
            collapsed=sorted(backend.collapsed),
            collapse_times=dict(backend.collapsed),
            exchanges=list(loop.exchanges),
            requests=self.db.request_log(),
        )

    def _leftovers(self, failed: set[str]) -> list[tuple[str, str]]:
        """Cases neither stored nor given up when the loop found nothing more to take."""
        stored = set(self.backend.stored)
        per = self.loop.perception
        seen = set(per.detected) if per is not None else set()
        last = self.loop.last
        checked = {s.id: s for s in last.boxes} if last is not None else {}
        out = []
        world = self.executive.world
        for b in self.pallet.boxes:
            if b.id in stored or b.id in failed:
                continue
            given_up = world.get(b.id, "given_up")
            if given_up:
                reason = str(given_up)
            elif world.get(b.id, "waiting") and b.id in seen:
                reason = str(world.get(b.id, "waiting"))  # failed, not retried: no change since
            elif b.id not in seen and b.id in self.loop.last_seen:
                # seen before, not since: it fell from the pallet out of the cameras' view
                # (a collapse), where the arm does not reach — for an operator
                t, (x, y, z) = self.loop.last_seen[b.id]
                reason = (f"not seen by the cameras since {t:.0f} s, when it stood at "
                          f"({x:.2f}, {y:.2f}, {z:.2f}): fallen off the pallet, or hidden; "
                          "for an operator")
                if b.id not in self.loop.for_operator:
                    self.loop.report_for_operator(world, b.id, reason)
            elif b.id not in seen:
                reason = "never seen by the cameras"
            elif last is not None and last.graph is not None and b.id in last.graph.index and (
                    on := last.graph.resting_on(b.id)):
                reason = f"carries {', '.join(on)}: never lifted"
            elif b.id in checked and checked[b.id].graspable is False:
                reason = "no reachable collision-free grasp"
            else:
                reason = "not taken"
            out.append((b.id, reason))
        return out

    def close(self) -> None:
        """Close the executive and the cell, then the database (releasing its lease) even
        when one of them fails."""
        try:
            self._stop_watch()
            self.executive.close()
            self.cell.close()
            if self.site is not None:
                self._close_site()
        finally:
            self.db.close()

    def _close_site(self) -> None:
        site, cfg = self.site, self.config
        assert site is not None
        if not self._ended:  # interrupted, or failed: not running any more
            site.link.status("stopped")
        left = site.link.close(cfg.broker_flush)
        if left:
            self._warn(f"broker {site.link.address}: {left} messages not delivered within "
                       f"{cfg.broker_flush:g} s (the database keeps the store log and notices)")

    def __enter__(self) -> DepalletizingRun:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def run(config: RunConfig | None = None, **callbacks: Any) -> RunSummary:
    """Build, run and close one :class:`DepalletizingRun`; returns its summary."""
    with DepalletizingRun(config, **callbacks) as job:
        return job.run()

"""``depal run``: the simulated KR60 cell depalletizes a pallet through htnexec's executive.

:class:`DepalletizingRun` builds the cell (PyBullet), the arm's skills, the camera, the
logistics database and an :class:`~htnexec.Executive` on ``tasks/`` with a simulated
clock, allocates ``depalletize(pallet)`` and runs it to the end. :class:`Depalletizer` is
the loop's side of it, a backend and a sensor at once: its ``select_next`` primitive is
Algorithm 1 with the KR60 grasp check (it allocates ``store(t)``), and its sensor brings
perception and the database's requests into the world and watches the store task. The
store task's primitives are :class:`~depal.primitives.KR60Backend`'s. :class:`RunSummary`
is DESIGN §5's SUMMARY.json. Imports PyBullet, Pinocchio and OMPL; see docs/run.md.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from depal.cell import Cell, CellLayout, CellRobot, planning_scene
from depal.errors import DataError, DepalError
from depal.generator import PalletSpec, generate_pallet
from depal.graph import build_graph
from depal.kinematics import KR60GraspCheck
from depal.logistics import LogisticsDB, LogisticsError
from depal.models import Box, GraspMode, Pallet, SelectionResult
from depal.perception import Perception, VisionSystem
from depal.primitives import BoxRecord, KR60Backend
from depal.selection import select
from htnexec import Context, Event, Executive, Repository, SimClock, primitive

if TYPE_CHECKING:
    from htnexec import Tree, World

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

DEFAULT_SEED = 0
DEFAULT_BOXES = 8
RUN_PALLET = PalletSpec(width_y=1.2, depth_x=0.6, height_z=0.6, front_x=1.0,
                        footprint=(0.25, 0.5))
"""The built-in pallets' load: 1.2 × 0.6 × 0.6 m from x = 1.0 m, cases 0.25–0.5 m across.

Within the KR60's reach everywhere, and every case fits a top compartment (0.74 × 0.56 m
inside a trolley) some way round. More cases than it holds come from taller, then
deeper and wider loads (up to case study 1's 1.6 × 0.8 × 1.0 m)."""
PALLET_ENTITY = "pallet"


class RunError(DepalError):
    """A run that cannot start as asked (nothing to resume, contradicting options)."""


def builtin_pallet(seed: int = DEFAULT_SEED, boxes: int = DEFAULT_BOXES) -> Pallet:
    """A seeded mixed pallet of ``boxes`` cases (the same seed, the same pallet).

    :func:`~depal.generator.generate_pallet` fills a load volume layer by layer; the
    first ``boxes`` cases it makes are the lowest ones, so keeping them keeps every case
    supported. Barcodes are the generator's (800 + 10 digits), which depal's catalogue
    maps to the top compartments.
    """
    if boxes < 1:
        raise DataError(f"boxes: {boxes} must be at least 1")
    volumes = (RUN_PALLET, replace(RUN_PALLET, height_z=1.0),
               replace(RUN_PALLET, width_y=1.6, depth_x=0.8, height_z=1.0))
    most = 0
    for spec in volumes:
        pallet = generate_pallet(seed, spec)
        if len(pallet.boxes) >= boxes:
            return Pallet(boxes=pallet.boxes[:boxes])
        most = max(most, len(pallet.boxes))
    raise DataError(f"boxes: seed {seed} makes at most {most} cases, not {boxes}")


@dataclass(frozen=True, slots=True)
class ScheduledRequest:
    """A request that arrives during the run, at simulated ``time`` (through the database)."""

    time: float
    box: str
    """A case id or a barcode, as ``depal request`` takes."""
    priority: float


@dataclass(slots=True)
class RunConfig:
    """What to run. The defaults are ``depal run`` with no arguments."""

    pallet: Pallet | None = None
    """The pallet; None: :func:`builtin_pallet` of ``seed`` and ``boxes``."""
    pallet_source: str | None = None
    """How to name the pallet in the database and the output (a file name)."""
    seed: int = DEFAULT_SEED
    boxes: int = DEFAULT_BOXES
    speed: float | None = None
    """Fraction of the KR60's joint speeds (the paper's cell ran at 0.04); None: 1.0, or
    what the resumed run used."""
    w: float = 0.5
    """Weight of the request priority l in Eq. 3."""
    fault_drop: float | None = None
    """Chance per transfer that the case drops in transit; None: 0, or the resumed run's."""
    db: str | Path | None = None
    """The logistics database file; None: an in-memory one."""
    resume: bool = False
    """Continue the pallet recorded in ``db`` (its manifest less the cases stored)."""
    gui: bool = False
    """PyBullet's window (needs a display), paced to real time."""
    read_chance: float = 0.9
    """Chance vision reads a label it sees well enough."""
    unreadable: frozenset[str] = frozenset()
    """Cases whose label vision never reads: they go to the barcode reader."""
    requests: Sequence[ScheduledRequest] = ()
    max_stores: int | None = None
    """Stop after this many cases are stored (a kill between two cases)."""
    max_sim_s: float | None = None
    """Stop at this simulated time (a kill in the middle of a motion)."""
    live: bool = False
    """The executive's live tree view while it runs (plain lines off a terminal)."""
    tasks: Path | None = None
    layout: CellLayout | None = None
    slice_s: float = 0.5
    """The longest step of a motion between two executive ticks (simulated seconds)."""


@dataclass(slots=True)
class RunSummary:
    """What a run did; :meth:`to_json` is SUMMARY.json (DESIGN §5), nothing more or less."""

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
            "per_box": [r.to_json() for r in self.per_box],
        }


# -- the loop: Algorithm 1, perception, requests ---------------------------------------------


class Depalletizer:
    """``select_next`` (Algorithm 1 as a primitive) and the run's sensor.

    The sensor, called by the executive at the start of every tick:

    - puts the requests that are due into the database, and the database's open
      requests into the world (``box.requested = p``): requests from ``depal request``
      in another process arrive the same way;
    - after a drop, perceives the cell again and gives the case up when it fell out of
      the camera's view or out of reach (else the store task takes it again);
    - when the store task has ended (stored, failed, given up) clears
      ``pallet.storing``, which enables ``select_next`` again;
    - perceives the cell when it changed and no store task is under way, writing
      ``detected``, ``known`` and ``barcode`` of each case.
    """

    STUCK_TICKS = 1000

    def __init__(
        self,
        backend: KR60Backend,
        vision: VisionSystem,
        check: KR60GraspCheck,
        db: LogisticsDB,
        *,
        w: float,
        requests: Sequence[ScheduledRequest] = (),
        exclude: Sequence[str] = (),
        warn: Callable[[str], Any] = log.warning,
    ) -> None:
        self.backend = backend
        self.robot = backend.robot
        self.cell = backend.cell
        self.vision = vision
        self.check = check
        self.db = db
        self.w = w
        self.schedule = sorted(requests, key=lambda r: r.time)
        self.exclude = set(exclude)
        """Cases never to perceive (stored before a resumed run)."""
        self.warn = warn
        self.perception: Perception | None = None
        self.current: tuple[str, Tree] | None = None
        self.failures: dict[str, str] = {}
        self.requested: dict[str, float] = {}
        self.selections: list[SelectionResult] = []
        self.last: SelectionResult | None = None
        self._idle = 0

    # -- perception ------------------------------------------------------------------------

    def perceive(self, world: World) -> Perception:
        """One camera frame; ``detected``, ``known`` and ``barcode`` of each case into the world."""
        held = [self.cell.held.box] if self.cell.held is not None else []
        skip = self.exclude | set(self.backend.stored) | set(held)
        per = self.vision.perceive(self.cell, exclude=sorted(skip))
        seen = set(per.detected)
        for box in self.cell.boxes:
            if box not in skip:
                world.set(box, "detected", box in seen)
        for b in per.boxes:
            if b.barcode:
                world.set(b.id, "barcode", b.barcode)
                world.set(b.id, "known", True)
                rec = self.backend.record(b.id)
                if rec.recognised_by is None:
                    rec.barcode, rec.recognised_by = b.barcode, "vision"
        self.perception = per
        self.backend.stale = False
        return per

    def candidates(self, world: World) -> list[Box]:
        """The perceived cases Algorithm 1 may choose from (not stored, not given up)."""
        assert self.perception is not None
        return [b for b in self.perception.boxes
                if not world.get(b.id, "given_up") and not world.get(b.id, "stored")]

    def _select(self, world: World) -> SelectionResult:
        boxes = self.candidates(world)
        # the paper's l(b): only requests for recognised cases can steer the selection
        requests = {b.id: float(world.get(b.id, "requested")) for b in boxes
                    if world.has(b.id, "requested") and world.get(b.id, "known")}
        self.check.q_ref = self.cell.arm()
        result = select(boxes, requests, self.w, self.check)
        self.last = result
        return result

    def _at_home(self) -> bool:
        return bool(np.allclose(self.cell.arm(), self.cell.layout.home, atol=1e-3))

    # -- the primitive ---------------------------------------------------------------------

    def primitives(self) -> dict[str, Callable[..., Any]]:
        backend, robot, cell = self.backend, self.robot, self.cell

        @primitive(resources=("arm",))
        def select_next(ctx: Context) -> Iterator[float]:
            """Algorithm 1: allocate store(t) for the best graspable case, or say done."""
            (pallet,) = ctx.args
            world = ctx.world
            yield from backend.catch_up(ctx)
            if cell.held is not None:  # a store task failed with the case in the gripper
                yield from backend.skill(None, robot.put_back_steps())
                backend.stale = True
                backend.check_collapses()
            if backend.stale or self.perception is None:
                self.perceive(world)
            result = self._select(world)
            if result.selected is None and not self._at_home():
                # the arm may hide cases from the camera: look again from out of its way
                yield from backend.skill(None, robot.home_steps())
                self.perceive(world)
                result = self._select(world)
            self.selections.append(result)
            if result.selected is None:
                world.set(pallet, "done", True)
                return
            box = result.selected
            world.set(box, "grasp_mode", str(result.grasp or GraspMode.VERTICAL))
            tree = ctx.executive.allocate(f"store({box})")
            self.current = (box, tree)
            world.set(pallet, "current", box)
            world.set(pallet, "storing", True)

        return {"select_next": select_next}

    # -- the sensor ------------------------------------------------------------------------

    def sense(self, ex: Executive) -> float | None:
        now = ex.clock.now()
        world = ex.world
        wake = self._requests(world, now)
        arm_idle = "arm" not in ex.holders
        if self.backend.dropped is not None and arm_idle:
            self._after_drop(world)
        self._watch_store(ex)
        if self.backend.stale and self.current is None and arm_idle:
            self.perceive(world)
        if self.current is not None and not ex.running:
            # between two primitives of the store task: look again next tick. Nothing
            # running for a few ticks with a failed node: the task cannot go on (the
            # rest of it waits for what failed), give the case up for that reason.
            self._idle += 1
            box, tree = self.current
            if self._idle >= 3 and any(n.failed for n in tree.nodes()):
                world.set(box, "given_up", _why_failed(tree))
            elif self._idle > self.STUCK_TICKS:
                world.set(box, "given_up", "its store task made no progress")
            return now
        self._idle = 0
        return wake

    def _requests(self, world: World, now: float) -> float | None:
        while self.schedule and self.schedule[0].time <= now + 1e-9:
            r = self.schedule.pop(0)
            try:
                self.db.request(r.box, r.priority, made=r.time)
            except LogisticsError as exc:
                self.warn(f"request at {r.time:g} s: {exc}")
        open_now = self.db.open_requests()
        if any(box not in self.requested for box in open_now):
            self.db.stamp_requests(now)
        for box, p in open_now.items():
            world.set(box, "requested", p)
        for box in self.requested.keys() - open_now.keys():
            world.unset(box, "requested")
        self.requested = open_now
        return self.schedule[0].time if self.schedule else None

    def _after_drop(self, world: World) -> None:
        box, self.backend.dropped = self.backend.dropped, None
        assert box is not None
        per = self.perceive(world)
        where = ", ".join(f"{v:.2f}" for v in self.cell.box_pose(box)[0])
        seen = {b.id: b for b in per.boxes}
        if box not in seen:
            world.set(box, "given_up", f"dropped in transit out of the camera's view ({where})")
            return
        if self.cell.tilt(box) > 10.0:  # the perceived box model is upright
            world.set(box, "given_up", f"dropped in transit, lies tilted ({where})")
            return
        boxes = self.candidates(world)
        self.check.q_ref = self.cell.arm()
        mode = self.check(seen[box], boxes, build_graph(boxes))
        if mode is None:
            world.set(box, "given_up", f"dropped in transit out of reach ({where})")
        else:
            world.set(box, "grasp_mode", str(mode))

    def _watch_store(self, ex: Executive) -> None:
        if self.current is None:
            return
        box, tree = self.current
        world = ex.world
        why = world.get(box, "given_up")
        if why and tree.status == "active":
            if any(n.job is not None and not n.prim.preemptible for n in tree.nodes()):
                return  # a case in the air: after the transfer
            ex.deallocate(tree, f"given up: {why}")
        if tree.status == "active":
            return
        if not world.get(box, "stored"):
            reason = str(why) if why else _why_failed(tree)
            self.failures[box] = reason
            world.set(box, "given_up", reason)
        self.current = None
        world.set(PALLET_ENTITY, "storing", False)
        world.unset(PALLET_ENTITY, "current")


def _why_failed(tree: Tree) -> str:
    failed = [n for n in tree.nodes() if n.failed]
    if not failed:
        return f"{tree.task} {tree.status}"
    n = failed[0]
    return f"{n.call} failed: {n.reason}" if n.reason else f"{n.call} failed"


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
        try:
            self._setup(cfg, on_event)
        except BaseException:
            self.db.close()
            raise

    def _warn(self, text: str) -> None:
        self.warnings.append(text)
        if self.warn_fn is not None:
            self.warn_fn(text)
        else:
            log.warning("%s", text)

    def _open_db(self) -> LogisticsDB:
        cfg = self.config
        if cfg.db is None:
            if cfg.resume:
                raise RunError("--resume needs --db FILE: the database the run was recorded in")
            return LogisticsDB()
        if cfg.resume and not Path(cfg.db).is_file():
            raise RunError(f"{cfg.db}: no such database, nothing to resume")
        return LogisticsDB(cfg.db)

    def _setup(self, cfg: RunConfig, on_event: Callable[[Event], Any] | None) -> None:
        db = self.db
        if db.product_count() == 0:
            db.load_catalogue()
        info = db.run_info()
        stored_before = db.stored_ids() if db.has_manifest() else set()
        if cfg.resume:
            if cfg.pallet is not None:
                raise RunError("--resume continues the recorded pallet: give no other pallet")
            if not db.has_manifest():
                raise RunError(f"{cfg.db}: no pallet recorded, nothing to resume")
            manifest = db.manifest()
            cfg.seed = int(info.get("seed", cfg.seed))
            cfg.w = float(info.get("w", cfg.w))
            cfg.read_chance = float(info.get("read_chance", cfg.read_chance))
            self.speed = float(cfg.speed if cfg.speed is not None else info.get("speed", 1.0))
            self.fault_drop = float(cfg.fault_drop if cfg.fault_drop is not None
                                    else info.get("fault_drop", 0.0))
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
                manifest = db.manifest()  # imported with `depal db import-manifest`
                cfg.pallet_source = cfg.pallet_source or f"the manifest in {cfg.db}"
            else:
                manifest = cfg.pallet or builtin_pallet(cfg.seed, cfg.boxes)
                if cfg.pallet is None:
                    cfg.pallet_source = f"built-in pallet (seed {cfg.seed})"
                for w in db.import_manifest(manifest):
                    self._warn(w)
                stored_before = db.stored_ids()
            self.start_time = 0.0
            db.set_run(pallet=cfg.pallet_source or "given", seed=cfg.seed, speed=self.speed,
                       w=cfg.w, fault_drop=self.fault_drop, read_chance=cfg.read_chance,
                       boxes=len(manifest.boxes), sim_time=0.0)
        self.manifest = manifest
        self.stored_before = [b.id for b in manifest.boxes if b.id in stored_before]
        self.pallet = Pallet.model_construct(
            boxes=[b for b in manifest.boxes if b.id not in stored_before])

        cell = self.cell = Cell(cfg.layout, seed=cfg.seed, gui=cfg.gui)
        cell.load_pallet(self.pallet)
        self.robot = robot = CellRobot(cell, speed=self.speed, seed=cfg.seed,
                                       slice_s=0.1 if cfg.gui else cfg.slice_s)
        self._restore_stored(manifest)
        cell.settle()
        cell.time = self.start_time  # the pallet arrives at rest; the run's clock starts
        cell.snapshot()
        vision = VisionSystem.for_cell(cell, seed=cfg.seed, read_chance=cfg.read_chance,
                                       unreadable=cfg.unreadable)
        check = KR60GraspCheck(robot.kr60, planning_scene(cell.layout, robot=robot.kr60),
                               seed=cfg.seed)
        self.backend = KR60Backend(robot, db, fault_drop=self.fault_drop, seed=cfg.seed,
                                   on_stored=self._stored)
        self.loop = Depalletizer(self.backend, vision, check, db, w=cfg.w,
                                 requests=cfg.requests, exclude=self.stored_before,
                                 warn=self._warn)
        from depal.executive_engine import default_tasks

        repo = Repository.load(cfg.tasks or default_tasks())
        self.clock = SimClock(start=self.start_time)
        self.executive = Executive(repo, backends=[self.backend, self.loop], clock=self.clock,
                                   seed=cfg.seed)
        if on_event is not None:
            self.executive.subscribe(on_event)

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
                spots = self.robot.spots(comp, ext, "", from_top=True)
                if spots:
                    centre = spots[0][0] - np.array([0.0, 0.0, 0.01])
                    self.cell.load_pallet([spec.model_copy(update={
                        "center": tuple(float(v) for v in centre),
                        "yaw": float(comp.yaw + quarter)})])
                    self.cell.handled.add(box_id)
                    break

    def _stored(self, rec: BoxRecord) -> None:
        self.db.set_run(sim_time=round(self.cell.time, 6))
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
        wall0 = time.perf_counter()
        stopped: list[str] = []

        def until() -> bool:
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
            self.db.set_run(status="interrupted", sim_time=round(self.clock.now(), 6))
            raise
        if result.stalled and ex.trees:
            stopped.append("the executive stalled")
            self._warn("the executive stalled with tasks left: " + ", ".join(result.remaining))
        return self._summary(stopped[0] if stopped else None)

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
        )

    def _leftovers(self, failed: set[str]) -> list[tuple[str, str]]:
        """Cases neither stored nor given up when the loop found nothing more to take."""
        stored = set(self.backend.stored)
        per = self.loop.perception
        seen = set(per.detected) if per is not None else set()
        last = self.loop.last
        checked = {s.id: s for s in last.boxes} if last is not None else {}
        out = []
        for b in self.pallet.boxes:
            if b.id in stored or b.id in failed:
                continue
            if b.id not in seen:
                reason = "not seen by the camera"
            elif b.id in checked and checked[b.id].graspable is False:
                reason = "no reachable collision-free grasp"
            else:
                reason = "not taken"
            out.append((b.id, reason))
        return out

    def close(self) -> None:
        self.executive.close()
        self.cell.close()
        self.db.close()

    def __enter__(self) -> DepalletizingRun:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def run(config: RunConfig | None = None, **callbacks: Any) -> RunSummary:
    """Build, run and close one :class:`DepalletizingRun`; returns its summary."""
    with DepalletizingRun(config, **callbacks) as job:
        return job.run()

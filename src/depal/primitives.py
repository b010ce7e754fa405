"""The KR60 backend: the store task's primitives (``tasks/store.schema``) on the simulated cell.

Each ``kr60_*`` primitive is a generator that drives one :class:`~depal.cell.CellRobot`
skill slice by slice and yields the simulated seconds each slice took, so the executive's
simulated clock and the cell's time advance together and other primitives (a message to
the logistics system) run meanwhile. ``read_barcode`` asks the cell's barcode reader,
``ask_target`` the logistics database. A failed motion raises :class:`MotionError`: a
failed attempt, which the executive retries. Imports PyBullet, Pinocchio and OMPL
(through :mod:`depal.cell`).
"""

from __future__ import annotations

import logging
import random
from collections import Counter
from collections.abc import Callable, Generator, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from depal.errors import DepalError
from depal.logistics.database import LogisticsError
from htnexec import Context, World, primitive

if TYPE_CHECKING:
    from depal.cell.motion import MotionReport, Steps
    from depal.cell.robot import CellRobot
    from depal.logistics.database import LogisticsDB

__all__ = ["BoxRecord", "KR60Backend", "MotionError", "ReaderError"]

log = logging.getLogger("depal.run")


class MotionError(DepalError):
    """A skill of the arm could not be done (no grasp, no motion, no room...); says why."""


class ReaderError(DepalError):
    """The barcode reader could not read the case held over it."""


@dataclass(slots=True)
class BoxRecord:
    """What the run learnt about one case: SUMMARY.json's ``per_box`` row, and more."""

    id: str
    barcode: str | None = None
    target: str | None = None
    grasp: str | None = None
    """The grasp mode of the take that stored it (``vertical`` or ``horizontal``)."""
    recognised_by: str | None = None
    """``vision`` (the camera read the label, or measured a size and the wrist a weight that
    only one product of the manifest has) or ``reader`` (the barcode reader read it)."""
    by_size: bool = False
    """Recognised by its size and weight, not by a label (counted apart by benchmarks)."""
    take_started: float | None = None
    """Simulated time at which the first ``kr60_approach`` of the case started."""
    stored_at: float | None = None
    """Simulated time at which ``kr60_release`` ended with the case in its compartment."""
    phases: Counter[str] = field(default_factory=Counter)
    """Simulated seconds of the case's skills by phase (``plan`` and ``perceive``: the arm
    waiting for the computer; docs/run.md)."""
    attempts: int = 0
    """Takes: how often the case was lifted (a case dropped in transit is taken again)."""
    drops: int = 0
    grasp_failures: int = 0
    reader_turns: int = 0
    """Side faces shown to the reader without a read (the next one is shown next)."""
    faces_shown: list[int] = field(default_factory=list)
    """The side faces (0–3: the case's −x, −y, +x, +y) shown to the reader, in order."""

    @property
    def plan_s(self) -> float:
        """Simulated seconds the arm stood still for its motions to be worked out."""
        return self.phases["plan"]

    @property
    def perceive_s(self) -> float:
        """Simulated seconds the arm stood still for a camera frame to be interpreted."""
        return self.phases["perceive"]

    @property
    def cycle_s(self) -> float | None:
        if self.take_started is None or self.stored_at is None:
            return None
        return self.stored_at - self.take_started

    def to_json(self) -> dict[str, Any]:
        """One ``per_box`` entry of SUMMARY.json (docs/run.md)."""
        cycle = self.cycle_s
        return {
            "id": self.id,
            "barcode": self.barcode,
            "target": self.target,
            "grasp": self.grasp,
            "recognised_by": self.recognised_by,
            "cycle_s": round(cycle, 3) if cycle is not None else None,
            "plan_s": round(self.plan_s, 3),
            "attempts": self.attempts,
            "perceive_s": round(self.perceive_s, 3),
            "phases": {k: round(v, 3) for k, v in sorted(self.phases.items()) if v > 0},
        }


class KR60Backend:
    """The store task's primitives on one :class:`~depal.cell.CellRobot` (an htnexec backend).

    World attributes written, per case: ``approached``, ``taken``, ``at_reader``,
    ``barcode``, ``known``, ``target``, ``at_target``, ``stored`` (the store task's
    conditions) and ``given_up`` (a reason: the run deallocates that store task).

    - ``fault_drop``: chance per transfer that the suction fails on the way (seeded by
      ``seed``, independent of everything else); the case falls, the store task's
      ``take`` is enabled again and the case is taken again, up to ``max_takes``.
    - ``on_stored(record)`` is called when a case is stored (the run prints a line).
    """

    NETWORK_S = 0.05
    """Simulated round trip of a query to the logistics system."""

    def __init__(
        self,
        robot: CellRobot,
        db: LogisticsDB,
        *,
        fault_drop: float = 0.0,
        seed: int = 0,
        max_takes: int = 3,
        max_grasp_failures: int = 3,
        on_stored: Callable[[BoxRecord], Any] | None = None,
        warn: Callable[[str], Any] = log.warning,
    ) -> None:
        if not 0.0 <= fault_drop <= 1.0:
            raise ValueError(f"fault_drop must be in [0, 1], got {fault_drop}")
        self.robot = robot
        self.cell = robot.cell
        self.db = db
        self.fault_drop = fault_drop
        self._faults = random.Random(f"depal fault-drop {seed}")
        self.max_takes = max_takes
        self.max_grasp_failures = max_grasp_failures
        self.on_stored = on_stored
        self.warn = warn
        self.location_blocked: Callable[[str], bool] = lambda _location: False
        """Whether a location takes no case now (its trolley is being exchanged)."""
        self.on_no_place: Callable[[Context, str, str, str], Any] | None = None
        """Called as (ctx, box, location, why) when a held case finds no place in its
        location; None: the case is given up."""
        self.records: dict[str, BoxRecord] = {}
        self.stored: list[str] = []
        """Cases stored, first stored first."""
        self.stored_before: set[str] = set()
        """Cases a resumed run found stored already (they stand in their compartments)."""
        self.collapsed: dict[str, float] = {}
        """Cases that moved or tipped while neither held nor stored → when first seen."""
        self.misplaced: dict[str, str] = {}
        """Cases logged stored that the simulator says came to rest elsewhere → where. The
        simulator's truth, for tests and benchmarks only: the cell never reads it."""
        self.stale = True
        """The cell changed since the last perception (a case left, fell or was placed)."""
        self.dropped: str | None = None
        """The case that fell in transit and has not been perceived since."""
        self._unknown: set[str] = set()
        self.recognise_by_size = True
        """Whether a case no label recognised may be recognised by its size and weight."""
        self.motion_phases: Counter[str] = Counter()
        """Simulated seconds of motions that belong to no case (going home, putting back)."""

    def location_for(self, box: str, barcode: str) -> str:
        """Where the logistics side stores the product, or the cell's exception location
        (with a warning and a notice) for a barcode no product has."""
        target = self.db.target_for(barcode)
        if target is not None:
            return target
        if box in self._unknown:
            return self.cell.layout.exception_location
        self._unknown.add(box)
        return self.to_exception(box, f"barcode {barcode} names no product", "unknown_product")

    def to_exception(self, box: str, why: str, kind: str = "exception") -> str:
        """Send ``box`` to the cell's exception location, where staff sort it: a warning
        and a notice of ``kind`` say why. Returns the location."""
        fallback = self.cell.layout.exception_location
        text = f"{why}: {box} goes to {fallback}"
        self.warn(text)
        self.db.notice(kind, self.cell.time, location=fallback, box=box, detail=text)
        return fallback

    def unread(self, ctx: Context, box: str, why: str) -> None:
        """A case neither vision nor the reader could read goes to the exception location
        (staff read it there), rather than back on the pallet."""
        fallback = self.to_exception(box, f"{box} {why}")
        self.record(box).target = fallback
        ctx.world.set(box, "target", fallback)
        ctx.world.set(box, "unread", fallback)  # kept if it waits: no second reader trip
        ctx.world.set(box, "known", True)

    def identify_by_size(self, ctx: Context, box: str, by: str = "vision") -> bool:
        """A lifted case whose label no camera read: when what was measured of it (by the
        camera, or ``by`` the reader station's sensors) and what the wrist weighed fit one
        product of the manifest still on the pallet, that is its product."""
        if not self.recognise_by_size or ctx.world.get(box, "known"):
            return False
        stored = Counter(r.barcode for b in self.stored if (r := self.records.get(b)))
        knowledge = self.robot.knowledge
        code = knowledge.identify({k: n - stored[k] for k, n in knowledge.counts.items()})
        if code is None:
            return False
        rec = self.record(box)
        rec.barcode, rec.recognised_by, rec.by_size = code, by, True
        knowledge.learn_barcode(code)
        ctx.world.set(box, "barcode", code)
        ctx.world.set(box, "known", True)
        return True

    def let_go_in(self, box: str, location: str) -> bool:
        """Whether the arm let ``box`` go inside ``location``, by what the cell knows: where
        its encoders say the pad stood, and how the case hung from it."""
        placed = self.robot.knowledge.placed.get(box)
        comp = self.cell.compartments[location]
        return placed is not None and comp.contains(placed.corners(), tol=0.02)

    def stored_in(self, world: World, box: str, location: str) -> None:
        """``box`` was let go in ``location``: the record, the database, the world.

        Where it came to rest is checked against the simulator only for the figures
        (:attr:`misplaced`): the cell sees nothing inside a trolley."""
        if not self.cell.in_compartment(box, location):
            self.misplaced[box] = self.cell.compartment_of(box) or "outside every compartment"
        rec = self.record(box)
        rec.target = location
        rec.stored_at = self.cell.time
        self.db.record_stored(box, rec.barcode, location, self.cell.time)
        self.stored.append(box)
        world.unset(box, "requested")
        world.set(box, "target", location)
        world.set(box, "stored", True)
        if self.on_stored is not None:
            self.on_stored(rec)

    def over_payload(self, weight: float | None) -> str | None:
        """Why a case of ``weight`` kg (None: not known yet) is too heavy to lift, or None."""
        if weight is None:
            return None
        tool, payload = self.cell.tool_mass, self.cell.layout.robot.payload_kg
        if weight + tool <= payload:
            return None
        return (f"over the payload: {weight:.1f} kg with the {tool:.1f} kg gripper is more "
                f"than the arm's {payload:.0f} kg")

    def record(self, box: str) -> BoxRecord:
        rec = self.records.get(box)
        if rec is None:
            rec = self.records[box] = BoxRecord(box)
        return rec

    # -- helpers ---------------------------------------------------------------------------

    def catch_up(self, ctx: Context) -> Iterator[float]:
        """Line the cell's time up with the executive's before the arm moves.

        The cases are at rest between motions, so an idle arm's seconds need no physics:
        the cell's time just moves on. After a safe stop the cell is ahead by the braking
        time: the primitive waits that out first.
        """
        gap = ctx.now - self.cell.time
        if gap > 1e-9:
            self.cell.time = ctx.now
        elif gap < -1e-9:
            yield -gap

    def skill(self, box: str | None, steps: Steps) -> Generator[float, None, MotionReport]:
        """Run a skill's steps (re-yielding its seconds) and book its time by phase."""
        report = yield from steps
        (self.motion_phases if box is None else self.record(box).phases).update(report.phases)
        return report

    def check_collapses(self, handled: str | None = None) -> list[str]:
        """Cases that moved since the last check, but for the stored ones and ``handled``
        (the case this step took, dropped, placed or put back): SUMMARY's ``collapses``."""
        skip = [*self.stored, *self.stored_before, *([handled] if handled else [])]
        moved = self.cell.moved_boxes(exclude=skip)
        for box in moved:
            self.collapsed.setdefault(box, self.cell.time)
        self.cell.snapshot()
        return moved

    def after_drop(self, ctx: Context, box: str) -> Iterator[float]:
        """The case fell from the pad: the arm goes out of the camera's way, so that the
        case can be looked for and taken again (up to ``max_takes``)."""
        yield from self.skill(box, self.robot.home_steps())
        rec = self.record(box)
        rec.drops += 1
        rec.faces_shown.clear()  # it lies another way now
        self.stale = True
        self.dropped = box
        self.check_collapses(box)
        for attr in ("taken", "approached", "at_reader"):
            ctx.world.unset(box, attr)
        if rec.attempts >= self.max_takes:
            # it lies within reach, but the arm takes it no more: staff pick it up
            why = f"dropped in transit {rec.drops} times"
            self.give_up(ctx, box, why)
            self.db.notice("operator", self.cell.time, box=box, detail=why)

    def give_up(self, ctx: Context, box: str, reason: str) -> None:
        ctx.world.set(box, "given_up", reason)

    def safe_stop(self, ctx: Context) -> None:
        """The cancel hook of the arm's primitives: brake to rest, keep a held case held."""
        self.robot.stop()

    # -- the primitives --------------------------------------------------------------------

    def primitives(self) -> dict[str, Callable[..., Any]]:
        """name → primitive, as htnexec wants a backend (docs/executive.md, "Backends")."""
        robot, cell = self.robot, self.cell
        stop = self.safe_stop

        @primitive(resources=("arm",), on_cancel=stop)
        def kr60_approach(ctx: Context) -> Iterator[float]:
            """Plan to the pre-grasp of the case and go straight onto its face."""
            (box,) = ctx.args
            yield from self.catch_up(ctx)
            rec = self.record(box)
            if rec.take_started is None:
                rec.take_started = cell.time
            # the mode Algorithm 1 found first; any mode when that attempt failed
            mode = ctx.world.get(box, "grasp_mode") if ctx.attempt == 1 else None
            report = yield from self.skill(box, robot.approach_steps(box, mode))
            if not report.ok:
                raise MotionError(report.reason)
            ctx.world.set(box, "approached", True)

        @primitive(resources=("arm", "gripper"), on_cancel=stop)
        def kr60_grasp(ctx: Context) -> Iterator[float]:
            """Suction on and lift; on failure let go, back off and approach again."""
            (box,) = ctx.args
            yield from self.catch_up(ctx)
            rec = self.record(box)
            held_mode = None
            report = yield from self.skill(box, robot.grasp_steps())
            if report.ok and cell.held is not None:
                held_mode = cell.held.mode
            if held_mode is None:
                yield from self.skill(box, robot.back_off_steps())
                ctx.world.unset(box, "approached")
                rec.grasp_failures += 1
                if rec.grasp_failures >= self.max_grasp_failures:
                    self.give_up(ctx, box, f"cannot take it ({report.reason})")
                raise MotionError(report.reason)
            rec.attempts += 1
            rec.grasp = str(held_mode)
            self.stale = True
            self.check_collapses(box)
            ctx.world.set(box, "taken", True)
            self.identify_by_size(ctx, box)
            held = robot.knowledge.held
            heavy = self.over_payload(held.box.weight if held is not None else None)
            if heavy:  # weighed by the wrist's sensor once lifted: it goes back
                self.give_up(ctx, box, heavy)

        @primitive(resources=("arm",), on_cancel=stop)
        def kr60_to_reader(ctx: Context) -> Iterator[float]:
            """Turn the case's next side face toward the reader's window (where its label
            is, the cell does not know: it shows the faces in turn)."""
            (box,) = ctx.args
            yield from self.catch_up(ctx)
            rec = self.record(box)
            while (face := robot.placing.reader_face(rec.faces_shown, robot.seed)) is not None:
                rec.faces_shown.append(face)
                report = yield from self.skill(box, robot.to_reader_steps(face))
                if report.dropped:  # it slipped on the way
                    yield from self.after_drop(ctx, box)
                    return
                if report.ok:
                    # the station's sensors: how far down the case reaches, and where
                    # the side turned to the window stands
                    tcp = robot.tcp_now()
                    robot.knowledge.learn_bottom(cell.measure_bottom(box), tcp)
                    reader = cell.layout.reader
                    robot.knowledge.learn_face(face, cell.measure_face(box), tcp,
                                               reader.center, reader.normal)
                    ctx.world.set(box, "at_reader", True)
                    return
                rec.reader_turns += 1  # that face cannot be shown: the next one
            # every side shown, no label read: the station measured its sides and height,
            # which may tell its product where the camera's view could not; else staff
            # read it at the exception location
            if not self.identify_by_size(ctx, box, by="reader"):
                self.unread(ctx, box, "cannot be read: no side shown to the reader has a "
                            "readable label")

        @primitive(resources=("barcode_reader",))
        def read_barcode(ctx: Context) -> None:
            """The reader reads the label facing it, if any (the dwell was in to_reader)."""
            (box,) = ctx.args
            code = cell.specs[box].barcode if box in cell.specs else None
            rec = self.record(box)
            if not code or not cell.reader_reads(box):
                # not this face: show the next one (kr60_to_reader runs again)
                rec.reader_turns += 1
                ctx.world.unset(box, "at_reader")
                return
            rec = self.record(box)
            rec.barcode, rec.recognised_by = code, "reader"
            robot.knowledge.learn_barcode(code)
            ctx.world.set(box, "barcode", code)
            held = robot.knowledge.held
            heavy = self.over_payload(held.box.weight if held is not None else None)
            if heavy:  # weighed by its barcode only now: it goes back on the pallet
                self.give_up(ctx, box, heavy)
                return
            ctx.world.set(box, "known", True)

        @primitive(resources=("network",))
        def ask_target(ctx: Context) -> Iterator[float]:
            """Ask the logistics database where the case's product is stored."""
            (box,) = ctx.args
            barcode = ctx.world.get(box, "barcode")
            yield self.NETWORK_S
            if not barcode:  # its label was never read (a case taken again after a deferral)
                self.unread(ctx, box, "has no barcode read")
                return
            target = self.location_for(box, str(barcode))
            if target not in cell.layout.locations():
                raise LogisticsError(f"barcode {barcode}: target {target} is not in this cell")
            self.record(box).target = target
            ctx.world.set(box, "target", target)

        @primitive(resources=("arm", "gripper"), preemptible=False)
        def kr60_transfer(ctx: Context) -> Iterator[float]:
            """Carry the case into its compartment (a case in the air: never cancelled)."""
            (box,) = ctx.args
            yield from self.catch_up(ctx)
            target = str(ctx.world.get(box, "target"))
            if self.on_no_place is not None and self.location_blocked(target):
                # learnt at the reader: its location is being exchanged; back it goes
                self.on_no_place(ctx, box, target, f"{target} is being exchanged")
                return
            drop_at = None
            if self.fault_drop > 0 and self._faults.random() < self.fault_drop:
                drop_at = self._faults.uniform(0.05, 0.4)
            report = yield from self.skill(box, robot.transfer_steps(target, drop_at))
            if report.dropped:
                yield from self.after_drop(ctx, box)
                return
            if not report.ok:
                if (report.reason or "").startswith(("no room", "cannot place")):
                    # trying again is no use until the location is emptied
                    if self.on_no_place is not None:
                        self.on_no_place(ctx, box, target, str(report.reason))
                        return
                    self.give_up(ctx, box, str(report.reason))
                raise MotionError(report.reason)
            self.check_collapses(box)
            ctx.world.set(box, "at_target", True)

        @primitive(resources=("arm", "gripper"), on_cancel=stop)
        def kr60_release(ctx: Context) -> Iterator[float]:
            """Suction off, let the case settle, back out; log it in the database."""
            (box,) = ctx.args
            yield from self.catch_up(ctx)
            target = str(ctx.world.get(box, "target"))
            self.stale = True  # the release's frame (robot.on_clear_view), if any, clears it
            report = yield from self.skill(box, robot.release_steps())
            if not report.ok:
                raise MotionError(report.reason)
            self.check_collapses(box)
            ctx.world.unset(box, "taken")
            if not self.let_go_in(box, target):
                self.stale = True  # where it fell, the camera may see it
                self.give_up(ctx, box, f"released, but let go outside {target}")
                return
            self.stored_in(ctx.world, box, target)

        return {
            f.__name__: f
            for f in (kr60_approach, kr60_grasp, kr60_to_reader, read_barcode, ask_target,
                      kr60_transfer, kr60_release)
        }

"""The depalletizing loop's side of a run: Algorithm 1 as a primitive, and the run's sensor.

:class:`Depalletizer` is a backend and a sensor at once: its ``select_next`` primitive is
Algorithm 1 with the KR60 grasp check (it allocates ``store(t)``), and its sensor brings
perception and the database's requests into the world and watches the store task.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable, Collection, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from depal.cell.grasps import KR60GraspCheck
from depal.cell.label_reading import box_corners
from depal.cell.perception import Perception, VisionSystem
from depal.logistics.database import LogisticsDB, LogisticsError
from depal.primitives import KR60Backend
from depal.run_requests import RunRequests, ScheduledRequest
from depal.selection.algorithm1 import SelectionResult, select
from depal.selection.cases import Box, GraspMode
from depal.selection.graph import REST, DependencyGraph, build_graph
from depal.selection.grasping import GraspCheck
from depal.unseen import over_unseen, passes_through, sunk_into
from htnexec import Context, Executive, primitive

if TYPE_CHECKING:
    from htnexec import Tree, World

__all__ = ["PALLET_ENTITY", "Depalletizer", "Exchange", "ScheduledRequest"]

log = logging.getLogger("depal.run")

PALLET_ENTITY = "pallet"
"""The world entity of the pallet being emptied (``pallet.storing``, ``pallet.current``)."""


@dataclass(slots=True)
class Exchange:
    """A full trolley swapped for an empty one (or the fixed shelf emptied by staff)."""

    unit: str
    location: str
    """The compartment found full."""
    full_s: float
    due_s: float
    done_s: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {"unit": self.unit, "location": self.location, "full_s": round(self.full_s, 3),
                "exchanged_s": None if self.done_s is None else round(self.done_s, 3)}


_TASK_STATE = ("approached", "taken", "at_reader", "target", "at_target")
"""What a store task wrote of its case: cleared when the case goes back to be taken again."""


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
    HIDDEN_REACH = 0.1
    """How far (m) at least an unrecognised case may reach past a side of its top the
    cameras did not see: what rests there rests on it (G's rest edges; nothing else is
    grown). With a manifest, as far as its largest case is long."""
    MAX_TASKS = 3
    """Store tasks a case may fail before it is given up: each retry waits until another
    case was stored since, so the view and what stands around it have changed."""

    def __init__(
        self,
        backend: KR60Backend,
        vision: VisionSystem,
        check: KR60GraspCheck,
        db: LogisticsDB,
        *,
        w: float,
        strategy: str = "h_plus_l",
        requests: Sequence[ScheduledRequest] = (),
        exclude: Sequence[str] = (),
        warn: Callable[[str], Any] = log.warning,
        exchange_time: float = 60.0,
    ) -> None:
        self.backend = backend
        self.robot = backend.robot
        self.cell = backend.cell
        self.vision = vision
        self.check = check
        self.db = db
        self.w = w
        self.strategy = strategy
        self.requests = RunRequests(db, requests, warn=warn)
        self.exclude = set(exclude)
        """Cases never to perceive (stored before a resumed run)."""
        self.warn = warn
        self.perception: Perception | None = None
        self.current: tuple[str, Tree] | None = None
        self.failures: dict[str, str] = {}
        self.waiting: dict[str, int] = {}
        """Cases whose store task failed → cases stored then: tried again after one more."""
        self.tasks_failed: dict[str, int] = {}
        self.for_operator: set[str] = set()
        self.last_seen: dict[str, tuple[float, tuple[float, float, float]]] = {}
        """Per case perceived, when (simulated s) and where (its centre) a frame last
        showed it: what the run reports of a case gone from the cameras' view."""
        self.place_retry: set[str] = set()
        """Cases found with no place in an empty location from where the arm stands: IK
        seeded from home may find one, so the arm goes home before they are given up."""
        self.selections: list[SelectionResult] = []
        self.last: SelectionResult | None = None
        self.exchange_time = exchange_time
        self.exchanging: dict[str, float] = {}
        """Units being exchanged → when the empty one stands there."""
        self.exchanges: list[Exchange] = []
        self.placed: dict[str, set[str]] = {}
        """Location → the cases standing in it (stored since its unit was last emptied)."""
        for row in db.show()["stored"]:
            if row["id"] in self.exclude:
                self.placed.setdefault(row["location"], set()).add(row["id"])
        self._idle = 0
        self._world: World | None = None
        backend.on_no_place = self._no_place
        self.robot.on_clear_view = self._look_ahead
        backend.location_blocked = (
            lambda location: self.cell.layout.unit_of(location).id in self.exchanging)

    def _no_place(self, ctx: Context, box: str, location: str, why: str) -> None:
        """A held case found no place (its location was unknown until the reader read it):
        the location is full; the case goes back on the pallet and waits its turn. With
        nothing in the location, the grasp it was taken by has no way in: the check before
        its next lift knows the location and tries every grasp mode (and gives it up when
        none has a place)."""
        if self._occupied(location):
            self.location_full(ctx.world, location, box, why)
        if self.backend.record(box).attempts >= self.backend.max_takes:
            ctx.world.set(box, "given_up", f"no place in {location} after "
                          f"{self.backend.max_takes} takes ({why})")
        elif not ctx.world.get(box, "given_up"):
            ctx.world.set(box, "deferred", why)

    # -- perception ------------------------------------------------------------------------

    def perceive(self, world: World, tilt_of: Collection[str] = ()) -> Perception:
        """One camera frame; ``detected``, ``known`` and ``barcode`` of each case into the world
        (``tilt_of``: cases whose tilt the frame is to measure)."""
        self._world = world
        for box, rec in self.backend.records.items():
            if (rec.barcode and (rec.recognised_by == "reader" or rec.by_size)
                    and rec.barcode in self.vision.sizes):
                # the tracker keeps a case's identity: one the reader read (or its size and
                # weight told) and the arm put back is that case, wherever its label faces
                # now (and its size is known)
                self.vision.read.setdefault(box, rec.barcode)
        held = [self.cell.held.box] if self.cell.held is not None else []
        skip = self.exclude | set(self.backend.stored) | set(held)
        per = self.vision.update(self.cell, self.robot.knowledge, exclude=sorted(skip),
                                 tilt_of=tilt_of)
        seen = set(per.detected)
        for box in self.cell.boxes:
            if box not in skip:
                world.set(box, "detected", box in seen)
        for b in per.boxes:
            self.last_seen[b.id] = (self.cell.time, b.center)
            if b.barcode:
                world.set(b.id, "barcode", b.barcode)
                world.set(b.id, "known", True)
                rec = self.backend.record(b.id)
                if rec.recognised_by is None:
                    rec.barcode, rec.recognised_by = b.barcode, "vision"
        self.perception = per
        self.backend.stale = False
        return per

    def _look_ahead(self) -> None:
        """A case let go in its compartment: perceive the pallet now, the arm far from it.
        The frame is interpreted while the arm backs out; the next case is chosen from it
        without waiting for another."""
        if (not self.backend.stale or self._world is None or self.backend.dropped is not None
                or self.vision.pallet is None):
            return
        parts, held = self.cell.arm_parts(), self.robot.knowledge.held
        if held is not None:
            parts.append(self.robot.knowledge.held_at(self.robot.tcp_now()).corners())
        if self._hides(parts):
            return
        self.perceive(self._world)
        self.robot.compute.in_parallel(self.cell.time)

    def _hides(self, parts: list[np.ndarray]) -> bool:
        """Whether solids (corner arrays: the arm's links, a held case) stand between a
        camera and a case last seen (what a removal uncovers lies inside the outline of
        what stood over it)."""
        if self.perception is None:
            return True
        regions = [box_corners(b) for b in self.perception.boxes]
        return any(cam.blocks_view(parts, regions) for cam in self.vision.cameras)

    def _out_of_view(self) -> bool:
        """The arm at home, or where it hides no case last seen."""
        return self._at_home() or not self._hides(self.cell.arm_parts())

    def on_pallet(self, world: World) -> list[Box]:
        """Every perceived case not stored: G's vertices, given up or not (a case given up
        still stands where it is and still carries what rests on it)."""
        assert self.perception is not None
        return [b for b in self.perception.boxes if not world.get(b.id, "stored")]

    def _graspable(self, world: World, *, place: bool = True) -> GraspCheck:
        """The KR60 grasp check, refusing the cases given up and, with ``place``, those with
        no place now: a recognised case whose location is being exchanged or has no room
        for it (that location is then reported full and its trolley exchanged)."""
        check = self.check
        check.q_ref = self.cell.arm()

        def graspable(box: Box, boxes: Sequence[Box], graph: DependencyGraph) -> GraspMode | None:
            if world.get(box.id, "given_up"):
                return None
            if self.waiting.get(box.id, -1) >= len(self.backend.stored):
                return None  # its store task failed, and nothing was stored since
            heavy = self.backend.over_payload(box.weight)
            if heavy:
                world.set(box.id, "given_up", heavy)
                return None
            target = self.target_of(world, box.id) if place else None
            if target is not None and self.cell.layout.unit_of(target).id in self.exchanging:
                return None
            if target is None:
                return check(box, boxes, graph)
            why = None
            modes = []  # every feasible mode, once the loop has run through (solved once)
            for mode in check.feasible(box, boxes, graph):
                modes.append(mode)
                why = self.robot.placing.place_for(box, mode, target)
                if why is None:
                    return mode  # taken so, it has a place (the first mode may have none)
            if why is None:
                return None
            if why.startswith(("no room", "cannot place")):
                if self._occupied(target):
                    self.location_full(world, target, box.id, why)
                    return None
                if why.startswith("cannot place") and not self._at_home():
                    self.place_retry.add(box.id)  # select_next goes home and looks again
                    return None
                # no place in its location with nothing in it: it never fits there
                fallback = self.cell.layout.exception_location
                if fallback != target:
                    for mode in modes:
                        if self.robot.placing.place_for(box, mode, fallback) is None:
                            self.backend.to_exception(
                                box.id, f"{box.id} does not fit in {target} ({why})")
                            world.set(box.id, "target", fallback)
                            return mode
                if GraspMode.VERTICAL not in check.modes(box, graph):
                    # taken from the side it fits nowhere; from above (once what covers its
                    # top is gone) it may: it waits for the load to change
                    self.waiting[box.id] = len(self.backend.stored)
                    world.set(box.id, "waiting", f"taken from the side, it does not fit in "
                              f"{target}, even empty ({why}); its top is covered")
                    return None
                world.set(box.id, "given_up", f"does not fit in {target}, even empty ({why})")
            return None

        return graspable

    # -- where cases go, full locations, exchanges -----------------------------------------

    def target_of(self, world: World, box: str) -> str | None:
        """The location of a recognised case (asked of the logistics side), None before."""
        for attr in ("target", "unread"):
            if world.has(box, attr):
                return str(world.get(box, attr))
        barcode = world.get(box, "barcode")
        if not barcode:
            return None
        return self.backend.location_for(box, str(barcode))

    def location_full(self, world: World, location: str, box: str, why: str) -> None:
        """No room in ``location`` for ``box``: tell the logistics side, have the trolley
        exchanged (staff empty the fixed shelf) after the exchange time.

        A case that finds no place in a location with nothing in it will never fit
        there: it is given up instead. While the unit is being exchanged, nothing is said.
        """
        unit = self.cell.layout.unit_of(location).id
        now = self.cell.time
        if unit in self.exchanging:
            return  # an empty one is on its way
        if not self._occupied(location):
            world.set(box, "given_up", f"does not fit in {location}, even empty ({why})")
            return
        due = now + self.exchange_time
        self.exchanging[unit] = due
        self.exchanges.append(Exchange(unit, location, full_s=now, due_s=due))
        self.db.notice("location_full", now, location=location, box=box, detail=why)

    def exchange_due(self, now: float) -> None:
        """Exchange every trolley whose time has come: its cases leave the cell."""
        for unit, due in sorted(self.exchanging.items(), key=lambda kv: kv[1]):
            if due > now + 1e-9:
                continue
            comps = {c for c in self.cell.compartments if c.startswith(unit + "/")}
            units = [self.cell.compartments[c] for c in comps]
            for box in list(self.cell.boxes):
                if self.cell.held is not None and self.cell.held.box == box:
                    continue
                # the trolley leaves with what is in it or lies on it (a case that came to
                # rest astride a wall too: staff sort it out)
                centre = self.cell.box_pose(box)[0]
                if any(np.all(np.abs(u.local(centre)[0, :2]) <= u.size[:2] / 2 + 0.05)
                       and u.local(centre)[0, 2] > -u.size[2] / 2 - 0.05 for u in units):
                    self.cell.remove_box(box)
            # what the cell believed stood in the unit leaves with it, whatever it was
            know = self.robot.knowledge
            know.forget([b for b, bel in list(know.placed.items())
                         if any(u.contains(bel.corners(), tol=0.05) for u in units)])
            del self.exchanging[unit]
            for comp in comps:
                self.placed.pop(comp, None)
            for ex in self.exchanges:
                if ex.unit == unit and ex.done_s is None:
                    ex.done_s = due
            self.db.notice("exchanged", due, location=unit)
            self.backend.stale = True

    def _occupied(self, location: str) -> bool:
        """Whether anything stands in ``location``: a case stored there since its unit was
        emptied, or one the cell let go there that did not come to rest inside."""
        if self.placed.get(location):
            return True
        comp = self.cell.compartments[location]
        return any(comp.contains(b.corners(), tol=0.05)
                   for b in self.robot.knowledge.placed.values())

    def next_exchange(self) -> float | None:
        return min(self.exchanging.values()) if self.exchanging else None

    def _select(self, world: World) -> SelectionResult:
        # the requests as they are now, not as the last tick's sensor saw them: one made
        # while the arm looked or moved (a tick can take 0.2–1 s of wall time) counts here
        with contextlib.suppress(LogisticsError):  # else as the sensor saw them
            self.requests.sense(world, self.cell.time)
        boxes = self.on_pallet(world)
        # the paper's l(b): only requests for recognised cases can steer the selection
        requests = {b.id: float(world.get(b.id, "requested")) for b in boxes
                    if world.has(b.id, "requested") and world.get(b.id, "known")
                    and not world.get(b.id, "given_up")}
        result = select(boxes, requests, self.w, self._graspable(world),
                        graph=self._graph(boxes), strategy=self.strategy)
        self.last = result
        return result

    def _graph(self, boxes: Sequence[Box]) -> DependencyGraph:
        """G, with a rest edge to whatever stands where an unrecognised case may reach past
        a side of its top the camera did not see (a taller case beside it hides that side,
        and often rests on it: lifted, it would drag that case down), or, seen only from
        the front, past the depth guessed for it (seed 7's b21, guessed 0.2 m deep, was
        0.47 m: the case on its back half fell when it was lifted)."""
        graph = build_graph(boxes)
        views = self.perception.views if self.perception is not None else {}
        grown, any_grown = [], False
        longest = max((max(c.size[:2]) for c in self.vision.sizes.values()), default=0.0)
        for b in boxes:
            view = views.get(b.id)
            if view is None or view.recognised or view.fit == "none" or not any(view.hidden):
                grown.append(b)
                continue
            any_grown = True
            seen = np.array([b.size[0], b.size[0], b.size[1], b.size[1]])
            h = np.array(view.hidden, dtype=float) * np.maximum(self.HIDDEN_REACH, longest - seen)
            local = np.array([h[1] - h[0], h[3] - h[2]]) / 2
            c, s = np.cos(b.yaw), np.sin(b.yaw)
            shift = (c * local[0] - s * local[1], s * local[0] + c * local[1])
            grown.append(b.model_copy(update={
                "size": (b.size[0] + h[0] + h[1], b.size[1] + h[2] + h[3], b.size[2]),
                "center": (b.center[0] + shift[0], b.center[1] + shift[1], b.center[2])}))
        if any_grown:
            for u, v, kind in build_graph(grown).graph.edges(data="kind"):
                if kind == REST and not graph.graph.has_edge(u, v):
                    graph.graph.add_edge(u, v, kind=REST)
        # (through where a case may reach, too: seed 18's b19, believed 9 cm lower than it
        # stood, passed through the strip of b10 the cameras did not see)
        for u, v in [*sunk_into(boxes), *passes_through(grown)]:
            if not graph.graph.has_edge(u, v) and not graph.graph.has_edge(v, u):
                graph.graph.add_edge(u, v, kind=REST)
        floor = self.vision.pallet[2] if self.vision.pallet is not None else 0.0
        for u, v in over_unseen(grown, floor):
            if not graph.graph.has_edge(u, v):
                graph.graph.add_edge(u, v, kind=REST)
        return graph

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
            lost = None
            if cell.held is not None:  # a store task failed with the case in the gripper
                put_back = cell.held.box
                report = yield from backend.skill(None, robot.put_back_steps(let_go=False))
                if not report.ok and cell.held is not None:
                    yield from self._to_exception(world, put_back, str(report.reason))
                if cell.held is not None:
                    report = yield from backend.skill(None, robot.put_back_steps())
                    if not report.ok:  # let go where the arm stood: maybe not over the pallet
                        lost = put_back
                backend.stale = True
                backend.check_collapses(put_back)
            if backend.stale or self.perception is None:
                self.perceive(world)
            if lost is not None and lost not in self.perception.detected:
                self.report_for_operator(world, lost, "let go where it was held (no way back "
                                         "to the pallet), out of the camera's view")
            result = self._select(world)
            if result.selected is not None and self._arm_in_the_way():
                # the arm hides part of a case: look again from out of its way
                yield from backend.skill(None, robot.clear_view_steps(self._hides))
                self.perceive(world)
                result = self._select(world)
            stepped_aside = homed = False
            while result.selected is None:
                if self.place_retry and not homed:  # once per selection: then given up
                    homed = True
                    self.place_retry.clear()
                    yield from backend.skill(None, robot.home_steps())
                    result = self._select(world)
                    continue
                if not stepped_aside and not self._out_of_view():
                    # the arm may hide cases from the camera: look again from out of its way
                    stepped_aside = True
                    yield from backend.skill(None, robot.clear_view_steps(self._hides))
                    if not self._out_of_view():
                        yield from backend.skill(None, robot.home_steps())
                    self.perceive(world)
                    result = self._select(world)
                    continue
                due = self.next_exchange()
                if due is None:
                    break
                # every case left waits for a location being exchanged: so does the arm
                if due > ctx.now:
                    yield due - ctx.now
                yield from backend.catch_up(ctx)
                self.exchange_due(ctx.now)
                self.perceive(world)
                result = self._select(world)
            self.selections.append(result)
            if result.selected is None:
                world.set(pallet, "done", True)
                return
            box = result.selected
            world.set(box, "grasp_mode", str(result.grasp or GraspMode.VERTICAL))
            target = self.target_of(world, box)
            if target is not None:  # asked while looking for its place
                backend.record(box).target = target
                world.set(box, "target", target)
            tree = ctx.executive.allocate("store", box)  # quoted if the id needs it
            self.current = (box, tree)
            world.set(pallet, "current", box)
            world.set(pallet, "storing", True)

        return {"select_next": select_next}

    def _to_exception(self, world: World, box: str, why: str) -> Iterator[float]:
        """A held case with no way back to the pallet goes to the exception location, where
        staff sort it (stored there, with a notice), if the arm can put it there."""
        fallback = self.cell.layout.exception_location
        backend, robot = self.backend, self.robot
        report = yield from backend.skill(box, robot.transfer_steps(fallback))
        if report.dropped:
            backend.dropped = box  # looked for, as any case dropped in transit
            return
        if not report.ok or self.cell.held is None:
            return
        report = yield from backend.skill(box, robot.release_steps())
        backend.check_collapses(box)
        if report.ok and backend.let_go_in(box, fallback):
            backend.to_exception(box, f"{box} could not be put back ({why})")
            backend.stored_in(world, box, fallback)
            self.placed.setdefault(fallback, set()).add(box)
            self.failures.pop(box, None)
            for attr in ("given_up", "waiting", "deferred"):
                world.unset(box, attr)
        elif self.cell.held is None:
            self.report_for_operator(world, box, f"could not be put back ({why}); let go "
                                     f"outside {fallback}")

    def _arm_in_the_way(self) -> bool:
        """Whether the arm hides part of a case in the last frame: not only the chosen one.
        A case seen in part may be believed off what it stands on (seed 19's b21, its
        manifest footprint laid over the corner the arm left in view, 13 cm off), and G
        would let that be lifted from under it."""
        per = self.perception
        return (per is not None and any(v.by_arm for v in per.views.values())
                and not self._at_home())

    # -- the sensor ------------------------------------------------------------------------

    def sense(self, ex: Executive) -> float | None:
        now = ex.clock.now()
        world = ex.world
        wake = self.requests.sense(world, now)
        self.exchange_due(now)
        due = self.next_exchange()
        if due is not None:
            wake = due if wake is None else min(wake, due)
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

    def _after_drop(self, world: World) -> None:
        box, self.backend.dropped = self.backend.dropped, None
        assert box is not None
        # the faces it showed the camera face elsewhere now
        self.vision.bare.pop(box, None)
        self.vision.labels.pop(box, None)
        per = self.perceive(world, tilt_of=(box,))
        seen = {b.id: b for b in per.boxes}
        if box not in seen:
            at = self.robot.dropped_at
            over = "" if at is None else (f" over {self.cell.layout.under(at[0], at[1])}"
                                          f" at ({at[0]:.2f}, {at[1]:.2f}, {at[2]:.2f})")
            self.report_for_operator(world, box,
                                     f"dropped in transit{over}, out of the camera's view")
            return
        where = ", ".join(f"{v:.2f}" for v in seen[box].center)  # where the camera saw it
        tilt = per.views[box].tilt_deg
        if tilt is not None and tilt > 10.0 and per.views[box].tilted is None:
            # tilted, but not by a top the pad can take along its normal (on its edge)
            self.report_for_operator(world, box, f"dropped in transit, lies tilted "
                                     f"{tilt:.0f}° ({where})")
            return
        boxes = self.on_pallet(world)
        mode = self._graspable(world, place=False)(seen[box], boxes, build_graph(boxes))
        if mode is None:
            # not now (on another case, against one): it waits its turn like any other;
            # what it rests on is not taken before it
            world.set(box, "deferred", f"dropped in transit; cannot be taken as it lies ({where})")
        else:
            world.set(box, "grasp_mode", str(mode))

    def _may_retry(self, box: str, reason: str) -> bool:
        """Whether a case whose store task failed may still be on the pallet as it was:
        not one for an operator, let go elsewhere, or over the payload."""
        return (box not in self.for_operator
                and not reason.startswith(("released", "over the payload")))

    def report_for_operator(self, world: World, box: str, why: str) -> None:
        """A case the arm cannot take any more: given up, and a notice for an operator."""
        self.for_operator.add(box)
        world.set(box, "given_up", why)
        self.db.notice("operator", self.cell.time, box=box, detail=why)

    def _watch_store(self, ex: Executive) -> None:
        if self.current is None:
            return
        box, tree = self.current
        world = ex.world
        why = world.get(box, "given_up") or world.get(box, "deferred")
        if why and tree.status == "active":
            if any(n.job is not None and not n.prim.preemptible for n in tree.nodes()):
                return  # a case in the air: after the transfer
            ex.deallocate(tree, f"given up: {why}" if world.get(box, "given_up")
                          else f"deferred: {why}")
        if tree.status == "active":
            return
        if world.get(box, "deferred") and not world.get(box, "given_up"):
            # not a failure: the case goes back on the pallet (select_next puts it back)
            # and is taken again when its location has room
            for attr in ("deferred", *_TASK_STATE):
                world.unset(box, attr)
        elif world.get(box, "stored"):
            self.placed.setdefault(str(world.get(box, "target")), set()).add(box)
        else:
            reason = str(why) if why else _why_failed(tree)
            failed = self.tasks_failed[box] = self.tasks_failed.get(box, 0) + 1
            if failed < self.MAX_TASKS and self._may_retry(box, reason):
                # what failed (no path, a pad that would not hold, a blocked lift) was
                # judged on one view of the load; given up, it would hold up every case
                # under it: it waits for the load to change, and is tried again
                self.waiting[box] = len(self.backend.stored)
                self.backend.record(box).grasp_failures = 0
                for attr in ("given_up", *_TASK_STATE):
                    world.unset(box, attr)
                times = "once" if failed == 1 else f"{failed} times"
                world.set(box, "waiting", f"{reason} (tried {times})")
            else:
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

"""The depalletizing loop's side of a run: Algorithm 1 as a primitive, and the run's sensor.

:class:`Depalletizer` is a backend and a sensor at once: its ``select_next`` primitive is
Algorithm 1 with the KR60 grasp check (it allocates ``store(t)``), and its sensor brings
perception and the database's requests into the world and watches the store task.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from depal.cell.grasps import KR60GraspCheck
from depal.cell.perception import Perception, VisionSystem
from depal.logistics.database import LogisticsDB, LogisticsError
from depal.primitives import KR60Backend
from depal.selection.algorithm1 import SelectionResult, select
from depal.selection.cases import Box, GraspMode
from depal.selection.graph import build_graph
from htnexec import Context, Executive, primitive

if TYPE_CHECKING:
    from htnexec import Tree, World

__all__ = ["PALLET_ENTITY", "Depalletizer", "ScheduledRequest"]

log = logging.getLogger("depal.run")

PALLET_ENTITY = "pallet"
"""The world entity of the pallet being emptied (``pallet.storing``, ``pallet.current``)."""


@dataclass(frozen=True, slots=True)
class ScheduledRequest:
    """A request that arrives during the run, at simulated ``time`` (through the database)."""

    time: float
    box: str
    """A case id or a barcode, as ``depal request`` takes."""
    priority: float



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

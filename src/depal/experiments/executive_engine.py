"""A :class:`~depal.experiments.StoringEngine` that runs through htnexec's executive.

The cell is a world: every box on the pallet has ``on_pallet``; a request is a world
change (``box.requested = p``). ``select_box`` (Algorithm 1, a primitive) reads the
world, picks a box and allocates ``store(t)``; the store task of ``tasks/store.schema``
then runs with instant kinematic primitives, and ``kr60_grasp`` takes the box off the
pallet. The case study's numbers must not depend on which engine ran them: a test
checks that this engine and :class:`~depal.experiments.DirectEngine` store the same
sequences.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from depal.experiments.episode import Modality
from depal.selection.algorithm1 import select
from depal.selection.grasping import GraspCheck, geometric_grasp
from depal.selection.pallet import Pallet
from depal.task_files import default_tasks
from htnexec import Executive, Repository

__all__ = ["ExecutiveEngine"]

#: Ticks allowed for one store task; instant primitives need a handful.
MAX_TICKS_PER_STORE = 200


class ExecutiveEngine:
    """One modality of one pallet, executed as allocated task trees."""

    def __init__(
        self,
        pallet: Pallet,
        w: float,
        modality: Modality,
        grasp: GraspCheck = geometric_grasp,
        tasks: Path | None = None,
        strategy: str = "h_plus_l",
    ) -> None:
        repo = Repository.load(tasks or default_tasks())
        self._boxes = {b.id: b for b in pallet.boxes}
        self._w = w if modality is Modality.H_PLUS_L else 0.0
        self._use_requests = modality is Modality.H_PLUS_L
        self._grasp = grasp
        self._strategy = strategy if modality is Modality.H_PLUS_L else "h_only"
        self.executive = Executive(repo, backends=[self._primitives()])
        world = self.executive.world
        for box_id in self._boxes:
            world.set(box_id, "on_pallet", True)
            world.set(box_id, "known", True)  # vision read every barcode: no reader trip
        world.set("cell", "storing", False)

    # --- the StoringEngine protocol ---------------------------------------------------

    def remaining(self) -> list[str]:
        world = self.executive.world
        return [b for b in self._boxes if world.get(b, "on_pallet")]

    def request(self, box: str, priority: float) -> None:
        world = self.executive.world
        world.set(box, "requested", max(priority, world.get(box, "requested", 0.0)))

    def store_next(self) -> str | None:
        if not self.remaining():
            return None
        world = self.executive.world
        world.set("cell", "last_stored", None)
        self.executive.allocate("select_box")
        self.executive.run(max_ticks=MAX_TICKS_PER_STORE)
        stored = world.get("cell", "last_stored")
        return str(stored) if stored else None

    # --- primitives -------------------------------------------------------------------

    def _primitives(self) -> dict[str, Any]:
        def select_box(ctx: Any) -> None:
            world = ctx.world
            boxes = [b for b in self._boxes.values() if world.get(b.id, "on_pallet")]
            requests = (
                {b.id: world.get(b.id, "requested") for b in boxes if world.has(b.id, "requested")}
                if self._use_requests
                else {}
            )
            chosen = select(boxes, requests, self._w, self._grasp,
                            strategy=self._strategy).selected
            if chosen is None:
                raise RuntimeError("no graspable box")
            world.set("cell", "storing", True)
            ctx.executive.allocate("store", chosen)

        def setter(attr: str) -> Any:
            def primitive(ctx: Any) -> None:
                ctx.world.set(ctx.args[0], attr, True)

            return primitive

        def grasp(ctx: Any) -> None:
            (box,) = ctx.args
            ctx.world.set(box, "taken", True)
            ctx.world.set(box, "on_pallet", False)  # a box taken is off the pallet

        def release(ctx: Any) -> None:
            (box,) = ctx.args
            ctx.world.set(box, "stored", True)
            ctx.world.unset(box, "requested")
            ctx.world.set("cell", "last_stored", box)
            ctx.world.set("cell", "storing", False)

        return {
            "select_box": select_box,
            "kr60_approach": setter("approached"),
            "kr60_grasp": grasp,
            "kr60_to_reader": setter("at_reader"),
            "read_barcode": setter("known"),
            "ask_target": setter("target"),
            "kr60_transfer": setter("at_target"),
            "kr60_release": release,
        }

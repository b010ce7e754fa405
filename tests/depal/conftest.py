"""Helpers for depal's tests: boxes written as corners, the sample pallets' folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from depal.selection.cases import Box

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "pallets"


def box(box_id: str, lo: tuple[float, float, float], hi: tuple[float, float, float]) -> Box:
    """A box from its lower and upper corners, which is how the cases here are drawn."""
    size = tuple(b - a for a, b in zip(lo, hi, strict=True))
    center = tuple((a + b) / 2 for a, b in zip(lo, hi, strict=True))
    return Box(id=box_id, size=size, center=center)  # type: ignore[arg-type]


def settled_cell(boxes: list[Box], seed: int = 1):
    """A cell with ``boxes`` loaded, settled and snapshotted (the reference for collapses)."""
    from depal.cell import Cell

    cell = Cell(seed=seed)
    cell.load_pallet(boxes)
    cell.settle()
    cell.snapshot()
    return cell


def look(robot, **options) -> None:
    """What the robot's skills know of the cases: what the cell's cameras see now."""
    from depal.cell.perception import VisionSystem

    VisionSystem.for_cell(robot.cell, seed=robot.seed, **options).update(robot.cell,
                                                                         robot.knowledge)


@pytest.fixture
def examples() -> Path:
    return EXAMPLES

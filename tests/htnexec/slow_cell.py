"""A slow test double of the cell for the live view: every primitive waits wall seconds.

Each motion holds the arm and yields ``STEP`` seconds ``STEPS`` times, so with
``--clock wall`` a store task takes a few seconds and the view has time to draw
running, waiting and accomplished nodes. Used as
``--backend tests.htnexec.slow_cell:primitives`` from the repository root.
"""

from __future__ import annotations

import os

from htnexec import primitive

STEP = float(os.environ.get("SLOW_CELL_STEP", "0.05"))
STEPS = int(os.environ.get("SLOW_CELL_STEPS", "4"))


def _motion(name: str, resources: tuple[str, ...], effect):
    @primitive(name=name, resources=resources)
    def run(ctx):
        (box,) = ctx.args
        for _ in range(STEPS):
            yield STEP
        effect(ctx.world, box)

    return run


def _grasp(w, b):
    w.set(b, "taken", True)


def _release(w, b):
    w.set(b, "taken", False)
    w.set(b, "stored", True)


def _known(w, b):
    w.set(b, "known", True)


def _target(w, b):
    w.set(b, "target", "trolley1/1")


primitives = [
    _motion("kr60_approach", ("arm",), lambda w, b: w.set(b, "approached", True)),
    _motion("kr60_grasp", ("arm", "gripper"), _grasp),
    _motion("kr60_to_reader", ("arm",), lambda w, b: w.set(b, "at_reader", True)),
    _motion("read_barcode", ("barcode_reader",), _known),
    _motion("ask_target", ("network",), _target),
    _motion("kr60_transfer", ("arm",), lambda w, b: w.set(b, "at_target", True)),
    _motion("kr60_release", ("arm", "gripper"), _release),
]

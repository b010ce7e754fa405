"""What one pallet (PALLET.json, a manifest) may hold: the bounds every field is checked
against when it is read, so that nothing downstream (the overlap grid, the database, a
report) ever sees a value no real pallet in the KR60 cell can have.

The numbers are the default cell's (``robots/cell.json``, :mod:`depal.cell.layout`); a test
checks that they agree with it. docs/selection.md lists them, and where each comes from.
"""

from __future__ import annotations

import math

__all__ = [
    "CELL_X",
    "CELL_Y",
    "CELL_Z",
    "MAX_CASES",
    "MAX_HEIGHT",
    "MAX_SIDE",
    "MAX_TEXT",
    "MAX_WEIGHT",
    "MAX_YAW",
    "MIN_SIDE",
    "safe_text",
]

MAX_CASES = 10_000
"""Cases on one pallet (or manifest): a 1.6 × 0.8 m pallet never holds more."""
MAX_TEXT = 64
"""Characters of an id or a barcode (a GS1-128 barcode has at most 48)."""
MIN_SIDE = 0.01
"""The thinnest side of a case (m): the 1 cm within which a case rests on another
(:data:`depal.selection.geometry.STACK_GAP`); a thinner one would rest on itself."""
MAX_SIDE = 1.6
"""The longest horizontal side of a case (m): the pallet's length (``pallet.size`` in
robots/cell.json, 0.8 × 1.6 m); a longer case overhangs it."""
MAX_HEIGHT = 2.5
"""The tallest case (m), and the highest a case's centre may be: the beam the cameras
hang from (``camera.beam_z`` in robots/cell.json), above which nothing fits in the cell."""
CELL_X = (-2.0, 3.0)
"""Where a case's centre may be along x (m): the cell's floor plan (``cell.x``)."""
CELL_Y = (-2.5, 2.5)
"""… along y (``cell.y``)."""
CELL_Z = (-0.15, MAX_HEIGHT)
"""… along z: from the cell's floor (``floor_z``; the pallet's top is z = 0) to the beam."""
MAX_WEIGHT = 60.0
"""The heaviest case (kg): the KR60's payload (``robot.payload_kg``, default 60). A case
over what the arm may lift with its gripper (31 kg) is read, then refused in the run."""
MAX_YAW = 2 * math.pi
"""A case's yaw (rad) lies within one turn either way."""


def safe_text(value: object) -> bool:
    """Whether ``value`` may name a case in a message: a non-empty printable string of at most
    :data:`MAX_TEXT` characters (no newline that would split the line)."""
    return isinstance(value, str) and 0 < len(value) <= MAX_TEXT and value.isprintable()

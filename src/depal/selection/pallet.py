"""A pallet's load: the cases on it, checked for physical plausibility when built.

:class:`Pallet` is the PALLET.json format; :func:`parse_pallet` and :func:`load_pallet`
report every problem (see :mod:`depal.selection.validation`) as one line naming the
case and the field.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from depal.errors import MAX_BYTES, DataError, read_json
from depal.selection.cases import Box, problems_of
from depal.selection.limits import MAX_CASES
from depal.selection.validation import pallet_problems

__all__ = ["Pallet", "load_pallet", "parse_pallet"]


class Pallet(BaseModel):
    """The perceived load: boxes that stand on the floor or on each other, none overlapping."""

    model_config = ConfigDict(extra="forbid")

    boxes: list[Box] = Field(max_length=MAX_CASES)

    @model_validator(mode="after")
    def _physically_plausible(self) -> Pallet:
        problems = pallet_problems(self.boxes)
        if problems:
            raise DataError(problems)
        return self

    def ids(self) -> list[str]:
        return [b.id for b in self.boxes]


def parse_pallet(data: object) -> Pallet:
    """Build a pallet from decoded PALLET.json; raises :class:`DataError` listing every problem."""
    boxes = data.get("boxes") if isinstance(data, dict) else None
    if isinstance(boxes, list) and len(boxes) > MAX_CASES:  # one line, before any case is read
        raise DataError(f"pallet: {len(boxes):,} cases, more than the {MAX_CASES:,} a pallet holds")
    try:
        return Pallet.model_validate(data)
    except ValidationError as exc:
        raise DataError(problems_of(exc, data, "boxes", "box")) from None


def load_pallet(path: str | Path) -> Pallet:
    """Read and check a PALLET.json file; :class:`DataError` lines do not repeat the file name.

    A good file is validated by pydantic straight from its bytes, about three times faster
    than decoding it first; anything pydantic refuses is read again the careful way,
    :func:`read_json` then :func:`parse_pallet`, whose messages say what is wrong and where.
    Both read numbers and strings alike (tests/depal/test_select_at_scale.py checks it).
    """
    pallet = _from_bytes(path)
    return pallet if pallet is not None else parse_pallet(read_json(path))


def _from_bytes(path: str | Path) -> Pallet | None:
    """The pallet in a regular file of at most ``MAX_BYTES``, or None when anything is off."""
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_BYTES:
            return None
        with open(path, "rb") as f:
            data = f.read(MAX_BYTES + 1)
        return Pallet.model_validate_json(data)
    except (OSError, ValueError):  # a ValidationError, a DataError from the checks
        return None

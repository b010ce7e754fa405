"""The cases depal reasons about and the requests for them, in the robot frame.

Pydantic v2 models; :class:`Box` doubles as one entry of the PALLET.json format and its
JSON Schema. The helpers at the end turn pydantic's errors into one line per problem
that names the case and the field, which :mod:`depal.selection.pallet` reuses.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from enum import StrEnum
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError
from pydantic_core import PydanticCustomError

from depal.errors import DataError
from depal.selection.limits import (
    CELL_X,
    CELL_Y,
    CELL_Z,
    MAX_HEIGHT,
    MAX_SIDE,
    MAX_TEXT,
    MAX_WEIGHT,
    MAX_YAW,
    MIN_SIDE,
    safe_text,
)

__all__ = ["LABEL_FACES", "LABEL_SIZE", "Box", "GraspMode", "LabelFace", "Request", "label_patch",
           "make_requests"]


def _printable(text: str) -> str:
    if not text.isprintable():
        raise PydanticCustomError(
            "not_printable", "must be printable text (no control characters such as newlines)")
    return text


def _thick_enough(value: float) -> float:
    if value < MIN_SIDE:
        raise PydanticCustomError("too_thin", "must be at least {least} m", {"least": MIN_SIDE})
    return value


# The bounds of every field are in depal.selection.limits (docs/selection.md, "Bounds").
Name = Annotated[str, Field(min_length=1, max_length=MAX_TEXT), AfterValidator(_printable)]
Barcode = Annotated[str, Field(max_length=MAX_TEXT), AfterValidator(_printable)]
Side = Annotated[float, Field(gt=0, le=MAX_SIDE, allow_inf_nan=False),
                 AfterValidator(_thick_enough)]
Height = Annotated[float, Field(gt=0, le=MAX_HEIGHT, allow_inf_nan=False),
                   AfterValidator(_thick_enough)]
X = Annotated[float, Field(ge=CELL_X[0], le=CELL_X[1], allow_inf_nan=False)]
Y = Annotated[float, Field(ge=CELL_Y[0], le=CELL_Y[1], allow_inf_nan=False)]
Z = Annotated[float, Field(ge=CELL_Z[0], le=CELL_Z[1], allow_inf_nan=False)]
Yaw = Annotated[float, Field(ge=-MAX_YAW, le=MAX_YAW, allow_inf_nan=False)]
Weight = Annotated[float, Field(gt=0, le=MAX_WEIGHT, allow_inf_nan=False)]
Priority = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
LabelFace = Literal["+x", "-x", "+y", "-y", "+z"]
LABEL_FACES: tuple[LabelFace, ...] = ("+x", "-x", "+y", "-y", "+z")

LABEL_SIZE = (0.10, 0.07)
"""Width and height of a barcode label (m), as on a supermarket case."""

def label_patch(size: Sequence[float], axis: int) -> tuple[int, int, float, float]:
    """Where a label sits on the face of a case of ``size`` normal to its axis ``axis``:
    the face's up and across axes, and half the label's width and height (the label's
    size, or 80 % of the face where that is smaller), centred on the face."""
    half = np.asarray(size, dtype=float) / 2
    up_axis = 2 if axis != 2 else 1
    across_axis = next(a for a in range(3) if a not in (axis, up_axis))
    return (up_axis, across_axis, min(LABEL_SIZE[0] / 2, 0.8 * float(half[across_axis])),
            min(LABEL_SIZE[1] / 2, 0.8 * float(half[up_axis])))


class GraspMode(StrEnum):
    """How the gripper takes a case; the cell has one suction module for each."""

    VERTICAL = "vertical"
    """From above, on the top face."""
    HORIZONTAL = "horizontal"
    """From the robot's side (−x), on the front face."""


class Box(BaseModel):
    """One case on the pallet, in the robot frame (x towards the pallet, z up), m and kg."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    id: Name
    barcode: Barcode | None = None
    size: tuple[Side, Side, Height] = Field(description="extent along x, y, z (m)")
    center: tuple[X, Y, Z] = Field(description="robot frame (m)")
    yaw: Yaw = Field(default=0.0, description="rotation about z (rad)")
    weight: Weight | None = Field(default=None, description="kg")
    label_face: LabelFace | None = Field(
        default=None,
        description="the face its barcode label is on, in the case's own frame (yaw "
                    "applied): +x, -x, +y, -y or +z; none: drawn from the run's seed")
    label_readable: bool = Field(
        default=True, description="false: creased, torn or glossy, no scanner reads it")


class Request(BaseModel):
    """A logistic request for one case: how urgent (``priority``) and when it was made."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    box: Name
    priority: Priority
    arrival: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0


# --- reading files ------------------------------------------------------------------------


def _path(loc: tuple[Any, ...]) -> str:
    """``('size', 2)`` → ``size[2]``."""
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _describe(error: Mapping[str, Any]) -> str:
    """A person's wording for one pydantic error, without the location."""
    kind, ctx = error["type"], error.get("ctx") or {}
    if kind == "greater_than":
        return f"must be > {ctx['gt']:g}"
    if kind == "greater_than_equal":
        return f"must be >= {ctx['ge']:g}"
    if kind == "less_than_equal":
        return f"must be <= {ctx['le']:g}"
    if kind in ("float_parsing", "float_type"):
        return "must be a number"
    if kind == "finite_number":
        return "must be finite"
    if kind == "string_type":
        return "must be a string"
    if kind in ("too_short", "too_long") and ctx.get("field_type") == "List":
        if kind == "too_long":
            return f"must have at most {ctx['max_length']:,} items"
        return f"must have at least {ctx['min_length']:,} items"
    if kind in ("too_short", "too_long"):
        return f"must have {ctx.get('min_length', ctx.get('max_length'))} items"
    if kind == "string_too_short":
        return "must not be empty"
    if kind == "string_too_long":
        return f"must be at most {ctx['max_length']} characters"
    return str(error["msg"][0].lower() + error["msg"][1:])


def problems_of(exc: ValidationError, data: object, collection: str, noun: str) -> list[str]:
    """One line per error: ``box b3: size[2] must be > 0``, naming items by their id."""
    items = data.get(collection) if isinstance(data, dict) else None
    problems: list[str] = []
    for error in exc.errors():
        cause = (error.get("ctx") or {}).get("error")
        if isinstance(cause, DataError):
            problems += cause.problems
            continue
        loc = tuple(error["loc"])
        if len(loc) >= 2 and loc[0] == collection and isinstance(loc[1], int):
            index, rest = loc[1], loc[2:]
            item = items[index] if isinstance(items, list) and index < len(items) else None
            key = "id" if noun == "box" else "box"
            name = item.get(key) if isinstance(item, dict) else None
            subject = f"{noun} {name}" if safe_text(name) else f"{noun} #{index + 1}"
        else:
            subject, rest = "pallet" if noun == "box" else "requests", loc
        if error["type"] == "missing" and rest and isinstance(rest[-1], int):
            problems.append(f"{subject}: {_path(rest[:-1])} must have 3 items")  # x, y, z
        elif error["type"] == "missing":
            problems.append(f"{subject}: missing field '{_path(rest)}'")
        elif error["type"] == "extra_forbidden":
            problems.append(f"{subject}: unknown field '{_path(rest)}'")
        elif rest:
            problems.append(f"{subject}: {_path(rest)} {_describe(error)}")
        else:
            problems.append(f"{subject}: {_describe(error)}")
    return problems


def make_requests(
    requests: Iterable[Request] | Mapping[str, float] | Iterable[tuple[str, float]],
) -> list[Request]:
    """Requests from models, a ``{box: priority}`` mapping or pairs; DataError if out of range."""
    if isinstance(requests, Mapping):
        requests = list(requests.items())
    out: list[Request] = []
    problems: list[str] = []
    for k, item in enumerate(requests, 1):
        if isinstance(item, Request):
            out.append(item)
            continue
        box, priority = item
        try:
            out.append(Request(box=box, priority=priority))
        except ValidationError as exc:
            subject = f"request {box}" if safe_text(box) else f"request #{k}"
            for error in exc.errors():
                field = _path(tuple(error["loc"]))
                if field == "priority":
                    problems.append(f"{subject}: priority {priority!r} must be in [0, 1]")
                else:
                    problems.append(f"{subject}: {field} {_describe(error)}")
    if problems:
        raise DataError(problems)
    return out

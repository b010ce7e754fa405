"""The data depal reasons about: boxes, pallets, requests, and what a selection returns.

Pydantic v2 models; they double as the PALLET.json format (DESIGN §5) and its JSON
Schema. A :class:`Pallet` checks physical plausibility when built (see
:mod:`depal.validation`); :func:`parse_pallet` turns every problem into one line that
names the box and the field. Imports no simulator.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from depal.errors import DataError

if TYPE_CHECKING:
    from depal.graph import DependencyGraph

__all__ = [
    "Box",
    "BoxScore",
    "BoxScoreJSON",
    "GraspMode",
    "Pallet",
    "Request",
    "SelectionJSON",
    "SelectionResult",
    "load_pallet",
    "make_requests",
    "parse_pallet",
]

Length = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Coordinate = Annotated[float, Field(allow_inf_nan=False)]
Priority = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]


class GraspMode(StrEnum):
    """How the gripper takes a case; the cell has one suction module for each."""

    VERTICAL = "vertical"
    """From above, on the top face."""
    HORIZONTAL = "horizontal"
    """From the robot's side (−x), on the front face."""


class Box(BaseModel):
    """One case on the pallet, in the robot frame (x towards the pallet, z up), m and kg."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    id: str = Field(min_length=1)
    barcode: str | None = None
    size: tuple[Length, Length, Length] = Field(description="extent along x, y, z (m)")
    center: tuple[Coordinate, Coordinate, Coordinate] = Field(description="robot frame (m)")
    yaw: Coordinate = Field(default=0.0, description="rotation about z (rad)")
    weight: Length | None = Field(default=None, description="kg")


class Pallet(BaseModel):
    """The perceived load: boxes that stand on the floor or on each other, none overlapping."""

    model_config = ConfigDict(extra="forbid")

    boxes: list[Box]

    @model_validator(mode="after")
    def _physically_plausible(self) -> Pallet:
        from depal.validation import pallet_problems

        problems = pallet_problems(self.boxes)
        if problems:
            raise DataError(problems)
        return self

    def ids(self) -> list[str]:
        return [b.id for b in self.boxes]


class Request(BaseModel):
    """A logistic request for one case: how urgent (``priority``) and when it was made."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    box: str = Field(min_length=1)
    priority: Priority
    arrival: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0


@dataclass(frozen=True, slots=True)
class BoxScore:
    """One box's scores in one selection: h (position), l (requests), s (Eq. 3).

    A plain dataclass, not a pydantic model: Algorithm 1 makes one per box per call, and
    at 1,000 boxes pydantic's construction alone would cost half the 20 ms budget.
    """

    id: str
    h: float
    l: float  # noqa: E741  (the paper's name)
    s: float
    graspable: bool | None
    """None when Algorithm 1 stopped before checking this box."""
    grasp: GraspMode | None = None

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "h": self.h, "l": self.l, "s": self.s, "graspable": self.graspable}


@dataclass(frozen=True, slots=True)
class SelectionResult:
    """One run of Algorithm 1; :meth:`to_json` is the ``depal select --json`` contract."""

    w: float
    boxes: list[BoxScore]
    order: list[str]
    """Every box by decreasing s, ties by id."""
    selected: str | None
    """The first graspable box in ``order``; None when none is."""
    grasp: GraspMode | None = None
    graph: DependencyGraph | None = field(default=None, repr=False, compare=False)
    """G over the boxes; its edges are listed only when asked for (sorting them costs)."""

    @property
    def edges(self) -> list[tuple[str, str]]:
        """G's edges ``(b1, b2)``, b2 on or in front of b1, sorted."""
        return self.graph.edges() if self.graph is not None else []

    def score(self, box_id: str) -> BoxScore:
        return next(b for b in self.boxes if b.id == box_id)

    def to_json(self) -> dict[str, Any]:
        return {
            "w": self.w,
            "boxes": [b.to_json() for b in self.boxes],
            "edges": [list(e) for e in self.edges],
            "order": list(self.order),
            "selected": self.selected,
        }


class BoxScoreJSON(BaseModel):
    """One entry of ``boxes`` in the ``depal select --json`` output."""

    model_config = ConfigDict(extra="forbid")

    id: str
    h: float
    l: float  # noqa: E741
    s: float
    graspable: bool | None


class SelectionJSON(BaseModel):
    """The ``depal select --json`` contract (DESIGN §5); ``depal schema selection`` prints it."""

    model_config = ConfigDict(extra="forbid")

    w: float
    boxes: list[BoxScoreJSON]
    edges: list[tuple[str, str]]
    order: list[str]
    selected: str | None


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
    if kind in ("too_short", "too_long"):
        return f"must have {ctx.get('min_length', ctx.get('max_length'))} items"
    if kind == "string_too_short":
        return "must not be empty"
    return str(error["msg"][0].lower() + error["msg"][1:])


def _problems(exc: ValidationError, data: object, collection: str, noun: str) -> list[str]:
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
            subject = f"{noun} {name}" if isinstance(name, str) and name else f"{noun} #{index + 1}"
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


def parse_pallet(data: object) -> Pallet:
    """Build a pallet from decoded PALLET.json; raises :class:`DataError` listing every problem."""
    try:
        return Pallet.model_validate(data)
    except ValidationError as exc:
        raise DataError(_problems(exc, data, "boxes", "box")) from None


def load_pallet(path: str | Path) -> Pallet:
    """Read and check a PALLET.json file; :class:`DataError` lines do not repeat the file name."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror or exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataError(
            f"not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})"
        ) from None
    return parse_pallet(data)


def make_requests(
    requests: Iterable[Request] | Mapping[str, float] | Iterable[tuple[str, float]],
) -> list[Request]:
    """Requests from models, a ``{box: priority}`` mapping or pairs; DataError if out of range."""
    if isinstance(requests, Mapping):
        requests = list(requests.items())
    out: list[Request] = []
    problems: list[str] = []
    for item in requests:
        if isinstance(item, Request):
            out.append(item)
            continue
        box, priority = item
        try:
            out.append(Request(box=box, priority=priority))
        except ValidationError as exc:
            for error in exc.errors():
                field = _path(tuple(error["loc"]))
                why = "must be in [0, 1]" if field == "priority" else _describe(error)
                problems.append(f"request {box}: {field} {priority!r} {why}")
    if problems:
        raise DataError(problems)
    return out

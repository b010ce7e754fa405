"""What travels over a site's broker: topics and the JSON payloads on them (docs/site.md).

A cell ``<cell>`` subscribes to ``depal/<cell>/requests`` and publishes on
``depal/<cell>/events`` and, retained, ``depal/<cell>/status``. Each payload has a pydantic
model here; :func:`json_schemas` gives their JSON Schemas (docs/site.md prints them, a test
checks they agree). Standard library and pydantic only: no MQTT client.
"""

from __future__ import annotations

import json
import re
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from depal.selection.limits import MAX_TEXT

__all__ = [
    "CELL_ID",
    "EVENT_KINDS",
    "CellStatus",
    "EventMessage",
    "MessageError",
    "RequestMessage",
    "cell_id",
    "json_schemas",
    "parse_request",
    "problems",
    "topic",
]

CELL_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")
"""A cell's id: a topic level, so no ``/``, ``+`` or ``#``; letters, digits, ``_`` and ``-``."""

TOPICS = ("requests", "events", "status")

EVENT_KINDS = (
    "started",           # the run began: pallet, cases
    "request_accepted",  # a request from the broker is in the cell's database
    "request_rejected",  # a request refused, and why (malformed, unknown case, stored)
    "stored",            # a case came to rest in its compartment
    "request_met",       # a requested case was stored
    "location_full",     # a compartment has no room left: exchange its trolley
    "exchanged",         # an empty trolley stands there again
    "fault",             # a drop, a case for an operator, an unknown product, a case given up
    "ended",             # the run ended: stored, failed, why it stopped
)


class MessageError(ValueError):
    """A payload that is not what its topic carries; the text says why, in one line."""


def cell_id(text: str) -> str:
    """``text`` if it can be a cell's id (a topic level), else :class:`MessageError`."""
    if not CELL_ID.fullmatch(text):
        raise MessageError(f"cell id {text!r} must be 1 to 64 letters, digits, '_' or '-' "
                           "(it is a level of the cell's topics)")
    return text


def topic(cell: str, which: str) -> str:
    """``depal/<cell>/<which>``; ``cell`` may be ``+`` (every cell, for subscribers)."""
    if which not in TOPICS:
        raise ValueError(f"topic must be one of {', '.join(TOPICS)}, not {which!r}")
    return f"depal/{cell if cell == '+' else cell_id(cell)}/{which}"


Text = Field(min_length=1, max_length=MAX_TEXT, pattern=r"^[^\x00-\x1f\x7f]+$")


class RequestMessage(BaseModel):
    """``depal/<cell>/requests``: management or staff ask for a case, by id or barcode."""

    model_config = ConfigDict(
        extra="forbid", strict=True, title="depal request",
        json_schema_extra={"oneOf": [{"required": ["box"]}, {"required": ["barcode"]}]})

    box: str | None = Field(default=None, min_length=1, max_length=MAX_TEXT,
                            description="the case's id on the pallet, e.g. b1")
    barcode: str | None = Field(default=None, pattern=r"^[0-9]{8,14}$",
                                description="a product's barcode: the first case of it "
                                            "not stored, preferring one not requested")
    priority: float = Field(ge=0.0, le=1.0, description="p(b) in [0, 1]")
    from_: str | None = Field(default=None, alias="from", min_length=1, max_length=MAX_TEXT,
                              description="who asks (shown in the events)")
    id: str | None = Field(default=None, min_length=1, max_length=MAX_TEXT,
                           description="the message's own id: a request delivered twice "
                                       "(QoS 1 is at least once) is made once")

    @model_validator(mode="after")
    def _one_case(self) -> RequestMessage:
        if (self.box is None) == (self.barcode is None):
            raise ValueError("give exactly one of 'box' and 'barcode'")
        return self

    @property
    def asked(self) -> str:
        """The case id or barcode, as the database takes it."""
        return self.box if self.box is not None else str(self.barcode)


class EventMessage(BaseModel):
    """``depal/<cell>/events``: one thing that happened in the cell."""

    model_config = ConfigDict(extra="allow", title="depal event")

    cell: str
    run: str = Field(description="this run's id: seq counts from 1 within it")
    seq: int = Field(ge=1, description="1, 2, 3 … in the order published; a message "
                                       "delivered twice has the same seq")
    kind: Literal[EVENT_KINDS]  # type: ignore[valid-type]
    time_s: float = Field(description="the run's simulated clock")
    wall: float = Field(description="Unix time at which the cell made the event")
    box: str | None = None
    location: str | None = None
    detail: str | None = None


class CellStatus(BaseModel):
    """``depal/<cell>/status`` (retained): the cell's state for whoever looks now."""

    model_config = ConfigDict(extra="forbid", title="depal status")

    cell: str
    state: Literal["running", "idle", "stopped", "offline"] = Field(
        description="running a pallet; idle: the pallet is done; stopped: ended before it "
                    "was; offline: the broker's last will for a cell that died")
    run: str | None = None
    pallet: str | None = None
    boxes: int | None = None
    stored: int | None = None
    time_s: float | None = None
    wall: float | None = None


def parse_request(payload: bytes) -> RequestMessage:
    """A request payload, or :class:`MessageError` saying in one line what is wrong."""
    try:
        data = json.loads(payload.decode("utf-8"))
    except UnicodeDecodeError:
        raise MessageError("not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise MessageError(f"not JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") \
            from None
    if not isinstance(data, dict):
        raise MessageError(f"a JSON object is expected, not {type(data).__name__}")
    try:
        return RequestMessage.model_validate(data)
    except ValidationError as exc:
        raise MessageError(problems(exc)) from None


def problems(exc: ValidationError) -> str:
    """A payload's validation errors in one line, in the words of docs/site.md."""
    return "; ".join(_problem(e) for e in exc.errors())


def _problem(error: Any) -> str:
    where = ".".join(str(p) for p in error.get("loc", ()))
    kind, value = error.get("type", ""), error.get("input")
    if where == "priority" and kind in ("less_than_equal", "greater_than_equal"):
        return f"priority {value!r} must be in [0, 1]"
    if kind == "extra_forbidden":
        return (f"unknown field {where!r} (a request has 'box' or 'barcode', 'priority', "
                "and optionally 'from' and 'id')")
    if kind == "missing":
        return f"{where} is missing"
    if kind == "string_pattern_mismatch" and where == "barcode":
        return f"barcode {value!r} must be 8 to 14 digits"
    if kind.endswith("_type"):
        wanted = {"float_type": "a number", "string_type": "text"}.get(kind, kind[:-5])
        return f"{where} must be {wanted}, not {type(value).__name__} {value!r}"
    text = str(error.get("msg", "invalid")).removeprefix("Value error, ")
    return f"{where}: {text}" if where else text


def json_schemas() -> dict[str, dict[str, Any]]:
    """The JSON Schema of each topic's payload, by topic name."""
    return {
        "requests": RequestMessage.model_json_schema(by_alias=True),
        "events": EventMessage.model_json_schema(),
        "status": CellStatus.model_json_schema(),
    }

"""Conditions against a world: closed world, no surprises, no eval."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import htnexec
from htnexec.conditions import MISSING, CompiledCondition, compile_condition, evaluate
from htnexec.errors import SchemaSyntaxError
from htnexec.parser import parse_condition
from htnexec.world import World


def holds(text: str, world: dict) -> bool:
    return evaluate(parse_condition(text), world)


# ---------------------------------------------------------------- closed world


def test_a_value_the_world_does_not_hold_is_false():
    assert holds("b1.taken", {}) is False
    assert holds("b1.taken", {"b1": {}}) is False
    assert holds("b1.taken", {"b1": {"known": True}}) is False
    # ... so its negation holds.
    assert holds("not b1.taken", {}) is True


@pytest.mark.parametrize("op", ["==", "!=", "<", "<=", ">", ">="])
def test_any_comparison_with_a_missing_value_is_false(op):
    assert holds(f"b1.w {op} 3", {}) is False
    assert holds(f"3 {op} b1.w", {"b1": {}}) is False
    assert holds(f"b1.w {op} b2.w", {"b1": {"w": 3}}) is False
    assert holds(f"b1.w {op} b2.w", {}) is False
    # ... and the world's JSON null counts as missing.
    assert holds(f"b1.w {op} 3", {"b1": {"w": None}}) is False
    # The negation of such a comparison holds.
    assert holds(f"not b1.w {op} 3", {}) is True


def test_null_is_not_held():
    assert holds("b1.w", {"b1": {"w": None}}) is False
    assert holds("not b1.w", {"b1": {"w": None}}) is True


@pytest.mark.parametrize(
    ("value", "truthy"),
    [(True, True), (False, False), (0, False), (1, True), (0.0, False), ("", False),
     ("no", True), ([], False), ([0], True), ({}, False), ({"a": 1}, True)],
)
def test_a_reference_is_true_when_the_world_holds_a_truthy_value(value, truthy):
    assert holds("b1.v", {"b1": {"v": value}}) is truthy


# ---------------------------------------------------------------- comparisons


@pytest.mark.parametrize(
    ("text", "world", "expected"),
    [
        ("b1.w == 3", {"w": 3}, True),
        ("b1.w == 3.0", {"w": 3}, True),
        ("b1.w != 3", {"w": 4}, True),
        ("b1.w < 2.5", {"w": 2}, True),
        ("b1.w <= 2", {"w": 2}, True),
        ("b1.w > -1", {"w": -0.5}, True),
        ("b1.w >= 1e3", {"w": 999}, False),
        ('b1.t == "trolley 2"', {"t": "trolley 2"}, True),
        ("b1.t == trolley2", {"t": "trolley2"}, True),
        ('b1.t == "trolley2"', {"t": "trolley2"}, True),
        ('b1.t < "b"', {"t": "a"}, True),
        ("b1.t != trolley2", {"t": "shelf"}, True),
        ("b1.sealed == true", {"sealed": True}, True),
        ("b1.sealed == false", {"sealed": False}, True),
        ("b1.sealed != true", {"sealed": False}, True),
        ("b1.l == b1.m", {"l": [1, 2], "m": [1, 2]}, True),
    ],
)
def test_comparisons(text, world, expected):
    assert holds(text, {"b1": world}) is expected


@pytest.mark.parametrize(
    ("text", "world", "expected"),
    [
        # Values of kinds that do not order make an ordering comparison false...
        ('b1.w < 2', {"w": "3"}, False),
        ('b1.w >= 2', {"w": "3"}, False),
        ("b1.w < b1.v", {"w": {"a": 1}, "v": {"b": 2}}, False),
        ("b1.w > 0", {"w": [1]}, False),
        # ... while == and != compare as values of different kinds do.
        ('b1.w == 3', {"w": "3"}, False),
        ('b1.w != 3', {"w": "3"}, True),
        # JSON's true is no number: not 1, not ordered.
        ("b1.w == 1", {"w": True}, False),
        ("b1.w != 1", {"w": True}, True),
        ("b1.w == true", {"w": 1}, False),
        ("b1.w < 2", {"w": True}, False),
        ("b1.w > false", {"w": True}, False),
        ("b1.w == 0", {"w": False}, False),
    ],
)
def test_incomparable_values_are_false(text, world, expected):
    assert holds(text, {"b1": world}) is expected


# ---------------------------------------------------------------- nested values


def test_nested_lookups():
    world = {"b1": {"pose": {"position": {"z": 0.7}, "frame": "robot"}}, "cell": {"t2": {}}}
    assert holds("b1.pose.position.z > 0.5", world) is True
    assert holds('b1.pose.frame == "robot"', world) is True
    assert holds("b1.pose.position", world) is True
    assert holds("b1.pose.position.y", world) is False
    assert holds("b1.pose.position.y != 1", world) is False
    assert holds("b1.pose.frame.x", world) is False  # a string holds no attributes
    assert holds("cell.t2.free", world) is False
    assert holds("b1.pose.position.z > b2.pose.position.z", world) is False


def test_and_or_not():
    world = {"b1": {"a": True, "b": False}}
    assert holds("b1.a and not b1.b", world) is True
    assert holds("b1.a and b1.b and b1.a", world) is False
    assert holds("b1.b or b1.b or b1.a", world) is True
    assert holds("not (b1.a or b1.b)", world) is False
    assert holds("b1.b or not b1.c and b1.a", world) is True
    assert holds("true and not false", {}) is True


# ---------------------------------------------------------------- compiled for a schema


def test_a_compiled_condition_binds_parameters_by_position():
    c = CompiledCondition(parse_condition("Box.target == To and Box.n > N"), ("Box", "To", "N"))
    data = World({"b1": {"target": "trolley2", "n": 5}}).data
    assert c(data, ("b1", "trolley2", "3"), ("b1", "trolley2", 3)) is True
    assert c(data, ("b1", "shelf", "3"), ("b1", "shelf", 3)) is False
    assert c(data, ("b9", "trolley2", "3"), ("b9", "trolley2", 3)) is False


def test_what_a_condition_reads():
    c = compile_condition(parse_condition("Box.taken and b2.pose.z < Box.h or not Box.taken"),
                          ("Box",))
    assert c.reads(("b1",)) == [("b1", "taken"), ("b2", "pose"), ("b1", "h")]
    assert compile_condition(parse_condition("true")).constant is True
    assert compile_condition(parse_condition("b1.x")).constant is None


def test_missing_is_falsy_and_named():
    assert not MISSING and repr(MISSING) == "MISSING"


# ---------------------------------------------------------------- nothing is eval'd


def test_no_python_eval_anywhere_in_the_library():
    src = Path(htnexec.__file__).parent
    offenders = []
    for f in sorted(src.rglob("*.py")):
        for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"(?<![\w.])(eval|exec)\s*\(|__import__\s*\(|\bliteral_eval\b", line):
                offenders.append(f"{f.name}:{n}: {line.strip()}")
    assert offenders == []


@pytest.mark.parametrize(
    "text",
    ["__import__('os').system('true')", "b1.x == (lambda: 1)()", "b1.x if b1.y else b1.z",
     "b1.x + 1 > 2", "b1.items[0]", "b1.f()"],
)
def test_python_in_a_condition_is_a_syntax_error(text):
    with pytest.raises(SchemaSyntaxError):
        parse_condition(text)

"""``depal select`` at scale: the fast paths give exactly what the plain ones gave.

The pair finder, G's arrays, the pallet read straight from its bytes and the compact JSON
writer each replace a slower way of computing the same thing; each is checked against it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from depal.cli import _selection_json, main
from depal.errors import DataError, read_json
from depal.selection import geometry
from depal.selection.algorithm1 import select
from depal.selection.cases import Box
from depal.selection.generator import generate_pallet
from depal.selection.geometry import (
    OVERLAP_MIN,
    footprint_pair_chunks,
    overlapping_pair_chunks,
    touching_pair_chunks,
)
from depal.selection.graph import build_graph
from depal.selection.pallet import load_pallet, parse_pallet
from depal.selection.validation import pallet_problems

from .conftest import EXAMPLES
from .test_graph import DEEP

FIG5 = str(EXAMPLES / "fig5.json")


def unordered(chunks: object) -> list[tuple[int, int]]:
    return [(min(a, b), max(a, b)) for x, y in chunks  # type: ignore[attr-defined]
            for a, b in zip(x.tolist(), y.tolist(), strict=True)]


def touching(lo: np.ndarray, hi: np.ndarray) -> set[tuple[int, int]]:
    """By definition: every pair whose closed extents meet along every axis."""
    meet = np.all(np.maximum(lo[:, None], lo[None]) <= np.minimum(hi[:, None], hi[None]), axis=2)
    a, b = np.nonzero(np.triu(meet, 1))
    return set(zip(a.tolist(), b.tolist(), strict=True))


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 3), st.sampled_from([1 << 20, 64, 1]))
def test_touching_pairs_are_each_touching_pair_once(seed: int, k: int, chunk: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 150))
    step = rng.choice([0.05, 0.01])  # on a lattice: exact contacts
    lo = np.round(rng.uniform(0, 2, (n, k)) / step) * step
    size = np.round(rng.uniform(0.01, 0.5, (n, k)) / step) * step + rng.choice([0, 1e-3], (n, k))
    size[: n // 12] *= 10  # a few huge boxes among small ones
    hi = lo + size
    old = geometry.GRID_CHUNK
    geometry.GRID_CHUNK = chunk
    try:
        pairs = unordered(touching_pair_chunks(lo, hi))
        inner = unordered(overlapping_pair_chunks(lo, hi))
    finally:
        geometry.GRID_CHUNK = old
    assert len(pairs) == len(set(pairs)) and set(pairs) == touching(lo, hi)
    # the overlapping pairs are those sharing more than OVERLAP_MIN along every axis
    shared = np.minimum(hi[:, None], hi[None]) - np.maximum(lo[:, None], lo[None])
    a, b = np.nonzero(np.triu(np.all(shared > OVERLAP_MIN, axis=2), 1))
    assert len(inner) == len(set(inner))
    assert set(zip(a.tolist(), b.tolist(), strict=True)) == set(inner) <= set(pairs)
    if k > 1:  # strict along some axes, touching along the others
        mixed = unordered(overlapping_pair_chunks(lo, hi, [True] + [False] * (k - 1)))
        meet = (shared[..., 0] > OVERLAP_MIN) & np.all(shared[..., 1:] >= 0, axis=2)
        a, b = np.nonzero(np.triu(meet, 1))
        assert set(mixed) == set(zip(a.tolist(), b.tolist(), strict=True))


def test_footprint_pairs_are_remembered_only_when_complete() -> None:
    boxes = generate_pallet(3, DEEP).boxes
    lo, hi = geometry.extents(boxes)
    geometry._footprints = None
    first = next(iter(footprint_pair_chunks(lo, hi)))  # a caller that stops early
    assert geometry._footprints is None
    full = list(footprint_pair_chunks(lo, hi))
    assert geometry._footprints is not None and first[0].tolist() == full[0][0].tolist()
    again = list(footprint_pair_chunks(lo, hi))
    assert all(x is y for (x, _), (y, _) in zip(full, again, strict=True))
    assert not again[0][0].flags.writeable
    moved = hi.copy()
    moved[0, 0] += 1e-9  # other bounds, a fresh answer
    assert next(iter(footprint_pair_chunks(lo, moved)))[0] is not full[0][0]


def test_edges_added_to_networkx_are_seen_by_the_queries() -> None:
    graph = build_graph(load_pallet(FIG5).boxes)
    assert not graph.supports_another("b7")
    graph.graph.add_edge("b7", "b3", kind="rest")  # what the cell does for a case seen on top
    assert graph.supports_another("b7") and graph.resting_on("b7") == ["b3"]
    assert ("b7", "b3") in graph.edges() and "b3" in graph.blocking("b7")


def test_boxes_sharing_an_id_behave_as_before() -> None:
    boxes = list(load_pallet(FIG5).boxes)
    twin = boxes[6].model_copy(update={"center": (boxes[6].center[0], 0.9, boxes[6].center[2])})
    graph = build_graph([*boxes, twin])
    assert graph._nx is not None  # networkx merges them into one vertex, as it always did
    assert graph.graph.number_of_nodes() == len(boxes)


# --- reading the pallet ---------------------------------------------------------------------


def write_pallet(path: Path, boxes: list[Box]) -> Path:
    path.write_text(json.dumps({"boxes": [b.model_dump(exclude_none=True) for b in boxes]}))
    return path


def test_a_pallet_read_from_its_bytes_is_the_pallet_decoded_first(tmp_path: Path) -> None:
    boxes = [b.model_copy(update={"yaw": 1e-4 * (k % 3), "label_readable": k % 2 == 0})
             for k, b in enumerate(generate_pallet(5, DEEP).boxes)]
    path = write_pallet(tmp_path / "p.json", boxes)
    fast = load_pallet(path)
    careful = parse_pallet(read_json(path))
    assert fast == careful
    assert [b.model_dump() for b in fast.boxes] == [b.model_dump() for b in careful.boxes]


@pytest.mark.parametrize("text", [
    '{"boxes": [{"id": "b1", "size": [0.3, 0.3, NaN], "center": [1, 0, 0.1]}]}',
    '{"boxes": [{"id": "b1", "size": [0.3, 0.3, 1e400], "center": [1, 0, 0.1]}]}',
    '\ufeff{"boxes": [{"id": "b1", "size": [0.3, 0.3, 0.2], "center": [1, 0, 0.1]}]}',
    '{"boxes": [{"id": "b1", "size": [0.3, 0.3, 0.2], "center": [1, 0, 0.1]}]} trailing',
    '{"boxes": [{"id": "\\ud800", "size": [0.3, 0.3, 0.2], "center": [1, 0, 0.1]}]}',
    '{"boxes": [{"id": "b1", "size": [0.3, 0.3, 0.2], "center": [1, 0, 0.5]}]}',
    '{"boxes": [{"id": "b1", "size": [0.3, 0.3, 0.2], "center": [1, 0, 0.1], "x": 1}]}',
    '{"boxes": [{"id": "b1", "id": "b2", "size": [0.3, 0.3, 0.2], "center": [1, 0, 0.1]}]}',
    '[]',
])
def test_odd_files_read_as_the_careful_reader_reads_them(tmp_path: Path, text: str) -> None:
    path = tmp_path / "p.json"
    path.write_text(text, encoding="utf-8")
    try:
        expected: object = parse_pallet(read_json(path))
    except DataError as exc:
        expected = exc.problems
    try:
        got: object = load_pallet(path)
    except DataError as exc:
        got = exc.problems
    assert got == expected


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 12), st.integers(0, 12), st.integers(0, 6),
                          st.integers(1, 5), st.integers(1, 5), st.integers(1, 4),
                          st.sampled_from([0.0, 0.0, 0.001, -0.001, 0.4])), max_size=40))
def test_validation_finds_what_all_pairs_find(cells: list[tuple]) -> None:
    boxes = []
    for k, (x, y, z, sx, sy, sz, jitter) in enumerate(cells):
        size = (0.1 * sx, 0.1 * sy, 0.1 * sz)
        center = (0.1 * x + size[0] / 2 + jitter / 40, 0.1 * y + size[1] / 2,
                  0.1 * z + size[2] / 2 + (jitter if jitter != 0.4 else 0.0) / 10)
        boxes.append(Box(id=f"b{k}", size=size, center=center, yaw=jitter if k % 5 == 0 else 0))
    problems = pallet_problems(boxes)
    # all pairs, by the definitions of docs/selection.md
    lo, hi = geometry.extents(boxes)
    shared = np.minimum(hi[:, None], hi[None]) - np.maximum(lo[:, None], lo[None])
    footprint = (shared[..., 0] > OVERLAP_MIN) & (shared[..., 1] > OVERLAP_MIN)
    np.fill_diagonal(footprint, False)
    on = footprint & (np.abs(lo[:, None, 2] - hi[None, :, 2]) <= 0.01)
    floating = {boxes[i].id for i in range(len(boxes))
                if abs(lo[i, 2]) > 0.01 and not on[i].any() and lo[i, 2] >= -0.01}
    found = {p.split(":")[0].removeprefix("box ") for p in problems if "floats" in p}
    if not any("more than" in p for p in problems):  # not stopped at MAX_CLASHES
        assert found == floating


# --- the command's JSON ---------------------------------------------------------------------


def test_compact_json_is_json_dumps_of_the_contract() -> None:
    boxes = generate_pallet(2, DEEP).boxes
    result = select(boxes, {boxes[10].id: 0.8, boxes[-3].id: 0.4}, 0.5, evaluate_all=True)
    text = _selection_json(result)
    assert text == json.dumps(result.to_json(), separators=(",", ":"))
    edgeless = select(boxes[:1], (), 0.5)
    assert _selection_json(edgeless) == json.dumps(edgeless.to_json(), separators=(",", ":"))


def test_json_to_a_pipe_is_compact_and_the_same_data(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    boxes = generate_pallet(4, DEEP).boxes
    path = write_pallet(tmp_path / "p.json", boxes)
    argv = ["select", "--pallet", str(path), "--request", f"{boxes[7].id}:0.8", "--w", "0.3"]
    expected = select(boxes, {boxes[7].id: 0.8}, 0.3, evaluate_all=True).to_json()
    done = subprocess.run([sys.executable, "-m", "depal.cli", *argv, "--json", "-"],
                          capture_output=True, text=True, check=True)
    assert done.stdout.count("\n") == 1  # one line: compact
    assert json.loads(done.stdout) == json.loads(json.dumps(expected))
    assert main([*argv, "--json"]) == 0  # no file: stdout too
    assert json.loads(capsys.readouterr().out) == json.loads(done.stdout)
    assert main([*argv, "--json", "-", "--pretty"]) == 0
    pretty = capsys.readouterr().out
    assert pretty == json.dumps(expected, indent=2) + "\n"
    assert main([*argv, "--json", str(tmp_path / "out.json")]) == 0
    assert json.loads((tmp_path / "out.json").read_text()) == json.loads(done.stdout)


def test_pretty_needs_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["select", "--pallet", FIG5, "--pretty"]) == 2
    assert "--pretty: only with --json" in capsys.readouterr().err

"""Every field of a pallet, manifest, request and catalogue is bounded, and refused beyond
with one line per problem before anything is computed or written (docs/selection.md,
"Bounds"); within the bounds no numpy arithmetic overflows or warns."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from depal.cli import main
from depal.errors import DataError
from depal.logistics.database import LogisticsDB, LogisticsError
from depal.selection import limits
from depal.selection.cases import Box, make_requests
from depal.selection.geometry import grid_pairs
from depal.selection.pallet import Pallet, parse_pallet
from depal.selection.validation import MAX_CLASHES

SRC = Path(__file__).resolve().parents[2] / "src"


def case(box_id: str = "b1", x: float = 1.2, y: float = 0.0, z: float = 0.1,
         size: tuple[float, float, float] = (0.3, 0.3, 0.2), **fields: object) -> dict:
    return {"id": box_id, "size": list(size), "center": [x, y, z], **fields}


def grid_of(n: int) -> list[dict]:
    """``n`` cases standing side by side and in layers on the pallet: a plausible load."""
    return [case(f"c{k}", x=0.925 + 0.05 * (k % 16), y=-0.775 + 0.05 * (k // 16 % 32),
                 z=0.025 + 0.05 * (k // 512), size=(0.045, 0.045, 0.05)) for k in range(n)]


def write(tmp_path: Path, boxes: list[dict], name: str = "PALLET.json") -> str:
    path = tmp_path / name
    path.write_text(json.dumps({"boxes": boxes}))
    return str(path)


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def depal(*argv: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``depal`` in its own process, every RuntimeWarning shown (none may reach stderr)."""
    env = {**os.environ, "PYTHONPATH": str(SRC), "PYTHONWARNINGS": "always::RuntimeWarning"}
    return subprocess.run([sys.executable, "-m", "depal.cli", *argv], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=300)


def refused(capsys: pytest.CaptureFixture[str], path: str) -> list[str]:
    code, out, err = run(capsys, "select", "--pallet", path)
    assert code == 1 and out == ""
    return err.splitlines()


# -- the holes of the issue, one by one ------------------------------------------------------


def test_a_100000_character_barcode_is_refused_fast_in_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = write(tmp_path, [case(barcode="8" * 100_000)])
    start = time.perf_counter()
    lines = refused(capsys, path)
    assert time.perf_counter() - start < 5
    assert lines == [f"{path}: box b1: barcode must be at most 64 characters"]


@pytest.mark.parametrize("side", [3000.0, 100_000.0])
def test_a_kilometre_case_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, side: float
) -> None:
    path = write(tmp_path, [case(size=(side, 0.3, 0.2))])
    assert refused(capsys, path) == [f"{path}: box b1: size[0] must be <= 1.6"]


def test_1e308_among_99_plausible_cases_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    boxes = [*grid_of(99), case("huge", x=2.5, y=2.0, size=(1e308, 0.3, 0.2))]
    path = write(tmp_path, boxes)
    assert refused(capsys, path) == [f"{path}: box huge: size[0] must be <= 1.6"]


def test_a_case_at_x_1e300_is_refused(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = write(tmp_path, [case(x=1e300)])
    assert refused(capsys, path) == [f"{path}: box b1: center[0] must be <= 3"]


def test_10001_cases_are_refused_in_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = write(tmp_path, grid_of(10_001))
    assert refused(capsys, path) == [
        f"{path}: pallet: 10,001 cases, more than the 10,000 a pallet holds"]
    boxes = [Box(id=f"c{k}", size=(0.1, 0.1, 0.1), center=(1.0, 0.0, 0.05))
             for k in range(10_001)]
    with pytest.raises(ValidationError, match="at most 10000 items"):  # the model says so too
        Pallet(boxes=boxes)


def test_10000_cases_are_accepted() -> None:
    assert len(parse_pallet({"boxes": grid_of(10_000)}).boxes) == 10_000


def test_a_case_over_the_payload_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = write(tmp_path, [case(weight=60.5), case("b2", x=1.6, weight=0), case("b3", x=0.5,
                                                                              weight=60)])
    assert refused(capsys, path) == [f"{path}: box b1: weight must be <= 60",
                                     f"{path}: box b2: weight must be > 0"]


def test_an_id_with_a_newline_is_refused_in_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = write(tmp_path, [case("b\n1"), case("b2", x=1.6, barcode="80\t01")])
    assert refused(capsys, path) == [
        f"{path}: box #1: id must be printable text (no control characters such as newlines)",
        f"{path}: box b2: barcode must be printable text (no control characters such as "
        "newlines)",
    ]


def test_every_field_is_bounded(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = write(tmp_path, [
        case("x" * 65),
        case("b2", x=-2.5, y=2.6, z=2.6),
        case("b3", x=1.6, size=(0.005, 1.7, 2.6), yaw=7.0),
        case("", x=0.5),
    ])
    assert [line.removeprefix(f"{path}: ") for line in refused(capsys, path)] == [
        "box #1: id must be at most 64 characters",
        "box b2: center[0] must be >= -2",
        "box b2: center[1] must be <= 2.5",
        "box b2: center[2] must be <= 2.5",
        "box b3: size[0] must be at least 0.01 m",
        "box b3: size[1] must be <= 1.6",
        "box b3: size[2] must be <= 2.5",
        "box b3: yaw must be <= 6.28319",
        "box #4: id must not be empty",
    ]


def test_requests_are_bounded(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = write(tmp_path, [case()])
    for priority in ("nan", "inf", "-0.1", "1.5"):
        code, _, err = run(capsys, "select", "--pallet", path, "--request", f"b1:{priority}")
        assert code == 1 and err == f"request b1: priority {float(priority)!r} must be in [0, 1]\n"
    with pytest.raises(DataError) as caught:
        make_requests([("b\n1", 0.5), ("y" * 65, 0.5)])
    assert caught.value.problems == [
        "request #1: box must be printable text (no control characters such as newlines)",
        "request #2: box must be at most 64 characters"]


def test_every_reader_uses_the_same_validation(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = write(tmp_path, [case(size=(3000.0, 0.3, 0.2))])
    line = f"{path}: box b1: size[0] must be <= 1.6"
    db = str(tmp_path / "db.sqlite")
    assert run(capsys, "db", "init", "--db", db)[0] == 0
    for argv in (["select", "--pallet", path], ["experiment", "case2", "--pallet", path],
                 ["db", "import-manifest", path, "--db", db], ["run", "--pallet", path]):
        code, out, err = run(capsys, *argv)
        assert (code, err.splitlines()) == (1, [line]), argv


def test_generated_pallets_read_back(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    for seed in range(5):
        out = str(tmp_path / f"gen{seed}.json")
        assert run(capsys, "generate", "--seed", str(seed), "--height", "1.8", "--out", out)[0] == 0
        assert run(capsys, "select", "--pallet", out, "--json")[0] == 0


# -- nothing is written on refusal ------------------------------------------------------------


def _files(db: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(db.parent.glob(db.name + "*"))}


def test_a_refused_manifest_writes_nothing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    db = tmp_path / "depal.sqlite"
    good = write(tmp_path, [case(barcode="8001234567804")], "good.json")
    assert run(capsys, "db", "init", "--db", str(db))[0] == 0
    assert run(capsys, "db", "import-manifest", good, "--db", str(db))[0] == 0
    before = _files(db)
    bad = [
        [case("b1", barcode="8" * 100_000)],
        [case("b1", size=(3000.0, 0.3, 0.2))],
        [*grid_of(99), case("huge", x=2.5, y=2.0, size=(1e308, 0.3, 0.2))],
        grid_of(10_001),
        [case("b\n1")],
        [case(weight=61.0)],
    ]
    for k, boxes in enumerate(bad):
        path = write(tmp_path, boxes, f"bad{k}.json")
        code, out, err = run(capsys, "db", "import-manifest", path, "--db", str(db), "--replace")
        assert code == 1 and out == "" and len(err.splitlines()) == 1, err[:200]
    code, _, err = run(capsys, "request", "b\n1", "--priority", "0.5", "--db", str(db))
    assert code == 1 and len(err.splitlines()) == 1
    assert _files(db) == before  # the same bytes: no transaction was even begun


def test_product_for_a_long_barcode_is_linear(tmp_path: Path) -> None:
    with LogisticsDB() as db:
        db.load_catalogue()
        start = time.perf_counter()
        assert db.target_for("8001234567804" + "9" * 1_000_000) == "trolley1/2"
        assert db.product_for("x" * 1_000_000) is None
        assert time.perf_counter() - start < 1
        with pytest.raises(LogisticsError, match="printable text of 1 to 64 characters"):
            db.request("z" * 100_000, 0.5)


def test_catalogue_fields_are_bounded(tmp_path: Path) -> None:
    bad = tmp_path / "products.json"
    bad.write_text(json.dumps({"products": [
        {"barcode_prefix": "40", "name": "milk\nbread", "location": "trolley1/2"},
        {"barcode_prefix": "41", "location": "t" * 100 + "/2"},
        {"barcode_prefix": "4" * 15, "location": "trolley1/2"},
    ]}))
    with LogisticsDB() as db, pytest.raises(DataError) as caught:
        db.load_catalogue(bad)
    assert caught.value.problems == [
        "product #1: name 'milk\\nbread' must be printable text (no control characters such "
        "as newlines)",
        "product #2: location must be at most 64 characters",
        "product #3: barcode_prefix '444444444444444' must be digits only",
    ]
    nan = tmp_path / "nan.json"
    nan.write_text('{"products": [{"barcode_prefix": NaN, "location": "trolley1/2"}]}')
    with LogisticsDB() as db, pytest.raises(DataError, match="NaN is not a JSON number"):
        db.load_catalogue(nan)


# -- the numbers come from the cell ---------------------------------------------------------


def test_the_bounds_are_the_cells() -> None:
    from depal.cell.layout import load_layout

    layout = load_layout()
    assert max(layout.pallet.size[:2]) == limits.MAX_SIDE
    assert tuple(layout.cell.x) == limits.CELL_X and tuple(layout.cell.y) == limits.CELL_Y
    assert layout.floor_z == limits.CELL_Z[0]
    beams = {c.beam_z for c in (layout.camera, *layout.extra_cameras)}
    assert beams == {limits.MAX_HEIGHT} == {limits.CELL_Z[1]}
    assert layout.robot.payload_kg == limits.MAX_WEIGHT
    assert pytest.approx(2 * math.pi) == limits.MAX_YAW


# -- the overlap grid: bounded memory, no overflow, the same pairs --------------------------


def _touching(lo: np.ndarray, hi: np.ndarray) -> set[tuple[int, int]]:
    n = len(lo)
    return {(a, b) for a in range(n) for b in range(n)
            if a != b and np.all(np.maximum(lo[a], lo[b]) <= np.minimum(hi[a], hi[b]))}


@pytest.mark.parametrize(("seed", "chunk"), [(0, 1 << 20), (1, 1 << 20), (2, 7), (3, 1), (4, 64)])
def test_grid_pairs_are_exactly_the_touching_ones(
    seed: int, chunk: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("depal.selection.geometry.GRID_CHUNK", chunk)  # pairs a part at a time
    rng = np.random.default_rng(seed)
    n = 120
    lo = np.column_stack([rng.uniform(-2, 3, n), rng.uniform(-2.5, 2.5, n)])
    side = np.where(rng.random((n, 1)) < 0.1, 1.6, 0.01)  # a few huge among tiny ones
    hi = lo + side * rng.uniform(0.5, 1.0, (n, 2))
    a, b = grid_pairs(lo, hi)
    pairs = list(zip(a.tolist(), b.tolist(), strict=True))
    assert len(pairs) == len(set(pairs))
    assert set(pairs) == _touching(lo, hi)


def test_the_extremes_of_the_bounds_neither_warn_nor_overflow(tmp_path: Path) -> None:
    extreme = [
        case("lo", x=-2.0, y=-2.5, z=0.005, size=(0.01, 0.01, 0.01), yaw=-limits.MAX_YAW,
             weight=1e-9),
        case("hi", x=3.0, y=2.5, z=1.25, size=(1.6, 1.6, 2.5), yaw=limits.MAX_YAW, weight=60),
        case("mid", x=0.5, y=0.0, z=0.005, size=(1.6, 0.01, 0.01), yaw=math.pi / 4,
             barcode="9" * 64),
        case("x" * 64, x=0.5, y=1.0, z=1.25, size=(0.01, 1.6, 2.5), yaw=1e-300, barcode=""),
    ]
    for name, boxes in (("extreme", extreme), ("empty", []), ("one", extreme[:1]),
                        ("full", grid_of(10_000))):
        path = write(tmp_path, boxes, f"{name}.json")
        done = depal("select", "--pallet", path)
        assert (done.returncode, done.stderr) == (0, ""), name
        done = depal("select", "--pallet", path, "--json")
        assert (done.returncode, done.stderr) == (0, ""), name


def test_a_heap_of_10000_cases_in_one_place_is_refused_quickly(tmp_path: Path) -> None:
    path = write(tmp_path, [case(f"c{k}") for k in range(10_000)])
    start = time.perf_counter()
    done = depal("select", "--pallet", path)
    assert time.perf_counter() - start < 60
    lines = done.stderr.splitlines()
    assert done.returncode == 1 and len(lines) == MAX_CLASHES + 1
    assert all("interpenetrates" in line for line in lines[:-1])
    assert lines[-1] == (f"{path}: pallet: more than {MAX_CLASHES} pairs of cases "
                         "interpenetrate; the rest are not listed")
    assert "Warning" not in done.stderr

"""The logistics database (docs/logistics.md): API, db show's JSON, refusals, WAL, two processes."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from depal.cli import main
from depal.errors import DataError, DepalError
from depal.logistics.database import SCHEMA_VERSION, LogisticsDB, LogisticsError
from depal.selection.cases import Box
from depal.selection.generator import generate_pallet
from depal.selection.pallet import Pallet, load_pallet

from .conftest import EXAMPLES

CASE2 = EXAMPLES / "case2.json"
FIG5 = EXAMPLES / "fig5.json"
SRC = Path(__file__).resolve().parents[2] / "src"


def _box(box_id: str, x: float, barcode: str | None = None, z: float = 0.1) -> Box:
    return Box(id=box_id, barcode=barcode, size=(0.3, 0.3, 0.2), center=(x, 0.0, z), weight=4.0)


@pytest.fixture
def db() -> Iterator[LogisticsDB]:
    """An in-memory database with the default catalogue and the case-2 line recorded."""
    with LogisticsDB() as database:
        database.load_catalogue()
        database.import_manifest(load_pallet(CASE2))
        yield database


@pytest.fixture
def db_file(tmp_path: Path) -> Path:
    path = tmp_path / "depal.sqlite"
    with LogisticsDB(path) as database:
        database.load_catalogue()
        database.import_manifest(load_pallet(CASE2))
    return path


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(SRC)}


# -- products ------------------------------------------------------------------------------


def test_catalogue_longest_prefix_wins(db: LogisticsDB) -> None:
    # 8001234567804 is a product of its own; 8001… otherwise is the pasta department
    assert db.target_for("8001234567804") == "trolley1/2"
    assert db.target_for("8001999999999") == "trolley2/2"
    assert db.product_for("8001234567804").name.startswith("spaghetti")  # type: ignore[union-attr]
    assert db.target_for("4006381333931") is None
    assert db.target_for("") is None


def test_catalogue_covers_example_and_generated_pallets(db: LogisticsDB) -> None:
    barcodes = [b.barcode for path in sorted(EXAMPLES.glob("*.json")) for b in load_pallet(path).boxes]
    barcodes += [b.barcode for seed in range(30) for b in generate_pallet(seed).boxes]
    assert len(barcodes) > 1000
    missing = [code for code in barcodes if code is None or db.target_for(code) is None]
    assert missing == []


def test_catalogue_targets_only_reachable_compartments() -> None:
    pytest.importorskip("pybullet")
    from depal.cell import load_layout

    data = json.loads((SRC / "depal" / "data" / "products.json").read_text(encoding="utf-8"))
    locations = {p["location"] for p in data["products"]}
    compartments = load_layout().compartments()
    top = {name for name, comp in compartments.items() if comp.open_top}  # the top level
    assert locations <= top
    assert locations == top  # and every reachable compartment is used


def test_load_catalogue_counts_and_bad_files(tmp_path: Path) -> None:
    site = tmp_path / "products.json"
    site.write_text(json.dumps({"products": [
        {"barcode_prefix": "4006", "name": "imported", "location": "trolley3/2"},
    ]}))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"products": [
        {"barcode_prefix": "40a6", "location": "trolley3/2"},
        {"barcode_prefix": "4007", "location": "trolley 3"},
        {"barcode_prefix": "4008"},
        {"barcode_prefix": "4009", "location": "shelf1/3"},
        {"barcode_prefix": "4009", "location": "shelf1/4"},
    ]}))
    with LogisticsDB() as db:
        assert db.load_catalogue() == 27
        assert db.load_catalogue(site) == 1
        assert db.product_count() == 28  # a site's lines add to the default ones
        assert db.target_for("4006381333931") == "trolley3/2"
        with pytest.raises(DataError) as error:
            db.load_catalogue(bad)
        assert error.value.problems == [
            "product #1: barcode_prefix '40a6' must be digits only",
            "product #2: location 'trolley 3' must be like 'trolley2/2'",
            "product #3: missing field 'location'",
        ]
        (tmp_path / "dup.json").write_text(json.dumps({"products": json.loads(bad.read_text())["products"][3:]}))
        with pytest.raises(DataError, match=r"product #2: barcode_prefix 4009 is already product #1"):
            db.load_catalogue(tmp_path / "dup.json")
        with pytest.raises(DataError, match="cannot read"):
            db.load_catalogue(tmp_path / "none.json")
        assert db.product_count() == 28  # refused files load nothing


# -- the manifest ----------------------------------------------------------------------------


def test_manifest_round_trip_and_warnings() -> None:
    pallet = Pallet(boxes=[
        _box("a", 1.0, "8001234567804"),
        Box(id="b", barcode="4006381333931", size=(0.3, 0.2, 0.1), center=(1.5, 0.2, 0.05),
            yaw=0.3),
        _box("c", 2.0),
    ])
    with LogisticsDB() as db:
        db.load_catalogue()
        with pytest.raises(LogisticsError, match="no pallet recorded"):
            db.manifest()
        warnings = db.import_manifest(pallet)
        assert warnings == [
            "box b: barcode 4006381333931 has no product (no target)",
            "box c: no barcode, so no target location",
        ]
        assert db.manifest() == pallet
        assert db.pending() == ["a", "b", "c"]
        assert db.import_manifest(pallet) == warnings  # the same pallet again: no change
        assert db.manifest() == pallet


def test_a_different_pallet_needs_replace(db: LogisticsDB) -> None:
    fig5 = load_pallet(FIG5)
    db.request("b1", 0.5)
    with pytest.raises(LogisticsError, match=r"another pallet is recorded \(10 cases, 0 stored, 1 requests\)"):
        db.import_manifest(fig5)
    assert len(db.manifest().boxes) == 10
    db.set_run(status="finished")
    db.record_stored("b2", "8001234567811", "trolley1/2", 3.0)
    db.import_manifest(fig5, replace=True)
    assert db.manifest() == fig5
    assert db.show() == {"stored": [], "requests": [], "pending": fig5.ids()}
    assert db.run_info() == {}
    # nothing requested or stored yet: a new pallet simply takes the old one's place
    db.import_manifest(load_pallet(CASE2))
    assert len(db.pending()) == 10


def test_an_empty_pallet_is_refused() -> None:
    with LogisticsDB() as db, pytest.raises(LogisticsError, match="no cases"):
        db.import_manifest(Pallet(boxes=[]))


# -- requests --------------------------------------------------------------------------------


def test_request_by_id_and_by_barcode(db: LogisticsDB) -> None:
    assert db.request("b3", 0.4) == "b3"
    assert db.request("8001234567866", 0.7, made=2.5) == "b7"
    assert db.open_requests() == {"b3": 0.4, "b7": 0.7}
    assert db.show()["requests"] == [
        {"box": "b3", "priority": 0.4, "made": None, "met": None},
        {"box": "b7", "priority": 0.7, "made": 2.5, "met": None},
    ]


def test_barcode_prefers_a_case_not_stored_nor_requested() -> None:
    same = "8001234567804"
    pallet = Pallet(boxes=[_box(f"c{k}", 1.0 + 0.4 * k, same) for k in range(3)])
    with LogisticsDB() as db:
        db.import_manifest(pallet)
        db.record_stored("c0", same, "trolley1/2", 1.0)
        assert db.request(same, 0.3) == "c1"
        assert db.request(same, 0.3) == "c2"
        assert db.request(same, 0.9) == "c1"  # every free case requested: the first one
        assert db.open_requests() == {"c1": 0.9, "c2": 0.3}
        db.record_stored("c1", same, "trolley1/2", 2.0)
        db.record_stored("c2", same, "trolley1/2", 3.0)
        with pytest.raises(LogisticsError) as error:
            db.request(same, 0.3)
        assert str(error.value) == f"barcode {same}: all its 3 cases (c0, c1, c2) are stored"


@pytest.mark.parametrize(
    ("asked", "priority", "message"),
    [
        ("b99", 0.5, "box b99: not on the pallet (no case has this id or barcode)"),
        ("b1", 1.5, "request b1: priority 1.5 must be in [0, 1]"),
        ("b1", -0.1, "request b1: priority -0.1 must be in [0, 1]"),
        ("b1", float("nan"), "request b1: priority nan must be in [0, 1]"),
        ("b6", 0.5, "box b6: already stored in trolley5/2 at 5.2 s"),
        ("8001234567859", 0.5,
         "barcode 8001234567859: its case b6 is already stored in trolley5/2 at 5.2 s"),
    ],
)
def test_request_refusals(db: LogisticsDB, asked: str, priority: float, message: str) -> None:
    db.record_stored("b6", "8001234567859", "trolley5/2", 5.2)
    with pytest.raises(LogisticsError) as error:
        db.request(asked, priority)
    assert str(error.value) == message
    assert isinstance(error.value, DepalError)
    assert db.show()["requests"] == []


def test_request_needs_a_pallet_and_a_sane_time(db: LogisticsDB) -> None:
    with LogisticsDB() as empty, pytest.raises(LogisticsError, match="no pallet recorded"):
        empty.request("b1", 0.5)
    with pytest.raises(LogisticsError, match="made: -1 must be a time >= 0 s"):
        db.request("b1", 0.5, made=-1)


def test_open_requests_max_priority_not_met_not_stored(db: LogisticsDB) -> None:
    db.request("b1", 0.2)
    db.request("b1", 0.6)
    db.request("b2", 0.5)
    db.request("b4", 1.0)
    db.meet_request("b2", 4.0)
    db.record_stored("b4", "8001234567835", "trolley4/2", 6.0)
    assert db.open_requests() == {"b1": 0.6}


def test_stamp_and_meet(db: LogisticsDB) -> None:
    db.request("b1", 0.2)
    db.request("b2", 0.3, made=1.0)
    db.stamp_requests(2.5)
    db.request("b3", 0.4)
    db.meet_request("b3", 7.0)  # met before the run saw it: made = met
    db.meet_request("b9", 7.0)  # nothing open for b9: nothing to do
    assert [(r["box"], r["made"], r["met"]) for r in db.show()["requests"]] == [
        ("b1", 2.5, None), ("b2", 1.0, None), ("b3", 7.0, 7.0),
    ]


# -- the store log ---------------------------------------------------------------------------


def test_record_stored_is_once_per_case_and_meets_requests(db: LogisticsDB) -> None:
    db.request("b1", 0.2, made=3.1)
    db.record_stored("b1", "8001234567804", "trolley1/2", 19.8)
    db.record_stored("b1", "8001234567804", "trolley3/2", 30.0)  # a resumed run repeats it
    db.meet_request("b1", 40.0)
    view = db.show()
    assert view["stored"] == [
        {"id": "b1", "barcode": "8001234567804", "location": "trolley1/2", "time": 19.8}
    ]
    assert view["requests"] == [{"box": "b1", "priority": 0.2, "made": 3.1, "met": 19.8}]
    assert db.stored_ids() == {"b1"}
    assert "b1" not in db.pending()
    with pytest.raises(LogisticsError, match="box b42: not on the pallet"):
        db.record_stored("b42", "8001234567804", "trolley1/2", 20.0)


def test_pending_keeps_manifest_order(db: LogisticsDB) -> None:
    for k, box in enumerate(["b7", "b2", "b10"]):
        db.record_stored(box, None, "shelf1/3", float(k))  # type: ignore[arg-type]
    assert db.pending() == ["b1", "b3", "b4", "b5", "b6", "b8", "b9"]
    assert [r["id"] for r in db.show()["stored"]] == ["b7", "b2", "b10"]  # first stored first


def test_show_is_exactly_the_section_7_json(db: LogisticsDB) -> None:
    db.request("b1", 0.2, made=3.1)
    db.record_stored("b3", "8001234567828", "trolley4/2", 12.4)
    db.record_stored("b1", "8001234567804", "trolley1/2", 19.8)
    view = db.show()
    assert list(view) == ["stored", "requests", "pending"]
    assert view == {
        "stored": [
            {"id": "b3", "barcode": "8001234567828", "location": "trolley4/2", "time": 12.4},
            {"id": "b1", "barcode": "8001234567804", "location": "trolley1/2", "time": 19.8},
        ],
        "requests": [{"box": "b1", "priority": 0.2, "made": 3.1, "met": 19.8}],
        "pending": ["b2", "b4", "b5", "b6", "b7", "b8", "b9", "b10"],
    }
    assert json.loads(json.dumps(view)) == view


def test_run_table(db: LogisticsDB) -> None:
    assert db.run_info() == {}
    db.set_run(seed=7, speed=0.04, pallet="examples/pallets/case2.json", status="running")
    db.set_run(status="finished", boxes=None)
    assert db.run_info() == {
        "seed": 7, "speed": 0.04, "pallet": "examples/pallets/case2.json",
        "status": "finished", "boxes": None,
    }
    with pytest.raises(TypeError):
        db.set_run(seed=[1])  # type: ignore[arg-type]


# -- the file: WAL, resume, a second connection, a second process ---------------------------


def test_file_is_wal_and_resumes_from_the_db_alone(db_file: Path) -> None:
    with LogisticsDB(db_file) as db:
        db.set_run(seed=3, speed=1.0, pallet="case2", status="running")
        db.record_stored("b6", "8001234567859", "trolley5/2", 5.2)
        db.request("b1", 0.2)
        assert db._conn.execute("PRAGMA busy_timeout").fetchone()[0] == 10000
    raw = sqlite3.connect(db_file)
    assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert raw.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    raw.close()
    with LogisticsDB(db_file) as db:  # a new process after a crash: everything is there
        assert db.manifest() == load_pallet(CASE2)
        assert db.run_info()["status"] == "running"
        assert db.stored_ids() == {"b6"}
        assert db.open_requests() == {"b1": 0.2}
        assert db.pending()[0] == "b1"


def test_opening_without_create_and_bad_files(tmp_path: Path) -> None:
    missing = tmp_path / "none.sqlite"
    with pytest.raises(LogisticsError, match="no such database"):
        LogisticsDB(missing, create=False)
    assert not missing.exists()
    junk = tmp_path / "junk.sqlite"
    junk.write_text("not a database, just text" * 100)
    with pytest.raises(LogisticsError, match="not a depal database"):
        LogisticsDB(junk)
    newer = tmp_path / "newer.sqlite"
    raw = sqlite3.connect(newer)
    raw.execute("PRAGMA user_version = 99")
    raw.close()
    with pytest.raises(LogisticsError, match="made by a newer depal"):
        LogisticsDB(newer)


def test_a_second_connection_writes_while_the_first_reads_and_writes(db_file: Path) -> None:
    run, clerk = LogisticsDB(db_file), LogisticsDB(db_file)
    try:
        assert run.open_requests() == {}
        clerk.request("b5", 0.9)
        assert run.open_requests() == {"b5": 0.9}  # seen at once, no reopening
        # the run holds a write transaction; the clerk's request waits for it, then lands
        raw = sqlite3.connect(db_file, isolation_level=None)
        raw.execute("BEGIN IMMEDIATE")
        raw.execute("INSERT INTO stored (box, barcode, location, time) VALUES ('b2', NULL, 'x/1', 1)")
        done = threading.Event()
        worker = threading.Thread(target=lambda: (clerk.request("b4", 0.3), done.set()))
        worker.start()
        time.sleep(0.2)
        assert not done.is_set()
        assert run.stored_ids() == set()  # readers see the last commit, not the open write
        raw.execute("COMMIT")
        worker.join(5)
        assert done.is_set()
        assert run.open_requests() == {"b5": 0.9, "b4": 0.3}
        assert run.stored_ids() == {"b2"}
        raw.close()
    finally:
        run.close()
        clerk.close()


def test_a_writer_gives_up_after_the_timeout(db_file: Path) -> None:
    raw = sqlite3.connect(db_file, isolation_level=None)
    raw.execute("BEGIN IMMEDIATE")
    try:
        with LogisticsDB(db_file, timeout=0.1) as clerk:
            with pytest.raises(LogisticsError, match="the database is busy"):
                clerk.request("b1", 0.5)
            assert clerk.open_requests() == {}  # still readable
    finally:
        raw.execute("ROLLBACK")
        raw.close()


def test_depal_request_from_another_process_during_a_run(db_file: Path) -> None:
    with LogisticsDB(db_file) as run:
        run.set_run(status="running")
        run.record_stored("b6", "8001234567859", "trolley5/2", 5.2)
        assert run.open_requests() == {}
        result = subprocess.run(
            [sys.executable, "-m", "depal.cli", "request", "8001234567804", "--priority", "0.8",
             "--db", str(db_file)],
            capture_output=True, text=True, env=_env(), timeout=60,
        )
        assert (result.returncode, result.stderr) == (0, "")
        assert result.stdout == f"{db_file}: requested b1 (barcode 8001234567804) with priority 0.8\n"
        assert run.open_requests() == {"b1": 0.8}
        run.stamp_requests(6.0)
        assert run.show()["requests"] == [{"box": "b1", "priority": 0.8, "made": 6.0, "met": None}]


def test_a_killed_run_loses_nothing_it_recorded(db_file: Path) -> None:
    script = (
        "import sys, time\n"
        "from depal.logistics import LogisticsDB\n"
        "db = LogisticsDB(sys.argv[1])\n"
        "db.record_stored('b6', '8001234567859', 'trolley5/2', 5.2)\n"
        "db.meet_request('b1', 5.0)\n"
        "print('recorded', flush=True)\n"
        "time.sleep(60)\n"
    )
    with LogisticsDB(db_file) as db:
        db.request("b1", 0.5, made=1.0)
    child = subprocess.Popen(
        [sys.executable, "-c", script, str(db_file)], stdout=subprocess.PIPE, text=True, env=_env()
    )
    try:
        assert child.stdout is not None
        assert child.stdout.readline() == "recorded\n"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(10)
    with LogisticsDB(db_file) as db:
        assert db.show()["stored"] == [
            {"id": "b6", "barcode": "8001234567859", "location": "trolley5/2", "time": 5.2}
        ]
        assert db.show()["requests"] == [{"box": "b1", "priority": 0.5, "made": 1.0, "met": 5.0}]


# -- the commands ----------------------------------------------------------------------------


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_init_import_request_show(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # --db defaults to depal.sqlite here
    code, out, _ = run_cli(capsys, "db", "init")
    assert (code, out) == (0, "depal.sqlite: ready; 27 products loaded from the default "
                              "catalogue (27 in all)\n")
    assert (tmp_path / "depal.sqlite").is_file()
    code, out, err = run_cli(capsys, "db", "import-manifest", str(CASE2))
    assert code == 0 and err == ""
    assert out == (f"depal.sqlite: pallet of 10 cases from {CASE2} recorded "
                   "(10 pending, 0 without a target)\n")
    code, out, _ = run_cli(capsys, "request", "b1", "--priority", "0.2")
    assert (code, out) == (0, "depal.sqlite: requested b1 with priority 0.2\n")
    code, out, _ = run_cli(capsys, "db", "show", "--json")
    assert code == 0
    with LogisticsDB("depal.sqlite") as db:
        assert json.loads(out) == db.show()
    assert json.loads(out)["requests"] == [{"box": "b1", "priority": 0.2, "made": None, "met": None}]
    code, out, _ = run_cli(capsys, "db", "show")
    assert code == 0
    assert "depal.sqlite: 0 of 10 cases stored" in out
    assert "│ b1  │      0.2 │ not yet seen │    open │" in out
    assert "pending (10): b1→trolley1/2  b2→trolley1/2" in out


def test_cli_refusals_are_one_line_exit_1(capsys: pytest.CaptureFixture[str], db_file: Path) -> None:
    with LogisticsDB(db_file) as db:
        db.record_stored("b6", "8001234567859", "trolley5/2", 5.2)
    cases = [
        (["b99", "--priority", "0.5"], "box b99: not on the pallet (no case has this id or barcode)"),
        (["b6", "--priority", "0.5"], "box b6: already stored in trolley5/2 at 5.2 s"),
        (["b1", "--priority", "1.5"], "request b1: priority 1.5 must be in [0, 1]"),
    ]
    for argv, why in cases:
        code, out, err = run_cli(capsys, "request", *argv, "--db", str(db_file))
        assert (code, out, err) == (1, "", f"{db_file}: {why}\n")


def test_cli_missing_or_bad_database(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    missing = tmp_path / "none.sqlite"
    for argv in (["request", "b1", "--priority", "0.5"], ["db", "show"],
                 ["db", "import-manifest", str(CASE2)]):
        code, out, err = run_cli(capsys, *argv, "--db", str(missing))
        assert code == 1
        assert err == (f"{missing}: no such database (create it with "
                       f"'depal db init --db {missing}')\n")
    assert not missing.exists()  # never an empty new database
    junk = tmp_path / "junk.sqlite"
    junk.write_text("hello" * 200)
    code, _, err = run_cli(capsys, "db", "show", "--db", str(junk))
    assert code == 1 and err.startswith(f"{junk}: not a depal database") and err.count("\n") == 1


def test_cli_bad_manifest_and_warnings(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, db_file: Path
) -> None:
    bad = tmp_path / "PALLET.json"
    bad.write_text(json.dumps({"boxes": [{"id": "b3", "size": [0.4, 0.3, 0], "center": [1, 0, 0.1]}]}))
    code, out, err = run_cli(capsys, "db", "import-manifest", str(bad), "--db", str(db_file))
    assert (code, out, err) == (1, "", f"{bad}: box b3: size[2] must be > 0\n")
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"boxes": [
        {"id": "x1", "barcode": "4006381333931", "size": [0.4, 0.3, 0.2], "center": [1, 0, 0.1]},
        {"id": "x2", "size": [0.4, 0.3, 0.2], "center": [1, 0, 0.3]},
    ]}))
    with LogisticsDB(db_file) as db:
        db.request("b1", 0.5)
    code, _, err = run_cli(capsys, "db", "import-manifest", str(other), "--db", str(db_file))
    assert code == 1
    assert err == (f"{db_file}: another pallet is recorded (10 cases, 0 stored, 1 requests); "
                   "use a new database, or replace it (--replace)\n")
    code, out, err = run_cli(
        capsys, "db", "import-manifest", str(other), "--db", str(db_file), "--replace"
    )
    assert code == 0
    assert err == (f"warning: {other}: box x1: barcode 4006381333931 has no product (no target)\n"
                   f"warning: {other}: box x2: no barcode, so no target location\n")
    assert out.endswith("(2 pending, 2 without a target)\n")


def test_cli_usage_errors_exit_2(capsys: pytest.CaptureFixture[str], db_file: Path) -> None:
    for argv in (["request", "b1"], ["request", "b1", "--priority", "high"], ["db"],
                 ["db", "drop"], ["db", "import-manifest"]):
        code, _, err = run_cli(capsys, *argv, "--db", str(db_file))
        assert code == 2, argv
        assert "Traceback" not in err
    code, _, err = run_cli(capsys, "request", "b1", "--priority", "high")
    assert "argument --priority: expected a number, got 'high'" in err


def test_cli_init_with_a_site_catalogue(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    site, path = tmp_path / "site.json", tmp_path / "site.sqlite"
    site.write_text(json.dumps({"products": [{"barcode_prefix": "40", "location": "shelf1/4"}]}))
    code, out, _ = run_cli(capsys, "db", "init", "--db", str(path), "--catalogue", str(site))
    assert (code, out) == (0, f"{path}: ready; 1 products loaded from {site} (1 in all)\n")
    site.write_text(json.dumps({"products": [{"barcode_prefix": "40"}]}))
    code, out, err = run_cli(capsys, "db", "init", "--db", str(path), "--catalogue", str(site))
    assert (code, err) == (1, f"{site}: product #1: missing field 'location'\n")


def test_a_version_1_file_gains_the_notices_table(db_file: Path) -> None:
    with LogisticsDB(db_file) as db:
        db.record_stored("b6", "8001234567859", "trolley5/2", 5.2)
    raw = sqlite3.connect(db_file)
    raw.execute("DROP TABLE notices")
    raw.execute("PRAGMA user_version = 1")
    raw.commit()
    raw.close()
    with LogisticsDB(db_file) as db:
        assert db.stored_ids() == {"b6"}
        db.notice("location_full", 7.5, location="trolley5/2", detail="no room")
        assert db.notices() == [{"time": 7.5, "kind": "location_full", "location": "trolley5/2",
                                 "box": None, "detail": "no room"}]


def test_a_version_2_manifest_gains_its_label_columns(db_file: Path) -> None:
    # a manifest table as schema 2 made it: no label columns
    raw = sqlite3.connect(db_file)
    raw.execute("DROP TABLE IF EXISTS manifest")
    raw.execute("""CREATE TABLE manifest (seq INTEGER PRIMARY KEY, id TEXT NOT NULL UNIQUE,
        barcode TEXT, weight REAL, size_x REAL NOT NULL, size_y REAL NOT NULL,
        size_z REAL NOT NULL, center_x REAL NOT NULL, center_y REAL NOT NULL,
        center_z REAL NOT NULL, yaw REAL NOT NULL DEFAULT 0)""")
    raw.execute("INSERT INTO manifest VALUES (0, 'b1', '8001234567804', 5.0, 0.3, 0.3, 0.3, "
                "1.2, 0.0, 0.15, 0.0)")
    raw.execute("PRAGMA user_version = 2")
    raw.commit()
    raw.close()
    with LogisticsDB(db_file) as db:
        (b1,) = db.manifest().boxes
    assert b1.id == "b1" and b1.label_face is None and b1.label_readable


def test_a_file_of_schema_4_gains_the_request_source_and_ref(tmp_path) -> None:
    db_file = tmp_path / "v4.sqlite"
    with LogisticsDB(db_file) as db:
        db.load_catalogue()
        db.import_manifest(Pallet(boxes=[Box(id="b1", size=(0.3, 0.3, 0.3),
                                             center=(1.2, 0.0, 0.15))]))
        db.request("b1", 0.4)
    raw = sqlite3.connect(db_file)  # what depal 0.1 of schema 4 wrote: no source, no ref
    raw.execute("DROP INDEX requests_ref")
    raw.execute("ALTER TABLE requests DROP COLUMN ref")
    raw.execute("ALTER TABLE requests DROP COLUMN source")
    raw.execute("PRAGMA user_version = 4")
    raw.commit()
    raw.close()
    with LogisticsDB(db_file, mode="write") as db:  # depal request: the schema as it is
        db.request("b1", 0.6, source="cli")
        assert [r["source"] for r in db.request_log()] == ["db", "db"]
    with LogisticsDB(db_file) as db:  # depal run, db init: brought up to date
        db.request("b1", 0.7, source="broker", ref="m1")
        assert [(r["source"], r["ref"]) for r in db.request_log()] == [
            ("db", None), ("db", None), ("broker", "m1")]
    raw = sqlite3.connect(db_file)
    assert raw.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 5
    raw.close()

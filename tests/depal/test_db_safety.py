"""What opens a database, and rows that are not what depal wrote (docs/logistics.md).

Real SQLite files (and files that are not) in tmp_path: every command but ``db init`` and
``run`` refuses a missing, empty, foreign or non-SQLite file with one line and leaves it
byte for byte as it was, with no ``-wal``/``-shm`` beside it; damaged rows are named one
line each by ``db show`` (which shows the rest) and by ``run --resume`` (which refuses or
skips them), and ids with a newline or rich markup print as text.
"""

from __future__ import annotations

import importlib.util
import json
import random
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from depal.cli import main
from depal.logistics.database import SCHEMA_VERSION, LogisticsDB
from depal.selection.pallet import load_pallet

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "pallets"
CASE2 = EXAMPLES / "case2.json"
DEPAL = [sys.executable, "-m", "depal.cli"]
needs_cell = pytest.mark.skipif(
    not all(importlib.util.find_spec(m) for m in ("pybullet", "pinocchio", "ompl")),
    reason="the simulated cell needs PyBullet, Pinocchio and OMPL")


def _foreign(path: Path, wal: bool) -> None:
    raw = sqlite3.connect(path)
    if wal:
        raw.execute("PRAGMA journal_mode = WAL")
    raw.execute("CREATE TABLE contacts (name TEXT, phone TEXT)")
    raw.execute("INSERT INTO contacts VALUES ('Ada', '555-0100')")
    raw.commit()
    raw.close()


def _foreign_with_depal_names(path: Path) -> None:  # a 'products' table, and more
    raw = sqlite3.connect(path)
    raw.execute("CREATE TABLE products (sku TEXT)")
    raw.execute("CREATE TABLE orders (n INTEGER)")
    raw.commit()
    raw.close()


KINDS = {
    "empty": lambda p: p.write_bytes(b""),
    "foreign-wal": lambda p: _foreign(p, wal=True),
    "foreign-rollback": lambda p: _foreign(p, wal=False),
    "foreign-like-depal": _foreign_with_depal_names,
    "text": lambda p: p.write_text("name,phone\nAda,555-0100\n"),
    "random": lambda p: p.write_bytes(random.Random(0).randbytes(5000)),
    "truncated-sqlite": lambda p: p.write_bytes(b"SQLite format 3\x00" + b"\x10\x00" * 10),
}
WHY = {
    "missing": "no such database (create it with 'depal db init --db {path}')",
    "empty": "an empty file, not a depal database yet (make it one with 'depal db init "
             "--db {path}')",
    "foreign-wal": "not a depal database: an SQLite file of another application (tables "
                   "contacts); depal leaves it as it is (create a depal database with 'depal "
                   "db init --db NEW.sqlite')",
    "foreign-like-depal": "not a depal database: an SQLite file of another application "
                          "(tables orders)",
    "text": "not a depal database: not an SQLite file: text;",
    "random": "not a depal database: not an SQLite file: binary data;",
    "truncated-sqlite": "not a depal database: a truncated SQLite file;",
}
WHY["foreign-rollback"] = WHY["foreign-wal"]
COMMANDS = {
    "db show": ["db", "show"],
    "db show --json": ["db", "show", "--json"],
    "request": ["request", "b1", "--priority", "0.5"],
    "db import-manifest": ["db", "import-manifest", str(CASE2)],
    "db init": ["db", "init"],
    "run": ["run", "--boxes", "2"],
    "run --resume": ["run", "--resume"],
}
MAKES = {"db init": {"missing", "empty"}, "run": {"missing", "empty"}}
"""The commands that make a depal database of a missing or empty file."""


def _folder(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_every_command_refuses_what_is_not_a_depal_database_and_leaves_it_alone(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    checked = 0
    for kind in ["missing", *KINDS]:
        for command, argv in COMMANDS.items():
            if kind in MAKES.get(command, set()):
                continue
            folder = tmp_path / f"{kind}-{command.replace(' ', '_')}"
            folder.mkdir()
            path = folder / "x.sqlite"
            if kind != "missing":
                KINDS[kind](path)
            before = _folder(folder)
            code = main([*argv, "--db", str(path)])
            out, err = capsys.readouterr()
            where = f"{kind}, {command}"
            assert code == 1, (where, err)
            assert out == "" and err.count("\n") == 1 and "Traceback" not in err, (where, err)
            if command == "run --resume" and kind == "missing":
                assert err == f"depal run: {path}: no such database, nothing to resume\n"
            else:
                prefix = "depal run: " if command.startswith("run") else ""
                assert err.startswith(f"{prefix}{path}: {WHY[kind].format(path=path)}"), (
                    where, err)
            assert _folder(folder) == before, f"{where}: the folder changed"  # no -wal, -shm
            checked += 1
    assert checked == 8 * 7 - 4


def test_refusals_in_real_processes_are_one_line(tmp_path: Path) -> None:
    for kind in ("foreign-wal", "random"):
        path = tmp_path / f"{kind}.sqlite"
        KINDS[kind](path)
        before = _folder(tmp_path)
        for argv in (["db", "show"], ["request", "b1", "--priority", "0.5"], ["run"]):
            proc = subprocess.run([*DEPAL, *argv, "--db", str(path)], capture_output=True,
                                  text=True, timeout=120)
            assert proc.returncode == 1 and proc.stdout == "", proc
            assert proc.stderr.count("\n") == 1 and str(path) in proc.stderr, proc.stderr
            assert "Traceback" not in proc.stderr
        assert _folder(tmp_path) == before


def test_db_init_makes_an_empty_file_a_depal_database(tmp_path: Path, capsys) -> None:
    path = tmp_path / "touched.sqlite"
    path.write_bytes(b"")
    assert main(["db", "init", "--db", str(path)]) == 0
    capsys.readouterr()
    raw = sqlite3.connect(path)
    assert raw.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    raw.close()


def test_reading_a_depal_database_changes_nothing_and_leaves_no_side_files(
        tmp_path: Path, capsys) -> None:
    path = tmp_path / "depal.sqlite"
    with LogisticsDB(path) as db:
        db.load_catalogue()
        db.import_manifest(load_pallet(CASE2))
    before = _folder(tmp_path)
    for argv in (["db", "show"], ["db", "show", "--json"]):
        assert main([*argv, "--db", str(path)]) == 0
    capsys.readouterr()
    assert _folder(tmp_path) == before
    with LogisticsDB(path, mode="read") as db, pytest.raises(Exception, match="readonly"):
        db.set_run(status="x")
    # an older depal's file is read as it is, not upgraded by a reader
    raw = sqlite3.connect(path)
    raw.execute("DROP TABLE lease")
    raw.execute("PRAGMA user_version = 3")
    raw.commit()
    raw.close()
    before = _folder(tmp_path)
    assert main(["db", "show", "--db", str(path)]) == 0
    assert main(["request", "b1", "--priority", "0.3", "--db", str(path)]) == 0
    capsys.readouterr()
    raw = sqlite3.connect(path)
    assert raw.execute("PRAGMA user_version").fetchone()[0] == 3
    assert "lease" not in {r[0] for r in raw.execute("SELECT name FROM sqlite_master")}
    raw.close()
    assert set(_folder(tmp_path)) == set(before)


@needs_cell
def test_run_makes_a_missing_or_empty_file_a_depal_database(tmp_path: Path, capsys) -> None:
    path = tmp_path / "touched.sqlite"
    path.write_bytes(b"")  # documented: a zero-byte file is initialised by run too
    assert main(["run", "--boxes", "2", "--db", str(path)]) == 0
    capsys.readouterr()
    with LogisticsDB(path, mode="read") as db:
        assert len(db.stored_ids()) == 2 and db.problems() == []


# -- damaged rows ----------------------------------------------------------------------------


def _damaged(tmp_path: Path) -> Path:
    path = tmp_path / "damaged.sqlite"
    with LogisticsDB(path) as db:
        db.load_catalogue()
        db.import_manifest(load_pallet(CASE2))
        db.set_run(seed=0, speed=1.0, pallet="case2", status="running")
        db.record_stored("b6", "8001234567859", "trolley5/2", 5.2)
        db.record_stored("b3", "8001234567828", "trolley4/2", 12.4)
        db.request("b1", 0.2, made=3.1)
        db.request("b7", 0.7)
    raw = sqlite3.connect(path)  # as another program, or a hand edit, might leave it
    raw.execute("PRAGMA ignore_check_constraints = ON")
    raw.execute("UPDATE run SET value = 'not json' WHERE key = 'seed'")
    raw.execute("""UPDATE run SET value = '"fast"' WHERE key = 'speed'""")
    raw.execute("INSERT INTO run VALUES ('note', NULL)")
    raw.execute("UPDATE manifest SET size_x = -0.3 WHERE id = 'b2'")
    raw.execute("UPDATE manifest SET size_y = 'NaN' WHERE id = 'b4'")
    raw.execute("UPDATE stored SET time = 'soon' WHERE box = 'b3'")
    raw.execute("UPDATE requests SET priority = 'high' WHERE box = 'b7'")
    # a store log as another program made it: no NOT NULL, no foreign key
    raw.execute("ALTER TABLE stored RENAME TO stored_old")
    raw.execute("CREATE TABLE stored (n INTEGER PRIMARY KEY, box TEXT UNIQUE, barcode TEXT, "
                "location TEXT, time REAL)")
    raw.execute("INSERT INTO stored SELECT * FROM stored_old")
    raw.execute("DROP TABLE stored_old")
    raw.execute("INSERT INTO stored (box, barcode, location, time) "
                "VALUES ('b[/x]\n9', NULL, '[bold]x/1', 7.0)")
    raw.execute("INSERT INTO stored (box, barcode, location, time) VALUES ('b9', NULL, NULL, 9)")
    raw.commit()
    raw.close()
    return path


PROBLEMS = [
    "manifest row 1 (id 'b2'): size_x -0.3 must be > 0",
    "manifest row 3 (id 'b4'): size_y 'NaN' is not a number",
    "requests row 2 (box 'b7'): priority 'high' is not a number",
    "stored row 2 (box 'b3'): time 'soon' is not a number",
    "stored row 3 (box 'b[/x]\\n9'): box 'b[/x]\\n9' is not printable text (control characters)",
    "stored row 4 (box 'b9'): location is NULL",
    "run row 'seed': value 'not json' is not valid JSON",
    """run row 'speed': value '"fast"' must be a number in (0, 1]""",
    "run row 'note': value is NULL (JSON text belongs there)",
]


def _lines_match(lines: list[str], expected: list[str], prefix: str) -> None:
    assert len(lines) == len(expected), lines
    for line, want in zip(lines, expected, strict=True):
        assert line.startswith(prefix + want), (line, want)


def test_db_show_names_each_damaged_row_and_shows_the_rest(tmp_path: Path, capsys) -> None:
    path = _damaged(tmp_path)
    before = _folder(tmp_path)
    assert main(["db", "show", "--db", str(path)]) == 1
    out, err = capsys.readouterr()
    _lines_match(err.splitlines(), PROBLEMS, f"{path}: ")
    assert f"{path}: 4 of 10 cases stored" in out
    assert "seed ✗" in out and "speed ✗" in out and "note ✗" in out and "pallet case2" in out
    table = {line.split("│")[1].strip(): line for line in out.splitlines()
             if line.startswith("│") and line.count("│") == 6}
    assert "trolley5/2" in table["1"] and "5.2" in table["1"]  # a sound row, as ever
    assert "soon" in table["✗ 2"] and "trolley4/2" in table["✗ 2"]
    assert "'b[/x]\\n9'" in table["✗ 3"] and "[bold]x/1" in table["✗ 3"]  # text, escaped
    assert "b9" in table["✗ 4"]
    assert "✗ b7" in out and "high" in out and "│ b1  " in out
    assert "pending (7): b1→trolley1/2  b2→trolley1/2  b4→trolley4/2" in out
    assert "9 damaged rows (✗): each is named on stderr" in out
    assert _folder(tmp_path) == before  # a reader

    assert main(["db", "show", "--json", "--db", str(path)]) == 1
    out, err = capsys.readouterr()
    data = json.loads(out)
    assert [r["id"] for r in data["stored"]] == ["b6", "b3", "b9"]  # its case id unreadable: out
    assert data["stored"][1]["time"] is None and data["stored"][2]["location"] is None
    assert [r["box"] for r in data["requests"]] == ["b1", "b7"]
    assert data["requests"][1]["priority"] is None
    _lines_match([f"{p['table']} row {p['key']}: {p['problem']}" for p in data["problems"]],
                 PROBLEMS, "")
    with LogisticsDB(path, mode="read") as db:
        assert db.show() == data


def test_db_show_in_a_process_no_traceback(tmp_path: Path) -> None:
    path = _damaged(tmp_path)
    proc = subprocess.run([*DEPAL, "db", "show", "--db", str(path)], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    _lines_match(proc.stderr.splitlines(), PROBLEMS, f"{path}: ")


def test_requests_and_messages_name_damaged_values_as_text(tmp_path: Path, capsys) -> None:
    path = _damaged(tmp_path)
    assert main(["request", "b3", "--priority", "0.5", "--db", str(path)]) == 1
    assert capsys.readouterr().err == (f"{path}: box b3: already stored in trolley4/2 at "
                                       "'soon' s\n")
    with LogisticsDB(path, mode="write") as db:
        assert db.open_requests() == {"b1": 0.2}  # the request with priority 'high' is left out
        with pytest.raises(Exception, match=r"^manifest row 1 \(id 'b2'\): size_x -0.3 must be "
                                            r"> 0 \(and 1 more damaged rows\)$"):
            db.manifest()
        assert db.run_info(problems=(found := [])) == {"pallet": "case2", "status": "running"}
        assert [str(p) for p in found][-1] == PROBLEMS[-1]
        with pytest.raises(Exception, match="run row 'seed': value 'not json' is not valid"):
            db.run_info()


def test_resume_refuses_rows_it_cannot_go_on_without(tmp_path: Path, capsys) -> None:
    path = _damaged(tmp_path)
    assert main(["run", "--resume", "--db", str(path)]) == 1
    out, err = capsys.readouterr()
    assert out == "" and "Traceback" not in err
    refused = [p for p in PROBLEMS if p.startswith(("manifest", "run row 'seed'", "run row 'speed'",
                                                    "stored row 3", "stored row 4"))]
    _lines_match(err.splitlines(), [*refused, "cannot resume safely with these rows damaged"],
                 f"{path}: ")
    with LogisticsDB(path, mode="read") as db:
        assert db.lease() is None  # released on the way out


@needs_cell
def test_resume_skips_rows_it_can_do_without_and_says_so(tmp_path: Path, capsys) -> None:
    from depal.run import builtin_pallet

    path = tmp_path / "resume.sqlite"
    with LogisticsDB(path) as db:  # a run killed after its first case, as it records one
        db.load_catalogue()
        db.import_manifest(builtin_pallet(0, 3))
        db.set_run(pallet="built-in pallet (seed 0)", seed=0, speed=1.0, w=0.5, fault_drop=0.0,
                   read_chance=1.0, boxes=3, sim_time=14.8, status="running")
        db.record_stored("b1", "8005077810806", "trolley6/2", 14.8)
        db.request("b3", 0.5)
        db.notice("operator", 10.0, box="b2", detail="fell")
    raw = sqlite3.connect(path)
    raw.execute("PRAGMA ignore_check_constraints = ON")
    raw.execute("UPDATE stored SET time = 'soon'")
    raw.execute("UPDATE requests SET priority = 'high'")
    raw.execute("UPDATE run SET value = NULL WHERE key = 'status'")
    raw.execute("UPDATE notices SET time = -1")
    raw.commit()
    raw.close()
    assert main(["run", "--resume", "--db", str(path)]) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    for skipped in ("notices row 1: time -1.0 must be >= 0",
                    "requests row 1 (box 'b3'): priority 'high' is not a number",
                    "stored row 1 (box 'b1'): time 'soon' is not a number",
                    "run row 'status': value is NULL (JSON text belongs there)"):
        assert f"warning: {path}: {skipped} (skipped)" in lines, out  # one line each
    assert "1 stored before (resumed)" in out and "stored 2 of 2 boxes" in out
    with LogisticsDB(path, mode="read") as db:
        assert db.pending() == [] and db.lease() is None


@needs_cell
def test_a_run_refuses_a_damaged_catalogue_line(tmp_path: Path, capsys) -> None:
    path = tmp_path / "catalogue.sqlite"
    with LogisticsDB(path) as db:
        db.load_catalogue()
    raw = sqlite3.connect(path)
    raw.execute("UPDATE products SET location = 'nowhere' WHERE barcode_prefix = '8000'")
    raw.commit()
    raw.close()
    assert main(["run", "--boxes", "2", "--db", str(path)]) == 1
    out, err = capsys.readouterr()
    assert err == (f"{path}: products row '8000': location 'nowhere' must be like "
                   f"'trolley2/2'\n{path}: cannot run safely with these rows damaged (fix or "
                   "delete them, or use a new database)\n")


def test_a_second_connection_in_this_process_keeps_the_first_seeing_other_processes(
        tmp_path: Path) -> None:
    # Reading the file's header to inspect it, then closing it, would drop this process's
    # POSIX locks: the writer below would then take itself for the file's last user,
    # delete its -wal and -shm files, and this process's connections would read (and
    # write) the deleted ones from then on.
    path = tmp_path / "shared.sqlite"
    with LogisticsDB(path) as db:
        db.load_catalogue()
        db.import_manifest(load_pallet(CASE2))
    run_side = LogisticsDB(path, mode="write")
    watcher = LogisticsDB(path, mode="read")  # as a run's request thread opens its own
    try:
        for box in ("b1", "b2", "b3"):
            done = subprocess.run([*DEPAL, "request", box, "--priority", "0.5", "--db",
                                   str(path)], capture_output=True, text=True)
            assert done.returncode == 0, done.stderr
            assert box in watcher.open_requests() and box in run_side.open_requests()
        run_side.request("b4", 0.25)  # this process's own write lands in the file
    finally:
        watcher.close()
        run_side.close()
    with LogisticsDB(path, mode="read") as db:
        assert set(db.open_requests()) == {"b1", "b2", "b3", "b4"}

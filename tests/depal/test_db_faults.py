"""A database locked by another process, read-only, or damaged: one line naming the file, and
nothing of what was recorded lost (docs/benchmarks.md, "The logistics link under load").

Read-only files are tested in a child process without the capability that lets root write
anyway (``setpriv``), or as the user the tests run as.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from depal.cli import main
from depal.logistics.database import LogisticsDB, LogisticsError
from depal.selection.generator import PalletSpec, generate_pallet

from .conftest import EXAMPLES

SRC = Path(__file__).resolve().parents[2] / "src"
CASE2 = EXAMPLES / "case2.json"


def _database(path: Path, requests: int = 0) -> None:
    """A depal database as a run leaves it: catalogue, manifest, requests, two cases stored."""
    with LogisticsDB(path) as db:
        db.load_catalogue()
        pallet = generate_pallet(3, PalletSpec(height_z=1.0))
        db.import_manifest(pallet)
        ids = [b.id for b in pallet.boxes]
        for i in range(requests):
            db.request(ids[i % 20 + 10], 0.5, ref=f"r{i}")
        db.record_stored(ids[0], None, "trolley1/2", 5.0)
        db.record_stored(ids[1], None, "trolley2/2", 9.0)


def _folder(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@contextmanager
def _held(path: Path, seconds: float, exclusive_mode: bool = False) -> Iterator[None]:
    """Another connection holds the write lock (``BEGIN EXCLUSIVE``) for ``seconds``; with
    ``exclusive_mode``, in SQLite's exclusive locking mode, which keeps even readers out."""
    raw = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
    if exclusive_mode:
        raw.execute("PRAGMA locking_mode = EXCLUSIVE")
    raw.execute("BEGIN EXCLUSIVE")
    if exclusive_mode:
        raw.execute("UPDATE run SET value = value")  # takes the lock on the file itself
    timer = threading.Timer(seconds, lambda: raw.execute("ROLLBACK"))
    timer.start()
    try:
        yield
    finally:
        timer.join()
        raw.close()


@pytest.fixture
def quick(monkeypatch: pytest.MonkeyPatch) -> float:
    """Commands give up waiting for a lock after 0.3 s instead of 10 s."""
    monkeypatch.setitem(LogisticsDB.__init__.__kwdefaults__, "timeout", 0.3)
    return 0.3


# -- (a) another process holds the database locked ------------------------------------------


def test_a_locked_database_is_busy_for_writers_readable_for_readers(
        tmp_path: Path, quick: float, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "site.sqlite"
    _database(path, requests=5)
    with _held(path, 1.5):
        assert main(["request", "b10", "--priority", "0.5", "--db", str(path)]) == 1
        assert capsys.readouterr().err == (f"{path}: the database is busy: another process "
                                           "kept it locked for more than 0.3 s\n")
        assert main(["db", "show", "--json", "--db", str(path)]) == 0  # WAL: readers read
        shown = json.loads(capsys.readouterr().out)
        assert len(shown["stored"]) == 2 and len(shown["requests"]) == 5
    with _held(path, 1.0, exclusive_mode=True):  # readers kept out too
        for argv in (["db", "show"], ["request", "b10", "--priority", "0.5"]):
            assert main([*argv, "--db", str(path)]) == 1
            assert capsys.readouterr().err == (f"{path}: the database is busy: another process"
                                               " kept it locked for more than 0.3 s\n")
    with LogisticsDB(path, mode="read") as db:  # nothing lost
        assert len(db.stored_ids()) == 2 and len(db.request_log()) == 5


# -- (b) the run's own writes while another process holds the lock --------------------------


def test_a_run_waits_out_a_lock_held_longer_than_the_timeout(tmp_path: Path) -> None:
    path = tmp_path / "run.sqlite"
    _database(path)
    with LogisticsDB(path, timeout=0.2) as run:
        run.acquire_lease("depal run")
        run.patience = 5.0
        waits: list[float] = []
        run.on_busy = waits.append
        box = run.pending()[0]
        with _held(path, 0.9):
            t0 = time.monotonic()
            run.record_stored(box, None, "trolley3/2", 12.0)
            assert time.monotonic() - t0 >= 0.8  # waited for the lock, then wrote
        assert run.write_failed is None and waits and all(w >= 0.2 for w in waits)
        assert box in run.stored_ids()


def test_a_run_write_that_cannot_wait_long_enough_is_named_and_nothing_else_is_lost(
        tmp_path: Path) -> None:
    path = tmp_path / "run.sqlite"
    _database(path)
    with LogisticsDB(path, timeout=0.2) as run:
        run.acquire_lease("depal run")
        run.patience = 0.5
        before = run.stored_ids()
        box = run.pending()[0]
        with _held(path, 1.5), pytest.raises(
                LogisticsError, match=r"busy: another process kept it locked for more than 0\.5 s"):
            run.record_stored(box, None, "trolley3/2", 12.0)
        assert run.write_failed == (f"box {box}: let go in trolley3/2 at 12.0 s, not recorded:"
                                    " the database is busy: another process kept it locked "
                                    "for more than 0.5 s")
        assert run.stored_ids() == before  # the failed write left nothing half-done
        run.record_stored(box, None, "trolley3/2", 12.0)  # and the next one goes in
        assert run.stored_ids() == before | {box}
    with LogisticsDB(path, timeout=0.2) as clerk, _held(path, 0.8):  # no lease: timeout only
        t0 = time.monotonic()
        with pytest.raises(LogisticsError, match=r"more than 0\.2 s"):
            clerk.request("b30", 0.5)
        assert time.monotonic() - t0 < 0.6 and clerk.write_failed is None


# -- (c) a read-only file or folder -------------------------------------------------------------


def _unprivileged() -> list[str] | None:
    """A prefix that runs a command without root's power to write read-only files."""
    if os.geteuid() != 0:
        return []
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        return None
    drop = "-dac_override,-dac_read_search"
    prefix = [setpriv, f"--bounding-set={drop}", f"--inh-caps={drop}"]
    probe = subprocess.run([*prefix, "true"], capture_output=True)
    return prefix if probe.returncode == 0 else None


CHILD = """
import contextlib, io, json, sys
from depal.cli import main
out = []
for argv in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    out.append([code, err.getvalue()])
print(json.dumps(out))
"""


def test_read_only_files_and_folders_are_named_and_left_as_they_are(tmp_path: Path) -> None:
    prefix = _unprivileged()
    if prefix is None:
        pytest.skip("running as root without setpriv: read-only files are writable")
    ro_file, ro_folder = tmp_path / "file" / "site.sqlite", tmp_path / "folder" / "site.sqlite"
    for path in (ro_file, ro_folder):
        path.parent.mkdir()
        _database(path, requests=3)
    ro_file.chmod(0o444)
    ro_folder.parent.chmod(0o555)
    commands = [["request", "b10", "--priority", "0.5"], ["db", "show"],
                ["run", "--boxes", "2"]]
    runs = [[*argv, "--db", str(path)] for path in (ro_file, ro_folder) for argv in commands]
    runs.append(["run", "--boxes", "2", "--db", str(ro_folder.parent / "new.sqlite")])
    before = {p: _folder(p.parent) for p in (ro_file, ro_folder)}
    try:
        child = subprocess.run([*prefix, sys.executable, "-c", CHILD, json.dumps(runs)],
                               capture_output=True, text=True, timeout=120,
                               env={**os.environ, "PYTHONPATH": str(SRC)})
        assert child.returncode == 0, child.stderr
        results = json.loads(child.stdout)
        after = {p: _folder(p.parent) for p in (ro_file, ro_folder)}
    finally:
        ro_folder.parent.chmod(0o755)
    file_says = (f"{ro_file}: the file is read-only: depal cannot record anything in it; make "
                 f"it writable, or read it with 'depal db show --db {ro_file}'\n")
    folder_says = (f"{ro_folder}: its folder {ro_folder.parent} is read-only: SQLite keeps "
                   "site.sqlite-wal and site.sqlite-shm beside the database and cannot make "
                   "them there\n")
    assert results == [
        [1, file_says], [0, ""], [1, f"depal run: {file_says}"],
        [1, folder_says], [0, ""], [1, f"depal run: {folder_says}"],
        [1, f"depal run: {ro_folder.parent / 'new.sqlite'}: cannot make the database: its "
            f"folder {ro_folder.parent} is read-only\n"],
    ]
    assert after == before  # db show read both as they are: no -wal or -shm left behind


# -- (d) a damaged file -------------------------------------------------------------------------


def _overwrite_middle(path: Path) -> None:
    data = bytearray(path.read_bytes())
    at = len(data) // 2
    data[at:at + 4096] = random.Random(0).randbytes(4096)
    path.write_bytes(bytes(data))


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


@pytest.mark.parametrize("damage", [_overwrite_middle, _truncate], ids=["overwritten", "truncated"])
def test_a_damaged_database_is_refused_by_every_command_and_left_as_it_is(
        tmp_path: Path, damage, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "site.sqlite"
    _database(path, requests=300)
    damage(path)
    before = _folder(tmp_path)
    for argv in (["db", "show"], ["db", "show", "--json"], ["request", "b10", "--priority",
                 "0.5"], ["db", "import-manifest", str(CASE2)], ["db", "init"]):
        assert main([*argv, "--db", str(path)]) == 1, argv
        out, err = capsys.readouterr()
        assert out == "" and err.startswith(f"{path}: the database is damaged ("), (argv, err)
        assert "); depal leaves it as it is: restore it from a backup, or recover what SQLite " \
               f"can still read with 'sqlite3 {path} .recover'\n" in err, err
        assert err.count("\n") == 1
    with pytest.raises(LogisticsError, match="the database is damaged"):
        LogisticsDB(path, mode="existing")  # what depal run --resume opens
    assert _folder(tmp_path) == before

"""One run per database: the lease (docs/logistics.md, "One run per database").

Real SQLite files in tmp_path and real ``depal run`` processes: two runs on one database
(only one runs, the other exits 1 with one line), a killed run's lease taken over by
``--resume``, Ctrl-C releasing the lease, a run whose lease was taken over stopping.
"""

from __future__ import annotations

import importlib.util
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from depal.cli import main
from depal.logistics import lease as lease_module
from depal.logistics.database import DatabaseInUse, LeaseLost, LogisticsDB

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "pallets"
DEPAL = [sys.executable, "-m", "depal.cli"]
IN_USE = (r"depal: error: {path} is in use by depal run \(pid {pid} on host \S+, since "
          r"\d\d:\d\d:\d\d, last heartbeat \d+ s ago\); wait for it to end, or stop it\n")


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONUNBUFFERED": "1"}


def _lease_row(path: Path) -> tuple | None:
    if not path.is_file():
        return None
    raw = sqlite3.connect(path, timeout=5)
    try:
        return raw.execute("SELECT pid, host, started, heartbeat, token FROM lease").fetchone()
    except sqlite3.Error:  # not made yet
        return None
    finally:
        raw.close()


def _set_lease(path: Path, *, pid: int, host: str, age: float, started_ago: float = 60.0) -> None:
    now = time.time()
    raw = sqlite3.connect(path)
    raw.execute("INSERT OR REPLACE INTO lease VALUES (1, 'someone', ?, ?, 'depal run', ?, ?)",
                (pid, host, now - started_ago, now - age))
    raw.commit()
    raw.close()


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture
def db_file(tmp_path: Path) -> Path:
    path = tmp_path / "depal.sqlite"
    with LogisticsDB(path) as db:
        db.load_catalogue()
    return path


# -- the lease itself ----------------------------------------------------------------------


def test_a_lease_is_taken_kept_fresh_and_released(db_file: Path, monkeypatch) -> None:
    monkeypatch.setattr(lease_module, "HEARTBEAT_S", 0.05)
    db = LogisticsDB(db_file)
    try:
        assert db.acquire_lease() is None  # nothing taken over
        pid, host, started, first, _ = _lease_row(db_file)
        assert (pid, host) == (os.getpid(), lease_module.this_host())
        deadline = time.time() + 10
        while _lease_row(db_file)[3] == first and time.time() < deadline:
            time.sleep(0.05)
        assert _lease_row(db_file)[3] > first  # the heartbeat thread refreshes it
        # a second run in this very process: refused
        with LogisticsDB(db_file) as other, pytest.raises(
                DatabaseInUse, match=r"is in use by depal run \(pid "):
            other.acquire_lease()
    finally:
        db.close()
    assert _lease_row(db_file) is None  # released on close
    assert db._heartbeat is None


def test_what_makes_a_lease_stale(db_file: Path) -> None:
    here = lease_module.this_host()
    cases = [  # (pid, host, heartbeat age) -> stale?
        (os.getpid(), here, 1.0, False),  # alive here, fresh
        (_dead_pid(), here, 1.0, True),  # its process is gone from this host
        (os.getpid(), here, 45.0, True),  # alive (or a reused pid), but no heartbeat for 45 s
        (1234, "elsewhere", 1.0, False),  # another host: its heartbeat alone tells
        (1234, "elsewhere", 45.0, True),
    ]
    for pid, host, age, stale in cases:
        _set_lease(db_file, pid=pid, host=host, age=age)
        with LogisticsDB(db_file) as db:
            if stale:
                taken = db.acquire_lease()
                assert taken is not None and taken.pid == pid and taken.stale() is not None
                assert _lease_row(db_file)[0] == os.getpid()
            else:
                with pytest.raises(DatabaseInUse) as refused:
                    db.acquire_lease()
                assert f"(pid {pid} on host {host}, since " in str(refused.value)
                assert _lease_row(db_file)[4] == "someone"  # untouched
    with LogisticsDB() as memory:  # in memory no other process can open it: no lease
        assert memory.acquire_lease() is None and memory.lease() is None


def test_a_run_whose_lease_was_taken_over_writes_no_more(db_file: Path) -> None:
    with LogisticsDB(db_file) as db:
        db.import_manifest(_case2())
        db.acquire_lease()
        db.record_stored("b1", "8001234567804", "trolley1/2", 3.0)
        _set_lease(db_file, pid=4321, host="elsewhere", age=0.0)  # another run took it over
        with pytest.raises(LeaseLost, match=re.escape(
                "no longer holds the database (taken over by depal run (pid 4321 on host "
                "elsewhere")):
            db.record_stored("b2", "8001234567811", "trolley1/2", 6.0)
        assert db.lease_lost is not None
        assert db.stored_ids() == {"b1"}  # nothing written beside the other run
    assert _lease_row(db_file)[4] == "someone"  # closing does not delete the other's lease


def test_db_init_and_import_are_refused_while_a_run_lives_request_is_not(
        db_file: Path, capsys) -> None:
    with LogisticsDB(db_file) as db:
        db.import_manifest(_case2())
    _set_lease(db_file, pid=1234, host="elsewhere", age=1.0)
    before = _files(db_file.parent)
    for argv in (["db", "init"], ["db", "import-manifest", str(EXAMPLES / "fig5.json"),
                                  "--replace"]):
        assert main([*argv, "--db", str(db_file)]) == 1
        out, err = capsys.readouterr()
        assert out == "" and re.fullmatch(IN_USE.format(path=re.escape(str(db_file)),
                                                        pid=1234), err), err
    assert _files(db_file.parent) == before  # not a byte written
    assert main(["request", "b1", "--priority", "0.5", "--db", str(db_file)]) == 0
    capsys.readouterr()


def _case2():
    from depal.selection.pallet import load_pallet

    return load_pallet(EXAMPLES / "case2.json")


# -- real runs -------------------------------------------------------------------------------

needs_cell = pytest.mark.skipif(
    not all(importlib.util.find_spec(m) for m in ("pybullet", "pinocchio", "ompl")),
    reason="the simulated cell needs PyBullet, Pinocchio and OMPL")


@needs_cell
def test_two_runs_on_one_database_only_one_runs(tmp_path: Path) -> None:
    from depal.run import builtin_pallet

    path = tmp_path / "two.sqlite"
    first = subprocess.Popen([*DEPAL, "run", "--boxes", "2", "--db", str(path)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=_env())
    try:
        deadline = time.time() + 30
        while (row := _lease_row(path)) is None or row[0] != first.pid:
            assert time.time() < deadline and first.poll() is None, "no lease taken"
            time.sleep(0.02)
        # hold the first run where it is (alive, its lease fresh) while two more try
        os.kill(first.pid, signal.SIGSTOP)
        try:
            line = IN_USE.format(path=re.escape(str(path)), pid=first.pid)
            for extra in (["--seed", "1", "--boxes", "3"], ["--resume"]):
                second = subprocess.run([*DEPAL, "run", *extra, "--db", str(path)],
                                        capture_output=True, text=True, env=_env(), timeout=60)
                assert second.returncode == 1, second
                assert second.stdout == "" and re.fullmatch(line, second.stderr), second.stderr
        finally:
            os.kill(first.pid, signal.SIGCONT)
        out, err = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert first.returncode == 0, err
    stored = [line.split()[3] for line in out.splitlines() if " stored b" in line]
    assert sorted(stored) == ["b1", "b2"]
    # the database holds exactly the first run's records
    with LogisticsDB(path, mode="read") as db:
        assert db.manifest() == builtin_pallet(0, 2)
        assert [row["id"] for row in db.show()["stored"]] == stored
        info = db.run_info()
        assert (info["seed"], info["boxes"], info["status"]) == (0, 2, "done")
        assert db.lease() is None and db.problems() == []


@needs_cell
def test_a_killed_runs_lease_is_taken_over_by_resume(tmp_path: Path) -> None:
    path = tmp_path / "kill.sqlite"
    run = subprocess.Popen([*DEPAL, "run", "--boxes", "3", "--db", str(path)],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                           env=_env())
    assert run.stdout is not None
    for line in run.stdout:
        if " stored " in line:
            run.send_signal(signal.SIGKILL)
            break
    run.wait(timeout=60)
    assert _lease_row(path)[0] == run.pid  # left behind, its process gone
    again = subprocess.run([*DEPAL, "run", "--resume", "--db", str(path)], capture_output=True,
                           text=True, env=_env(), timeout=120)
    assert again.returncode == 0, again.stderr
    assert f"took over from depal run (pid {run.pid} on host " in again.stdout.replace("\n", " ")
    assert f"(process {run.pid} is gone)" in again.stdout.replace("\n", " ")
    assert _lease_row(path) is None
    with LogisticsDB(path, mode="read") as db:
        assert db.pending() == [] and len(db.stored_ids()) == 3


@needs_cell
def test_without_resume_a_stale_lease_is_todays_refusal_and_nothing_is_dropped(
        tmp_path: Path, capsys) -> None:
    path = tmp_path / "stale.sqlite"
    with LogisticsDB(path) as db:  # a run killed after storing one case
        db.load_catalogue()
        from depal.run import builtin_pallet

        db.import_manifest(builtin_pallet(0, 2))
        db.set_run(seed=0, status="running")
        db.record_stored("b1", None, "trolley6/2", 14.8)
    _set_lease(path, pid=_dead_pid(), host=lease_module.this_host(), age=5.0)
    assert main(["run", "--seed", "1", "--boxes", "2", "--db", str(path)]) == 1
    err = capsys.readouterr().err
    assert err == (f"depal run: {path}: 1 cases of the recorded pallet are stored already: "
                   "continue it with --resume, or use a new database\n")
    with LogisticsDB(path, mode="read") as db:
        assert db.show()["stored"] == [{"id": "b1", "barcode": None, "location": "trolley6/2",
                                        "time": 14.8}]
        assert db.manifest() == builtin_pallet(0, 2) and db.run_info()["status"] == "running"
        assert db.lease() is None  # the stale lease was taken over, then released


@needs_cell
def test_ctrl_c_releases_the_lease(tmp_path: Path) -> None:
    path = tmp_path / "int.sqlite"
    # Ctrl-C's default action in the child even when this test runs in a background job
    # (a shell's `cmd &` starts it with SIGINT ignored, and a child inherits that)
    run = subprocess.Popen([*DEPAL, "run", "--boxes", "3", "--db", str(path)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           env=_env(),
                           preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert run.stdout is not None
    for line in run.stdout:
        if " stored " in line:
            run.send_signal(signal.SIGINT)
            break
    _, err = run.communicate(timeout=60)
    assert run.returncode == 130, err
    assert "interrupted after" in err and "Traceback" not in err
    assert _lease_row(path) is None
    with LogisticsDB(path, mode="read") as db:
        assert db.run_info()["status"] == "interrupted"


@needs_cell
def test_a_run_that_loses_its_lease_stops_and_says_so(tmp_path: Path) -> None:
    from depal.run import DepalletizingRun, RunConfig, RunError

    path = tmp_path / "lost.sqlite"

    def steal(_record, _job) -> None:  # after the first case: another run takes over
        _set_lease(path, pid=4321, host="elsewhere", age=0.0)

    job = DepalletizingRun(RunConfig(seed=0, boxes=3, db=path), on_stored=steal,
                           warn=lambda text: None)
    try:
        with pytest.raises(RunError, match="stopped: this run no longer holds the database "
                                           r"\(taken over by depal run \(pid 4321"):
            job.run()
    finally:
        job.close()
    with LogisticsDB(path, mode="read") as db:
        assert len(db.stored_ids()) == 1  # what it stored before is recorded
        assert db.lease().pid == 4321  # the other run's lease stays


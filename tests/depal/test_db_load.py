"""The logistics database under concurrent writers: no request lost, none written twice.

The same machinery as ``benchmarks/bench_db_load.py`` (``benchmarks/db_load.py``), scaled
down: 4 writer processes × 100 requests as fast as they can, while a process polls the
requests every 10 ms the way a run's sensor does. The figures are the benchmark's
(docs/benchmarks.md, "The logistics link under load").
"""

from __future__ import annotations

import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def _db_load():  # the benchmarks folder is no package: put it on the path (spawn inherits it)
    if str(BENCHMARKS) not in sys.path:
        sys.path.insert(0, str(BENCHMARKS))
    import db_load

    return db_load


def test_four_writer_processes_lose_and_duplicate_nothing(tmp_path: Path) -> None:
    db_load = _db_load()
    path = str(tmp_path / "load.sqlite")
    cases = db_load.prepare(path, seed=3)
    written, read = db_load.load(path, writers=4, count=100, rate=None, cases=cases,
                                 reader="loop", timeout=60)
    checked = db_load.check(path, written)
    assert [len(w.acked) for w in written] == [100] * 4, [w.errors for w in written]
    assert (checked["rows"], checked["acknowledged"]) == (400, 400)
    assert checked["lost"] == checked["duplicated"] == checked["unacknowledged_rows"] == []
    assert checked["busy"] == checked["errors"] == checked["refused"] == 0
    assert checked["integrity"] == "ok"
    assert read.errors == [] and read.polls > 0
    assert read.most_open <= len(cases)


def test_a_writer_repeating_its_refs_adds_no_row(tmp_path: Path) -> None:
    """A ref written twice (a message delivered again) is acknowledged twice, stored once."""
    from depal.logistics import LogisticsDB

    db_load = _db_load()
    path = str(tmp_path / "load.sqlite")
    cases = db_load.prepare(path, seed=3)
    with LogisticsDB(path, mode="write") as db:
        for _ in range(2):
            for i in range(5):
                db.request(cases[i], 0.5, ref=f"w0-{i}")
    report = db_load.WriterReport(0, acked=list(range(5)))
    checked = db_load.check(path, [report])
    assert (checked["rows"], checked["lost"], checked["duplicated"]) == (5, [], [])

"""The machinery of bench_db_load.py and tests/depal/test_db_load.py: writers, a reader, a check.

Several processes (``multiprocessing``, spawn) write requests into one logistics database
while another reads them the way a run does; afterwards :func:`check` compares what each
writer was told (the call returned: acknowledged; ``LogisticsError``: refused or busy) with
the ``requests`` table, ref by ref. The functions live here, not in the benchmark, so that
the test runs the very same code scaled down (it puts this folder on ``sys.path``; spawned
processes inherit it).
"""

from __future__ import annotations

import contextlib
import importlib.util
import multiprocessing as mp
import random
import sqlite3
import statistics
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if importlib.util.find_spec("depal") is None:  # else the depal installed (or on PYTHONPATH)
    sys.path.insert(0, str(ROOT / "src"))

__all__ = ["ReaderReport", "WriterReport", "as_json", "check", "fsync_probe", "load", "prepare",
           "quantile", "requestable", "summary"]

BUSY = "the database is busy"
"""How :class:`~depal.logistics.LogisticsError` begins when a write waited ``timeout`` in vain."""
SLOW_S = 0.05
"""A write slower than this is listed with its start time (to see what it waited for)."""


@dataclass
class WriterReport:
    """What one writer process did; ``acked`` etc. are request numbers ``i`` of ``w{k}-{i}``."""

    k: int
    acked: list[int] = field(default_factory=list)
    refused: dict[int, str] = field(default_factory=dict)
    """A refusal is an answer (``box b3: already stored …``): its ref must not be in the table."""
    busy: list[int] = field(default_factory=list)
    errors: dict[int, str] = field(default_factory=dict)
    latency_s: list[float] = field(default_factory=list)
    started: float = 0.0
    """``time.time()`` of the first write and just after the last one returned."""
    ended: float = 0.0
    behind_s: float = 0.0
    """How far behind its schedule a write of it started, at most (0: paced as asked)."""
    slow: list[tuple[float, float]] = field(default_factory=list)
    """``(time.time() at the start, seconds)`` of each write that took longer than 50 ms."""


@dataclass
class ReaderReport:
    """What the reading process saw: each poll's query time and the wall time between polls."""

    kind: str
    polls: int = 0
    query_s: list[float] = field(default_factory=list)
    gap_s: list[float] = field(default_factory=list)
    most_open: int = 0
    """The most cases open at once in one poll."""
    stored: int = 0
    """Cases the run stored while the writers wrote (run reader only)."""
    errors: list[str] = field(default_factory=list)
    writes_s: list[tuple[float, float]] = field(default_factory=list)
    """The run's own write transactions: ``(time.time() at the start, seconds)``."""
    ended_early: bool = False
    """The run finished its pallet before the writers were done."""


def quantile(values: list[float], q: float) -> float:
    """The ``q`` quantile (nearest rank) of ``values``; nan for none."""
    if not values:
        return float("nan")
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, round(q * len(ordered) + 0.5) - 1))]


def fsync_probe(folder: str, count: int = 200) -> dict[str, float]:
    """What one small append and ``fsync`` costs in ``folder`` now (ms): with ``synchronous =
    FULL`` every commit pays one, and the write lock is held meanwhile."""
    import os
    import tempfile

    took = []
    fd, name = tempfile.mkstemp(dir=folder, prefix="fsync-probe-")
    try:
        for _ in range(count):
            os.write(fd, b"x" * 128)
            a = time.perf_counter()
            os.fsync(fd)
            took.append(time.perf_counter() - a)
    finally:
        os.close(fd)
        os.unlink(name)
    return {"median_ms": statistics.median(took) * 1000, "p99_ms": quantile(took, 0.99) * 1000}


def prepare(path: str, seed: int = 3, height: float = 1.0) -> list[str]:
    """A fresh database at ``path`` with the catalogue and a generated pallet; returns the
    cases writers may request: the lower half by height, which a run does not reach in
    the seconds the writers write (a request for a stored case is refused, not lost)."""
    from depal.logistics import LogisticsDB
    from depal.selection.generator import PalletSpec, generate_pallet

    for suffix in ("", "-wal", "-shm"):
        Path(path + suffix).unlink(missing_ok=True)
    pallet = generate_pallet(seed, PalletSpec(height_z=height))
    with LogisticsDB(path) as db:
        db.load_catalogue()
        db.import_manifest(pallet)
    return requestable(pallet)


def requestable(pallet: Any) -> list[str]:
    """The lower half of the pallet's cases (by the height of their centre)."""
    ordered = sorted(pallet.boxes, key=lambda b: (b.center[2], b.id))
    return [b.id for b in ordered[: max(1, len(ordered) // 2)]]


# -- the processes (module-level: spawn imports them) ------------------------------------------


def _writer(path: str, k: int, count: int, rate: float | None, cases: list[str],
            ready: Any, go: Any, out: Any, synchronous: str | None = None) -> None:
    """``count`` requests ``w{k}-{i}``, the i-th due ``i / rate`` s after the start (as fast as
    possible for no rate); every answer recorded. ``synchronous``: another setting than the
    database's FULL, to try it (an experiment, not what depal does)."""
    from depal.logistics import LogisticsDB, LogisticsError

    report = WriterReport(k)
    rng = random.Random(k)
    try:
        db = LogisticsDB(path, mode="write")
        if synchronous is not None:
            db._conn.execute(f"PRAGMA synchronous = {synchronous}")
    except LogisticsError as exc:
        report.errors[-1] = f"open: {exc}"
        ready.put(k)
        out.put(report)
        return
    ready.put(k)
    go.wait()
    t0 = time.perf_counter()
    report.started = time.time()
    try:
        for i in range(count):
            if rate:
                due = t0 + i / rate
                wait = due - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                else:
                    report.behind_s = max(report.behind_s, -wait)
            box = cases[rng.randrange(len(cases))]
            a, wall = time.perf_counter(), time.time()
            try:
                db.request(box, round(rng.random(), 3), ref=f"w{k}-{i}")
            except LogisticsError as exc:
                text = str(exc)
                if text.startswith(BUSY):
                    report.busy.append(i)
                elif "already stored" in text or "are stored" in text:
                    report.refused[i] = text
                else:
                    report.errors[i] = text
                continue
            finally:
                took = time.perf_counter() - a
                report.latency_s.append(took)
                if took > SLOW_S:
                    report.slow.append((wall, took))
            report.acked.append(i)
        report.ended = time.time()
    finally:
        db.close()
        out.put(report)


def _reader_loop(path: str, period: float, ready: Any, stop: Any, out: Any) -> None:
    """Poll like the run's sensor (``Depalletizer._requests``): ``open_requests()``, and
    ``stamp_requests`` when a case is newly requested, every ``period`` s."""
    from depal.logistics import LogisticsDB, LogisticsError

    report = ReaderReport("loop")
    seen: set[str] = set()
    try:
        with LogisticsDB(path, mode="write") as db:
            ready.put("reader")
            last = None
            while not stop.is_set():
                a = time.perf_counter()
                if last is not None:
                    report.gap_s.append(a - last)
                last = a
                try:
                    open_now = db.open_requests()
                    report.query_s.append(time.perf_counter() - a)
                    if open_now.keys() - seen:
                        db.stamp_requests(time.perf_counter())
                        seen |= open_now.keys()
                except LogisticsError as exc:
                    report.errors.append(str(exc))
                    continue
                report.polls += 1
                report.most_open = max(report.most_open, len(open_now))
                time.sleep(max(0.0, period - (time.perf_counter() - a)))
    except LogisticsError as exc:
        report.errors.append(f"open: {exc}")
        ready.put("reader")
    out.put(report)


class _Stop(KeyboardInterrupt):
    """Ends the run from inside its sensor, as Ctrl-C would (the run records 'interrupted')."""


def _reader_run(path: str, seed: int, ready: Any, stop: Any, out: Any) -> None:
    """A real ``depal run --db path`` (the manifest recorded in the file), its sensor's
    ``open_requests`` timed, until ``stop`` is set."""
    import logging

    logging.disable(logging.WARNING)
    from depal.run import DepalletizingRun, RunConfig

    report = ReaderReport("run")
    try:
        job = DepalletizingRun(RunConfig(db=path, seed=seed), warn=lambda _t: None)
    except Exception as exc:  # reported, not raised: the parent waits for the report
        report.errors.append(f"start: {exc}")
        ready.put("reader")
        out.put(report)
        return
    polled = job.db.open_requests
    last: list[float] = []

    def timed() -> dict[str, float]:
        if stop.is_set():
            raise _Stop
        a = time.perf_counter()
        if last:
            report.gap_s.append(a - last[0])
        last[:] = [a]
        found = polled()
        report.query_s.append(time.perf_counter() - a)
        report.polls += 1
        report.most_open = max(report.most_open, len(found))
        return found

    job.db.open_requests = timed  # type: ignore[method-assign]
    writing = job.db._write

    @contextlib.contextmanager
    def timed_write(*args: Any, **kwargs: Any) -> Any:
        wall, a = time.time(), time.perf_counter()
        try:
            with writing(*args, **kwargs) as cur:
                yield cur
        finally:
            report.writes_s.append((wall, time.perf_counter() - a))

    job.db._write = timed_write  # type: ignore[method-assign]
    ready.put("reader")
    try:
        job.run()
        report.ended_early = not stop.is_set()
    except _Stop:
        pass
    except Exception as exc:
        report.errors.append(f"run: {exc}")
    finally:
        report.stored = len(job.backend.stored)
        with contextlib.suppress(Exception):
            job.close()
        out.put(report)


# -- the whole ------------------------------------------------------------------------------------


def _get(queue: Any, procs: list[Any], deadline: float) -> Any:
    """The next item of ``queue``; RuntimeError when a process it waits for died first."""
    import queue as queues

    while True:
        try:
            return queue.get(timeout=0.2)
        except queues.Empty:
            dead = [p for p in procs if p.exitcode not in (None, 0)]
            if dead or time.monotonic() > deadline:
                what = f"process {dead[0].pid} exited {dead[0].exitcode}" if dead else "timed out"
                raise RuntimeError(f"the load test failed: {what}") from None


def load(path: str, *, writers: int, count: int, rate: float | None, cases: list[str],
         reader: str = "loop", period: float = 0.01, seed: int = 3,
         timeout: float = 120.0, synchronous: str | None = None,
         ) -> tuple[list[WriterReport], ReaderReport]:
    """Start the reader, wait until it reads, then ``writers`` writers of ``count`` requests
    each at ``rate`` per second each (None: as fast as they can); stop the reader when they
    are done. ``reader`` is ``"loop"`` (:func:`_reader_loop`) or ``"run"`` (a real run)."""
    ctx = mp.get_context("spawn")
    ready, out = ctx.Queue(), ctx.Queue()
    stop, go = ctx.Event(), ctx.Event()
    deadline = time.monotonic() + timeout
    if reader == "run":
        reading = ctx.Process(target=_reader_run, args=(path, seed, ready, stop, out))
    else:
        reading = ctx.Process(target=_reader_loop, args=(path, period, ready, stop, out))
    procs = [ctx.Process(target=_writer,
                         args=(path, k, count, rate, cases, ready, go, out, synchronous))
             for k in range(writers)]
    try:
        reading.start()
        _get(ready, [reading], deadline)
        for p in procs:
            p.start()
        for _ in procs:
            _get(ready, [reading, *procs], deadline)
        go.set()
        reports: list[Any] = [_get(out, [reading, *procs], deadline) for _ in procs]
        stop.set()
        reports.append(_get(out, [reading], deadline))
    finally:
        stop.set()
        for p in [*procs, reading]:
            p.join(timeout=30)
            if p.exitcode is None:  # only our own children, by their handle
                p.kill()
                p.join()
    written = sorted((r for r in reports if isinstance(r, WriterReport)), key=lambda r: r.k)
    (read,) = [r for r in reports if isinstance(r, ReaderReport)]
    killed = [p.pid for p in procs if p.exitcode != 0]
    if killed:
        read.errors.append(f"writer processes {killed} exited abnormally")
    return written, read


def check(path: str, written: list[WriterReport]) -> dict[str, Any]:
    """Every acknowledged ref once in the table, nothing else there: the counts."""
    conn = sqlite3.connect(path)  # reads only; the last to close, it tidies -wal and -shm
    try:
        rows = dict(conn.execute(
            "SELECT ref, COUNT(*) FROM requests WHERE ref IS NOT NULL GROUP BY ref").fetchall())
        total = int(conn.execute("SELECT COUNT(*) FROM requests").fetchone()[0])
        integrity = str(conn.execute("PRAGMA integrity_check").fetchone()[0])
    finally:
        conn.close()
    acked = {f"w{r.k}-{i}" for r in written for i in r.acked}
    refused = {f"w{r.k}-{i}" for r in written for i in r.refused}
    failed = {f"w{r.k}-{i}" for r in written for i in [*r.busy, *r.errors]}
    return {
        "rows": total,
        "acknowledged": len(acked),
        "refused": len(refused),
        "busy": sum(len(r.busy) for r in written),
        "errors": sum(len(r.errors) for r in written),
        "lost": sorted(acked - rows.keys()),
        "duplicated": sorted(ref for ref, n in rows.items() if n > 1),
        "unacknowledged_rows": sorted(rows.keys() - acked),
        "refused_but_written": sorted(refused & rows.keys()),
        "failed_but_written": sorted(failed & rows.keys()),
        "integrity": integrity,
    }


def summary(written: list[WriterReport], read: ReaderReport, checked: dict[str, Any]
            ) -> dict[str, Any]:
    """The figures: write rate, write latency, reader query time, the check."""
    latency = [x for r in written for x in r.latency_s]
    answered = sum(len(r.acked) + len(r.refused) for r in written)
    span = (max(r.ended for r in written) - min(r.started for r in written)) if written else 0.0
    ms = 1000.0
    return {
        "writers": len(written),
        "writes": len(latency),
        "answered": answered,
        "span_s": span,
        "rate_per_s": answered / span if span > 0 else float("nan"),
        "behind_s": max((r.behind_s for r in written), default=0.0),
        "write_ms": {"median": statistics.median(latency) * ms if latency else float("nan"),
                     "p95": quantile(latency, 0.95) * ms, "p99": quantile(latency, 0.99) * ms,
                     "max": max(latency, default=float("nan")) * ms},
        "reader": {"kind": read.kind, "polls": read.polls, "most_open": read.most_open,
                   "stored": read.stored, "ended_early": read.ended_early,
                   "errors": Counter(read.errors).most_common(5),
                   "query_ms": {"median": quantile(read.query_s, 0.5) * ms,
                                "p95": quantile(read.query_s, 0.95) * ms,
                                "max": max(read.query_s, default=float("nan")) * ms},
                   "run_writes": {"n": len(read.writes_s),
                                  "median_ms": quantile([w for _, w in read.writes_s], 0.5) * ms,
                                  "max_ms": max((w for _, w in read.writes_s),
                                                default=float("nan")) * ms},
                   "gap_ms": {"median": quantile(read.gap_s, 0.5) * ms,
                              "p95": quantile(read.gap_s, 0.95) * ms,
                              "max": max(read.gap_s, default=float("nan")) * ms}},
        "check": checked,
        "writer_errors": Counter(e for r in written for e in r.errors.values()).most_common(5),
    }


def as_json(written: list[WriterReport]) -> list[dict[str, Any]]:
    """The writers' reports without their per-write lists (counts only)."""
    out = []
    for r in written:
        d = asdict(r)
        for key in ("acked", "busy", "latency_s"):
            d[key] = len(d[key])
        d["refused"] = len(d["refused"])
        out.append(d)
    return out

"""From a request made in another process to its effect on the run: wall milliseconds.

    .venv/bin/python benchmarks/bench_request_latency.py [--seed 3] [--requests 70]
        [--broker] [--slice 0.5] [--watch 0.02 | --no-watch] [--json OUT.json]

A real ``DepalletizingRun`` (this process) depalletizes the generated 1 m pallet of
``--seed`` with a ``--db`` file. A second process, at random wall times (every 0.3–1.7 s),
requests a case not stored yet, alternating two ways: the real CLI (``depal request BOX
--priority P --db FILE`` as a subprocess) and the API in that process
(``LogisticsDB.request``). With ``--broker`` the run has ``broker=…, cell="c1"`` on a local
Mosquitto and the two ways are ``depal request BOX --priority P --broker HOST:PORT --cell
c1`` and ``depal.site.link.send_request`` (QoS 1, returns on the broker's acknowledgement).
Each request's priority is higher than every earlier one, so each changes the world.

The run listens to its world and notes ``time.time()`` when ``box.requested = P`` is
written (by the run's request thread, or by the sensor with ``--no-watch``) and when the
next ``select_next`` starts. Latencies: world write − the request returned (API: just after the
commit; CLI: after the process exited, so it can be negative), world write − launched,
next selection − returned. The run's ticks are timed too (what each long one spent its
wall time on), since without the thread a request waits for the next tick's sensor.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing as mp
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from db_load import quantile  # noqa: E402

DEPAL = str(Path(sys.executable).with_name("depal"))


# -- the requesting process ------------------------------------------------------------------------


def requester(path: str, broker: str | None, cell: str, count: int, gaps: tuple[float, float],
              seed: int, go: Any, stop: Any, out: Any) -> None:
    """``count`` requests at random moments, CLI and API in turn; each result to ``out``."""
    from depal.logistics import LogisticsDB, LogisticsError

    rng = random.Random(seed)
    reading = LogisticsDB(path, mode="read")
    writing = LogisticsDB(path, mode="write") if broker is None else None
    asked: set[str] = set()
    go.wait()
    for k in range(count):
        if stop.wait(rng.uniform(*gaps)):
            break
        pending = reading.pending()
        fresh = [b for b in pending if b not in asked] or pending
        if not fresh:
            break
        box = rng.choice(fresh)
        asked.add(box)
        priority = round(0.05 + 0.9 * k / max(1, count - 1), 4)  # above every earlier one
        how = "cli" if k % 2 == 0 else "api"
        launched = time.time()
        ok, message = True, ""
        if how == "cli":
            where = (["--db", path] if broker is None else ["--broker", broker, "--cell", cell])
            done = subprocess.run([DEPAL, "request", box, "--priority", str(priority), *where],
                                  capture_output=True, text=True)
            ok, message = done.returncode == 0, (done.stderr or done.stdout).strip()
        elif writing is not None:
            try:
                writing.request(box, priority)
            except LogisticsError as exc:
                ok, message = False, str(exc)
        else:
            from depal.site.link import BrokerError, parse_broker, send_request
            from depal.site.messages import RequestMessage

            try:
                send_request(parse_broker(broker), cell, RequestMessage(
                    box=box, priority=priority, id=f"lat-{k}"))
            except BrokerError as exc:
                ok, message = False, str(exc)
        returned = time.time()
        out.put({"k": k, "box": box, "priority": priority, "how": how, "launched": launched,
                 "returned": returned, "ok": ok, "message": message})
    out.put(None)
    reading.close()
    if writing is not None:
        writing.close()


# -- the run's side: events, ticks, where a tick's time goes ---------------------------------------


class Timers:
    """Exclusive wall time per category, nested calls subtracted from their callers."""

    def __init__(self) -> None:
        self.tick: dict[str, float] = defaultdict(float)
        self._stack: list[list[float]] = []

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        import threading

        main = threading.get_ident()  # the run's thread: the request thread's calls are not its

        def timed(*args: Any, **kwargs: Any) -> Any:
            if threading.get_ident() != main:
                return fn(*args, **kwargs)
            frame = [time.perf_counter(), 0.0]
            self._stack.append(frame)
            try:
                return fn(*args, **kwargs)
            finally:
                self._stack.pop()
                took = time.perf_counter() - frame[0]
                self.tick[name] += took - frame[1]
                if self._stack:
                    self._stack[-1][1] += took

        return timed


class Watch:
    """The run's events and ticks, in wall time."""

    def __init__(self) -> None:
        self.requested: list[tuple[str, float, float]] = []  # box, priority, time.time()
        """From the executive's WORLD events (emitted in the tick whose sensor wrote it)."""
        self.written: list[tuple[str, float, float]] = []
        """From the world's own change listener: the moment of ``World.set``, any thread."""
        self.selections: list[float] = []
        self.ticks: list[dict[str, Any]] = []
        self.timers = Timers()
        self.steps: dict[str, float] = defaultdict(float)
        self.selects: list[tuple[float, dict[str, float]]] = []
        """Each run of Algorithm 1: ``time.time()`` and the requests the world held then."""
        self._tick_start: float | None = None
        self._running: list[str] = []

    def on_event(self, event: Any) -> None:
        from htnexec.events import EventKind

        if event.kind is EventKind.WORLD and event.data:
            now = time.time()
            for entity, attr, old, new in event.data.get("changes", ()):
                if attr == "requested" and new is not None and new != old:
                    self.requested.append((str(entity), float(new), now))
        elif event.kind is EventKind.STARTED and event.primitive == "select_next":
            self.selections.append(time.time())

    def instrument(self, job: Any) -> None:
        """Time the run's ticks (from one sensor pass to the next) and, within each, the
        primitives' steps and the heavy calls: physics, settling, planning, perceiving,
        Algorithm 1, the database."""
        ex, t = job.executive, self.timers

        def written(entity: str, attr: str, old: Any, new: Any) -> None:
            if attr == "requested" and new is not None and new != old:
                self.written.append((str(entity), float(new), time.time()))

        ex.world.subscribe(written)
        sensors = list(ex.sensors)

        def first_sensor(ex_: Any, _sense: Callable[..., Any] = sensors[0]) -> Any:
            self._close_tick(ex_)
            return _sense(ex_)

        ex.sensors[0] = first_sensor
        for i, sense in enumerate(ex.sensors):
            ex.sensors[i] = t.wrap(f"sensor {ex._sensor_labels[i]}", sense)
        step = type(ex)._step  # the Executive has slots: its class is patched (this process)

        def timed_step(ex_: Any, job_: Any) -> None:  # inclusive: what the primitive's step took
            a = time.perf_counter()
            try:
                step(ex_, job_)
            finally:
                self.steps[job_.spec.name] += time.perf_counter() - a

        type(ex)._step = timed_step
        job.cell._step = t.wrap("physics step", job.cell._step)
        job.cell.settle = t.wrap("settle", job.cell.settle)
        job.robot.planner.plan = t.wrap("motion planning", job.robot.planner.plan)
        job.loop.perceive = t.wrap("perceiving", job.loop.perceive)
        select = t.wrap("Algorithm 1 (select)", job.loop._select)

        def noted_select(world: Any) -> Any:
            given = {e: a["requested"] for e, a in list(world.data.items()) if "requested" in a}
            self.selects.append((time.time(), given))
            return select(world)

        job.loop._select = noted_select
        job.db._conn = _TimedConnection(job.db._conn, t)

    def _close_tick(self, ex: Any) -> None:
        now = time.time()
        if self._tick_start is not None:
            self.ticks.append({"start": self._tick_start, "s": now - self._tick_start,
                               "running": self._running, "spent": dict(self.timers.tick),
                               "steps": dict(self.steps)})
        self.timers.tick.clear()
        self.steps.clear()
        self._tick_start = now
        self._running = [n.prim.name for n in ex.running]


class _TimedConnection:
    """The database connection with its ``execute`` timed (every query of LogisticsDB)."""

    def __init__(self, conn: Any, timers: Timers) -> None:
        self._conn = conn
        self.execute = timers.wrap("database", conn.execute)
        self.cursor = lambda: _TimedCursor(conn.cursor(), timers)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._conn, name)


class _TimedCursor:
    def __init__(self, cur: Any, timers: Timers) -> None:
        self._cur = cur
        self.execute = timers.wrap("database", cur.execute)
        self.executemany = timers.wrap("database", cur.executemany)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._cur, name)


# -- the whole ---------------------------------------------------------------------------------------


@contextlib.contextmanager
def _broker(wanted: bool) -> Iterator[str | None]:
    if not wanted:
        yield None
        return
    from depal.site.local_broker import LocalBroker

    with LocalBroker() as running:
        yield running.address


def measure(seed: int, count: int, use_broker: bool, slice_s: float,
            gaps: tuple[float, float], watch_s: float | None = 0.02) -> dict[str, Any]:
    import logging

    logging.disable(logging.WARNING)
    from depal.run import DepalletizingRun, RunConfig
    from depal.selection.generator import PalletSpec, generate_pallet

    pallet = generate_pallet(seed, PalletSpec(height_z=1.0))
    watch = Watch()
    ctx = mp.get_context("spawn")
    go, stop, out = ctx.Event(), ctx.Event(), ctx.Queue()
    with tempfile.TemporaryDirectory(prefix="depal-latency-") as tmp, \
            _broker(use_broker) as address:
        path = str(Path(tmp) / "run.sqlite")
        config = RunConfig(pallet=pallet, pallet_source=f"seed {seed}", seed=seed, db=path,
                           max_sim_s=3600.0, slice_s=slice_s, broker=address,
                           request_watch_s=watch_s,
                           cell="c1" if address else None)
        job = DepalletizingRun(config, on_event=watch.on_event, warn=lambda _t: None)
        asking = ctx.Process(target=requester, args=(path, address, "c1", count, gaps, seed,
                                                     go, stop, out))
        asking.start()
        results: list[dict[str, Any]] = []
        try:
            watch.instrument(job)
            go.set()
            w0 = time.time()
            summary = job.run()
            wall = time.time() - w0
        finally:
            stop.set()
            while (item := out.get(timeout=60)) is not None:
                results.append(item)
            asking.join(30)
            job.close()
    return {"results": results, "watch": watch, "summary": summary, "wall_s": wall,
            "boxes": len(pallet.boxes), "broker": address}


def analyse(m: dict[str, Any]) -> dict[str, Any]:
    watch: Watch = m["watch"]
    samples: list[dict[str, Any]] = []
    changes = watch.written  # the moment of World.set, whichever thread made it
    for r in m["results"]:
        if not r["ok"]:
            samples.append({**r, "world": None})
            continue
        seen = [t for box, p, t in changes
                if box == r["box"] and abs(p - r["priority"]) < 1e-9]
        world = seen[0] if seen else None
        after = [t for t in watch.selections if world is not None and t >= world]
        # Algorithm 1's runs after the request returned: the first, and the first given it
        runs = [(t, seen.get(r["box"], -1.0) >= r["priority"] - 1e-9)
                for t, seen in watch.selects if t >= r["returned"]]
        used = next((t for t, given in runs if given), None)
        samples.append({**r, "world": world, "selection": after[0] if after else None,
                        "first_algorithm1": runs[0][0] if runs else None,
                        "algorithm1_given": used,
                        "missed": sum(1 for t, given in runs if used is None or t < used)})
    ms = 1000.0

    def stats(values: list[float]) -> dict[str, float | int]:
        return {"n": len(values), "median": statistics.median(values) * ms if values else
                float("nan"), "p95": quantile(values, 0.95) * ms,
                "max": max(values, default=float("nan")) * ms}

    out: dict[str, Any] = {}
    for how in ("cli", "api"):
        done = [s for s in samples if s["how"] == how and s["world"] is not None]
        out[how] = {
            "requests": sum(s["how"] == how for s in samples),
            "refused": [s["message"] for s in samples if s["how"] == how and not s["ok"]],
            "not_seen": sum(s["how"] == how and s["ok"] and s["world"] is None for s in samples),
            "command_s": stats([s["returned"] - s["launched"] for s in done]),
            "world_minus_returned": stats([s["world"] - s["returned"] for s in done]),
            "world_minus_launched": stats([s["world"] - s["launched"] for s in done]),
            "selection_minus_returned": stats([s["selection"] - s["returned"] for s in done
                                               if s["selection"] is not None]),
            "algorithm1_minus_returned": stats([s["algorithm1_given"] - s["returned"]
                                                for s in done if s["algorithm1_given"]]),
            "missed_selections": sum(s["missed"] for s in done
                                     if s["algorithm1_given"] is not None),
            "requests_missed": sum(1 for s in done if s["missed"] and s["algorithm1_given"]),
        }
    ticks = watch.ticks
    durations = [t["s"] for t in ticks]
    long = [t for t in ticks if t["s"] > 0.1]
    spent: dict[str, float] = defaultdict(float)
    stepped: dict[str, float] = defaultdict(float)
    for t in long:
        for name, s in t["spent"].items():
            spent[name] += s
        for name, s in t["steps"].items():
            stepped[name] += s
    in_long = sum(t["s"] for t in long)
    spent["other"] = in_long - sum(spent.values())
    out["ticks"] = {
        "n": len(ticks), "median_ms": quantile(durations, 0.5) * ms,
        "p95_ms": quantile(durations, 0.95) * ms, "p99_ms": quantile(durations, 0.99) * ms,
        "max_ms": max(durations, default=float("nan")) * ms,
        "over_100ms": len(long), "wall_in_long_s": in_long,
        "wall_share_in_long": in_long / sum(durations) if durations else float("nan"),
        "long_spent_s": dict(sorted(spent.items(), key=lambda kv: -kv[1])),
        "long_by_primitive_s": dict(sorted(stepped.items(), key=lambda kv: -kv[1])),
    }
    s = m["summary"]
    out["run"] = {"boxes": m["boxes"], "stored": s.stored, "sim_time_s": s.sim_time_s,
                  "wall_s": m["wall_s"], "broker": m["broker"]}
    out["samples"] = samples
    return out


def _row(name: str, st: dict[str, Any]) -> str:
    return (f"| {name} | {st['n']} | {st['median']:.1f} | {st['p95']:.1f} | {st['max']:.1f} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--requests", type=int, default=90)
    parser.add_argument("--broker", action="store_true", help="requests through MQTT")
    parser.add_argument("--slice", type=float, default=0.5, dest="slice_s",
                        help="RunConfig.slice_s: simulated seconds of a motion per tick")
    parser.add_argument("--gaps", type=float, nargs=2, default=(0.3, 1.7),
                        metavar=("MIN", "MAX"), help="wall seconds between two requests")
    parser.add_argument("--watch", type=float, default=0.02, metavar="S", dest="watch_s",
                        help="RunConfig.request_watch_s: the run's request thread looks "
                             "every S wall seconds (default 0.02)")
    parser.add_argument("--no-watch", action="store_const", const=None, dest="watch_s",
                        help="no request thread: requests wait for the next tick's sensor")
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()
    load_before = os.getloadavg()[0]
    m = measure(args.seed, args.requests, args.broker, args.slice_s, tuple(args.gaps),
                args.watch_s)
    a = analyse(m)
    run = a["run"]
    run["load_average"] = [round(load_before, 2), round(os.getloadavg()[0], 2)]
    path = "broker" if args.broker else "database"
    print(f"seed {args.seed}: {run['stored']} of {run['boxes']} cases stored, "
          f"{run['sim_time_s']:.0f} simulated s in {run['wall_s']:.0f} wall s; requests "
          f"through the {path}; slice {args.slice_s:g} s"
          + (f"; the request thread looks every {args.watch_s * 1000:g} ms"
             if args.watch_s else "; no request thread")
          + f"; load average {run['load_average'][0]:.2f} before, "
            f"{run['load_average'][1]:.2f} after ({os.cpu_count()} cores)")
    print("| latency (ms) | n | median | p95 | max |")
    print("|---|---:|---:|---:|---:|")
    for how, label in (("cli", "`depal request`"), ("api", "API" if not args.broker
                                                     else "send_request")):
        h = a[how]
        print(_row(f"{label}: world write − returned", h["world_minus_returned"]))
        print(_row(f"{label}: world write − launched", h["world_minus_launched"]))
        print(_row(f"{label}: next select_next − returned", h["selection_minus_returned"]))
        print(_row(f"{label}: first Algorithm 1 given it − returned",
                   h["algorithm1_minus_returned"]))
        print(_row(f"{label}: the command itself", h["command_s"]))
        print(f"{label}: {h['requests_missed']} requests missed by {h['missed_selections']} "
              "runs of Algorithm 1 that started after they returned", file=sys.stderr)
        if h["refused"] or h["not_seen"]:
            print(f"{label}: {len(h['refused'])} refused, {h['not_seen']} never seen: "
                  f"{sorted(set(h['refused']))[:3]}", file=sys.stderr)
    t = a["ticks"]
    print(f"\nticks: {t['n']}, median {t['median_ms']:.1f} ms, p95 {t['p95_ms']:.0f} ms, "
          f"p99 {t['p99_ms']:.0f} ms, max {t['max_ms']:.0f} ms; {t['over_100ms']} over 100 ms "
          f"hold {100 * t['wall_share_in_long']:.0f} % of the wall time ({t['wall_in_long_s']:.1f} s)")
    print("in those: " + ", ".join(f"{k} {v:.1f} s" for k, v in t["long_spent_s"].items()))
    print("by primitive: " + ", ".join(f"{k} {v:.1f} s"
                                       for k, v in t["long_by_primitive_s"].items()))
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), **a}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

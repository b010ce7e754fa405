"""Does the live view slow the executive down? Tick rate with the view on vs off, one run.

Keeps ``--trees`` store trees alive (about 12 nodes each, ~500 nodes for 42), each
primitive a generator taking ``--steps`` ticks with no shared resource, so every
tick steps dozens of primitives and some tree changes state on most ticks. The
executive ticks as fast as it can on a simulated clock. Phases alternate in one
process (off, events, view, off, events, view, ...):

- ``off``: no subscriber at all (the executive builds no events);
- ``events``: a bare ``deque.append`` subscriber, drained now and then: what any
  subscriber (a log, a test recorder, the view) costs the executive by itself;
- ``view``: a :class:`htnexec.view.LiveView` as ``htnexec run --live`` makes it
  on this simulated clock (it polls: no events), drawing into an in-memory
  terminal (``force_terminal=True``, 160×50) from its own thread;
- ``view+events``: the same view subscribed to the executive's events (what it
  does on the wall clock, or with ``--log``): mostly the ``events`` cost.

Ticks per wall second are what a user sees; ticks per CPU second of the process
(both threads) are steadier on a shared machine and count the drawing thread's
own CPU as cost.

Run: ``.venv/bin/python benchmarks/bench_live.py [--trees 42] [--steps 50] [--phase 3]``
"""

from __future__ import annotations

import argparse
import collections
import io
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from rich.console import Console

from htnexec import Executive, Repository, SimClock, primitive
from htnexec.view import LiveView

ROOT = Path(__file__).resolve().parents[1]


def cell(steps: int) -> list[Any]:
    def motion(name: str, effect: Any) -> Any:
        @primitive(name=name)
        def run(ctx: Any) -> Any:
            (box,) = ctx.args
            for _ in range(steps):
                yield
            effect(ctx.world, box)

        return run

    def release(w: Any, b: str) -> None:
        w.set(b, "taken", False)
        w.set(b, "stored", True)

    return [
        motion("kr60_approach", lambda w, b: w.set(b, "approached", True)),
        motion("kr60_grasp", lambda w, b: w.set(b, "taken", True)),
        motion("kr60_to_reader", lambda w, b: w.set(b, "at_reader", True)),
        motion("read_barcode", lambda w, b: w.set(b, "known", True)),
        motion("ask_target", lambda w, b: w.set(b, "target", "trolley1/1")),
        motion("kr60_transfer", lambda w, b: w.set(b, "at_target", True)),
        motion("kr60_release", release),
    ]


class Refill:
    """A sensor backend: keeps ``n`` store trees allocated (a new box for each one stored)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.next = 0
        self.on = False

    def sense(self, ex: Executive) -> None:
        if len(ex.finished_trees) > 64:  # keep the view's "finished" panel small
            del ex.finished_trees[:-8]
        while self.on and len(ex.trees) < self.n:
            ex.allocate(f"store(b{self.next})")
            self.next += 1


class Sink(io.TextIOBase):
    """A terminal that keeps nothing: counts what the view writes."""

    def __init__(self) -> None:
        self.bytes = 0

    def write(self, s: str) -> int:
        self.bytes += len(s)
        return len(s)

    def isatty(self) -> bool:
        return True


def phase(ex: Executive, refill: Refill, seconds: float) -> tuple[float, float]:
    """Ticks per wall second and per CPU second of the whole process (both threads)."""
    deadline = time.perf_counter() + seconds
    t0, c0, k0 = time.perf_counter(), time.process_time(), ex.ticks
    while time.perf_counter() < deadline:  # run() returns when the last tree is done
        refill.sense(ex)
        ex.run(until=lambda: time.perf_counter() >= deadline)
    n = ex.ticks - k0
    return n / (time.perf_counter() - t0), n / max(1e-9, time.process_time() - c0)


def stagger(ex: Executive, refill: Refill, steps: int) -> None:
    """Allocate the trees one after another so they are at different steps (no lockstep)."""
    gap = max(1, 7 * steps // refill.n)
    for _ in range(refill.n):
        ex.allocate(f"store(b{refill.next})")
        refill.next += 1
        for _ in range(gap):
            ex.tick()
    refill.on = True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trees", type=int, default=42)
    ap.add_argument("--steps", type=int, default=50, help="ticks per primitive")
    ap.add_argument("--phase", type=float, default=3.0, help="seconds per phase")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--fps", type=float, default=12.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    repo = Repository.load(ROOT / "tasks" / "store.schema")
    refill = Refill(args.trees)
    ex = Executive(repo, backends=[cell(args.steps), refill], clock=SimClock(step=0.01))
    stagger(ex, refill, args.steps)
    phase(ex, refill, 1.0)  # warm up
    nodes = ex.live_nodes
    modes = ("off", "events", "view", "view+events")
    wall: dict[str, list[float]] = {k: [] for k in modes}
    cpu: dict[str, list[float]] = {k: [] for k in modes}
    frames = {"view": 0, "view+events": 0}
    render_cpu = {"view": 0.0, "view+events": 0.0}
    for _ in range(args.rounds):
        for mode in modes:
            view: LiveView | None = None
            unsub = None
            if mode == "events":
                inbox: collections.deque[Any] = collections.deque(maxlen=5000)
                unsub = ex.subscribe(inbox.append)
            elif mode.startswith("view"):
                console = Console(file=Sink(), force_terminal=True, width=160, height=50,
                                  color_system="truecolor")
                watch = "events" if mode == "view+events" else "auto"
                view = LiveView(ex, console, fps=args.fps, watch=watch).start()
            w, c = phase(ex, refill, args.phase)
            wall[mode].append(w)
            cpu[mode].append(c)
            if unsub is not None:
                unsub()
            if view is not None:
                view.stop()
                frames[mode] += view.frames
                render_cpu[mode] += view.render_cpu
    med = {k: statistics.median(v) for k, v in wall.items()}
    medc = {k: statistics.median(v) for k, v in cpu.items()}
    seconds = args.rounds * args.phase
    result = {
        "trees": args.trees, "nodes": nodes, "steps": args.steps,
        "phase_s": args.phase, "rounds": args.rounds,
        "ticks_per_wall_s": {k: round(v) for k, v in med.items()},
        "ticks_per_cpu_s": {k: round(v) for k, v in medc.items()},
        "ratio_to_off_wall": {k: round(med[k] / med["off"], 3) for k in modes},
        "ratio_to_off_cpu": {k: round(medc[k] / medc["off"], 3) for k in modes},
        "fps": {k: round(frames[k] / seconds, 1) for k in frames},
        "ms_cpu_per_frame": {k: round(1000 * render_cpu[k] / max(1, frames[k]), 2)
                             for k in frames},
        "rounds_wall": {k: [round(x) for x in v] for k, v in wall.items()},
    }
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"{args.trees} store trees, {nodes} live nodes, primitives of {args.steps} ticks; "
              f"{args.rounds} rounds of {args.phase:g} s per mode, interleaved")
        print(f"  {'mode':<12} {'ticks/s':>9} {'vs off':>7} {'ticks/cpu-s':>12} {'vs off':>7}"
              f"   fps  ms/frame")
        for k in modes:
            extra = (f"  {result['fps'][k]:>5}  {result['ms_cpu_per_frame'][k]:>7}"
                     if k in frames else "")
            print(f"  {k:<12} {med[k]:>9,.0f} {med[k] / med['off']:>7.3f} "
                  f"{medc[k]:>12,.0f} {medc[k] / medc['off']:>7.3f}{extra}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

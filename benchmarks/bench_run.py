"""depal run's numbers for docs/run.md: cycle times at two speeds, wall against simulated time.

    .venv/bin/python benchmarks/bench_run.py [--seeds 0,1,2,3,4] [--boxes 8] [--json OUT.json]

For each seed and each speed (1.0 and the paper's 0.04) one built-in pallet is
depalletized; the table gives cases stored, mean cycle (start of the take to the end of
the release, simulated), simulated and wall seconds, and boxes per wall minute; the
breakdown gives the mean simulated seconds of each store-task primitive, from the
executive's events.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from depal.run import DepalletizingRun, RunConfig  # noqa: E402
from htnexec import EventKind  # noqa: E402


def one(seed: int, boxes: int, speed: float) -> dict[str, object]:
    events: list = []
    t0 = time.perf_counter()
    with DepalletizingRun(RunConfig(seed=seed, boxes=boxes, speed=speed),
                          on_event=events.append, warn=lambda _t: None) as job:
        summary = job.run()
    wall = time.perf_counter() - t0
    started: dict[str, float] = {}
    spans: dict[str, list[float]] = defaultdict(list)
    for e in events:
        if e.kind is EventKind.STARTED:
            started[e.path] = e.time
        elif e.kind is EventKind.FINISHED and e.path in started:
            spans[e.primitive].append(e.time - started.pop(e.path))
    return {
        "seed": seed, "speed": speed, "boxes": summary.boxes, "stored": summary.stored,
        "mean_cycle_s": summary.mean_cycle_s, "sim_s": summary.sim_time_s, "wall_s": wall,
        "reader": sum(r.recognised_by == "reader" for r in summary.per_box),
        "collapses": summary.collapses,
        "primitives": {k: sum(v) / len(v) for k, v in sorted(spans.items())},
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--boxes", type=int, default=8)
    parser.add_argument("--json")
    args = parser.parse_args()
    rows = [one(int(s), args.boxes, speed) for speed in (1.0, 0.04)
            for s in args.seeds.split(",")]
    print("| speed | seed | stored | via reader | mean cycle (s) | simulated (s) | wall (s) "
          "| sim/wall | boxes per wall minute |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['speed']} | {r['seed']} | {r['stored']}/{r['boxes']} | {r['reader']} "
              f"| {r['mean_cycle_s']:.1f} | {r['sim_s']:.1f} | {r['wall_s']:.1f} "
              f"| {r['sim_s'] / r['wall_s']:.0f}x | {60 * r['stored'] / r['wall_s']:.0f} |")
    for speed in (1.0, 0.04):
        group = [r for r in rows if r["speed"] == speed]
        cycles = [r["mean_cycle_s"] for r in group]
        names = sorted({k for r in group for k in r["primitives"]})
        parts = {k: statistics.mean(r["primitives"][k] for r in group if k in r["primitives"])
                 for k in names}
        print(f"\nspeed {speed}: mean cycle {statistics.mean(cycles):.1f} s "
              f"(seeds {min(cycles):.1f}-{max(cycles):.1f}); per primitive (s): "
              + ", ".join(f"{k} {v:.2f}" for k, v in parts.items()))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()

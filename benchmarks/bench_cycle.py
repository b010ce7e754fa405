"""Where a case's cycle goes: per-phase simulated time, and the ratio to the arm's floor.

    .venv/bin/python benchmarks/bench_cycle.py [--builtin 0-4] [--seeds 1-3] [--speed 1.0]
        [--jobs 2] [--json OUT.json]

Runs ``depal run`` at ``--speed`` on the built-in 8-case pallets of ``--builtin`` seeds,
the generated 1 m pallets of ``--seeds`` and the pallets in ``examples/pallets``. For
each stored case: its cycle (the start of its take to its release in the compartment)
split by phase (approach, descend, grasp, lift, reader, transfer, insert, release,
retreat, settle, plan, perceive, ...), and its floor: the same motions — each from the
configuration it started at to the one it ended at — as straight joint-space moves at
the joint limits, with no dwell (vacuum, reader, settling) and no computing. The floor
is what no planner or tuning can beat on those start and goal poses. The arm's work is
the sum of the phases: the cycle less its waits for the logistics side (every case left
going to a location being exchanged).

Also the simulation's pace: simulated seconds per wall second.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if not part:
            continue
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def one(job: tuple[str, str, int | str, float]) -> dict[str, object]:
    import numpy as np

    from depal.cell.timing import time_parameterise
    from depal.run import DepalletizingRun, RunConfig
    from depal.selection.generator import PalletSpec, generate_pallet
    from depal.selection.pallet import load_pallet

    name, kind, source, speed = job
    if kind == "builtin":
        config = RunConfig(seed=int(source), speed=speed, max_sim_s=3600.0)
    elif kind == "generated":
        config = RunConfig(pallet=generate_pallet(int(source), PalletSpec(height_z=1.0)),
                           pallet_source=name, seed=int(source), speed=speed,
                           max_sim_s=3600.0)
    else:
        config = RunConfig(pallet=load_pallet(str(source)), pallet_source=name, speed=speed,
                           max_sim_s=3600.0)
    floors: Counter[str] = Counter()
    t0 = time.perf_counter()
    with DepalletizingRun(config, warn=lambda _t: None) as run:
        backend = run.backend
        vmax = run.robot.kr60.vmax
        skill = backend.skill

        def counted(box, steps):  # type: ignore[no-untyped-def]
            report = yield from skill(box, steps)
            if box is not None:
                floors[box] += sum(
                    time_parameterise([np.array([t.start, t.end])], vmax).duration
                    for t in report.trajectories)
            return report

        backend.skill = counted  # type: ignore[method-assign]
        summary = run.run()
        wall = time.perf_counter() - t0
        specs = run.cell.specs  # the simulator's truth, here only: was it recognised right?
        cases = [{"id": r.id, "cycle_s": r.cycle_s, "floor_s": floors[r.id],
                  "recognised_by": "size" if r.by_size else r.recognised_by,
                  "right": r.id not in specs or r.barcode == specs[r.id].barcode,
                  "phases": dict(r.phases)}
                 for r in summary.per_box if r.cycle_s is not None]
    return {"pallet": name, "boxes": summary.boxes, "stored": summary.stored,
            "sim_time_s": summary.sim_time_s, "wall_time_s": wall, "cases": cases}


def _stats(values: list[float]) -> str:
    if not values:
        return "—"
    vs = sorted(values)
    p95 = vs[min(len(vs) - 1, round(0.95 * (len(vs) - 1)))]
    return f"{statistics.mean(vs):.2f} / {statistics.median(vs):.2f} / {p95:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--builtin", type=_seeds, default=_seeds("0-4"))
    parser.add_argument("--seeds", type=_seeds, default=_seeds("1-3"))
    parser.add_argument("--speed", type=float, default=1.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--no-examples", action="store_true")
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()
    jobs: list[tuple[str, str, int | str, float]] = [
        (f"built-in {s}", "builtin", s, args.speed) for s in args.builtin]
    jobs += [(f"generated {s}", "generated", s, args.speed) for s in args.seeds]
    if not args.no_examples:
        jobs += [(p.name, "file", str(p), args.speed)
                 for p in sorted((ROOT / "examples" / "pallets").glob("*.json"))]
    t0 = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for row in pool.map(one, jobs):
            rows.append(row)
            print(f"{row['pallet']}: {row['stored']}/{row['boxes']} in "
                  f"{row['wall_time_s']:.0f} s", file=sys.stderr, flush=True)
    cases = [c for r in rows for c in r["cases"]]  # type: ignore[attr-defined]
    by_vision = [c for c in cases if c["recognised_by"] == "vision"]
    by_size = [c for c in cases if c["recognised_by"] == "size"]
    by_reader = [c for c in cases if c["recognised_by"] == "reader"]
    # the arm's work: the phases (its motions, dwells and its waits for the computer);
    # the cycle also holds its waits for the logistics side (a location being exchanged)
    print("| cases | n | cycle mean / median / p95 (s) | the arm's work mean / median / p95 (s) "
          "| floor mean (s) | work / floor |")
    print("|---|---|---|---|---|---|")
    for name, group in (("all", cases), ("label read by vision", by_vision),
                        ("recognised by size and weight", by_size),
                        ("read at the reader", by_reader)):
        if not group:
            continue
        cyc = [float(c["cycle_s"]) for c in group]
        work = [sum(c["phases"].values()) for c in group]
        flo = [float(c["floor_s"]) for c in group]
        ratio = statistics.mean(w / f for w, f in zip(work, flo, strict=True) if f > 0)
        print(f"| {name} | {len(group)} | {_stats(cyc)} | {_stats(work)} "
              f"| {statistics.mean(flo):.2f} | {ratio:.2f} |")
    phases: Counter[str] = Counter()
    for c in cases:
        phases.update(c["phases"])
    total = sum(phases.values())
    print("\n| phase | mean per case (s) | share |")
    print("|---|---|---|")
    for phase, secs in phases.most_common():
        print(f"| {phase} | {secs / len(cases):.2f} | {100 * secs / total:.0f} % |")
    sim = sum(float(r["sim_time_s"]) for r in rows)
    wall = sum(float(r["wall_time_s"]) for r in rows)
    stored = sum(int(r["stored"]) for r in rows)
    boxes = sum(int(r["boxes"]) for r in rows)
    print(f"\n{stored} of {boxes} cases stored on {len(rows)} pallets at speed {args.speed}; "
          f"simulated {sim:.0f} s in {wall:.0f} s of wall time ({sim / wall:.1f} simulated "
          f"s per wall s, one process); {time.perf_counter() - t0:.0f} s on {args.jobs} "
          f"processes; {sum(not c['right'] for c in cases)} recognised as another product")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows}, indent=2))


if __name__ == "__main__":
    main()

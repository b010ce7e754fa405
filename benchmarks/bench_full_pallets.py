"""depal run on pallets as they arrive: how much of each pallet the cell stores, and at what cost.

    .venv/bin/python benchmarks/bench_full_pallets.py [--seeds 1-20] [--height 1.0]
        [--fault-drop 0] [--jobs 2] [--json OUT.json]

Each seeded pallet is ``depal generate --seed S --height H`` (mixed cases on the
1.6 × 0.8 m footprint, 20–45 of them at 1 m), plus every pallet in ``examples/pallets``;
each is depalletized at full speed with the default cell and catalogue. The table gives
cases stored of cases on the pallet (let go in their compartment, and come to rest there:
the simulator checks the second part, which the cell cannot see) under their own barcode;
the cases in the exception location (no label read anywhere and a size and weight that
more than one product of the manifest has: staff tell what they are); the cases left and
why; collapses, trolley exchanges, mean cycle (simulated), simulated and wall seconds. Runs fan out over
``--jobs`` processes; each run is seeded, so the figures do not depend on the fan-out.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def one(job: tuple[str, int | str, float, float]) -> dict[str, object]:
    from depal.run import DepalletizingRun, RunConfig
    from depal.selection.generator import PalletSpec, generate_pallet
    from depal.selection.pallet import load_pallet

    name, source, height, fault_drop = job
    if isinstance(source, int):
        pallet = generate_pallet(source, PalletSpec(height_z=height))
        seed = source
    else:
        pallet = load_pallet(source)
        seed = 0
    t0 = time.perf_counter()
    # a guard, not a target: a pallet the cell has not emptied in an hour of simulated
    # time is reported as stopped (the table says so), not waited for
    config = RunConfig(pallet=pallet, pallet_source=name, seed=seed, fault_drop=fault_drop,
                       max_sim_s=3600.0)
    with DepalletizingRun(config, warn=lambda _t: None) as run:
        summary = run.run()
        notices = run.db.notices()
        misplaced = dict(run.backend.misplaced)
        # the simulator's truth, here only: a case stored under another product's barcode
        # stands in that product's location, not its own
        specs = run.cell.specs
        excepted = {}  # no barcode known: stored in the exception location, for staff
        for r in summary.per_box:
            if r.stored_at is None or r.id not in specs or r.id in misplaced:
                continue
            if r.barcode is None:
                excepted[r.id] = r.target
            elif r.barcode != specs[r.id].barcode:
                misplaced[r.id] = f"as {r.barcode} (it is {specs[r.id].barcode}), in {r.target}"
        by_size = sum(r.by_size for r in summary.per_box if r.stored_at is not None)
        levelled, creeps = run.robot.levelled, run.robot.creeps
    wall = time.perf_counter() - t0
    return {
        "pallet": name,
        "boxes": summary.boxes,
        # stored: let go inside their compartment and come to rest there (the simulator
        # checks the second part: the cell sees nothing inside a trolley)
        "stored": summary.stored - len(misplaced) - len(excepted),
        "excepted": [{"id": b, "location": where} for b, where in sorted(excepted.items())],
        "failed": [{"id": b, "reason": f"recognised {where}" if where.startswith("as ")
                    else f"let go in its compartment, came to rest {where}"}
                   for b, where in sorted(misplaced.items())]
        + [{"id": b, "reason": r} for b, r in summary.failed],
        "collapses": summary.collapses,
        "exchanges": len(summary.exchanges),
        "by_size": by_size,
        "by_reader": sum(r.recognised_by == "reader" for r in summary.per_box
                         if r.stored_at is not None),
        "levelled": levelled,
        "creeps": creeps,
        "stopped": summary.stopped,
        "operator_notices": sum(n["kind"] == "operator" for n in notices),
        "mean_cycle_s": summary.mean_cycle_s,
        "sim_time_s": summary.sim_time_s,
        "wall_time_s": wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=_seeds, default=_seeds("1-20"))
    parser.add_argument("--height", type=float, default=1.0)
    parser.add_argument("--fault-drop", type=float, default=0.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--no-examples", action="store_true")
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()
    jobs: list[tuple[str, int | str, float, float]] = [
        (f"seed {s}", s, args.height, args.fault_drop) for s in args.seeds]
    if not args.no_examples:
        jobs += [(p.name, str(p), args.height, args.fault_drop)
                 for p in sorted((ROOT / "examples" / "pallets").glob("*.json"))]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = []
        for row in pool.map(one, jobs):
            rows.append(row)
            print(f"{row['pallet']}: {row['stored']}/{row['boxes']} in {row['wall_time_s']:.0f} s",
                  file=sys.stderr, flush=True)
    total_wall = time.perf_counter() - t0
    print("| pallet | stored | exception location | left (why) | collapses | exchanges "
          "| mean cycle (s) | simulated (s) | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        left = "; ".join(f"{f['id']}: {f['reason']}" for f in r["failed"]) or "—"
        if r["stopped"]:
            left = f"{r['stopped']}; {left}"
        cycle = f"{r['mean_cycle_s']:.1f}" if r["mean_cycle_s"] is not None else "—"
        excepted = ", ".join(e["id"] for e in r["excepted"]) or "—"
        print(f"| {r['pallet']} | {r['stored']}/{r['boxes']} | {excepted} | {left} "
              f"| {r['collapses']} | {r['exchanges']} | {cycle} | {r['sim_time_s']:.0f} "
              f"| {r['wall_time_s']:.0f} |")
    boxes = sum(int(r["boxes"]) for r in rows)
    stored = sum(int(r["stored"]) for r in rows)
    excepted = sum(len(r["excepted"]) for r in rows)
    cycles = [float(r["mean_cycle_s"]) for r in rows if r["mean_cycle_s"] is not None]
    print(f"\n{stored} of {boxes} cases stored in their location ({100 * stored / boxes:.1f} %)"
          f" and {excepted} in the exception location (no label read, size and weight not"
          f" one product's: {100 * (stored + excepted) / boxes:.1f} % handled) on {len(rows)} "
          f"pallets; {sum(int(r['collapses']) for r in rows)} collapses, "
          f"{sum(int(r['exchanges']) for r in rows)} exchanges; "
          f"{sum(int(r['by_size']) for r in rows)} recognised by size and weight, "
          f"{sum(int(r['by_reader']) for r in rows)} at the reader; "
          f"{sum(int(r['levelled']) for r in rows)} taken tilted and levelled, "
          f"{sum(int(r['creeps']) for r in rows)} pads felt on for a face; mean cycle "
          f"{statistics.mean(cycles):.1f} s; {total_wall:.0f} s of wall time on "
          f"{args.jobs} processes")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "wall_s": total_wall}, indent=2))


if __name__ == "__main__":
    main()

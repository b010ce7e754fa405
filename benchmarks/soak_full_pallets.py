"""Soak: full pallets as they arrive, with cases dropping in transit. No run may end in a
traceback, and every case must be accounted for: stored exactly once, or reported.

    .venv/bin/python benchmarks/soak_full_pallets.py [--seeds 1-50] [--fault-drop 0.3]
        [--height 1.0] [--jobs 2] [--json OUT.json]

Each pallet is ``depal generate --seed S --height H`` (20–45 mixed cases at 1 m), run at
full speed with ``--fault-drop`` (the chance per transfer that the suction fails on the
way). Per pallet the checks are those of ``tests/depal/test_soak.py`` (which runs 50 small
pallets in the test suite, where these would take too long): no case stored twice; the
logistics database's stored rows are the run's; the stored and the failed cases are
disjoint and together every case on the pallet; every failed case has a reason; a case
that fell where the arm could not take it again has an ``operator`` notice. The table
gives, per pallet, what was stored, dropped, taken again after a drop, and reported.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from depal.run import RunSummary

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from bench_full_pallets import _seeds  # noqa: E402  (the same --seeds syntax)


def _accounting(summary: RunSummary, ids: set[str], stored_rows: list[dict[str, Any]],
                notices: list[dict[str, Any]]) -> list[str]:
    """What is wrong with a run's books (empty: every case accounted for)."""
    wrong = []
    stored = [r.id for r in summary.per_box]
    failed = dict(summary.failed)
    if len(stored) != len(set(stored)):
        wrong.append("a case stored twice")
    if [row["id"] for row in stored_rows] != stored:
        wrong.append("the database's stored rows differ from the run's")
    if set(stored) | set(failed) != ids:
        wrong.append(f"unaccounted: {sorted(ids - set(stored) - set(failed))}")
    if set(stored) & set(failed):
        wrong.append(f"stored and failed: {sorted(set(stored) & set(failed))}")
    if not all(failed.values()):
        wrong.append("a failed case without a reason")
    for box, reason in failed.items():
        if "dropped in transit" in reason and not any(
                n["kind"] == "operator" and n["box"] == box for n in notices):
            wrong.append(f"{box} fell out of reach without an operator notice")
    return wrong


def one(job: tuple[int, float, float]) -> dict[str, object]:
    from depal.run import DepalletizingRun, RunConfig
    from depal.selection.generator import PalletSpec, generate_pallet

    seed, height, fault_drop = job
    t0 = time.perf_counter()
    try:
        pallet = generate_pallet(seed, PalletSpec(height_z=height))
        config = RunConfig(pallet=pallet, pallet_source=f"seed {seed}", seed=seed,
                           fault_drop=fault_drop, max_sim_s=3600.0)
        with DepalletizingRun(config, warn=lambda _t: None) as run:
            summary = run.run()
            stored_rows = run.db.show()["stored"]
            notices = run.db.notices()
            ids = {b.id for b in run.pallet.boxes}
        wrong = _accounting(summary, ids, stored_rows, notices)
        return {
            "seed": seed, "boxes": summary.boxes, "stored": summary.stored,
            "dropped": sum(r.drops for r in summary.per_box)
            + sum("dropped in transit" in r for _b, r in summary.failed),
            "retaken": sum(1 for r in summary.per_box if r.drops),
            "reported": len(summary.failed),
            "operator_notices": sum(n["kind"] == "operator" for n in notices),
            "collapses": summary.collapses, "stopped": summary.stopped,
            "wrong": wrong, "traceback": None,
            "sim_time_s": summary.sim_time_s, "wall_time_s": time.perf_counter() - t0,
        }
    except Exception:  # the soak's question: does any run end in one?
        return {"seed": seed, "boxes": 0, "stored": 0, "dropped": 0, "retaken": 0,
                "reported": 0, "operator_notices": 0, "collapses": 0, "stopped": None,
                "wrong": ["traceback"], "traceback": traceback.format_exc(),
                "sim_time_s": 0.0, "wall_time_s": time.perf_counter() - t0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1-50")
    parser.add_argument("--fault-drop", type=float, default=0.3)
    parser.add_argument("--height", type=float, default=1.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", dest="json_out")
    args = parser.parse_args()
    jobs = [(s, args.height, args.fault_drop) for s in _seeds(args.seeds)]
    t0 = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(args.jobs) as pool:
        for row in pool.map(one, jobs):
            rows.append(row)
            print(f"seed {row['seed']}: {row['stored']}/{row['boxes']} stored, "
                  f"{row['dropped']} dropped, {row['retaken']} taken again, "
                  f"{'ok' if not row['wrong'] else row['wrong']}", flush=True)
    wall = time.perf_counter() - t0
    print()
    print("| pallet | stored | drops | taken again after a drop | reported | operator notices "
          "| collapses | books |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| seed {r['seed']} | {r['stored']}/{r['boxes']} | {r['dropped']} | "
              f"{r['retaken']} | {r['reported']} | {r['operator_notices']} | "
              f"{r['collapses']} | {'ok' if not r['wrong'] else '; '.join(r['wrong'])} |")
    boxes = sum(int(r["boxes"]) for r in rows)
    stored = sum(int(r["stored"]) for r in rows)
    bad = [r for r in rows if r["wrong"]]
    tracebacks = [r for r in rows if r["traceback"]]
    print()
    print(f"{len(rows)} pallets at fault-drop {args.fault_drop}: {stored} of {boxes} cases "
          f"stored ({100 * stored / max(1, boxes):.1f} %), "
          f"{sum(int(r['dropped']) for r in rows)} drops, "
          f"{sum(int(r['retaken']) for r in rows)} cases taken again after a drop; "
          f"{len(rows) - len(bad)} of {len(rows)} pallets with every case accounted for, "
          f"{len(tracebacks)} tracebacks; {wall:.0f} s of wall time on {args.jobs} processes")
    for r in tracebacks:
        print(f"\nseed {r['seed']}:\n{r['traceback']}")
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()

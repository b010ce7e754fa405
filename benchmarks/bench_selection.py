"""Algorithm 1 (graph + scores + pick) at 100, 1,000 and 10,000 boxes, against all-pairs graphs.

Run by hand: ``python benchmarks/bench_selection.py [--quick]``. Prints one row per size:
the median time of :func:`depal.selection.select` (spatially hashed graph), of the hashed
graph alone, of the naive pure-Python all-pairs builder and of the numpy all-pairs one,
and the growth exponent fitted to the select times. ``--quick`` skips the naive builder
at 10,000 boxes (about 10⁸ pair tests, minutes of pure Python).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from depal.selection import select
from depal.selection.graph import build_graph, build_graph_naive

# the pallets and the timer of bench_select_cli.py: two generated halves of small cases
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_select_cli import big_pallet as wide_pallet
from bench_select_cli import median_time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="no naive builder at 10,000")
    args = parser.parse_args()
    sizes = (100, 1_000, 10_000)
    rows = []
    for n in sizes:
        boxes = wide_pallet(n)
        rng = np.random.default_rng(n)
        requests = {boxes[int(i)].id: 0.8 for i in rng.choice(n, size=3, replace=False)}
        repeats = 30 if n <= 1_000 else 5
        t_select = median_time(lambda b=boxes, r=requests: select(b, r, 0.5), repeats)
        t_graph = median_time(lambda b=boxes: build_graph(b, dense_up_to=0), repeats)
        edges = build_graph(boxes).graph.number_of_edges()
        if n < 10_000 or not args.quick:
            t_naive = median_time(lambda b=boxes: build_graph_naive(b), 3 if n <= 1_000 else 1)
        else:
            t_naive = math.nan
        t_dense = (
            median_time(lambda b=boxes, k=n: build_graph(b, dense_up_to=k), 5)
            if n <= 2_000
            else math.nan
        )
        rows.append((n, edges, t_select, t_graph, t_naive, t_dense))
        print(f"measured n={n}", flush=True)

    slope = np.polyfit(np.log([r[0] for r in rows]), np.log([r[2] for r in rows]), 1)[0]
    print()
    print(
        "| boxes | edges | select (ms) | hashed graph (ms) | naive graph (ms) | numpy all-pairs (ms) |"
    )
    print("|---:|---:|---:|---:|---:|---:|")
    for n, edges, t_select, t_graph, t_naive, t_dense in rows:
        cells = [
            f"{1e3 * t:.1f}" if not math.isnan(t) else "—"
            for t in (t_select, t_graph, t_naive, t_dense)
        ]
        print(f"| {n:,} | {edges:,} | " + " | ".join(cells) + " |")
    print(f"\nselect time grows as n^{slope:.2f} (least-squares fit over the three sizes)")


if __name__ == "__main__":
    main()

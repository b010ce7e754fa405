"""Algorithm 1 under each strategy at 100, 1,000 and 10,000 cases (the stable strategy's
cost beside plain h + l).

    .venv/bin/python benchmarks/bench_strategies.py [--repeats 30]

The pallets are bench_select_cli.py's (two generated halves of small cases side by
side, the lowest n), three requests at p = 0.8; the time is one ``select`` call, G
included, median of ``--repeats``. Figures in docs/benchmarks.md, "Strategies".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from bench_select_cli import big_pallet, median_time

from depal.selection import select
from depal.selection.strategies import Strategy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    print(f"{'n':>6} " + " ".join(f"{s.value:>10}" for s in Strategy) + "   (ms per select)")
    for n in (100, 1_000, 10_000):
        boxes = big_pallet(n)
        rng = np.random.default_rng(n)
        requests = {boxes[int(i)].id: 0.8 for i in rng.choice(n, size=3, replace=False)}
        repeats = args.repeats if n <= 1_000 else max(3, args.repeats // 6)
        times = [median_time(lambda s=s, b=boxes, r=requests: select(b, r, 0.5, strategy=s),
                             repeats) for s in Strategy]
        print(f"{n:>6} " + " ".join(f"{1e3 * t:>10.2f}" for t in times))


if __name__ == "__main__":
    main()

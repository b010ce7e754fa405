"""Case study 1 end to end: 50 pallets per weight, 5 weights, both modalities (500 executions).

Run by hand: ``python benchmarks/bench_table1.py [--runs 50] [--engine direct|executive]``.
Prints the wall time, the time per execution and per selection (Algorithm 1 call).
"""

from __future__ import annotations

import argparse
import time

from depal.experiments import DirectEngine, run_table1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--engine", choices=["direct", "executive"], default="direct")
    args = parser.parse_args()
    engine = DirectEngine
    if args.engine == "executive":
        from depal.experiments.executive_engine import ExecutiveEngine

        engine = ExecutiveEngine  # type: ignore[assignment]
    start = time.perf_counter()
    result = run_table1(runs=args.runs, seed=args.seed, engine=engine)
    seconds = time.perf_counter() - start
    executions = 2 * args.runs * len(result.waits)
    # every execution stores its whole pallet: one selection per box
    data = result.to_json()
    requests = sum(row["h_only"]["n"] for row in data["rows"])
    print(f"engine: {args.engine}; {executions} executions, {requests} requests per modality")
    print(f"wall time: {seconds:.1f} s ({1e3 * seconds / executions:.1f} ms per execution)")


if __name__ == "__main__":
    main()

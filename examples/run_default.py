"""depal run from Python: the simulated KR60 cell depalletizes a seeded mixed pallet.

    .venv/bin/python examples/run_default.py            # the built-in 8-case pallet
    .venv/bin/python examples/run_default.py --boxes 4 --request b2:0.9@10

The same as ``depal run``, spelt out: a :class:`~depal.run.RunConfig` says what to run,
a :class:`~depal.run.DepalletizingRun` builds the cell, the logistics database and the
executive, ``run()`` depalletizes and returns the summary (SUMMARY.json is
``summary.to_json()``). Copy it and change what you need: another pallet
(``load_pallet("my_pallet.json")``), requests that arrive during the run, the speed, a
database file to look at with ``depal db show --db FILE`` afterwards.
"""

from __future__ import annotations

import argparse
import json

from depal.run import DepalletizingRun, RunConfig, ScheduledRequest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--boxes", type=int, default=8)
    parser.add_argument("--speed", type=float, default=1.0)
    parser.add_argument("--db", help="a logistics database file to record the run in")
    parser.add_argument("--request", action="append", default=[], metavar="BOX:PRIORITY@TIME",
                        help="a request arriving at TIME simulated seconds, e.g. b2:0.9@10")
    args = parser.parse_args()

    requests = []
    for text in args.request:
        box, _, rest = text.partition(":")
        priority, _, at = rest.partition("@")
        requests.append(ScheduledRequest(float(at or 0), box, float(priority)))

    config = RunConfig(seed=args.seed, boxes=args.boxes, speed=args.speed, db=args.db,
                       requests=requests)

    def stored(record, job):  # called as each case goes into its compartment
        print(f"{job.clock.now():7.1f} s  {record.id} -> {record.target} "
              f"({record.grasp} grasp, read by {record.recognised_by}, "
              f"cycle {record.cycle_s:.1f} s)")

    with DepalletizingRun(config, on_stored=stored) as job:
        summary = job.run()
        # the cell is still there: look at where each case ended up
        for record in summary.per_box:
            assert job.cell.in_compartment(record.id, record.target)

    print(json.dumps(summary.to_json(), indent=2))


if __name__ == "__main__":
    main()

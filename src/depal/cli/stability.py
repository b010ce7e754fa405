"""``depal experiment stability``: the three strategies side by side, in physics.

:func:`add_stability_command` adds the experiment to ``depal experiment``;
:func:`cmd_stability` runs it (docs/results.md, "Stability in physics"). Imports the
experiment, and PyBullet, only when the command runs.
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

from depal.cli.run import STRATEGIES

__all__ = ["STRATEGIES", "STRATEGY_HELP", "add_stability_command", "cmd_stability",
           "strategy_names"]

STRATEGY_HELP = ("h_only (s = h, requests ignored), h_plus_l (the paper's Eq. 3) or stable "
                 "(blockers of requests first, pillars avoided; docs/selection.md)")


def strategy_names(text: str) -> list[str]:
    """An argparse type: strategies separated by commas."""
    from depal.selection.strategies import Strategy

    names = [part.strip() for part in text.split(",") if part.strip()]
    known = [s.value for s in Strategy]
    for name in names:
        if name not in known:
            raise argparse.ArgumentTypeError(
                f"unknown strategy {name!r} (one of {', '.join(known)})")
    if not names:
        raise argparse.ArgumentTypeError("no strategy given")
    return names


def add_stability_command(which: Any, weights: Any, positive_int: Any, bounded: Any) -> None:
    stability = which.add_parser(
        "stability", help="the strategies side by side: requests served against collapses, "
                          "pillars and support, each removal replayed in physics")
    stability.add_argument("--runs", type=positive_int, default=20,
                           help="pallets (case study 1's) each strategy empties (default 20)")
    stability.add_argument("--weights", type=weights, default=[0.1, 0.3, 0.5, 0.7, 0.9],
                           metavar="W,W,...",
                           help="weights of h+l (default 0.1,0.3,0.5,0.7,0.9)")
    stability.add_argument("--strategies", type=strategy_names,
                           default=list(STRATEGIES), metavar="S,S,...",
                           help="which to run (default all three): " + STRATEGY_HELP)
    stability.add_argument("--seed", type=int, default=0, help="seed of the first pallet")
    stability.add_argument("--jobs", type=positive_int, default=None,
                           help="processes (default: the machine's cores)")
    stability.add_argument("--jolt", type=bounded("g", 0.0, 1.0), default=None, metavar="G",
                           help="after each removal, also the jolt test at G g (0.4: the "
                                "strongest a whole load survives); four short simulations "
                                "per removal, about ten times the cost")
    stability.add_argument("--no-physics", action="store_true",
                           help="pillars and waits only, no PyBullet (fast)")
    stability.add_argument("--json", metavar="OUT.json", help="write the JSON ('-' for stdout)")
    stability.add_argument("--plot", metavar="OUT.png",
                           help="draw actions-to-request against pillars and collapses")


def cmd_stability(args: argparse.Namespace, console: Any, write_json: Any) -> int:
    from depal.errors import DataError
    from depal.experiments.stability import Arm, run_stability
    from depal.selection.strategies import Strategy
    from depal.selection.validation import weight_problems

    problems = [p for w in args.weights for p in weight_problems(w)]
    if problems:
        raise DataError(problems)
    arms: list[Arm] = []
    for name in args.strategies:
        strategy = Strategy(name)
        if strategy is Strategy.H_PLUS_L:
            arms += [Arm(strategy, w) for w in args.weights]
        else:
            arms.append(Arm(strategy, 0.0 if strategy is Strategy.H_ONLY
                            else max(args.weights)))
    jobs = args.jobs or os.cpu_count() or 1
    start = time.perf_counter()
    from depal.cli.run import native_output_hidden

    with native_output_hidden():  # PyBullet's banners, in every worker, off stdout
        result = run_stability(runs=args.runs, seed=args.seed, arms=arms, jobs=jobs,
                               physics=not args.no_physics, jolt=args.jolt)
    seconds = time.perf_counter() - start
    if args.json:
        write_json(result.to_json(), args.json)
    if args.json != "-":
        from depal.experiments.report import print_stability

        print_stability(console, result, seconds)
    if args.plot:
        from depal.experiments.plots import plot_stability

        plot_stability(result, args.plot)
    return 0

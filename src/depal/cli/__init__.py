"""The ``depal`` command: box selection, the paper's case studies, plots and schemas.

Exit status: 0 success, 1 bad data or failed work (one line per problem, never a
traceback), 2 usage. Every command prints for a person by default; ``--json`` gives
the stable format documented in docs/. Heavy imports (matplotlib) happen inside commands.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

from depal.cli.logistics import LOGISTICS_HANDLERS, add_logistics_commands
from depal.cli.run import RUN_HANDLERS, STRATEGIES, add_run_command, bounded, positive_int
from depal.cli.stability import STRATEGY_HELP, add_stability_command
from depal.errors import DataError
from htnexec.errors import ConfigurationError
from htnexec.output import console, write_json

__all__ = ["main"]


class _UsageError(Exception):
    """Arguments that argparse accepted but that make no sense together (exit 2)."""


def _request(text: str) -> tuple[str, float]:
    box, sep, priority = text.rpartition(":")
    if not sep or not box:
        raise argparse.ArgumentTypeError(f"expected BOX_ID:PRIORITY, got {text!r}")
    try:
        return box, float(priority)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"priority of {box} is not a number: {priority!r}"
        ) from None


def _speeds(text: str) -> list[float]:
    """``0.04,1``: speed fractions in (0, 1], each once, in the order given."""
    out: list[float] = []
    for part in text.split(","):
        try:
            value = float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected speed fractions separated by commas: {text!r}") from None
        if not 0.0 < value <= 1.0:
            raise argparse.ArgumentTypeError(f"a speed must be in (0, 1], got {part.strip()}")
        if value not in out:
            out.append(value)
    return out


def _weights(text: str) -> list[float]:
    try:
        weights = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas: {text!r}"
        ) from None
    if not weights:
        raise argparse.ArgumentTypeError("no weights given")
    return weights


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="depal", description="Depalletizing box selection and the paper's case studies."
    )
    parser.add_argument("--version", action="version", version=f"depal {_version()}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    select = commands.add_parser("select", help="one run of Algorithm 1 on a pallet")
    select.add_argument("--pallet", required=True, metavar="PALLET.json",
                        help="the pallet's cases (depal schema pallet)")
    select.add_argument(
        "--request", action="append", default=[], type=_request, metavar="BOX_ID:PRIORITY",
        help="a requested case and its priority in [0, 1]; repeat for several",
    )
    select.add_argument("--w", type=float, default=0.5, help="weight of l in Eq. 3 (default 0.5)")
    select.add_argument("--strategy", choices=STRATEGIES,
                        default="h_plus_l", help="the order of the grasp checks (default "
                                                 "h_plus_l): " + STRATEGY_HELP)
    select.add_argument("--json", nargs="?", const="-", metavar="OUT.json",
                        help="write the JSON (docs/selection.md) to a file, or to stdout with "
                             "'-' or no file; compact unless stdout is a terminal")
    select.add_argument("--pretty", action="store_true",
                        help="with --json: indented JSON, also off a terminal")

    schema = commands.add_parser("schema", help="print a JSON Schema")
    schema.add_argument("what", choices=["pallet", "selection"],
                        help="pallet (the input of select and run) or selection (select's JSON)")

    generate = commands.add_parser("generate", help="write a seeded random mixed pallet")
    generate.add_argument("--seed", type=int, default=0,
                          help="seed of the random load: the same seed, the same pallet")
    generate.add_argument("--height", type=bounded("metres", 0.1, 1.8), default=1.0,
                          metavar="METRES",
                          help="height of the load on the 1.6 x 0.8 m pallet (default 1.0)")
    generate.add_argument("--cases", type=positive_int, metavar="N",
                          help="keep the lowest N cases (default: all the load holds)")
    generate.add_argument("--out", metavar="PALLET.json", help="file to write (default stdout)")

    experiment = commands.add_parser("experiment", help="the paper's case studies")
    which = experiment.add_subparsers(dest="experiment", required=True, metavar="NAME")
    table1 = which.add_parser("table1", help="case study 1: Table I and Fig. 8")
    table1.add_argument("--runs", type=positive_int, default=50, help="pallets per weight")
    table1.add_argument("--weights", type=_weights, default=[0.1, 0.3, 0.5, 0.7, 0.9],
                        metavar="W,W,...",
                        help="weights w of l in Eq. 3 (default 0.1,0.3,0.5,0.7,0.9)")
    table1.add_argument("--seed", type=int, default=0, help="seed of the first pallet")
    table1.add_argument("--json", metavar="OUT.json", help="write the JSON ('-' for stdout)")
    table1.add_argument("--plot", metavar="OUT.png", help="draw Fig. 8")
    table1.add_argument(
        "--engine",
        choices=["direct", "executive"],
        default="executive",
        help="run Algorithm 1 directly or through htnexec's executive",
    )
    table1.add_argument("--strategy", choices=STRATEGIES[1:], default="h_plus_l",
                        help="the request-aware modality's order (default h_plus_l, the "
                             "paper's Eq. 3; stable: docs/selection.md); the baseline is "
                             "h only")
    add_stability_command(which, _weights, positive_int, bounded)
    case2 = which.add_parser("case2", help="case study 2: one frontal line, b1 requested")
    case2.add_argument("--pallet", metavar="PALLET.json", help="default: the packaged line")
    case2.add_argument("--json", metavar="OUT.json", help="write the JSON ('-' for stdout)")
    case2.add_argument("--plot", metavar="OUT.png", help="draw the line with scores (Fig. 10)")
    case2.add_argument("--physics", action="store_true",
                       help="run the simulated KR60 cell on the line, every case to one "
                            "trolley, beside the paper's 19'56'' and 2'28'' (docs/results.md)")
    case2.add_argument("--speed", type=_speeds, default=None, metavar="FRACTION[,FRACTION...]",
                       help="with --physics: fractions of the joint speeds, one run each "
                            "(default 0.04, the paper's; 0.04,1 runs both)")
    case2.add_argument("--trolley", default=None, metavar="UNIT",
                       help="with --physics: the trolley every case goes to (default trolley4, "
                            "the paper's first on the right)")
    case2.add_argument("--exchange-time", type=bounded("seconds", 0.0, 86_400.0), default=None,
                       metavar="SECONDS",
                       help="with --physics: simulated seconds to exchange a full trolley "
                            "(default 0: the paper's trolley held all ten cases)")
    case2.add_argument("--labels", choices=["front", "seeded"], default=None,
                       help="with --physics: labels the pallet gives no face on the face "
                            "toward the robot (default front: the camera recognises b1, as "
                            "in the paper's Fig. 10) or on faces drawn from the seed")
    case2.add_argument("--seed", type=int, default=None, metavar="S",
                       help="with --physics: the run's seed (default 0)")

    plot = commands.add_parser("plot", help="figures")
    figure = plot.add_subparsers(dest="figure", required=True, metavar="FIGURE")
    priority = figure.add_parser("priority", help="h over the pallet volume (Fig. 4)")
    priority.add_argument("--out", required=True, metavar="OUT.png", help="the PNG to write")

    paths = commands.add_parser(
        "paths", help="print where the packaged task files, cell files and catalogue are",
        description="The folders depal reads its own files from (inside the installed "
                    "package): tasks (the task files; DEPAL_TASKS if set), robots (cell.json "
                    "and the KR60 URDF), data (the product catalogue, case study 2's line).",
    )
    paths.add_argument(
        "what", nargs="?", choices=list(_PATHS),
        help="print only this folder's path, e.g. htnexec check \"$(depal paths tasks)\"",
    )

    add_logistics_commands(commands)  # db, request: src/depal/cli/logistics.py
    add_run_command(commands)  # run, the main job: src/depal/cli/run.py
    return parser


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("htnexec")  # the distribution that ships depal
    except PackageNotFoundError:
        return "unknown"


def _cmd_select(args: argparse.Namespace) -> int:
    import gc
    import os

    if args.pretty and not args.json:
        raise _UsageError("--pretty: only with --json")
    # Selection does no linear algebra: numpy (imported next) need not start OpenBLAS's
    # thread per core, 60 ms of the command's start-up on 2 busy cores. A user's own
    # setting stands; the cell's commands (run) are not affected.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    # The cases, their scores and the JSON are tens of thousands of objects that all live
    # to the end: the cyclic collector would walk them again and again (10 % of the time
    # at 10,000 cases) to find nothing. Paused for the command, as htnexec's parser does.
    collecting = gc.isenabled()
    gc.disable()
    try:
        return _select_and_write(args)
    finally:
        if collecting:
            gc.enable()


def _select_and_write(args: argparse.Namespace) -> int:
    from depal.selection.algorithm1 import select
    from depal.selection.graph import build_graph

    pallet = _load(args.pallet)
    requests = dict(args.request)
    graph = build_graph(pallet.boxes)
    result = select(pallet.boxes, args.request, args.w, evaluate_all=True, graph=graph,
                    strategy=args.strategy)
    if args.json:
        from htnexec.output import write_text

        to_stdout = args.json == "-"
        if args.pretty or (to_stdout and sys.stdout.isatty()):
            write_json(result.to_json(), args.json)  # indented, for a person
        else:
            write_text(_selection_json(result), None if to_stdout else args.json)
    else:
        from depal.experiments.report import print_selection  # rich: only for people

        print_selection(console(), result, graph, requests)
    return 0


def _selection_json(result: Any) -> str:
    """``result.to_json()`` as compact JSON text, the edges written straight from G's arrays.

    A 10,000-case pallet can have 300,000 edges: as pairs of Python strings handed to
    ``json.dumps`` they cost more than the whole selection. Every other field is dumped from
    ``to_json()`` itself, in its order; a test checks the text equals
    ``json.dumps(result.to_json(), separators=(",", ":"))``.
    """
    import dataclasses
    import json

    graph = result.graph
    fields = dataclasses.replace(result, graph=None).to_json()  # the same, edges left empty
    parts = []
    for key, value in fields.items():
        if key == "edges" and graph is not None:
            text = _edges_json(graph)
        else:
            text = json.dumps(value, separators=(",", ":"))
        parts.append(f"{json.dumps(key)}:{text}")
    return "{" + ",".join(parts) + "}"


def _edges_json(graph: Any) -> str:
    """G's sorted edges as a JSON array of ``[b1, b2]`` pairs: each id encoded once, and the
    edges of one tail joined in one go."""
    from itertools import pairwise
    from json.encoder import encode_basestring_ascii  # what json.dumps does with a str

    import numpy as np

    tails, heads = graph.edge_indices()
    if tails.size == 0:
        return "[]"
    quoted = np.array([encode_basestring_ascii(b.id) for b in graph.boxes], dtype=object)
    head_text = quoted[heads].tolist()
    runs = np.flatnonzero(np.r_[True, tails[1:] != tails[:-1], True]).tolist()
    pieces = []
    for start, stop in pairwise(runs):
        tail = quoted[tails[start]]
        pieces.append(f"[{tail}," + f"],[{tail},".join(head_text[start:stop]) + "]")
    return "[" + ",".join(pieces) + "]"


def _load(path: str) -> Any:
    from depal.selection.pallet import load_pallet

    try:
        return load_pallet(path)
    except DataError as exc:
        raise DataError([f"{path}: {p}" for p in exc.problems]) from None


def _cmd_schema(args: argparse.Namespace) -> int:
    from depal.selection.algorithm1 import SelectionJSON
    from depal.selection.pallet import Pallet

    model = Pallet if args.what == "pallet" else SelectionJSON
    schema = model.model_json_schema()
    write_json(schema, "-")
    return 0


def _cmd_generate(args: argparse.Namespace) -> int:
    from depal.selection.generator import PalletSpec, generate_pallet

    pallet = generate_pallet(args.seed, PalletSpec(height_z=args.height), cases=args.cases)
    data = pallet.model_dump(exclude_none=True, exclude_defaults=True)
    if args.out:
        write_json(data, args.out)
        console().print(f"{args.out}: {len(pallet.boxes)} boxes (seed {args.seed})",
                        markup=False, emoji=False)
    else:
        write_json(data, "-")
    return 0


def _cmd_table1(args: argparse.Namespace) -> int:
    from depal.experiments.report import print_table1
    from depal.experiments.table1 import run_table1
    from depal.selection.validation import weight_problems

    problems = [p for w in args.weights for p in weight_problems(w)]
    if problems:
        raise DataError(problems)
    engine = _engine(args.engine)
    if args.strategy != "h_plus_l":
        import functools

        engine = functools.partial(engine, strategy=args.strategy)
    start = time.perf_counter()
    result = run_table1(runs=args.runs, weights=args.weights, seed=args.seed, engine=engine)
    seconds = time.perf_counter() - start
    if args.json:
        write_json(result.to_json(), args.json)
    if args.json != "-":
        print_table1(console(), result, seconds)
        if args.strategy != "h_plus_l":
            console().print(f"(the h+l columns: the {args.strategy} strategy, "
                            "not the paper's Eq. 3)", markup=False)
    if args.plot:
        from depal.experiments.plots import plot_table1

        plot_table1(result, args.plot)
    return 0


def _cmd_stability(args: argparse.Namespace) -> int:
    from depal.cli.stability import cmd_stability

    return cmd_stability(args, console(), write_json)


def _engine(name: str) -> Any:
    from depal.experiments.episode import DirectEngine

    if name == "direct":
        return DirectEngine
    try:
        from depal.experiments.executive_engine import ExecutiveEngine
    except ImportError as exc:
        raise _UsageError(f"--engine executive is not available: {exc}") from None
    return ExecutiveEngine


def _cmd_case2(args: argparse.Namespace) -> int:
    from depal.experiments.case2 import run_case2
    from depal.experiments.report import print_case2

    if args.physics:
        return _case2_physics(args)
    given = [opt for opt, value in (("--speed", args.speed), ("--trolley", args.trolley),
                                    ("--exchange-time", args.exchange_time),
                                    ("--labels", args.labels),
                                    ("--seed", args.seed)) if value is not None]
    if given:
        raise _UsageError(f"{', '.join(given)}: only with --physics")
    pallet = _load(args.pallet) if args.pallet else _packaged_case2()
    result = run_case2(pallet)
    if args.json:
        write_json(result.to_json(), args.json)
    if args.json != "-":
        print_case2(console(), result)
    if args.plot:
        from depal.experiments.plots import plot_case2

        plot_case2(pallet, result, args.plot)
    return 0


def _case2_physics(args: argparse.Namespace) -> int:
    """The line in the simulated cell; exit 1 when a case was not stored in the trolley."""
    from depal.cli.run import native_output_hidden
    from depal.errors import DepalError
    from depal.experiments import case2_physics as c2p
    from depal.experiments.report import print_case2_physics

    if args.plot:
        raise _UsageError("--plot draws Fig. 10 of Algorithm 1's sequences: run it without "
                          "--physics")
    pallet = _load(args.pallet) if args.pallet else _packaged_case2()
    to_stdout = args.json == "-"
    out = console(stderr=to_stdout)

    def started(speed: float, job: Any) -> None:
        out.print(f"case study 2 in the cell: {len(job.pallet.boxes)} cases, speed {speed:g}, "
                  f"to {args.trolley or c2p.DEFAULT_TROLLEY}", markup=False, emoji=False)

    def stored(speed: float, rec: Any, job: Any) -> None:
        out.print(f"{job.clock.now():8.1f} s  stored {rec.id:<4} -> {rec.target:<11} "
                  f"{rec.recognised_by or '-':<7} cycle {rec.cycle_s or 0:6.1f} s",
                  markup=False, emoji=False)

    try:
        result = c2p.run_case2_physics(
            pallet, args.speed or [c2p.PAPER_SPEED],
            trolley=args.trolley or c2p.DEFAULT_TROLLEY,
            exchange_time=(c2p.DEFAULT_EXCHANGE_TIME if args.exchange_time is None
                           else args.exchange_time),
            seed=0 if args.seed is None else args.seed,
            labels=args.labels or c2p.DEFAULT_LABELS,
            pallet_source=args.pallet or "case2.json (packaged)",
            on_stored=stored, on_start=started, building=native_output_hidden)
    except DataError:
        raise
    except DepalError as exc:  # a run that could not start or go on: no traceback
        raise DataError(f"depal experiment case2 --physics: {exc}") from None
    if args.json:
        write_json(result.to_json(), args.json)
    print_case2_physics(out, result)
    return 0 if result.ok else 1


def _packaged_case2() -> Any:
    from importlib.resources import files

    from depal.selection.pallet import parse_pallet
    from htnexec.jsonfile import parse_json

    data = parse_json(files("depal").joinpath("data/case2.json").read_bytes(), "case2.json")
    return parse_pallet(data)


_PATHS = {
    "tasks": "the task files (depalletize, select_box, store)",
    "robots": "the cell layout (cell.json) and the KR60 URDF",
    "data": "the product catalogue (products.json) and case study 2's line",
}


def _cmd_paths(args: argparse.Namespace) -> int:
    from importlib.resources import files
    from pathlib import Path

    from depal.cell.layout import ROBOTS_DIR
    from depal.task_files import default_tasks

    folders = {"tasks": default_tasks(), "robots": ROBOTS_DIR,
               "data": Path(str(files("depal").joinpath("data")))}
    if args.what:
        print(folders[args.what])
    else:  # plain lines, never wrapped: the paths are for copying
        width = max(len(str(folder)) for folder in folders.values())
        for name, what in _PATHS.items():
            print(f"{name:<7} {folders[name]!s:<{width}}  {what}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from depal.experiments.plots import plot_priority

    plot_priority(args.out)
    console().print(f"wrote {args.out}", markup=False, emoji=False)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``depal``; returns the exit status instead of raising SystemExit."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: usage errors (2) and --help (0)
        return int(exc.code or 0)
    handlers = {
        "select": _cmd_select,
        "schema": _cmd_schema,
        "generate": _cmd_generate,
        "plot": _cmd_plot,
        "paths": _cmd_paths,
        **LOGISTICS_HANDLERS,
        **RUN_HANDLERS,
    }
    handler = handlers.get(args.command)
    if args.command == "experiment":
        handler = {"table1": _cmd_table1, "case2": _cmd_case2,
                   "stability": _cmd_stability}[args.experiment]
    assert handler is not None
    try:
        return handler(args)
    except DataError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        return 1
    except ConfigurationError as exc:  # an output file that cannot be written
        print(f"depal: {exc}", file=sys.stderr)
        return 1
    except _UsageError as exc:
        print(f"depal: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"depal: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


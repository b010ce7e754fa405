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
from depal.cli.run import RUN_HANDLERS, add_run_command, bounded, positive_int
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
    select.add_argument("--json", action="store_true", help="print the JSON (docs/selection.md)")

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
    case2 = which.add_parser("case2", help="case study 2: one frontal line, b1 requested")
    case2.add_argument("--pallet", metavar="PALLET.json", help="default: the packaged line")
    case2.add_argument("--json", metavar="OUT.json", help="write the JSON ('-' for stdout)")
    case2.add_argument("--plot", metavar="OUT.png", help="draw the line with scores (Fig. 10)")
    case2.add_argument("--physics", action="store_true", help="simulate the KR60 cell")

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
    from depal.experiments.report import print_selection
    from depal.selection.algorithm1 import select
    from depal.selection.graph import build_graph

    pallet = _load(args.pallet)
    requests = dict(args.request)
    graph = build_graph(pallet.boxes)
    result = select(pallet.boxes, args.request, args.w, evaluate_all=True, graph=graph)
    if args.json:
        write_json(result.to_json(), "-")
    else:
        print_selection(console(), result, graph, requests)
    return 0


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
    start = time.perf_counter()
    result = run_table1(runs=args.runs, weights=args.weights, seed=args.seed, engine=engine)
    seconds = time.perf_counter() - start
    if args.json:
        write_json(result.to_json(), args.json)
    if args.json != "-":
        print_table1(console(), result, seconds)
    if args.plot:
        from depal.experiments.plots import plot_table1

        plot_table1(result, args.plot)
    return 0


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
        raise _UsageError("--physics needs the simulated KR60 cell, which is not available yet")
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
        handler = _cmd_table1 if args.experiment == "table1" else _cmd_case2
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


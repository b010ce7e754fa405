"""``depal run``: the command line of the main job (docs/run.md); the work is :mod:`depal.run`'s.

:func:`add_run_command` adds ``run`` to ``depal``'s subparsers and :data:`RUN_HANDLERS`
maps it to its handler. It prints one line per case as it is stored and a summary table
at the end (plain lines off a terminal); ``--json`` writes SUMMARY.json. Exit 0 when
every case was stored, 1 when some were not (or the run could not start), 2 for usage
errors. Importing this module loads no simulator: :mod:`depal.run` is imported when the
command runs.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from htnexec.output import console as make_console

if TYPE_CHECKING:
    from rich.console import Console

    from depal.primitives import BoxRecord
    from depal.run import DepalletizingRun, RunSummary

__all__ = ["RUN_HANDLERS", "add_run_command", "native_output_hidden"]

# depal.run's DEFAULT_SEED and DEFAULT_BOXES, repeated here so that `depal --help` does not
# load the simulator (a test checks that they agree)
DEFAULT_SEED = 0
DEFAULT_BOXES = 8
STRATEGIES = ("h_only", "h_plus_l", "stable")
"""``depal.selection.strategies.Strategy``'s values, spelled here so that building the
parser loads no numpy (a test checks they agree)."""
PAPER_CYCLE_S = 148.0
"""The paper's cell at 4 % of the maximum speed: 2'28'' per box on average, as the paper reports."""


def positive_int(text: str) -> int:
    """An argparse type: a whole number >= 1 (shared with the other depal commands)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _fraction(low_open: bool) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        ok = (value > 0.0 if low_open else value >= 0.0) and value <= 1.0
        if not ok:
            where = "(0, 1]" if low_open else "[0, 1]"
            raise argparse.ArgumentTypeError(f"must be in {where}, got {text}")
        return value

    return parse


def bounded(unit: str, low: float, high: float) -> Callable[[str], float]:
    """An argparse type: a number of ``unit`` within [low, high]."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number of {unit}: {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"must be between {low:g} and {high:g} {unit}, got {text}")
        return value

    return parse


def add_run_command(commands: Any) -> None:
    """Add ``run`` to ``depal``'s subparsers."""
    run = commands.add_parser(
        "run",
        help="the main job: the simulated KR60 cell depalletizes a pallet",
        description=(
            "The simulated KR60 cell (PyBullet, headless) depalletizes a pallet through "
            "htnexec's executive: Algorithm 1 picks each case, the store task takes it, "
            "shows it to the barcode reader when vision could not read it, asks the "
            "logistics database for its compartment and puts it there. With no arguments: "
            f"a built-in mixed pallet of {DEFAULT_BOXES} cases (seed {DEFAULT_SEED}). "
            "See docs/run.md."
        ),
    )
    run.add_argument("--pallet", metavar="PALLET.json", help="the pallet to depalletize")
    run.add_argument("--seed", type=int, metavar="S",
                     help=f"seed of the built-in pallet and of the run (default {DEFAULT_SEED})")
    run.add_argument("--boxes", type=positive_int, metavar="N",
                     help=f"cases on the built-in pallet (default {DEFAULT_BOXES})")
    run.add_argument("--speed", type=_fraction(True), metavar="FRACTION",
                     help="fraction of the KR60's joint speeds (default 1.0; the paper's "
                          "cell ran at 0.04)")
    run.add_argument("--db", metavar="FILE",
                     help="record everything in this logistics database (default: in memory)")
    run.add_argument("--resume", action="store_true",
                     help="continue the pallet recorded in --db after a kill")
    run.add_argument("--fault-drop", type=_fraction(False), metavar="P",
                     help="chance per transfer that the case drops in transit (seeded)")
    run.add_argument("--exchange-time", type=bounded("seconds", 0.0, 86_400.0),
                     metavar="SECONDS", default=60.0,
                     help="simulated seconds from a location found full to its trolley "
                          "exchanged for an empty one (default 60)")
    run.add_argument("--no-size-recognition", dest="by_size", action="store_false",
                     help="recognise a case only by its label (in the camera's images or at "
                          "the barcode reader), not by a size and weight only one product "
                          "of the manifest has")
    run.add_argument("--request", action="append", default=[], type=_scheduled,
                     metavar="BOX=P[@SECONDS]",
                     help="a request the run itself makes: case id or barcode BOX with "
                          "priority P, at SECONDS of simulated time (default 0); repeatable")
    run.add_argument("--strategy", choices=STRATEGIES, default=None,
                     help="how Algorithm 1 orders the cases (default h_plus_l, the paper's "
                          "Eq. 3); stable: blockers of requests first, pillars avoided")
    run.add_argument("--broker", metavar="HOST:PORT",
                     help="the site's MQTT broker: requests in, events and status out "
                          "(docs/site.md); needs --cell")
    run.add_argument("--cell", metavar="ID",
                     help="this cell's id on the broker (topics depal/ID/requests, events, "
                          "status)")
    run.add_argument("--live", action="store_true", help="the executive's live tree view")
    run.add_argument("--gui", action="store_true",
                     help="PyBullet's window (needs a display), paced to real time")
    run.add_argument("--json", metavar="SUMMARY.json", help="write SUMMARY.json ('-': stdout)")


def _scheduled(text: str) -> Any:
    """``BOX=P[@SECONDS]`` as a :class:`~depal.depalletizer.ScheduledRequest`."""
    from depal.depalletizer import ScheduledRequest

    box, eq, rest = text.partition("=")
    priority_text, at, when_text = rest.partition("@")
    if not eq or not box or not priority_text or (at and not when_text):
        raise argparse.ArgumentTypeError(f"expected BOX=P or BOX=P@SECONDS, got {text!r}")
    priority = _fraction(False)(priority_text)
    when = bounded("seconds", 0.0, 1e7)(when_text) if at else 0.0
    return ScheduledRequest(time=when, box=box, priority=priority)


class _Usage(Exception):
    pass


def _config(args: argparse.Namespace, say: Callable[[str], None]) -> Any:
    from depal.run import RunConfig
    from depal.selection.pallet import load_pallet

    if args.resume:
        if not args.db:
            raise _Usage("--resume needs --db FILE, the database the run was recorded in")
        given = [opt for opt, value in (("--pallet", args.pallet), ("--seed", args.seed),
                                        ("--boxes", args.boxes)) if value is not None]
        if given:
            raise _Usage(f"--resume continues the recorded pallet: {', '.join(given)} "
                         "cannot be given")
    if (args.broker is None) != (args.cell is None):
        raise _Usage("--broker HOST:PORT and --cell ID go together (the cell's topics are "
                     "depal/ID/…)")
    if args.pallet is not None and args.boxes is not None:
        raise _Usage("--boxes is for the built-in pallet: not with --pallet")
    pallet, source = None, None
    if args.pallet is not None:
        pallet, source = load_pallet(args.pallet), args.pallet
    elif args.seed is not None or args.boxes is not None:
        from depal.run import builtin_pallet

        seed = DEFAULT_SEED if args.seed is None else args.seed
        boxes = DEFAULT_BOXES if args.boxes is None else args.boxes
        pallet = builtin_pallet(seed, boxes)
        source = f"built-in pallet (seed {seed})"
    gui = args.gui
    if gui and not _display():
        say("depal run: --gui needs a display (DISPLAY is not set): running headless")
        gui = False
    return RunConfig(
        pallet=pallet, pallet_source=source,
        seed=DEFAULT_SEED if args.seed is None else args.seed,
        boxes=DEFAULT_BOXES if args.boxes is None else args.boxes,
        speed=args.speed, fault_drop=args.fault_drop, db=args.db, resume=args.resume,
        gui=gui, live=args.live, exchange_time=args.exchange_time,
        recognise_by_size=args.by_size, requests=tuple(args.request), broker=args.broker,
        cell=args.cell,
        **({"strategy": args.strategy} if args.strategy else {}),
    )


def _display() -> bool:
    """Whether PyBullet's GUI can open a window here."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


@contextlib.contextmanager
def native_output_hidden() -> Iterator[None]:
    """Hide what C code prints while the simulator starts (PyBullet's build time, ``argv[0]=``).

    File descriptors 1 and 2 point at /dev/null inside the block; nothing of ours prints
    there (problems are raised, and shown after the block).
    """
    try:
        libc = ctypes.CDLL(None)
        sys.stdout.flush()
        sys.stderr.flush()
        libc.fflush(None)
        saved = [os.dup(1), os.dup(2)]
    except (OSError, AttributeError, ValueError):  # no libc to flush, no fds: leave them
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    try:
        yield
    finally:
        libc.fflush(None)
        for fd, copy in enumerate(saved, 1):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


class _Printer:
    """One line per case stored, as it happens; the table at the end."""

    def __init__(self, console: Console) -> None:
        self.console = console
        self.count = 0

    def header(self, job: DepalletizingRun) -> None:
        cfg = job.config
        before = f", {len(job.stored_before)} stored before (resumed)" if job.stored_before else ""
        mode = "PyBullet window" if cfg.gui else "headless"
        self.console.print(
            f"depal run: {len(job.pallet.boxes)} boxes, {cfg.pallet_source}{before}, "
            f"speed {job.speed}, {mode}", markup=False, emoji=False)
        for text in job.warnings:
            # one line each, never wrapped (a damaged database row is named on one line)
            self.console.print(f"warning: {text}", markup=False, emoji=False, soft_wrap=True)

    def stored(self, rec: BoxRecord, job: DepalletizingRun) -> None:
        self.count += 1
        line = (f"{job.clock.now():8.1f} s  stored {rec.id:<5} {rec.barcode or '-':<14} "
                f"-> {rec.target:<11} {rec.grasp:<10} {rec.recognised_by:<7} "
                f"cycle {rec.cycle_s or 0:6.1f} s  takes {rec.attempts}")
        style = "green" if self.console.is_terminal else None
        self.console.print(line, markup=False, emoji=False, style=style)

    def summary(self, s: RunSummary) -> None:
        from rich import box
        from rich.table import Table

        from depal.display import literal

        c = self.console
        table = Table(box=box.SIMPLE_HEAD, title="depal run", title_justify="left")
        for name, justify in (("#", "right"), ("box", "left"), ("barcode", "left"),
                              ("target", "left"), ("grasp", "left"), ("read by", "left"),
                              ("cycle s", "right"), ("plan s", "right"), ("takes", "right")):
            table.add_column(name, justify=justify)  # type: ignore[arg-type]
        for k, r in enumerate(s.per_box, 1):
            table.add_row(str(k), *(literal(v or "-") for v in (
                r.id, r.barcode, r.target, r.grasp, r.recognised_by)),
                f"{r.cycle_s or 0:.1f}", f"{r.plan_s:.2f}", str(r.attempts))
        for box_id, reason in s.failed:
            table.add_row("-", literal(box_id), "", literal(("not stored", "red")),
                          literal(reason), "", "", "", "")
        c.print(table)
        real = s.sim_time_s / s.wall_time_s if s.wall_time_s > 0 else 0.0
        per_min = 60.0 * s.stored / s.wall_time_s if s.wall_time_s > 0 else 0.0
        c.print(f"stored {s.stored} of {s.boxes} boxes, {len(s.failed)} not stored, "
                f"{s.collapses} collapses" + (f" ({', '.join(s.collapsed)})" if s.collapsed
                                              else "")
                + f", {len(s.exchanges)} trolley exchanges", markup=False, emoji=False)
        c.print(f"simulated {s.sim_time_s:.1f} s at speed {s.speed} in {s.wall_time_s:.1f} s "
                f"of wall time ({real:.0f}x real time, {per_min:.0f} boxes per wall minute)",
                markup=False, emoji=False)
        if s.mean_cycle_s is not None:
            c.print(f"mean cycle {s.mean_cycle_s:.1f} s per box (the paper's cell: "
                    f"{PAPER_CYCLE_S:.0f} s at speed 0.04)", markup=False)
        if s.stopped:
            c.print(s.stopped, markup=False, emoji=False)


def _cmd_run(args: argparse.Namespace) -> int:
    from depal.errors import DataError, DepalError

    to_stdout = args.json == "-"
    console = make_console(stderr=to_stdout)
    printer = _Printer(console)

    def say(text: str) -> None:
        print(text, file=sys.stderr)

    notes: list[str] = []
    try:
        with native_output_hidden():  # building a pallet loads the simulator
            config = _config(args, notes.append)
    except _Usage as exc:
        say(f"depal run: error: {exc}")
        return 2
    except DataError as exc:
        prefix = f"{args.pallet}: " if args.pallet else ""
        for problem in exc.problems:
            say(prefix + problem)
        return 1
    for note in notes:
        say(note)

    try:
        with native_output_hidden():
            from depal.run import DepalletizingRun

            job = DepalletizingRun(config, on_stored=printer.stored, warn=lambda text: None)
    except DataError as exc:
        for problem in exc.problems:
            say(problem)
        return 1
    except DepalError as exc:
        from depal.logistics.database import DatabaseInUse

        # another run holds the database: "depal: error: FILE is in use by depal run (...)"
        say(f"depal: error: {exc}" if isinstance(exc, DatabaseInUse) else f"depal run: {exc}")
        return 1
    try:
        printer.header(job)
        job.warn_fn = lambda text: console.print(f"warning: {text}", markup=False, emoji=False,
                                                 soft_wrap=True)
        summary = job.run()
    except KeyboardInterrupt:
        again = f" (continue with: depal run --resume --db {args.db})" if args.db else ""
        say(f"depal run: interrupted after {len(job.backend.stored)} stores{again}")
        return 130
    except DepalError as exc:
        say(f"depal run: {exc}")
        return 1
    finally:
        job.close()
    if args.json:
        text = json.dumps(summary.to_json(), indent=2) + "\n"
        if to_stdout:
            sys.stdout.write(text)
        else:
            Path(args.json).write_text(text, encoding="utf-8")
    printer.summary(summary)
    return 0 if summary.ok else 1


RUN_HANDLERS: dict[str, Callable[[argparse.Namespace], int]] = {"run": _cmd_run}

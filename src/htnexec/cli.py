"""``htnexec``: check task files, show a task's tree, run tasks, replay a run.

Exit status everywhere: 0 success, 1 the work failed (errors found, a task
failed), 2 usage. Bad input is reported as ``FILE:LINE:COL: error: ...`` and
never as a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import subprocess
import sys
from collections.abc import Sequence
from typing import Any, TextIO

from . import __version__
from .errors import HtnError, SchemaError
from .output import console, write_json, write_text

__all__ = ["main"]

SIM_MAX_TICKS = 100_000
"""A simulated run's default tick limit: a primitive that yields for ever ends there."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="htnexec",
        description="Check, show, run and replay tasks written in the schema language.",
    )
    p.add_argument("--version", action="version", version=f"htnexec {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    c = sub.add_parser("check", help="parse and lint .schema files")
    c.add_argument("paths", nargs="+", metavar="FILE_OR_DIR",
                   help=".schema files, or folders searched for them")
    c.add_argument("--strict", action="store_true", help="warnings fail the check too")
    c.add_argument("--json", action="store_true", help="diagnostics as JSON")

    s = sub.add_parser("show", help="the grounded tree of a task and each node's state")
    s.add_argument("paths", nargs="+", metavar="FILE_OR_DIR",
                   help=".schema files, or folders searched for them")
    s.add_argument("--task", required=True, help='the task to ground, e.g. "store(b1)"')
    s.add_argument("--world", metavar="WORLD.json",
                   help="the world the states are evaluated in: entity → attribute → value")
    s.add_argument("--format", default="text",
                   choices=["text", "json", "dot", "mermaid", "svg", "png"],
                   help="text (coloured on a terminal), json, Graphviz dot, mermaid, or "
                        "svg/png drawn by Graphviz (needs --out); default text")
    s.add_argument("--out", metavar="FILE", help="write there instead of standard output")

    r = sub.add_parser("run", help="run tasks until accomplished or failed")
    r.add_argument("paths", nargs="+", metavar="FILE_OR_DIR",
                   help=".schema files, or folders searched for them")
    r.add_argument("--task", action="append", required=True,
                   help='a task to allocate, e.g. "store(b1)"; repeat for several tasks')
    r.add_argument("--backend", action="append", default=[],
                   help="MODULE:OBJECT (MODULE importable from the current folder, which "
                        "is searched first), or an installed plugin name (e.g. loopback); "
                        "repeat for several, searched in order")
    r.add_argument("--world", metavar="WORLD.json",
                   help="the initial world: entity → attribute → value")
    r.add_argument("--timeout", type=float, default=None, metavar="SECONDS",
                   help="stop after this many seconds of the run's clock")
    r.add_argument("--max-ticks", type=int, default=None, metavar="N",
                   help="stop after N ticks (default: none on the wall clock, "
                        f"{SIM_MAX_TICKS:,} on a simulated one)")
    r.add_argument("--rate", type=float, default=100.0, metavar="HZ",
                   help="wall clock: ticks per second while a primitive asks for the next "
                        "tick (a bare yield); idle runs sleep (default 100)")
    r.add_argument("--log", metavar="EVENTS.jsonl", help="write every event, one JSON per line")
    r.add_argument("--live", action="store_true", help="draw the trees live in the terminal")
    r.add_argument("--clock", choices=["wall", "sim"], default=None,
                   help="time source (default: the backend's clock, else the wall)")
    r.add_argument("--watch", action="store_true",
                   help="reload the task files when they change (errors keep the running "
                        "version); new trees use the new schemata")
    r.add_argument("--reground", action="store_true",
                   help="with --watch: ground live trees again on each reload (running "
                        "primitives of nodes that no longer exist are cancelled)")
    r.add_argument("--seed", type=int, default=0,
                   help="seed of ctx.random, for reproducible runs (default 0)")
    _view_options(r)

    rp = sub.add_parser("replay", help="play an event log back")
    rp.add_argument("log", metavar="EVENTS.jsonl", help="an event log written by --log")
    rp.add_argument("--speed", type=float, default=None, metavar="X",
                    help="times the logged clock; 0: as fast as possible "
                         "(default: 1 on a terminal, 0 off one)")
    rp.add_argument("--at", type=float, default=None, metavar="TIME",
                    help="show the trees as they were at this (logged clock) time")
    rp.add_argument("--step", action="store_true",
                    help="one event at a time: Enter for the next, c to continue, q to quit")
    _view_options(rp)

    im = sub.add_parser("import-seed", help="translate a SEED long-term memory (Prolog) into "
                        "a .schema file (docs/seed.md)")
    im.add_argument("file", metavar="FILE.prolog", help="the SEED long-term memory to translate")
    im.add_argument("-o", "--output", metavar="OUT.schema",
                    help="write the schemata there (default: standard output); exit 0 clean, "
                         "1 with warnings, 2 for a file that is not SEED's format")
    return p


def _view_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("live view")
    g.add_argument("--focus", metavar="PATTERN",
                   help="draw only trees with a node matching PATTERN (glob or substring)")
    g.add_argument("--active-only", action="store_true",
                   help="draw only trees with a node running, waiting or failed")
    g.add_argument("--height", type=int, default=None, metavar="LINES",
                   help="the most lines the live view takes (default: the terminal's)")
    g.add_argument("--fps", type=float, default=12.0, help="redraw rate (default 12)")


def _view_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    return {"focus": args.focus, "active_only": args.active_only, "height": args.height,
            "fps": args.fps}


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(globals()[f"_cmd_{args.command.replace('-', '_')}"](args))
    except SchemaError as e:
        print(e.format(caret=True), file=sys.stderr)
        return 1
    except HtnError as e:
        print(f"htnexec: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("htnexec: interrupted", file=sys.stderr)
        return 1
    except BrokenPipeError:
        # The reader went away (`| head`): stop quietly, without Python's flush warning.
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


# ---------------------------------------------------------------- check


def _cmd_check(args: argparse.Namespace) -> int:
    from .repository import Repository

    repo = Repository.collect(*args.paths)
    if not repo.sources:
        print(f"htnexec: error: no .schema files in {' '.join(args.paths)}", file=sys.stderr)
        return 1
    diags = repo.diagnostics
    errors = sum(1 for d in diags if d.severity == "error")
    warnings = len(diags) - errors
    if args.json:
        write_json({
            "files": len(repo.sources), "schemata": len(repo.schemata),
            "errors": errors, "warnings": warnings,
            "diagnostics": [
                {"severity": d.severity, "file": d.file, "line": d.line, "column": d.column,
                 "message": d.message, "hint": d.hint} for d in diags
            ],
        }, "-")
    else:
        for d in diags:
            print(d.format(caret=True), file=sys.stderr)
        print(
            f"{len(repo.sources)} file(s), {len(repo.schemata)} schemata: "
            f"{errors} error(s), {warnings} warning(s)"
        )
    if errors or (args.strict and warnings):
        return 1
    return 0


# ---------------------------------------------------------------- show


def _load_world(path: str | None) -> Any:
    from .world import World

    return World.load(path) if path else World()


def _cmd_show(args: argparse.Namespace) -> int:
    from . import display
    from .repository import Repository
    from .tree import Tree

    repo = Repository.load(*args.paths)
    world = _load_world(args.world)
    tree = Tree(repo, args.task)
    tree.grow_eager()
    tree.evaluate(world.data)
    fmt = args.format
    if fmt in ("svg", "png"):
        return _render_graphviz(display.to_dot(tree, legend=True), fmt, args.out)
    if fmt == "json":
        text = display.to_json(tree)
    elif fmt == "dot":
        text = display.to_dot(tree)
    elif fmt == "mermaid":
        text = display.to_mermaid(tree)
    else:
        color = args.out is None and sys.stdout.isatty() and "NO_COLOR" not in os.environ
        if color:
            console().print(display.to_rich(tree))
            return 0
        text = display.to_text(tree)
    write_text(text, args.out)
    return 0


def _render_graphviz(dot: str, fmt: str, out: str | None) -> int:
    if not out:
        print(f"htnexec: error: --format {fmt} needs --out FILE", file=sys.stderr)
        return 2
    exe = shutil.which("dot")
    if exe is None:
        print(
            "htnexec: error: Graphviz's 'dot' is not installed "
            "(Debian: apt-get install graphviz); --format dot writes the source instead",
            file=sys.stderr,
        )
        return 1
    extra = ["-Gdpi=144"] if fmt == "png" else []  # readable when shown at half size
    proc = subprocess.run([exe, f"-T{fmt}", *extra, "-o", out], input=dot.encode(),
                          capture_output=True)
    if proc.returncode != 0:
        print(f"htnexec: error: dot failed: {proc.stderr.decode().strip()}", file=sys.stderr)
        return 1
    return 0


# ---------------------------------------------------------------- run


def _cmd_run(args: argparse.Namespace) -> int:
    from .clock import SimClock, WallClock
    from .executive import Executive
    from .repository import Repository

    repo = Repository.load(*args.paths)
    world = _load_world(args.world)
    if not args.backend:
        print("htnexec: error: give at least one --backend MODULE:OBJECT (or 'loopback')",
              file=sys.stderr)
        return 2
    if not args.rate > 0:
        print(f"htnexec: error: --rate must be a positive number of ticks per second, "
              f"not {args.rate}", file=sys.stderr)
        return 2
    clock = {"sim": SimClock, "wall": WallClock}[args.clock]() if args.clock else None
    ex = Executive(repo, backends=args.backend, world=world, clock=clock, seed=args.seed,
                   rate=args.rate)
    max_ticks = args.max_ticks
    if max_ticks is None and ex.clock.simulated and args.timeout is None:
        max_ticks = SIM_MAX_TICKS
    limits = {"max_ticks": max_ticks, "timeout": args.timeout}
    log: TextIO | None = None
    if args.log:
        try:
            log = open(args.log, "w", encoding="utf-8")  # noqa: SIM115 - closed below
        except OSError as e:
            print(f"htnexec: error: {args.log}: {e.strerror}", file=sys.stderr)
            return 1
        from .recording import JsonlLog

        ex.subscribe(JsonlLog(log, executive=ex, tasks=list(args.task)))
    if args.reground and not args.watch:
        print("htnexec: error: --reground needs --watch", file=sys.stderr)
        return 2
    ex.subscribe(_reload_errors)
    watcher: Any = contextlib.nullcontext()
    if args.watch:
        from .reloading import Watcher

        watcher = Watcher(ex, args.paths, reground=args.reground)
    try:
        trees = [ex.allocate(t) for t in args.task]
        with watcher:
            result = _run_shown(ex, args, limits)
    finally:
        ex.close()  # its "closed" deallocations still go to the log
        if log is not None:
            log.close()
    for t in trees:
        print(f"{t.task}: {t.status}")
    if result.stalled:
        print(f"stalled after {result.ticks} ticks: nothing can run and nothing changes; "
              "what holds each task:", file=sys.stderr)
        for b in result.blocked:
            for line in b.lines():
                print(f"  {line}", file=sys.stderr)
    elif result.timed_out:
        print(f"stopped at the --timeout of {args.timeout:g} s with "
              f"{len(result.remaining)} task(s) unfinished", file=sys.stderr)
    elif result.remaining:
        print(f"stopped after {result.ticks} ticks (--max-ticks) with "
              f"{len(result.remaining)} task(s) unfinished", file=sys.stderr)
    return 0 if result.ok else 1


def _run_shown(ex: Any, args: argparse.Namespace, limits: dict[str, Any]) -> Any:
    if args.live:
        from .view import LiveView

        # Off a terminal the view prints plain lines itself (no escape codes). With a
        # log the executive builds every event anyway: the view may as well read them.
        watch = "events" if args.log else "auto"
        with LiveView(ex, watch=watch, **_view_kwargs(args)):
            return ex.run(**limits)
    from .lines import LinePrinter

    ex.subscribe(LinePrinter(sys.stdout))
    return ex.run(**limits)


def _reload_errors(ev: Any) -> None:
    """A reload refused: its errors go to standard error, the run goes on."""
    from .events import EventKind

    if ev.kind is EventKind.RELOADED and ev.data and not ev.data.get("ok"):
        print("htnexec: the task files changed but do not check; the running version "
              "is kept:", file=sys.stderr)
        for line in ev.data.get("errors", ()):
            print(f"  {line}", file=sys.stderr)
        sys.stderr.flush()


# ---------------------------------------------------------------- replay


def _cmd_replay(args: argparse.Namespace) -> int:
    from .recording import replay

    return replay(args.log, speed=args.speed, at=args.at, step=args.step, **_view_kwargs(args))


# ---------------------------------------------------------------- import-seed


def _cmd_import_seed(args: argparse.Namespace) -> int:
    from .seed_import import run_import

    return run_import(args.file, args.output)


if __name__ == "__main__":
    sys.exit(main())

"""``depal db …`` and ``depal request``: the logistics database from the command line.

:func:`add_logistics_commands` adds the two commands to ``depal``'s parser and
:data:`LOGISTICS_HANDLERS` maps them to their handlers. A refused operation prints one
line, ``FILE: why``, and exits 1. Imports :mod:`depal.logistics` only when a command runs.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from depal.errors import DataError

if TYPE_CHECKING:
    from depal.logistics.database import LogisticsDB

__all__ = ["DEFAULT_DB", "LOGISTICS_HANDLERS", "add_logistics_commands"]

DEFAULT_DB = "depal.sqlite"


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def _db_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--db", default=DEFAULT_DB, metavar="FILE", help=f"the database (default {DEFAULT_DB})"
    )


def add_logistics_commands(commands: Any) -> None:
    """Add ``db`` (init, import-manifest, show) and ``request`` to ``depal``'s subparsers."""
    db = commands.add_parser(
        "db", help="the supermarket's database: products, manifest, requests, store log"
    )
    action = db.add_subparsers(dest="db_command", required=True, metavar="ACTION")
    init = action.add_parser("init", help="create the database and load the product catalogue")
    _db_option(init)
    init.add_argument(
        "--catalogue", metavar="PRODUCTS.json", help="a site's catalogue (default: depal's)"
    )
    manifest = action.add_parser("import-manifest", help="record the pallet's cases (B_pall)")
    manifest.add_argument("manifest", metavar="MANIFEST.json", help="a PALLET.json")
    _db_option(manifest)
    manifest.add_argument(
        "--replace", action="store_true",
        help="replace a different recorded pallet, clearing its requests and store log",
    )
    show = action.add_parser("show", help="what is stored, requested and pending")
    _db_option(show)
    show.add_argument("--json", action="store_true", help="print the JSON (docs/logistics.md)")

    request = commands.add_parser("request", help="request a case on the recorded pallet")
    request.add_argument("box", metavar="BOX_ID_OR_BARCODE",
                         help="the case requested, by its id or its product's barcode")
    request.add_argument(
        "--priority", required=True, type=_number, metavar="P", help="how urgent, in [0, 1]"
    )
    _db_option(request)
    request.add_argument("--broker", metavar="HOST:PORT",
                         help="send it to a cell over the site's MQTT broker instead of "
                              "writing it into --db (docs/site.md); needs --cell")
    request.add_argument("--cell", metavar="ID", help="the cell the request is for")
    request.add_argument("--from", dest="sender", metavar="NAME",
                         help="who asks (with --broker: shown in the cell's events)")


def _open(path: str, mode: str) -> LogisticsDB:
    """The database as the command may use it: ``create`` for ``db init`` only, ``write``
    (a depal database, its schema as it is) or ``read`` (read-only); see docs/logistics.md,
    "What opens a database"."""
    from depal.logistics.database import LogisticsDB

    return LogisticsDB(path, mode=mode)


def _refusals(handler: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Turn a :class:`LogisticsError` into ``FILE: why`` on stderr and exit status 1 (a
    database a live run holds: ``depal: error: FILE is in use by depal run (…)``)."""

    def run(args: argparse.Namespace) -> int:
        from depal.logistics.database import DatabaseInUse, LogisticsError

        try:
            return handler(args)
        except DatabaseInUse as exc:
            print(f"depal: error: {exc}", file=sys.stderr)
            return 1
        except LogisticsError as exc:
            print(f"{args.db}: {exc}", file=sys.stderr)
            return 1

    run.__doc__ = handler.__doc__
    return run


def _cmd_init(args: argparse.Namespace) -> int:
    from depal.logistics.database import read_catalogue

    try:
        read_catalogue(args.catalogue)  # a bad catalogue makes no database
        with _open(args.db, "create") as db:
            loaded = db.load_catalogue(args.catalogue)
            total = db.product_count()
    except DataError as exc:
        raise DataError([f"{args.catalogue}: {p}" for p in exc.problems]) from None
    source = args.catalogue or "the default catalogue"
    print(f"{args.db}: ready; {loaded} products loaded from {source} ({total} in all)")
    return 0


def _cmd_import(args: argparse.Namespace) -> int:
    from depal.selection.pallet import load_pallet

    try:
        pallet = load_pallet(args.manifest)
    except DataError as exc:
        raise DataError([f"{args.manifest}: {p}" for p in exc.problems]) from None
    with _open(args.db, "write") as db:
        warnings = db.import_manifest(pallet, replace=args.replace)
        pending = len(db.pending())
    for warning in warnings:
        print(f"warning: {args.manifest}: {warning}", file=sys.stderr)
    print(
        f"{args.db}: pallet of {len(pallet.boxes)} cases from {args.manifest} recorded "
        f"({pending} pending, {len(warnings)} without a target)"
    )
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    """What is stored, requested and pending; a damaged row is marked in the tables and
    named on stderr, one line each (``FILE: stored row 3 (box 'b1'): time 'x' is not a
    number``), and the exit status is then 1."""
    from htnexec.output import console, write_json

    with _open(args.db, "read") as db:
        view = db.view()
        data = db.show(view)
    if args.json:
        write_json(data, "-")
    else:
        _print_show(console(), args.db, view)
    for problem in view["problems"]:
        print(f"{args.db}: {problem}", file=sys.stderr)
    return 1 if view["problems"] else 0


def _seconds(value: object) -> str:
    from depal.logistics.rows import shown

    if value is None:
        return "—"
    if isinstance(value, int | float) and not isinstance(value, bool):
        return f"{value:.1f}"
    return shown(value)


def _cell(value: object, empty: str = "—") -> Any:
    from depal.display import literal
    from depal.logistics.rows import shown

    return literal(empty if value is None else shown(value))


def _print_show(console: Any, path: str, view: dict[str, Any]) -> None:
    from rich.table import Table

    from depal.display import literal
    from depal.logistics.rows import shown

    bad = "✗"  # marks a damaged row; what is wrong is on stderr
    total = view["total"]
    console.print(literal((path, "bold"), f": {len(view['stored'])} of {total} cases stored"))
    lease = view["lease"]
    if lease is not None:
        stale = lease.stale()
        console.print(literal(f"in use by {lease.describe()}" if stale is None else
                              f"not released by {lease.describe()}: {stale}"))
    if view["run"]:
        console.print(literal("run: " + ", ".join(
            f"{shown(k)} " + (bad if problem is not None else
                              shown(v) if isinstance(v, str) else str(v))
            for k, v, problem in view["run"])))
    if view["stored"]:
        stored = Table(title="stored", title_justify="left")
        for column in ("#", "box", "barcode", "location", "time (s)"):
            stored.add_column(column, justify="right" if column in ("#", "time (s)") else "left")
        for k, (_, raw, problem) in enumerate(view["stored"], 1):
            _, box, barcode, location, when = raw
            stored.add_row(f"{bad} {k}" if problem else str(k), _cell(box), _cell(barcode),
                           _cell(location), literal(_seconds(when)),
                           style="red" if problem else None)
        console.print(stored)
    if view["requests"]:
        requests = Table(title="requests", title_justify="left")
        for column in ("box", "priority", "made (s)", "met (s)"):
            requests.add_column(column, justify="left" if column == "box" else "right")
        for _, raw, problem in view["requests"]:
            _, box, _, priority, made, met = raw
            p = f"{priority:g}" if isinstance(priority, float | int) and not isinstance(
                priority, bool) else shown(priority)
            requests.add_row(literal(f"{bad} " if problem else "", shown(box)), literal(p),
                             literal("not yet seen" if made is None else _seconds(made)),
                             literal("open" if met is None else _seconds(met)),
                             style="red" if problem else None)
        console.print(requests)
    if view["pending"]:
        targets = view["targets"]
        names = [f"{shown(b)}→{shown(targets[b]) if targets.get(b) else '?'}"
                 for b in view["pending"]]
        console.print(literal(f"pending ({len(names)}): " + "  ".join(names)))
    elif total:
        console.print("pending: none, the pallet is done")
    else:
        console.print("no pallet recorded")
    if view["problems"]:
        console.print(literal((f"{len(view['problems'])} damaged rows ({bad}): each is named "
                               "on stderr", "red")))


def _cmd_db(args: argparse.Namespace) -> int:
    handler = {"init": _cmd_init, "import-manifest": _cmd_import, "show": _cmd_show}
    return handler[args.db_command](args)


def _cmd_request(args: argparse.Namespace) -> int:
    if args.broker is not None or args.cell is not None:
        return _broker_request(args)
    priority = args.priority
    with _open(args.db, "write") as db:
        box = db.request(args.box, priority)
    asked = "" if box == args.box else f" (barcode {args.box})"
    print(f"{args.db}: requested {box}{asked} with priority {priority:g}")
    return 0


def _broker_request(args: argparse.Namespace) -> int:
    """``depal request … --broker HOST:PORT --cell ID``: one QoS 1 message to the cell; the
    cell checks the case and answers on its events topic."""
    import uuid

    from pydantic import ValidationError

    from depal.site.link import BrokerError, parse_broker, send_request
    from depal.site.messages import MessageError, RequestMessage, cell_id, problems

    if args.broker is None or args.cell is None:
        print("depal request: error: --broker HOST:PORT and --cell ID go together",
              file=sys.stderr)
        return 2
    key = "barcode" if args.box.isdigit() and 8 <= len(args.box) <= 14 else "box"
    try:
        cell = cell_id(args.cell)
        request = RequestMessage.model_validate(
            {key: args.box, "priority": args.priority, "id": uuid.uuid4().hex,
             **({"from": args.sender} if args.sender else {})})
        where = send_request(parse_broker(args.broker), cell, request)
    except (BrokerError, MessageError) as exc:
        print(f"depal request: {exc}", file=sys.stderr)
        return 1
    except ValidationError as exc:
        print(f"depal request: request {args.box}: {problems(exc)}", file=sys.stderr)
        return 1
    print(f"broker {args.broker}: requested {key} {args.box} with priority "
          f"{args.priority:g} of cell {cell} ({where}); the cell answers on "
          f"depal/{cell}/events")
    return 0


LOGISTICS_HANDLERS: dict[str, Callable[[argparse.Namespace], int]] = {
    "db": _refusals(_cmd_db),
    "request": _refusals(_cmd_request),
}
"""``depal``'s command name → handler, for :func:`depal.cli.main`."""

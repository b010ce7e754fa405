"""The logistics database under load: concurrent writers while a run reads, nothing lost.

    .venv/bin/python benchmarks/bench_db_load.py [--writers 4] [--rate 1000] [--seconds 10]
        [--reader run|loop] [--db PATH] [--json OUT.json]

``--writers`` processes (spawn) each open their own ``LogisticsDB(PATH, mode="write")`` and
call ``request(case, priority, ref=f"w{k}-{i}")`` paced to ``rate / writers`` per second for
``--seconds``; each records every ref acknowledged (the call returned), refused (a
``LogisticsError`` such as a case already stored: an answer, not a loss) or failed busy.
Meanwhile the reader reads: ``--reader run`` (the default) is a real ``DepalletizingRun`` on
the database's recorded manifest (a generated 1 m pallet), whose sensor calls
``open_requests()`` every executive tick; ``--reader loop`` a process polling like that
sensor every 10 ms. The writers ask for the lower half of the pallet's cases, which the
run does not reach in those seconds. At the end every acknowledged ref must be in the
``requests`` table exactly once and no other ref there.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import db_load


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--writers", type=int, default=4)
    parser.add_argument("--rate", type=float, default=1000.0,
                        help="requests per second, all writers together (0: as fast as they can)")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--reader", choices=("run", "loop"), default="run")
    parser.add_argument("--seed", type=int, default=3, help="the generated pallet")
    parser.add_argument("--db", metavar="PATH", help="the database (default: a temporary file)")
    parser.add_argument("--synchronous", choices=("NORMAL",),
                        help="an experiment: the writers' connections with this setting "
                             "instead of depal's FULL (not what depal does)")
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()

    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="depal-load-") as tmp:
        path = args.db or str(Path(tmp) / "load.sqlite")
        cases = db_load.prepare(path, seed=args.seed)
        disk = db_load.fsync_probe(str(Path(path).parent))
        count = round(args.rate * args.seconds / args.writers) if args.rate else 2500
        each = args.rate / args.writers if args.rate else None
        written, read = db_load.load(path, writers=args.writers, count=count, rate=each,
                                     cases=cases, reader=args.reader, seed=args.seed,
                                     synchronous=args.synchronous)
        checked = db_load.check(path, written)
    s = db_load.summary(written, read, checked)
    s["load_average"] = [round(load_before, 2), round(os.getloadavg()[0], 2)]
    s["fsync_ms"] = disk
    s["synchronous"] = args.synchronous or "FULL"
    c, w, r = s["check"], s["write_ms"], s["reader"]
    print(f"{args.writers} writers × {count} requests at {args.rate:g}/s in all, "
          f"{args.seconds:g} s; reader: {'a depal run' if r['kind'] == 'run' else 'a 10 ms poll'}; "
          f"load average {s['load_average'][0]:.2f} before, {s['load_average'][1]:.2f} after "
          f"({os.cpu_count()} cores); fsync here {disk['median_ms']:.2f} ms median, "
          f"{disk['p99_ms']:.2f} ms p99; synchronous = {s['synchronous']}")
    print("| measure | value |")
    print("|---|---:|")
    rows = [
        ("requests answered (acknowledged + refused)", f"{s['answered']} of {s['writes']}"),
        ("achieved rate", f"{s['rate_per_s']:.0f} /s over {s['span_s']:.2f} s"),
        ("furthest behind schedule", f"{s['behind_s'] * 1000:.1f} ms"),
        ("acknowledged", f"{c['acknowledged']}"),
        ("refused (case already stored)", f"{c['refused']}"),
        ("busy errors", f"{c['busy']}"),
        ("other errors", f"{c['errors']}"),
        ("rows in the table", f"{c['rows']}"),
        ("lost (acknowledged, not in the table)", f"{len(c['lost'])}"),
        ("duplicated (one ref, several rows)", f"{len(c['duplicated'])}"),
        ("rows not acknowledged", f"{len(c['unacknowledged_rows'])}"),
        ("refused or failed, yet written", f"{len(c['refused_but_written']) + len(c['failed_but_written'])}"),
        ("integrity_check", c["integrity"]),
        ("write latency median / p95 / p99 / max",
         f"{w['median']:.2f} / {w['p95']:.2f} / {w['p99']:.2f} / {w['max']:.1f} ms"),
        ("reader polls", f"{r['polls']} (at most {r['most_open']} cases open)"),
        ("reader query median / p95 / max",
         f"{r['query_ms']['median']:.2f} / {r['query_ms']['p95']:.2f} / "
         f"{r['query_ms']['max']:.1f} ms"),
        ("reader poll gap median / p95 / max",
         f"{r['gap_ms']['median']:.1f} / {r['gap_ms']['p95']:.1f} / {r['gap_ms']['max']:.0f} ms"),
    ]
    if r["kind"] == "run":
        rw = r["run_writes"]
        rows.append(("the run's own writes: n, median / max",
                     f"{rw['n']}, {rw['median_ms']:.2f} / {rw['max_ms']:.1f} ms"))
        rows.append(("cases the run stored meanwhile",
                     f"{r['stored']}" + (" (pallet done before the writers)"
                                         if r["ended_early"] else "")))
    for name, value in rows:
        print(f"| {name} | {value} |")
    for what, n in [*r["errors"], *s["writer_errors"]]:
        print(f"error ({n}×): {what}", file=sys.stderr)
    if args.json:
        Path(args.json).write_text(json.dumps(
            {"args": vars(args), "summary": s, "writers": db_load.as_json(written)}, indent=2))
    ok = not (c["lost"] or c["duplicated"] or c["unacknowledged_rows"]
              or c["refused_but_written"] or c["failed_but_written"])
    read_ok = not r["errors"] and r["polls"] > 0  # the reader read all along
    return 0 if ok and read_ok and c["integrity"] == "ok" else 1


if __name__ == "__main__":
    sys.exit(main())

"""Parse + check of a generated 100,000-line task file, against lark's raw tree build.

    .venv/bin/python benchmarks/bench_parse.py [--lines 100000] [--repeat 3]

Generates a file in a temporary folder (by default copies of a store family, renamed,
dense with small schemata, comparisons, nested references and the Unicode operators;
``--file store``: copies of tasks/store.schema as it is, comments and all), then times

- ``Repository.collect`` on it: read, parse (htnexec's driver over lark's LALR tables,
  building the typed AST) and every static check of ``htnexec check``;
- lark's own parse of the same text into a parse tree
  (``Lark(grammar, parser="lalr")``, no transformer), for comparison;

and prints a table with seconds (best and median of the runs), lines per second and
memory: the peak of Python allocations (tracemalloc) and the growth of the max RSS,
each measured in a forked child so that tracing does not slow the timed runs.
The target: parse + check in at most 3 s on a 2-core machine.
"""

from __future__ import annotations

import argparse
import gc
import os
import re
import resource
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

FAMILY = """\
% store family {k}: the paper's task, renamed, with a few more forms of condition
schema(store{k}(Box), <
    (take{k}(Box),  true),
    (check{k}(Box), Box.taken and not Box.known),
    (query{k}(Box), Box.known ∧ ¬Box.target),
    (leave{k}(Box), Box.taken and Box.target)
>, Box.stored).

schema(take{k}(Box), <
    (approach{k}(Box), true),             # move above the case
    (grasp{k}(Box),    Box.approached or Box.pose.z > 0.25)
>, Box.taken).

schema(check{k}(Box), <
    (to_reader{k}(Box), true),
    (read{k}(Box),      Box.at_reader & !(Box.known | Box.label == "unreadable"))
>, Box.known).

schema(query{k}(Box), <(ask{k}(Box, logistics), true)>, Box.target).

schema(leave{k}(Box), <
    (transfer{k}(Box), true),
    (release{k}(Box),  Box.at_target and Box.weight <= 60)
>, Box.stored).

schema(approach{k}(Box),    <>, Box.approached or Box.taken).
schema(grasp{k}(Box),       <>, Box.taken).
schema(to_reader{k}(Box),   <>, Box.at_reader).
schema(read{k}(Box),        <>, Box.known).
schema(ask{k}(Box, System), <>, Box.target != none and System.up).
schema(transfer{k}(Box),    <>, Box.at_target).
schema(release{k}(Box),     <>, Box.stored).

"""


def store_family() -> str:
    """tasks/store.schema itself, each task renamed with {k} (its comments and all)."""
    text = (Path(__file__).resolve().parents[1] / "tasks" / "store.schema").read_text()
    text = text.replace("{", "{{").replace("}", "}}")
    names = sorted(set(re.findall(r"schema\((\w+)", text)), key=len, reverse=True)
    return re.sub(rf"\b({'|'.join(names)})\(", r"\1{k}(", text) + "\n"


def generate(lines: int, kind: str = "dense") -> str:
    family = FAMILY if kind == "dense" else store_family()
    per = family.count("\n")
    return "".join(family.format(k=k) for k in range(-(-lines // per)))


def timed(fn, repeat: int) -> tuple[float, float, object]:
    times, result = [], None
    for _ in range(repeat):
        result = None
        gc.collect()
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times), result


def _in_child(fn) -> str:
    """Run ``fn`` in a forked child (same starting point as every other step)."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        try:
            os.write(write, fn().encode())
        finally:
            os._exit(0)
    os.close(write)
    with os.fdopen(read) as f:
        out = f.read()
    os.waitpid(pid, 0)
    return out


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def peak_mb(fn) -> tuple[float, float]:
    """(peak of Python allocations by tracemalloc, growth of max RSS) for one run, MB."""

    def traced() -> str:
        gc.collect()
        tracemalloc.start()
        fn()
        return str(tracemalloc.get_traced_memory()[1] / 2**20)

    def rss() -> str:
        gc.collect()
        before = _rss_mb()
        fn()
        return str(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - before)

    return float(_in_child(traced)), float(_in_child(rss))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=5, help="timed runs of htnexec (best shown)")
    ap.add_argument("--lark-repeat", type=int, default=1, help="timed runs of lark's parse")
    ap.add_argument("--file", choices=["dense", "store"], default="dense",
                    help="dense: many small schemata and conditions of every form (default); "
                         "store: copies of tasks/store.schema, comments and all")
    ap.add_argument("--no-lark", action="store_true", help="skip lark's raw tree build")
    ap.add_argument("--no-memory", action="store_true", help="skip the peak memory runs")
    args = ap.parse_args(argv)

    start = time.perf_counter()
    from lark import Lark
    from lark import __version__ as lark_version

    from htnexec.parser import _grammar, _tables
    from htnexec.repository import Repository

    _tables()  # lark builds the LALR tables once per process
    build_s = time.perf_counter() - start

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "generated.schema"
        text = generate(args.lines, args.file)
        path.write_text(text, encoding="utf-8")
        n_lines = text.count("\n")
        size_mb = len(text.encode()) / 2**20

        def collect():
            return Repository.collect(path)

        best, median, repo = timed(collect, args.repeat)
        assert isinstance(repo, Repository)
        errors = [d for d in repo.diagnostics if d.severity == "error"]
        assert not errors, errors[:3]
        check_best, check_median, _ = timed(repo.check, args.repeat)
        rows = [
            ("htnexec: Repository.collect (read + parse + check)", best, median,
             None if args.no_memory else peak_mb(collect)),
            ("  of which the static checks (Repository.check)", check_best, check_median,
             None),
        ]
        if not args.no_lark:
            raw = Lark(_grammar(), parser="lalr")  # contextual lexer, builds a Tree
            lark_best, lark_median, _ = timed(lambda: raw.parse(text), args.lark_repeat)
            rows.append(("lark: Lark(grammar, parser='lalr').parse -> Tree", lark_best,
                         lark_median, None if args.no_memory else peak_mb(
                             lambda: raw.parse(text))))

    loop = time.process_time()
    for _ in range(10_000_000):
        pass
    loop = time.process_time() - loop
    print(f"file ({args.file}): {n_lines:,} lines, {size_mb:.1f} MB, {len(repo.schemata):,} schemata; "
          f"Python {sys.version.split()[0]}, lark {lark_version}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}; LALR tables built once in {build_s:.2f} s; "
          f"machine speed: 10M empty Python loop iterations in {loop:.2f} s")
    print(f"{'step':<52} {'best s':>7} {'median s':>9} {'lines/s':>10} "
          f"{'peak MB':>8} {'+RSS MB':>8}")
    for label, b, m, mem in rows:
        peak, rss = (f"{mem[0]:.0f}", f"{mem[1]:.0f}") if mem else ("", "")
        print(f"{label:<52} {b:>7.2f} {m:>9.2f} {n_lines / b:>10,.0f} {peak:>8} {rss:>8}")
    target = "met" if best <= 3.0 else "MISSED"
    print(f"target (parse + check <= 3 s): {target} ({best:.2f} s best, {median:.2f} s median)")
    return 0 if best <= 3.0 else 1


if __name__ == "__main__":
    sys.exit(main())

"""``depal select --json -`` end to end on 1,000 to 10,000 cases, and Algorithm 1 at 1,000.

    .venv/bin/python benchmarks/bench_select_cli.py [--sizes 1000,2000,5000,10000]
        [--repeats 5] [--json OUT.json]

For each n a PALLET.json of n cases is written to a temporary folder (see
:func:`big_pallet`) and three cases are requested at priority 0.8. Measured:

- **CLI**: the wall time of ``depal select --pallet P --request … --json -`` as a
  subprocess whose stdout is a pipe (so compact JSON), read to the end by this process,
  less the start-up: the wall time of ``depal --version`` (the interpreter and
  ``import depal.cli``), run just before it. Medians of ``--repeats`` such pairs; the
  CPU time (user + system) the same way; and the wall time beyond the imports the
  command needs besides (numpy, pydantic, the models: :data:`IMPORTS`), run just before.
- **In process**, the same steps one by one (median of ``--repeats``, the cyclic garbage
  collector paused as the command pauses it): read + validate (``load_pallet``), G
  (``build_graph``), scores (h, l, s and the order, on a G of their own), select
  (``select`` given G: the scores again and the grasp check of every case, as the
  command asks), JSON (the text the command writes off a terminal, to /dev/null) and, for
  comparison, ``to_json()`` indented by 2, as the command always wrote it before.
- **Algorithm 1** at 1,000 cases: ``select(boxes, requests, 0.5)`` (it builds G), the
  paper's loop that stops at the first graspable case; median of 20 calls.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from depal.selection import geometry  # noqa: E402
from depal.selection.algorithm1 import score_order, select  # noqa: E402
from depal.selection.cases import Box, make_requests  # noqa: E402
from depal.selection.generator import PalletSpec, generate_pallet  # noqa: E402
from depal.selection.graph import build_graph  # noqa: E402
from depal.selection.pallet import load_pallet  # noqa: E402
from depal.selection.scores import (  # noqa: E402
    combined_score,
    position_priority,
    request_priority,
)

#: One half of the load: 2.4 m (y) by 4.8 m (x) by 2.4 m, cases of 10–25 cm sides; a half
#: holds about 6,700 cases (generate_pallet refuses more than 10,000 in one load).
HALF = PalletSpec(width_y=2.4, depth_x=4.8, front_x=-1.9, height_z=2.4, footprint=(0.1, 0.25))
#: The two halves' centres along y, 4 cm apart: the whole load fits the cell's floor plan.
HALF_Y = (-1.22, 1.22)
DEPAL = Path(sys.executable).with_name("depal")
STEPS = ("read+validate", "G", "scores", "select", "JSON", "JSON indent=2")
#: what ``depal select`` imports beyond ``depal --version`` (numpy, pydantic, the models)
IMPORTS = "import depal.cli, depal.selection.algorithm1, depal.selection.pallet"
#: as ``depal select`` imports them: numpy's OpenBLAS with one thread unless told otherwise
IMPORTS_ENV = {**os.environ, "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "1")}


def big_pallet(n: int, seed: int = 0) -> list[Box]:
    """n cases: the lowest n/2 of each of two generated halves (seeds ``seed``, ``seed+1``)
    side by side, renumbered b1…bn. Every case kept stays supported (a case's supports
    were made before it), and every n sees the same kind of load: layers over one floor."""
    boxes: list[Box] = []
    for k, dy in enumerate(HALF_Y):
        count = n // 2 if k == 0 else n - n // 2
        for b in generate_pallet(seed + k, HALF).boxes[:count]:
            x, y, z = b.center
            boxes.append(b.model_copy(update={"id": f"b{len(boxes) + 1}",
                                              "center": (x, y + dy, z)}))
    return boxes


def median_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def requested(boxes: list[Box]) -> list[tuple[str, float]]:
    """Three requests spread over the load (the same for every run of one n)."""
    n = len(boxes)
    return [(boxes[k].id, 0.8) for k in (n // 7, n // 2, 5 * n // 6)]


def run_once(argv: list[str], env: dict[str, str] | None = None) -> tuple[float, float, bytes]:
    """Wall and CPU (user + system) seconds of one run of a command, and what it printed."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    out = subprocess.run(argv, capture_output=True, check=True, env=env).stdout
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime, out


def beyond_startup(argv: list[str], repeats: int) -> tuple[dict[str, float], bytes]:
    """Medians of the command's time less its start-up, each run paired with a start-up
    run just before it (the machine's speed drifts between them less than across runs)."""
    diffs: dict[str, list[float]] = {k: [] for k in
                                     ("wall", "cpu", "beyond_imports", "startup", "imports")}
    out = b""
    for _ in range(repeats):
        startup, startup_cpu, _ = run_once([str(DEPAL), "--version"])
        imports, _, _ = run_once([sys.executable, "-c", IMPORTS], IMPORTS_ENV)
        wall, cpu, out = run_once(argv)
        for key, value in (("wall", wall - startup), ("cpu", cpu - startup_cpu),
                           ("beyond_imports", wall - imports), ("startup", startup),
                           ("imports", imports)):
            diffs[key].append(value)
    return {k: statistics.median(v) for k, v in diffs.items()}, out


def cli_argv(path: Path, requests: list[tuple[str, float]]) -> list[str]:
    argv = [str(DEPAL), "select", "--pallet", str(path), "--json", "-"]
    for box, p in requests:
        argv += ["--request", f"{box}:{p}"]
    return argv


def json_text(result: Any) -> str:
    """The text ``depal select --json -`` writes off a terminal."""
    try:
        from depal.cli import _selection_json  # the command's own writer
    except ImportError:  # before it had one: it indented
        return json.dumps(result.to_json(), indent=2)
    return str(_selection_json(result))


def in_process(path: Path, requests: list[tuple[str, float]], repeats: int) -> dict[str, float]:
    """The command's steps one at a time (median seconds of each), the cyclic collector
    paused as the command pauses it."""
    steps: dict[str, list[float]] = {k: [] for k in STEPS}
    for _ in range(repeats):
        gc.collect()
        gc.disable()
        if hasattr(geometry, "_footprints"):  # as in a fresh process: nothing remembered
            geometry._footprints = None
        t0 = time.perf_counter()
        pallet = load_pallet(path)
        t1 = time.perf_counter()
        graph = build_graph(pallet.boxes)
        t2 = time.perf_counter()
        result = select(pallet.boxes, requests, 0.5, evaluate_all=True, graph=graph)
        t3 = time.perf_counter()
        with open(os.devnull, "w", encoding="utf-8") as sink:
            sink.write(json_text(result) + "\n")
        t4 = time.perf_counter()
        with open(os.devnull, "w", encoding="utf-8") as sink:
            sink.write(json.dumps(result.to_json(), indent=2) + "\n")
        t5 = time.perf_counter()
        other = build_graph(pallet.boxes)  # a G of their own: nothing cached by select
        t6 = time.perf_counter()
        h = position_priority(pallet.boxes)
        l_of = request_priority(other, make_requests(requests))
        score_order({b: combined_score(h[b], l_of[b], 0.5) for b in h})
        t7 = time.perf_counter()
        gc.enable()
        for key, seconds in zip(steps, (t1 - t0, t2 - t1, t7 - t6, t3 - t2, t4 - t3, t5 - t4),
                                strict=True):
            steps[key].append(seconds)
    return {k: statistics.median(v) for k, v in steps.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1000,2000,5000,10000",
                        help="numbers of cases, comma-separated")
    parser.add_argument("--repeats", type=int, default=5, help="runs per measurement")
    parser.add_argument("--json", metavar="OUT.json", help="also write the figures here")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]

    rows: list[dict[str, Any]] = []
    algorithm1 = float("nan")
    with tempfile.TemporaryDirectory() as folder:
        for n in sizes:
            boxes = big_pallet(n)
            path = Path(folder) / f"pallet{n}.json"
            path.write_text(json.dumps({"boxes": [
                b.model_dump(exclude_none=True, exclude_defaults=True) for b in boxes]}))
            requests = requested(boxes)
            cli, out = beyond_startup(cli_argv(path, requests), args.repeats)
            json.loads(out)  # it is JSON
            steps = in_process(path, requests, args.repeats)
            edges = build_graph(boxes).graph.number_of_edges()
            rows.append({"cases": n, "edges": edges, "json_bytes": len(out),
                         "startup_s": cli["startup"], "imports_s": cli["imports"],
                         "cli_beyond_startup_s": cli["wall"],
                         "cli_cpu_beyond_startup_s": cli["cpu"],
                         "cli_beyond_imports_s": cli["beyond_imports"], **steps})
            print(f"measured n={n}", file=sys.stderr, flush=True)
            if n == 1000:
                algorithm1 = median_time(lambda b=boxes, r=requests: select(b, r, 0.5), 20)

    startup = statistics.median(r["startup_s"] for r in rows)
    imports = statistics.median(r["imports_s"] for r in rows)
    print(f"start-up (depal --version): {1e3 * startup:.0f} ms; with the imports select "
          f"needs besides: {1e3 * imports:.0f} ms (medians)\n")
    print("| cases | edges | JSON MB | CLI beyond start-up, wall (ms) | CPU (ms) | "
          "beyond the imports (ms) | " + " | ".join(f"{k} (ms)" for k in STEPS) + " |")
    print("|---:" * (6 + len(STEPS)) + "|")
    for r in rows:
        cells = [f"{r['cases']:,}", f"{r['edges']:,}", f"{r['json_bytes'] / 1e6:.1f}",
                 f"**{1e3 * r['cli_beyond_startup_s']:.0f}**",
                 f"{1e3 * r['cli_cpu_beyond_startup_s']:.0f}",
                 f"{1e3 * r['cli_beyond_imports_s']:.0f}",
                 *(f"{1e3 * r[k]:.0f}" for k in STEPS)]
        print("| " + " | ".join(cells) + " |")
    if algorithm1 == algorithm1:
        print(f"\nAlgorithm 1 at 1,000 cases (select, G built inside, median of 20): "
              f"{1e3 * algorithm1:.1f} ms")
    if args.json:
        Path(args.json).write_text(json.dumps(
            {"startup_s": startup, "imports_s": imports, "sizes": rows,
             "algorithm1_1000_s": algorithm1},
            indent=2) + "\n")


if __name__ == "__main__":
    main()

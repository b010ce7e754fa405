"""Executive cost at scale, against py_trees ticking a tree of as many nodes.

    .venv/bin/python benchmarks/bench_executive.py [--trees 834]

834 store trees (12 nodes each, ~10,000 live nodes) compete for one arm. Measured:
an idle tick (nothing changed, the arm holder asleep), a tick after one world
change, a full re-evaluation, and memory per live node; py_trees 2.x ticks a
10,000-node tree of sequences in the same process.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from htnexec import Executive, Repository, SimClock, primitive  # noqa: E402


def make_backend():
    def motion(name, effect):
        @primitive(name=name, resources=("arm",))
        def run(ctx):
            yield 1e9  # asleep for the whole benchmark: the arm stays held
            effect(ctx)

        return run

    @primitive(resources=("network",))
    def ask_target(ctx):
        yield 1e9

    def noop(ctx):
        pass

    names = ["kr60_approach", "kr60_grasp", "kr60_to_reader", "kr60_transfer", "kr60_release"]
    prims = [motion(n, noop) for n in names] + [ask_target]
    prims.append(primitive(name="read_barcode", resources=("barcode_reader",))(noop))
    return prims


def best(fn, repeat=7, number=200):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return min(times), statistics.median(times)


def bench_htnexec(n_trees: int) -> dict[str, float]:
    repo = Repository.load(ROOT / "tasks" / "store.schema")
    gc.collect()
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    ex = Executive(repo, backends=[make_backend()], clock=SimClock())
    for i in range(n_trees):
        ex.world.set(f"b{i}", "known", i % 2 == 0)
        ex.allocate(f"store(b{i})")
    for _ in range(3):
        ex.tick()  # first evaluation; b0 takes the arm, everyone else waits
    gc.collect()
    after = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    nodes = ex.live_nodes
    idle_best, idle_med = best(ex.tick, number=2000)

    k = [0]

    def one_change():
        # flip one box's known flag: re-evaluates the few conditions that read it
        k[0] += 1
        ex.world.set(f"b{n_trees // 2}", "known", k[0] % 2 == 0)
        ex.tick()

    change_best, change_med = best(one_change, number=500)
    full_best, full_med = best(ex.reevaluate, repeat=5, number=3)
    return {
        "nodes": nodes,
        "idle_tick_s": idle_best,
        "change_tick_s": change_best,
        "full_reeval_s": full_best,
        "full_per_node_s": full_best / nodes,
        "bytes_per_node": (after - before) / nodes,
    }


def bench_py_trees(n_nodes: int) -> dict[str, float] | None:
    try:
        import py_trees
    except ImportError:
        return None

    # Same shape as a store tree: root sequence of 4 sequences with behaviours beneath.
    def store_subtree(i):
        seq = py_trees.composites.Sequence(name=f"store{i}", memory=False)
        for j, k in enumerate((2, 2, 1, 2)):
            sub = py_trees.composites.Sequence(name=f"s{i}.{j}", memory=False)
            sub.add_children([py_trees.behaviours.Success(name=f"c{i}.{j}.{m}") for m in range(k)])
            seq.add_child(sub)
        return seq

    per = 12
    gc.collect()
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    root = py_trees.composites.Parallel(
        name="root", policy=py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=False)
    )
    root.add_children([store_subtree(i) for i in range(n_nodes // per)])
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup()
    tree.tick()
    gc.collect()
    after = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    count = sum(1 for _ in root.iterate())
    tick_best, tick_med = best(tree.tick, repeat=5, number=5)
    return {"nodes": count, "tick_s": tick_best, "bytes_per_node": (after - before) / count}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trees", type=int, default=834)
    a = ap.parse_args()
    h = bench_htnexec(a.trees)
    p = bench_py_trees(h["nodes"])
    print(f"htnexec: {h['nodes']} live nodes in {a.trees} store trees")
    print(f"  idle tick           {h['idle_tick_s'] * 1e6:10.2f} µs")
    print(f"  tick after 1 change {h['change_tick_s'] * 1e6:10.2f} µs")
    print(
        f"  full re-evaluation  {h['full_reeval_s'] * 1e3:10.2f} ms  "
        f"({h['full_per_node_s'] * 1e9:.0f} ns per node)"
    )
    print(f"  memory              {h['bytes_per_node']:10.0f} B per live node")
    if p is None:
        print("py_trees not installed: no comparison")
        return 0
    print(
        f"py_trees {__import__('importlib.metadata').metadata.version('py_trees')}: {p['nodes']} nodes"
    )
    print(f"  tick                {p['tick_s'] * 1e3:10.2f} ms")
    print(f"  memory              {p['bytes_per_node']:10.0f} B per node")
    print("ratios (py_trees / htnexec):")
    print(f"  idle tick           {p['tick_s'] / h['idle_tick_s']:10.0f}x   (target >= 1000x)")
    print(f"  tick after 1 change {p['tick_s'] / h['change_tick_s']:10.0f}x   (target >= 200x)")
    print(
        f"  full re-evaluation  {p['tick_s'] / h['full_reeval_s']:10.1f}x   "
        f"(target: <= 1 µs per node: {h['full_per_node_s'] * 1e9:.0f} ns)"
    )
    print(
        f"  memory per node     {h['bytes_per_node'] / p['bytes_per_node']:10.2f}x   "
        "(target <= 1 KB per node)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Motion costs of the KR60 cell: IK, RRTConnect, and one simulated pick and place.

    .venv/bin/python benchmarks/bench_motion.py [--seeds 10] [--json OUT.json]

Measured: IK solve time and success on random reachable targets (5-D pad task, with and
without restarts) and on the grasp targets of a sample pallet; RRTConnect solve and
simplification time for a pick motion (home → pre-grasp) and a place motion (case held,
after the lift → pre-place over a trolley), over several seeds; simulated against wall
time of one whole pick and place (approach, grasp, reader, transfer, release) at speed
1.0 and at the paper's 0.04.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from depal.cell import Cell, CellRobot  # noqa: E402
from depal.cell.grasps import grasp_poses  # noqa: E402
from depal.cell.kinematics import KR60  # noqa: E402
from depal.cell.planning import MotionPlan  # noqa: E402
from depal.selection.cases import GraspMode  # noqa: E402
from depal.selection.pallet import load_pallet  # noqa: E402

PALLET = ROOT / "examples" / "pallets" / "fig5.json"


def ms(values: list[float]) -> dict[str, float]:
    xs = sorted(values)
    return {"median_ms": 1000 * statistics.median(xs), "p90_ms": 1000 * xs[int(0.9 * (len(xs) - 1))],
            "n": len(xs)}


def bench_ik(n: int = 300) -> dict[str, object]:
    robot = KR60()
    rng = np.random.default_rng(0)
    targets = [robot.fk(robot.random_configuration(rng), "tcp_vertical") for _ in range(n)]
    out: dict[str, object] = {}
    for label, restarts in (("restarts_10", 10), ("single_seed", 0)):
        times, ok = [], 0
        for i, target in enumerate(targets):
            t0 = time.perf_counter()
            q = robot.ik(target, "tcp_vertical", seed=i, restarts=restarts)
            times.append(time.perf_counter() - t0)
            ok += q is not None
        out[label] = {**ms(times), "success": ok / n}
    # grasp targets on a real pallet, seeded at the home pose like the cell does
    home = np.array([np.pi, -np.pi / 2, np.pi / 2, 0.0, np.pi / 2, 0.0])
    times, ok, total = [], 0, 0
    for box in load_pallet(PALLET).boxes:
        for mode in GraspMode:
            target = grasp_poses(box, mode)
            t0 = time.perf_counter()
            q = robot.ik(target.grasp, target.frame, q0=home, seed=1)
            times.append(time.perf_counter() - t0)
            ok += q is not None
            total += 1
    out["pallet_grasps"] = {**ms(times), "success": ok / total}
    return out


def pick_and_place(speed: float, seed: int, plans: list[tuple[str, MotionPlan]] | None = None
                   ) -> dict[str, float]:
    cell = Cell(seed=seed)
    cell.load_pallet(load_pallet(PALLET))
    cell.settle()
    cell.snapshot()
    robot = CellRobot(cell, speed=speed, seed=seed)
    phase = ["?"]
    if plans is not None:
        plan = robot.planner.plan

        def recording(*args: object, **kwargs: object) -> MotionPlan:
            result = plan(*args, **kwargs)  # type: ignore[arg-type]
            plans.append((phase[0], result))
            return result

        robot.planner.plan = recording  # type: ignore[method-assign]
    t_sim0, t0 = cell.time, time.perf_counter()
    steps = {}
    for name, run in (("approach", lambda: robot.approach("b7")), ("grasp", robot.grasp),
                      ("to_reader", robot.to_reader), ("transfer", lambda: robot.transfer("trolley4/2")),
                      ("release", robot.release)):
        phase[0] = "pick" if name == "approach" else ("place" if name == "transfer" else name)
        report = run()
        if not report.ok:
            raise RuntimeError(f"{name}: {report.reason}")
        steps[name] = report.sim_s
    wall = time.perf_counter() - t0
    assert cell.in_compartment("b7", "trolley4/2") and not cell.moved_boxes()
    cell.close()
    return {"speed": speed, "sim_s": cell.time - t_sim0, "wall_s": wall,
            "faster_than_real_time": (cell.time - t_sim0) / wall, **{f"{k}_s": v for k, v in steps.items()}}


def bench_planning(seeds: int) -> dict[str, object]:
    plans: list[tuple[str, MotionPlan]] = []
    for seed in range(seeds):
        pick_and_place(1.0, seed, plans)
    out: dict[str, object] = {}
    for phase in ("pick", "place"):
        # the query that reaches the pre-grasp / pre-place (straight lines are not planned)
        chosen = [p for ph, p in plans if ph == phase and p.ok]
        searched = [p for p in chosen if p.solve_s > 0]
        out[phase] = {
            "queries": len(chosen),
            "searched": len(searched),
            "solve": ms([p.solve_s for p in searched]) if searched else None,
            "simplify": ms([p.simplify_s for p in searched]) if searched else None,
            "waypoints_median": statistics.median(len(p.path) for p in chosen) if chosen else None,
        }
    return out


def bench_stack(seeds: int) -> dict[str, object]:
    """A pick motion that needs a search: from over one side of a 0.9 m wall of cases to the other."""
    from depal.cell import planning_scene
    from depal.cell.frames import Pose, frame_with_z
    from depal.cell.planning import JointPlanner
    from depal.selection.cases import Box

    robot = KR60()
    scene = planning_scene(robot=robot)
    walls = [((1.3, 0.0, z), (0.6, 0.4, 0.3)) for z in (0.15, 0.45, 0.75)]
    sides = [((1.2, 0.5, 0.15), (0.4, 0.4, 0.3)), ((1.2, -0.5, 0.15), (0.4, 0.4, 0.3))]
    scene.set_boxes(Box(id=f"w{i}", center=c, size=s) for i, (c, s) in enumerate(walls + sides))
    down = frame_with_z((0.0, 0.0, -1.0))
    q0 = np.array([0.0, -1.2, 1.9, 0.0, 0.9, 0.0])
    ends = [robot.ik(Pose(down, np.array([1.2, y, 0.45])), "tcp_vertical", q0=q0, seed=3)
            for y in (0.5, -0.5)]
    planner = JointPlanner(scene, robot.lower, robot.upper)
    found = [planner.plan(ends[0], ends[1], seed=s) for s in range(seeds)]
    ok = [p for p in found if p.ok]
    return {"queries": seeds, "solved": len(ok), "solve": ms([p.solve_s for p in ok]),
            "simplify": ms([p.simplify_s for p in ok]),
            "checks_median": statistics.median(p.checks for p in ok)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    result = {"ik": bench_ik(), "planning": bench_planning(args.seeds),
              "stack": bench_stack(args.seeds),
              "pick_and_place": [pick_and_place(s, 0) for s in (1.0, 0.04)]}
    ik = result["ik"]
    for label, r in ik.items():  # type: ignore[union-attr]
        print(f"IK {label:13s} median {r['median_ms']:.2f} ms  p90 {r['p90_ms']:.2f} ms  "
              f"success {100 * r['success']:.0f} %  (n={r['n']})")
    for phase, r in result["planning"].items():  # type: ignore[union-attr]
        if r["solve"]:
            print(f"RRTConnect {phase:5s}: solve median {r['solve']['median_ms']:.1f} ms "
                  f"(p90 {r['solve']['p90_ms']:.1f}), simplify median {r['simplify']['median_ms']:.1f} ms, "
                  f"{r['searched']}/{r['queries']} needed a search, {r['waypoints_median']} waypoints")
        else:
            print(f"RRTConnect {phase:5s}: every query was a direct move ({r['queries']})")
    st = result["stack"]
    print(f"RRTConnect pick around a stack: solve median {st['solve']['median_ms']:.1f} ms "  # type: ignore[index]
          f"(p90 {st['solve']['p90_ms']:.1f}), simplify median {st['simplify']['median_ms']:.1f} ms, "  # type: ignore[index]
          f"{st['solved']}/{st['queries']} solved, {st['checks_median']:.0f} checks")  # type: ignore[index]
    for r in result["pick_and_place"]:  # type: ignore[union-attr]
        print(f"pick and place at speed {r['speed']:.2f}: simulated {r['sim_s']:.1f} s, "
              f"wall {r['wall_s']:.2f} s ({r['faster_than_real_time']:.0f}x real time)")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()

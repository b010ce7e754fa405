"""What the cell's computing costs on this machine, and how well the layout's `compute` costs
predict it.

    .venv/bin/python benchmarks/bench_compute.py [--builtin 0] [--seeds 1,3]

Runs ``depal run`` on the pallets given and, around every skill of the arm, every run of
Algorithm 1 and every camera frame, measures the wall time spent computing (a skill's
time less its simulating) and counts the work done (collision checks, IK iterations,
frames, segment pixels fitted). A least-squares fit of wall time against the counts gives
the costs per unit; the table compares what the layout's costs predict with what was
measured. These costs are what ``depal run`` charges as simulated time (docs/run.md):
measuring wall time inside a simulated run would make two runs with one seed differ.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if part:
            lo, _, hi = part.partition("-")
            out += list(range(int(lo), int(hi or lo) + 1))
    return out


def measure(config: object) -> tuple[list[tuple[float, ...]], list[tuple[float, ...]]]:
    """(planning rows: wall, checks, IK steps; perceiving rows: wall, frames, pixels)."""
    from depal.run import DepalletizingRun

    plan_rows: list[tuple[float, ...]] = []
    frame_rows: list[tuple[float, ...]] = []
    with DepalletizingRun(config, warn=lambda _t: None) as run:  # type: ignore[arg-type]
        robot, loop = run.robot, run.loop
        scenes = [robot.scene, loop.check.scene]
        simulating = [0.0]

        def counts() -> tuple[int, int]:
            return sum(s.checks for s in scenes), robot.kr60.ik_steps

        # wall time spent stepping the world's physics is simulating, not computing
        step = run.cell._step

        def step_timed() -> None:
            t0 = time.perf_counter()
            step()
            simulating[0] += time.perf_counter() - t0

        run.cell._step = step_timed  # type: ignore[method-assign]
        skill = run.backend.skill

        def skill_timed(box, steps):  # type: ignore[no-untyped-def]
            c0, sim0 = counts(), simulating[0]
            busy = 0.0
            while True:
                t0 = time.perf_counter()
                try:
                    dt = next(steps)
                except StopIteration as stop:
                    busy += time.perf_counter() - t0
                    report = stop.value
                    break
                busy += time.perf_counter() - t0
                yield dt
            c1 = counts()
            plan_rows.append((busy - (simulating[0] - sim0), c1[0] - c0[0], c1[1] - c0[1]))
            return report

        run.backend.skill = lambda box, steps: skill(box, skill_timed(box, steps))  # type: ignore
        select = loop._select

        def select_timed(world):  # type: ignore[no-untyped-def]
            c0, t0 = counts(), time.perf_counter()
            out = select(world)
            c1 = counts()
            plan_rows.append((time.perf_counter() - t0, c1[0] - c0[0], c1[1] - c0[1]))
            return out

        loop._select = select_timed  # type: ignore[method-assign]
        vision = loop.vision
        update = vision.update

        def update_timed(*a, **k):  # type: ignore[no-untyped-def]
            f0, p0, t0 = vision.frames, vision.fitted, time.perf_counter()
            out = update(*a, **k)
            frame_rows.append((time.perf_counter() - t0, vision.frames - f0,
                               vision.fitted - p0))
            return out

        vision.update = update_timed  # type: ignore[method-assign]
        run.run()
    return plan_rows, frame_rows


def main() -> None:
    from depal.cell.layout import ComputeSpec
    from depal.run import RunConfig
    from depal.selection.generator import PalletSpec, generate_pallet

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--builtin", type=_seeds, default=_seeds("0"))
    parser.add_argument("--seeds", type=_seeds, default=_seeds("1,3"))
    args = parser.parse_args()
    configs = [RunConfig(seed=s) for s in args.builtin]
    configs += [RunConfig(pallet=generate_pallet(s, PalletSpec(height_z=1.0)), seed=s,
                          max_sim_s=1800.0) for s in args.seeds]
    plan: list[tuple[float, ...]] = []
    frames: list[tuple[float, ...]] = []
    for cfg in configs:
        p, f = measure(cfg)
        plan += p
        frames += f
        print(f"pallet done: {len(p)} computing intervals, {len(f)} frames", file=sys.stderr)
    P, F = np.array(plan), np.array(frames)
    (c_check, c_ik), *_ = np.linalg.lstsq(P[:, 1:], P[:, 0], rcond=None)
    (c_frame, c_pixel), *_ = np.linalg.lstsq(F[:, 1:], F[:, 0], rcond=None)
    spec = ComputeSpec()
    print("| work | fitted here | layout default |")
    print("|---|---|---|")
    print(f"| collision check | {c_check * 1e6:.1f} µs | {spec.check_s * 1e6:.1f} µs |")
    print(f"| IK iteration | {c_ik * 1e6:.1f} µs | {spec.ik_step_s * 1e6:.1f} µs |")
    print(f"| camera frame | {c_frame * 1e3:.1f} ms | {spec.frame_s * 1e3:.1f} ms |")
    print(f"| segment pixel | {c_pixel * 1e6:.2f} µs | {spec.pixel_s * 1e6:.2f} µs |")
    pred_plan = P[:, 1] * spec.check_s + P[:, 2] * spec.ik_step_s
    pred_frame = F[:, 1] * spec.frame_s + F[:, 2] * spec.pixel_s
    print("\n| computing | intervals | measured total (s) | predicted total (s) "
          "| median abs error (ms) |")
    print("|---|---|---|---|---|")
    for name, rows, pred in (("planning", P, pred_plan), ("perceiving", F, pred_frame)):
        err = np.median(np.abs(rows[:, 0] - pred)) * 1e3
        print(f"| {name} | {len(rows)} | {rows[:, 0].sum():.1f} | {pred.sum():.1f} "
              f"| {err:.1f} |")


if __name__ == "__main__":
    main()

"""How well vision perceives cases from its depth frames: pose, size, recall, time per frame.

    .venv/bin/python benchmarks/bench_perception.py [--seeds 1-10] [--noise 0.003]
        [--dropout 0.01] [--json OUT.json]

Each pallet (``depal generate --seed S`` at 1 m, and every pallet in ``examples/pallets``)
is loaded into the cell and perceived as the cell would see it while it is emptied: the
full load, then after each removal of the highest cases (the truth decides which, five at
a time; no physics is needed to lift a case off the top). Each perceived case is scored
against the simulator's truth (only here): horizontal centre error, 3-D centre error, yaw
error (modulo a quarter turn), footprint and height errors; split by whether vision read
its label (the manifest's size then refines the fit) and by what was fitted (top face, or
front face only). Recall counts the cases with at least 200 visible pixels.

The peer is the previous model, which copied each case's pose from the simulator: its
error is zero by construction, so the figures here are the price of honesty.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from bench_full_pallets import _seeds  # noqa: E402  (a sibling script)


def _yaw_error(a: float, b: float) -> float:
    d = (a - b) % (math.pi / 2)
    return min(d, math.pi / 2 - d)


def _footprint_error(est: tuple[float, ...], true: tuple[float, ...], yaw_e: float,
                     yaw_t: float) -> float:
    """Largest footprint side error, the sides matched through the two yaws."""
    turns = round((yaw_e - yaw_t) / (math.pi / 2)) % 2
    ex, ey = (est[1], est[0]) if turns else (est[0], est[1])
    return max(abs(ex - true[0]), abs(ey - true[1]))


def _covered(truth: dict[str, Any]) -> set[str]:
    """Cases with another standing on them (by the truth): no camera sees their whole top."""
    out = set()
    for k, b in truth.items():
        top = b.center[2] + b.size[2] / 2
        for o in truth.values():
            if o.id != k and abs(o.center[2] - o.size[2] / 2 - top) < 0.02 and all(
                    abs(o.center[i] - b.center[i]) < (o.size[i] + b.size[i]) / 2 - 0.01
                    for i in (0, 1)):
                out.add(k)
                break
    return out


def score_pallet(name: str, pallet: object, noise: float, dropout: float, seed: int
                 ) -> tuple[list[dict[str, object]], list[float], int, int]:
    from depal.cell.camera import DepthNoise
    from depal.cell.perception import VisionSystem
    from depal.cell.world import Cell

    cell = Cell(seed=seed)
    cell.load_pallet(pallet)  # type: ignore[arg-type]
    vision = VisionSystem.for_cell(cell, seed=seed, read_chance=0.9,
                                   noise=DepthNoise(noise, dropout),
                                   manifest=pallet.boxes)  # type: ignore[attr-defined]
    rows: list[dict[str, object]] = []
    times: list[float] = []
    seen_enough = recalled = 0
    while cell.boxes:
        t0 = time.perf_counter()
        per = vision.perceive(cell)
        times.append(time.perf_counter() - t0)
        truth = {k: cell.box_state(k) for k in cell.boxes}
        covered = _covered(truth)
        for view in per.views.values():
            if view.pixels >= 200:
                seen_enough += 1
                recalled += view.detected
        for b in per.boxes:
            t = truth[b.id]
            e = np.asarray(b.center) - np.asarray(t.center)
            rows.append({
                "pallet": name, "box": b.id, "recognised": b.id in per.recognised,
                "fit": per.views[b.id].fit,
                "xy": float(np.hypot(e[0], e[1])), "xyz": float(np.linalg.norm(e)),
                "yaw": math.degrees(_yaw_error(b.yaw, t.yaw)),
                "footprint": _footprint_error(b.size, t.size, b.yaw, t.yaw),
                "height": abs(b.size[2] - t.size[2]),
                "short": t.size[2] - b.size[2] > 0.02,
                "whole": not any(per.views[b.id].hidden),
                "free": b.id not in covered,
            })
        tops = sorted(cell.boxes, key=lambda k: -float(cell.corners(k)[:, 2].max()))
        for k in tops[:5]:
            cell.remove_box(k)
    cell.close()
    return rows, times, seen_enough, recalled


def _stats(rows: list[dict[str, object]], key: str) -> str:
    vals = [float(r[key]) for r in rows]  # type: ignore[arg-type]
    if not vals:
        return "—"
    return (f"{statistics.median(vals):.3f} / {np.percentile(vals, 95):.3f} / "
            f"{max(vals):.3f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-10")
    ap.add_argument("--noise", type=float, default=0.003, help="depth σ at 2 m (m)")
    ap.add_argument("--dropout", type=float, default=0.01)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    from depal.selection.generator import PalletSpec, generate_pallet
    from depal.selection.pallet import load_pallet

    jobs = [(f"seed {s}", generate_pallet(s, PalletSpec(height_z=1.0)), s)
            for s in _seeds(args.seeds)]
    jobs += [(p.name, load_pallet(p), 0) for p in sorted((ROOT / "examples/pallets").glob("*.json"))]
    rows: list[dict[str, object]] = []
    times: list[float] = []
    enough = recalled = 0
    for name, pallet, seed in jobs:
        r, t, e, c = score_pallet(name, pallet, args.noise, args.dropout, seed)
        rows += r
        times += t
        enough += e
        recalled += c
    groups = {
        "all": rows,
        "recognised, top face": [r for r in rows if r["recognised"] and r["fit"] == "top"],
        "unrecognised, top face seen whole": [
            r for r in rows if not r["recognised"] and r["fit"] == "top" and r["whole"]],
        "unrecognised, top face": [r for r in rows if not r["recognised"] and r["fit"] == "top"],
        "front face only": [r for r in rows if r["fit"] == "front"],
        "nothing on it (what the cell may take)": [r for r in rows if r.get("free")],
        "nothing on it, not recognised": [r for r in rows if r.get("free")
                                          and not r["recognised"]],
    }
    print(f"{len(jobs)} pallets, {len(times)} frames, {len(rows)} perceived cases; depth σ "
          f"{args.noise * 1000:.1f} mm at 2 m, {args.dropout:.0%} dropped pixels")
    print("median / p95 / max of each error (m, degrees)\n")
    print("| cases | n | centre xy (m) | centre 3-D (m) | yaw (°) | footprint (m) | height (m) |")
    print("|---|---|---|---|---|---|---|")
    for label, group in groups.items():
        print(f"| {label} | {len(group)} | {_stats(group, 'xy')} | {_stats(group, 'xyz')} | "
              f"{_stats(group, 'yaw')} | {_stats(group, 'footprint')} | "
              f"{_stats(group, 'height')} |")
    short = sum(bool(r["short"]) for r in rows)
    print(f"\nheights more than 2 cm short of the truth (a case believed smaller than it is): "
          f"{short} of {len(rows)}")
    print(f"recall: {recalled} of {enough} cases with ≥ 200 visible pixels detected "
          f"({recalled / max(enough, 1):.1%})")
    print(f"time per frame: median {statistics.median(times) * 1000:.0f} ms, "
          f"p95 {np.percentile(times, 95) * 1000:.0f} ms (capture and fit)")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "frame_s": times, "recall": [
            recalled, enough]}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

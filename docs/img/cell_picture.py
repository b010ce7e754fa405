"""Draw docs/img/cell.png: the default cell with a full pallet, mid-run, from above the rear.

    .venv/bin/python docs/img/cell_picture.py [--seed 1] [--stores 5] [--out docs/img/cell.png]

The pallet is ``depal generate --seed S`` (1 m high); the run stores ``--stores`` cases,
then PyBullet's TinyRenderer (headless) draws the cell from a camera above the rear
corner: six roll-container trolleys on the sides, the shelf at the back, the barcode
reader, the pallet in front of the arm.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from depal.cell.perception import Camera, capture
from depal.run import DepalletizingRun, RunConfig
from depal.selection.generator import generate_pallet


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--stores", type=int, default=5)
    parser.add_argument("--out", default=str(Path(__file__).with_name("cell.png")))
    args = parser.parse_args()
    config = RunConfig(pallet=generate_pallet(args.seed), seed=args.seed, max_stores=args.stores)
    with DepalletizingRun(config, warn=lambda _t: None) as run:
        run.run()
        camera = Camera(position=(-2.6, -2.9, 3.6), target=(0.3, 0.0, 0.2), fov_deg=55.0,
                        width=1200, height=800, near=0.1, far=12.0)
        frame = capture(run.cell, camera, shadow=True)
    fig = plt.figure(figsize=(12, 8), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.imshow(frame.rgb)
    ax.set_axis_off()
    fig.savefig(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

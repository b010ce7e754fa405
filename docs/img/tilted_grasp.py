"""Draw docs/img/tilted_grasp.png: a case lying tilted, taken along its top and turned level.

    .venv/bin/python docs/img/tilted_grasp.py [--out docs/img/tilted_grasp.png]

A 0.4 × 0.3 × 0.2 m case leans about 20° on a 12 cm case (the scene of
``tests/depal/test_tilted.py``, built by
``tests/depal/conftest.py``). Three frames from PyBullet's TinyRenderer (headless):
as the cameras see it, with the pad on its measured top face, and lifted with the wrist
turned down, the case hanging level.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from depal.cell.perception import Camera, VisionSystem, capture
from depal.cell.robot import CellRobot

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from tests.depal.conftest import leaning_cell  # the scene the test takes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).with_name("tilted_grasp.png")))
    args = parser.parse_args()
    cell = leaning_cell()
    robot = CellRobot(cell, seed=0)
    VisionSystem.for_cell(cell, seed=0).update(cell, robot.knowledge)
    camera = Camera(position=(1.15, -1.05, 1.1), target=(1.15, 0.0, 0.2), fov_deg=50.0,
                    width=640, height=480, near=0.1, far=8.0)
    top = robot.knowledge.tilted["lean"]
    frames = [(f"lying {cell.tilt('lean'):.0f}° (measured {top.tilt_deg:.1f}°)",
               capture(cell, camera, shadow=True).rgb)]
    assert robot.approach("lean", "vertical").ok
    frames.append(("the pad on its top, along the normal", capture(cell, camera, shadow=True).rgb))
    assert robot.grasp().ok
    frames.append((f"lifted, turned level ({cell.tilt('lean'):.1f}°)",
                   capture(cell, camera, shadow=True).rgb))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), dpi=100)
    for ax, (title, rgb) in zip(axes, frames, strict=True):
        ax.imshow(rgb)
        ax.set_title(title)
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(args.out)
    cell.close()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

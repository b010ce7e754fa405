"""A case lying tilted (left leaning on a neighbour by a collapse) is measured by its top
face, taken along that face's normal, turned level once lifted and stored."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("pinocchio")
pytest.importorskip("ompl")

from depal.cell.robot import CellRobot
from depal.cell.tilted import tilted_top

from .conftest import leaning_cell, look


def _turn_y(deg: float) -> np.ndarray:
    t = math.radians(deg)
    return np.array([[math.cos(t), 0.0, math.sin(t)], [0.0, 1.0, 0.0],
                     [-math.sin(t), 0.0, math.cos(t)]])


def _case_points(deg: float, rng: np.random.Generator) -> np.ndarray:
    """What cameras above and in front see of a 0.4 × 0.3 × 0.2 case turned ``deg`` about
    y: its top face and its −x side, with 3 mm of noise."""
    g = np.mgrid[-0.2:0.2:0.008, -0.15:0.15:0.008].reshape(2, -1).T
    top = np.column_stack([g, np.full(len(g), 0.1)])
    s = np.mgrid[-0.15:0.15:0.008, -0.1:0.1:0.008].reshape(2, -1).T
    side = np.column_stack([np.full(len(s), -0.2), s])
    local = np.vstack([top, side])
    pts = local @ _turn_y(deg).T + (1.1, 0.0, 0.3)
    return pts + rng.normal(0.0, 0.003, pts.shape)


@pytest.mark.parametrize("deg", [12.0, 25.0, 35.0])
def test_a_tilted_top_gives_its_normal_centre_extents_and_depth(deg: float) -> None:
    top = tilted_top(_case_points(-deg, np.random.default_rng(1)))
    assert top is not None
    assert top.tilt_deg == pytest.approx(deg, abs=1.5)
    centre = _turn_y(-deg) @ np.array([0.0, 0.0, 0.1]) + (1.1, 0.0, 0.3)
    assert np.allclose(top.centre, centre, atol=0.01)
    assert sorted(top.extent) == pytest.approx([0.3, 0.4], abs=0.015)
    assert top.depth == pytest.approx(0.2, abs=0.015)


def test_a_level_top_is_not_tilted() -> None:
    assert tilted_top(_case_points(0.0, np.random.default_rng(2))) is None
    assert tilted_top(_case_points(3.0, np.random.default_rng(3))) is None


def test_a_case_lying_tilted_is_taken_by_its_face_turned_level_and_stored() -> None:
    cell = leaning_cell()
    tilt = cell.tilt("lean")
    assert 12.0 < tilt < 30.0  # beyond what the suction seals when it comes straight down
    robot = CellRobot(cell, seed=0)
    look(robot)
    seen = robot.knowledge.tilted["lean"]
    assert seen.tilt_deg == pytest.approx(tilt, abs=2.0)
    assert "low" not in robot.knowledge.tilted
    # the perceived upright model holds the whole case (the planner's obstacle)
    model = robot.knowledge.pallet["lean"]
    assert max(model.size[:2]) > 0.38
    assert robot.approach("lean", "vertical").ok
    report = robot.grasp()
    assert report.ok, report.reason
    assert cell.held is not None and cell.held.box == "lean"
    assert cell.tilt("lean") < 3.0  # the wrist turned it level
    # what the cell believes it holds is where it hangs
    believed = robot.knowledge.held_at(robot.tcp_now()).corners().mean(axis=0)
    assert np.allclose(believed, cell.box_pose("lean")[0], atol=0.02)
    assert robot.transfer("trolley1/2").ok
    assert robot.release().ok
    assert cell.compartment_of("lean") == "trolley1/2"
    assert cell.tilt("low") < 1.0  # what it leaned on stayed put

"""Motion planning: collision scene, RRTConnect around a stack, time parameterisation."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ompl")
pytest.importorskip("pybullet")
pytest.importorskip("pinocchio")

from depal.cell.frames import Pose, frame_with_z
from depal.cell.kinematics import KR60
from depal.cell.planning import (
    CollisionScene,
    JointPlanner,
    PlannerSettings,
    planning_scene,
)
from depal.cell.timing import time_parameterise
from depal.cell.trajectories import blended

from .conftest import box

# a wall of cases along the middle of the pallet, 0.9 m high, and one low case each side
STACK = [
    box("s1", (1.0, -0.2, 0.0), (1.6, 0.2, 0.3)),
    box("s2", (1.0, -0.2, 0.3), (1.6, 0.2, 0.6)),
    box("s3", (1.0, -0.2, 0.6), (1.6, 0.2, 0.9)),
    box("left", (1.0, 0.3, 0.0), (1.4, 0.7, 0.3)),
    box("right", (1.0, -0.7, 0.0), (1.4, -0.3, 0.3)),
]
DOWN = frame_with_z((0.0, 0.0, -1.0))


@pytest.fixture(scope="module")
def kr60() -> KR60:
    return KR60()


@pytest.fixture(scope="module")
def scene(kr60: KR60) -> CollisionScene:
    sc = planning_scene(robot=kr60)
    sc.set_boxes(STACK)
    return sc


def _over(kr60: KR60, y: float, q0: np.ndarray) -> np.ndarray:
    q = kr60.ik(Pose(DOWN, np.array([1.2, y, 0.45])), "tcp_vertical", q0=q0, seed=3)
    assert q is not None
    return q


def test_path_around_a_stack_is_collision_free_at_a_fine_recheck(
    kr60: KR60, scene: CollisionScene
) -> None:
    q0 = np.array([0.0, -1.2, 1.9, 0.0, 0.9, 0.0])
    start, goal = _over(kr60, 0.5, q0), _over(kr60, -0.5, q0)
    assert not scene.in_collision(start) and not scene.in_collision(goal)
    assert not scene.motion_free(start, goal)  # the straight move goes through the stack
    planner = JointPlanner(scene, kr60.lower, kr60.upper)
    plan = planner.plan(start, goal, seed=11)
    assert plan.ok, plan.reason
    assert np.allclose(plan.path[0], start) and np.allclose(plan.path[-1], goal)
    # re-check what the arm executes: the path blended through its corners, timed, sampled
    # at 240 Hz, each step subdivided to 2 mrad, in a scene with the true obstacles
    exact = planning_scene(robot=kr60, margin=0.0)
    exact.set_boxes(STACK)
    path = blended(plan.path, scene)
    traj = time_parameterise([path], kr60.vmax, speed=1.0)
    executed = traj.positions(1 / 240)
    assert exact.path_free(executed, step=0.002)
    assert exact.path_free(plan.path, step=0.002)
    if len(plan.path) > 2:  # through the corners without stopping: faster than corner by corner
        assert traj.duration < time_parameterise([plan.path], kr60.vmax).duration


def test_same_seed_same_path_and_trivial_moves_skip_search(
    kr60: KR60, scene: CollisionScene
) -> None:
    q0 = np.array([0.0, -1.2, 1.9, 0.0, 0.9, 0.0])
    start, goal = _over(kr60, 0.5, q0), _over(kr60, -0.5, q0)
    planner = JointPlanner(scene, kr60.lower, kr60.upper)
    a = planner.plan(start, goal, seed=4)
    planner.plan(goal, start, seed=9)  # another query in between changes nothing
    b = planner.plan(start, goal, seed=4)
    assert a.ok and b.ok and np.array_equal(a.path, b.path)
    near = start + np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
    direct = planner.plan(start, near)
    assert direct.ok and len(direct.path) == 2 and direct.solve_s == 0.0


def test_a_search_gives_up_after_its_budget_of_checks_whatever_the_machine(
    kr60: KR60, scene: CollisionScene
) -> None:
    # a wall-time limit made a hard query pass or fail with the machine's load: the budget
    # is counted in checks, so a query that runs out does so at the same check every time
    q0 = np.array([0.0, -1.2, 1.9, 0.0, 0.9, 0.0])
    start, goal = _over(kr60, 0.5, q0), _over(kr60, -0.5, q0)
    lower, upper = kr60.lower.copy(), kr60.upper.copy()
    for j in (1, 2, 4):  # the arm may not rise over the stack: no way round it
        lower[j], upper[j] = min(start[j], goal[j]) - 0.05, max(start[j], goal[j]) + 0.05
    planner = JointPlanner(scene, lower, upper, PlannerSettings(max_checks=2000))
    a, b = (planner.plan(start, goal, seed=3) for _ in range(2))
    assert not a.ok and a.reason == "no path in 2,000 checks"
    assert a.checks == b.checks and 2000 <= a.checks < 3000


def test_invalid_queries_say_why(kr60: KR60, scene: CollisionScene) -> None:
    planner = JointPlanner(scene, kr60.lower, kr60.upper, PlannerSettings(max_checks=15_000))
    inside = kr60.ik(Pose(DOWN, np.array([1.3, 0.0, 0.6])), "tcp_vertical", seed=1)
    assert inside is not None and scene.in_collision(inside)
    plan = planner.plan(scene.home, inside)
    assert not plan.ok and plan.reason == "goal in collision"
    beyond = scene.home.copy()
    beyond[1] = 1.0  # A2 stops at +35°
    assert planner.plan(beyond, scene.home).reason == "start outside the joint limits"


def test_a_wrist_past_the_planning_bounds_plans_its_way_back(kr60: KR60,
                                                             scene: CollisionScene) -> None:
    lower, upper = kr60.lower.copy(), kr60.upper.copy()
    lower[5], upper[5] = -1.5 * np.pi, 1.5 * np.pi  # plans keep A6 within ±270°
    planner = JointPlanner(scene, lower, upper, PlannerSettings(max_checks=15_000),
                           limits=(kr60.lower, kr60.upper))
    past = scene.home.copy()
    past[5] = np.radians(294.0)  # where a straight lift left it: within A6's ±350°
    back = planner.plan(past, scene.home)
    assert back.ok and np.allclose(back.path[0], past)
    # a goal there is still refused: plans go within the bounds
    assert planner.plan(scene.home, past).reason == "goal outside the joint limits"
    beyond = scene.home.copy()
    beyond[5] = np.radians(355.0)  # past the joint's own range
    assert planner.plan(beyond, scene.home).reason == "start outside the joint limits"


def test_margin_and_held_case(kr60: KR60) -> None:
    sc = planning_scene(robot=kr60)  # obstacles 5 mm larger: the planning clearance
    exact = planning_scene(robot=kr60, margin=0.0)
    q = kr60.ik(Pose(DOWN, np.array([1.2, 0.0, 0.5])), "tcp_vertical", seed=2)
    assert q is not None
    pad_z = kr60.fk(q, "tcp_vertical").translation[2]
    gap = [box("gap", (1.05, -0.15, pad_z - 0.303), (1.35, 0.15, pad_z - 0.003))]
    sc.set_boxes(gap)
    exact.set_boxes(gap)
    assert sc.in_collision(q)  # 3 mm below the pad: inside the 5 mm margin
    assert not exact.in_collision(q)
    sc.set_boxes([box("low", (1.05, -0.15, 0.0), (1.35, 0.15, pad_z - 0.25))])
    assert not sc.in_collision(q)
    # a 30 cm case hanging from the pad reaches 5 cm into the low case
    sc.set_held((0.3, 0.3, 0.3), "tcp_vertical", ((0.0, 0.0, 0.15), (0.0, 0.0, 0.0, 1.0)))
    assert sc.in_collision(q)
    sc.clear_held()
    assert not sc.in_collision(q)


def test_a_case_made_after_a_held_one_is_an_obstacle_to_the_pad(kr60: KR60) -> None:
    """PyBullet gives a removed body's id to the next body made, with its filter pairs: the
    held case's "the pad may touch it" must not pass to a case on the pallet."""
    sc = planning_scene(robot=kr60)
    q = kr60.ik(Pose(DOWN, np.array([1.2, 0.0, 0.5])), "tcp_vertical", seed=2)
    assert q is not None
    pad_z = kr60.fk(q, "tcp_vertical").translation[2]
    sc.set_held((0.3, 0.3, 0.3), "tcp_vertical", ((0.0, 0.0, 0.15), (0.0, 0.0, 0.0, 1.0)))
    sc.clear_held()
    # a case whose top the pad reaches 2 cm into
    sc.set_boxes([box("under", (1.05, -0.15, pad_z - 0.3), (1.35, 0.15, pad_z + 0.02))])
    assert sc.in_collision(q)

"""The cell's computer as simulated time: what the arm waits for, and what runs meanwhile."""

from __future__ import annotations

import numpy as np
import pytest

from depal.cell.box_fit import convex_overlap
from depal.cell.camera import Camera
from depal.cell.compute import ComputeClock
from depal.cell.layout import ComputeSpec


class Counters:
    """Stands in for a collision scene and a vision system: it only counts work."""

    def __init__(self) -> None:
        self.checks = 0
        self.frames = 0


SPEC = ComputeSpec(check_s=0.001, ik_step_s=0.0, frame_s=0.1, pixel_s=0.0)


def clock() -> tuple[ComputeClock, Counters]:
    work = Counters()
    return ComputeClock(SPEC, work), work


def test_work_wanted_at_once_is_waited_for_in_full() -> None:
    c, work = clock()
    work.checks = 300  # 0.3 s of planning
    owed = c.settle(10.0)
    assert owed.plan_s == pytest.approx(0.3)
    assert c.settle(10.3).total == 0.0  # nothing new: nothing to wait for


def test_a_plan_settled_before_the_motion_under_way_runs_beside_it() -> None:
    c, work = clock()
    c.overlap_from(10.0)  # a lift starts; what follows it is decided
    work.checks = 300
    assert c.settle(11.0).total == 0.0  # the lift took 1 s: the plan was ready
    c.overlap_from(20.0)
    work.checks = 600
    assert c.settle(20.1).plan_s == pytest.approx(0.2)  # 0.1 s of it ran beside the motion
    c.overlap_from(None)  # the lift was blocked: what the arm does instead is planned now
    work.checks = 700
    assert c.settle(30.0).plan_s == pytest.approx(0.1)


def test_the_computer_does_one_job_at_a_time() -> None:
    c, work = clock()
    c.overlap_from(0.0)
    work.checks = 500
    assert c.settle(0.2).plan_s == pytest.approx(0.3)  # busy until 0.5
    c.overlap_from(0.2)
    work.checks = 800  # 0.3 s more, from 0.5 at the earliest
    assert c.settle(0.6).plan_s == pytest.approx(0.2)


def test_a_frame_in_parallel_holds_up_only_plans_made_after_it() -> None:
    c, work = clock()
    work.frames = 2  # 0.2 s, taken as the arm backs out at t = 5
    assert c.in_parallel(5.0) == pytest.approx(0.2)
    assert c.settle(5.0).total == 0.0  # the back-out needs no new plan: it goes at once
    c.overlap_from(5.0)
    work.checks = 50  # the next case chosen and approached from that frame
    owed = c.settle(5.1)
    assert owed.perceive_s == pytest.approx(0.1)  # the frame is ready at 5.2
    assert owed.plan_s == pytest.approx(0.05)


def test_a_frame_taken_when_wanted_is_waited_for() -> None:
    c, work = clock()
    c.overlap_from(0.0)
    work.frames, work.checks = 1, 100
    owed = c.settle(5.0)  # taken now: the plan that uses it cannot have run before
    assert owed.perceive_s == pytest.approx(0.1)
    assert owed.plan_s == pytest.approx(0.1)


def test_convex_polygons_overlap_only_when_they_share_area() -> None:
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert convex_overlap(square, square + 0.5)
    assert not convex_overlap(square, square + np.array([1.0, 0.0]))  # touching edges
    assert not convex_overlap(square, square + np.array([0.8, 1.5]))
    assert convex_overlap(square, square[::-1] * 3 - 1)  # either sense, one inside the other


def _cube(centre: tuple[float, float, float], half: float) -> np.ndarray:
    signs = np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return np.asarray(centre) + half * signs


def test_the_view_is_blocked_only_by_what_stands_in_front_of_what_it_must_see() -> None:
    cam = Camera((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), up=(1.0, 0.0, 0.0))
    case = _cube((0.0, 0.0, 0.2), 0.2)
    assert cam.blocks_view([_cube((0.0, 0.0, 1.5), 0.1)], [case])  # between
    assert not cam.blocks_view([_cube((0.0, 0.0, -1.0), 0.1)], [case])  # behind it
    assert not cam.blocks_view([_cube((1.2, 0.0, 1.0), 0.1)], [case])  # beside the view
    assert not cam.blocks_view([_cube((0.0, 0.0, 3.5), 0.2)], [case])  # behind the camera
    # a long link reaching from behind the camera across the view: cut at the near plane
    link = np.array([(x, y, z) for x in (-0.05, 0.05) for y in (-0.05, 0.05)
                     for z in (2.0, 3.6)])
    assert cam.blocks_view([link], [case])
    assert not cam.blocks_view([link + np.array([1.5, 0.0, 0.0])], [case])

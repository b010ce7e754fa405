"""The KR60 model: URDF against the KR 60-3's DH parameters, IK, grasp targets, grasp check."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("pybullet")

from depal.cell.frames import Pose
from depal.cell.grasps import KR60GraspCheck, grasp_poses
from depal.cell.kinematics import KR60
from depal.selection.cases import Box, GraspMode
from depal.selection.graph import build_graph

from .conftest import box

# The KR 60-3's standard DH parameters (the table in docs/cell.md, "Frames")
D = [0.815, 0.0, 0.0, 0.820, 0.0, 0.170]
A = [0.350, 0.850, 0.145, 0.0, 0.0, 0.0]
ALPHA = [-math.pi / 2, 0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, 0.0]
# URDF joint angles → DH θ: A1, A4, A6 turn about −axes in the URDF, the DH zero has the
# forearm pointing down (A3 offset −90°) and flange x opposite (A6 offset 180°)
SIGN = np.array([-1, 1, 1, -1, 1, -1])
OFFSET = np.array([0.0, 0.0, -math.pi / 2, 0.0, 0.0, math.pi])


def dh_fk(q: np.ndarray) -> np.ndarray:
    theta = SIGN * q + OFFSET
    t = np.eye(4)
    for i in range(6):
        ct, st = math.cos(theta[i]), math.sin(theta[i])
        ca, sa = math.cos(ALPHA[i]), math.sin(ALPHA[i])
        t = t @ np.array([
            [ct, -st * ca, st * sa, A[i] * ct],
            [st, ct * ca, -ct * sa, A[i] * st],
            [0.0, sa, ca, D[i]],
            [0.0, 0.0, 0.0, 1.0],
        ])
    return t


@pytest.fixture(scope="module")
def kr60() -> KR60:
    return KR60()


def test_urdf_flange_matches_dh_at_random_configurations(kr60: KR60) -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = rng.uniform(kr60.lower, kr60.upper)
        # the flange frame of the URDF is DH frame 6 exactly (same origin, same axes)
        assert np.allclose(kr60.fk(q, "flange").matrix, dh_fk(q), atol=1e-6)


def test_limits_and_speeds_are_the_kr60_table(kr60: KR60) -> None:
    deg = np.degrees
    assert np.allclose(deg(kr60.lower), [-185, -135, -120, -350, -119, -350], atol=1e-3)
    assert np.allclose(deg(kr60.upper), [185, 35, 158, 350, 119, 350], atol=1e-3)
    assert np.allclose(deg(kr60.vmax), [128, 102, 128, 260, 245, 322], atol=1e-3)


def test_pads_point_down_and_sideways_with_the_flange_down(kr60: KR60) -> None:
    q = np.array([0.0, -math.pi / 2, math.pi / 2, 0.0, math.pi / 2, 0.0])
    flange = kr60.fk(q, "flange")
    assert np.allclose(flange.rotation[:, 2], [0, 0, -1], atol=1e-9)
    vertical = kr60.fk(q, "tcp_vertical")
    horizontal = kr60.fk(q, "tcp_horizontal")
    # pad_vertical: along the flange axis, 25 cm out; pad_horizontal: along the flange's x
    assert np.allclose(vertical.rotation[:, 2], [0, 0, -1], atol=1e-9)
    assert np.allclose(vertical.translation, flange.translation + np.array([0, 0, -0.25]), atol=1e-9)
    assert np.allclose(horizontal.rotation[:, 2], flange.rotation[:, 0], atol=1e-9)
    assert abs(horizontal.rotation[2, 2]) < 1e-9


def test_ik_round_trips_on_reachable_targets(kr60: KR60) -> None:
    rng = np.random.default_rng(1)
    solved = 0
    for i in range(100):
        target = kr60.fk(kr60.random_configuration(rng), "tcp_vertical")
        q = kr60.ik(target, "tcp_vertical", seed=i, restarts=10)
        if q is None:
            continue
        assert kr60.within_limits(q)
        got = kr60.fk(q, "tcp_vertical")
        assert np.linalg.norm(got.translation - target.translation) < 1e-3
        # 5-D task: the pad axis matches, the spin about it is free
        assert got.rotation[:, 2] @ target.rotation[:, 2] > math.cos(2e-3)
        solved += 1
    assert solved >= 95


def test_ik_full_pose_and_seed_reproducibility(kr60: KR60) -> None:
    rng = np.random.default_rng(2)
    target = kr60.fk(kr60.random_configuration(rng), "tcp_horizontal")
    a = kr60.ik(target, "tcp_horizontal", axis_free=False, seed=5)
    b = kr60.ik(target, "tcp_horizontal", axis_free=False, seed=5)
    assert a is not None and b is not None
    assert np.array_equal(a, b)
    assert np.allclose(kr60.fk(a, "tcp_horizontal").matrix, target.matrix, atol=1e-3)


def test_unreachable_target_gives_none(kr60: KR60) -> None:
    far = Pose(np.diag([1.0, -1.0, -1.0]), np.array([3.2, 0.0, 1.0]))
    assert kr60.ik(far, "tcp_vertical", seed=0, restarts=5) is None
    below = Pose(np.diag([1.0, -1.0, -1.0]), np.array([0.0, 0.0, -2.0]))
    assert kr60.ik(below, "tcp_vertical", seed=0, restarts=5) is None


def test_grasp_poses_vertical_top_centre_and_horizontal_front_face() -> None:
    b = Box(id="b", size=(0.4, 0.3, 0.2), center=(1.2, -0.3, 0.1))
    v = grasp_poses(b, GraspMode.VERTICAL)
    assert v.frame == "tcp_vertical" and v.face == "top"
    assert np.allclose(v.approach, [0, 0, -1])
    assert np.allclose(v.grasp.translation, [1.2, -0.3, 0.2], atol=0.003)
    assert np.allclose(v.pregrasp.translation - v.grasp.translation, [0, 0, 0.15])
    h = grasp_poses(b, "horizontal")
    assert h.frame == "tcp_horizontal" and h.face == "-x"
    assert np.allclose(h.approach, [1, 0, 0])
    assert np.allclose(h.grasp.translation, [1.0, -0.3, 0.1], atol=0.003)
    # a case turned by 100° shows its +y face to the robot; the pad pushes into it
    turned = b.model_copy(update={"yaw": math.radians(100)})
    t = grasp_poses(turned, "horizontal")
    assert t.face == "+y" and t.approach[0] > 0.98


@pytest.fixture(scope="module")
def grasp_check(kr60: KR60) -> KR60GraspCheck:
    return KR60GraspCheck(kr60, seed=0)


def test_grasp_check_follows_geometry_then_reach(grasp_check: KR60GraspCheck) -> None:
    boxes = [
        box("under", (1.0, -0.2, 0.0), (1.3, 0.2, 0.2)),  # a lid overhangs it, nothing in front
        box("tall", (1.32, -0.25, 0.0), (1.72, 0.25, 0.3)),
        box("lid", (1.05, -0.2, 0.3), (1.65, 0.2, 0.45)),  # rests on tall only
        box("free", (1.0, 0.45, 0.0), (1.3, 0.75, 0.25)),
    ]
    graph = build_graph(boxes)
    by_id = {b.id: b for b in boxes}
    # supports another: never; free top: vertical; covered, front free: horizontal
    assert grasp_check(by_id["tall"], boxes, graph) is None
    assert grasp_check(by_id["lid"], boxes, graph) is GraspMode.VERTICAL
    assert grasp_check(by_id["free"], boxes, graph) is GraspMode.VERTICAL
    assert grasp_check(by_id["under"], boxes, graph) is GraspMode.HORIZONTAL
    far = [box("far", (2.6, -0.2, 0.0), (2.9, 0.2, 0.3))]
    assert grasp_check(far[0], far, build_graph(far)) is None  # geometry allows, reach does not


def test_import_depal_loads_no_simulator() -> None:
    code = (
        "import sys, depal, depal.selection, depal.cell, depal.logistics, depal.experiments\n"
        "bad = [m for m in ('pybullet', 'pinocchio', 'ompl') if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""

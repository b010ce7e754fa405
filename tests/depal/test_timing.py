"""Timing joint paths: within the joint limits, through blended corners, slow near contact."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from depal.cell.frames import Pose
from depal.cell.kinematics import KR60
from depal.cell.timing import blend_corners, time_parameterise
from depal.cell.trajectories import accelerations, contact_caps


@pytest.fixture(scope="module")
def kr60() -> KR60:
    return KR60()


def _zigzag(seed: int = 0, n: int = 6, lo: float = 1.0, hi: float = 1.5) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.uniform(lo, hi, (n, 6)) * rng.choice([-1, 1], (n, 6)), axis=0)


def _sampled(traj, dt: float) -> tuple[np.ndarray, np.ndarray]:
    ts = np.arange(0.0, traj.duration, dt)
    states = [traj.sample(t) for t in ts]
    return np.array([s[0] for s in states]), np.array([s[1] for s in states])


def test_joint_speeds_and_accelerations_stay_within_the_scaled_limits(kr60: KR60) -> None:
    path = _zigzag()
    for speed in (1.0, 0.04):
        traj = time_parameterise([path], kr60.vmax, speed)
        dt = 1e-3 / speed
        qs, qd = _sampled(traj, dt)
        limit = kr60.vmax * speed
        assert np.all(np.abs(np.diff(qs, axis=0)) / dt <= limit * (1 + 1e-6))
        assert np.all(np.abs(qd) <= limit * (1 + 1e-9))
        a = kr60.vmax / 0.3 * speed
        assert np.all(traj.peak_acceleration() <= a * (1 + 1e-6))
        assert np.allclose(traj.sample(0.0)[0], path[0]) and np.allclose(traj.end, path[-1])
        assert np.allclose(traj.sample(traj.duration + 1)[1], 0.0)
        # a sharp corner of a planner's path is taken at rest
        piece = traj.pieces[0]
        for corner in path[1:-1]:
            k = int(np.argmin(np.linalg.norm(piece.points - corner, axis=1)))
            assert piece.x[k] == 0.0
    # every edge reaches full speed: the override scales the cruising, the 0.3 s ramps stay
    slow = time_parameterise([path], kr60.vmax, 0.04)
    fast = time_parameterise([path], kr60.vmax, 1.0)
    ramps = 0.3 * (len(path) - 1)
    assert slow.duration - ramps == pytest.approx((fast.duration - ramps) / 0.04, rel=1e-3)
    with pytest.raises(ValueError, match="speed"):
        time_parameterise([path], kr60.vmax, 0.0)


def test_a_short_move_is_a_triangle_profile(kr60: KR60) -> None:
    path = np.array([np.zeros(6), np.full(6, 0.01)])
    traj = time_parameterise([path], kr60.vmax, 1.0, ramp_time=0.3)
    # 0.01 rad at A2's 1.78 rad/s (the slowest joint): no time to reach full speed
    assert traj.duration == pytest.approx(2 * math.sqrt(0.3 * 0.01 / kr60.vmax.min()), rel=1e-9)


def test_blended_corners_are_passed_moving_and_stay_near_the_path(kr60: KR60) -> None:
    path = _zigzag(1, n=5, lo=0.3, hi=1.0)
    blended, curves = blend_corners(path, [0.3] * (len(path) - 2))
    assert len(curves) == len(path) - 2 and all(c is not None for c in curves)
    sharp = time_parameterise([path], kr60.vmax)
    smooth = time_parameterise([blended], kr60.vmax)
    assert smooth.duration < 0.95 * sharp.duration
    # the arm moves on the blended polyline: every sample lies on one of its edges
    qs, qd = _sampled(smooth, 0.01)
    seg_a, seg_b = blended[:-1], blended[1:]
    for q in qs[::7]:
        ab = seg_b - seg_a
        t = np.clip(np.einsum("ij,ij->i", q - seg_a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
        assert np.min(np.linalg.norm(seg_a + t[:, None] * ab - q, axis=1)) < 1e-9
    # it does not stop at the corners it blends
    speeds = np.linalg.norm(qd, axis=1)
    assert np.min(speeds[len(speeds) // 10: -len(speeds) // 10]) > 0.1
    # a blend leaves its corner at most 0.3 rad before and rejoins 0.3 rad after
    for k, curve in enumerate(curves, start=1):
        assert np.linalg.norm(curve[0] - path[k]) <= 0.3 + 1e-9
        assert np.linalg.norm(curve[-1] - path[k]) <= 0.3 + 1e-9
    # radius 0 keeps a corner sharp
    kept, curves0 = blend_corners(path, [0.0] * (len(path) - 2))
    assert curves0 == [None] * (len(path) - 2) and np.allclose(kept, path)


def test_a_straight_move_slows_to_the_contact_speed_only_near_contact(kr60: KR60) -> None:
    q0 = kr60.ik(Pose(np.diag([1.0, -1.0, -1.0]), np.array([1.3, 0.3, 0.9])), seed=3)
    assert q0 is not None
    rot = kr60.fk(q0).rotation
    line = kr60.cartesian_path(q0, "tcp_vertical", Pose(rot, np.array([1.3, 0.3, 0.6])))
    assert line is not None
    caps = contact_caps(kr60, line, "tcp_vertical", "end", speed=0.25, zone=0.05)
    capped = time_parameterise([line], kr60.vmax, caps=[caps], sharp=False)
    free = time_parameterise([line], kr60.vmax, sharp=False)
    # the TCP's speed over the last 5 cm stays within 0.25 m/s; before, it goes faster
    ts = np.arange(0.0, capped.duration, 0.002)
    tcp = np.array([kr60.fk(capped.sample(t)[0]).translation for t in ts])
    v = np.linalg.norm(np.diff(tcp, axis=0), axis=1) / 0.002
    left = np.linalg.norm(tcp[1:] - tcp[-1], axis=1)
    assert np.max(v[left < 0.045]) <= 0.25 * 1.02
    assert np.max(v[left > 0.1]) > 0.5
    assert free.duration < capped.duration < free.duration + 0.05 / 0.25 + 0.1


def test_accelerations_fall_with_the_load(kr60: KR60) -> None:
    empty = accelerations(kr60, 0.0, 25.0)
    full = accelerations(kr60, 25.0, 25.0)
    assert np.allclose(empty, kr60.vmax / 0.3) and np.allclose(full, empty / 2)
    path = np.array([np.zeros(6), np.full(6, 1.0)])
    assert (time_parameterise([path], kr60.vmax, amax=full).duration
            > time_parameterise([path], kr60.vmax, amax=empty).duration)

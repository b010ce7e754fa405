"""Timing joint paths as fast as the arm's limits allow: through waypoints, not stopping at them.

:func:`time_parameterise` times polylines of joint positions: along each, from rest to
rest, the fastest motion with every joint within its velocity and acceleration limits
and, where the caller caps it, the speed along the path at each point (a Cartesian speed
near contact, which the caller converts). It is a discretised time-optimal path
parameterisation (TOPP, as in TOPP-RA's reachability analysis, on ṡ² over the path's
points): the largest ṡ² each point allows — its velocity limits and the curvature the
joints can follow at their accelerations — then a forward pass accelerating as hard as
allowed and a backward pass braking as late as allowed.

The arm moves *along the polyline exactly*: between two points on the straight
joint-space edge joining them. A polyline checked free of collisions at a fine step is
free at any timing; the timing never leaves the checked corridor. A sharp corner can
only be taken at rest, so :func:`blend_corners` first turns a planner's sparse path into
one with parabolic blends at its corners, each of which the caller checks (and keeps
sharp where a blend is not free).

Jerk is not bounded: the acceleration switches between its limits, as a time-optimal
profile does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Trajectory", "blend_corners", "parabolic_blend", "time_parameterise"]

_EPS = 1e-12
_CORNER = 0.1
"""A turn (rad, between unit edge directions) sharper than this at one point is a corner."""


@dataclass(frozen=True, slots=True)
class _Piece:
    """One polyline timed from rest to rest: ṡ² at each point, constant s̈ between points."""

    t0: float
    times: np.ndarray
    """Time at each point, from the piece's start."""
    s: np.ndarray
    """Arc length (joint space, rad) at each point."""
    x: np.ndarray
    """ṡ² at each point."""
    points: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        pts = self.points
        if t <= 0.0:
            return pts[0].copy(), np.zeros(pts.shape[1])
        if t >= self.times[-1]:
            return pts[-1].copy(), np.zeros(pts.shape[1])
        i = min(int(np.searchsorted(self.times, t, side="right")) - 1, len(pts) - 2)
        tau = t - float(self.times[i])
        ds = float(self.s[i + 1] - self.s[i])
        v0 = math.sqrt(float(self.x[i]))
        u = (float(self.x[i + 1]) - float(self.x[i])) / (2 * ds)
        d = min(max(v0 * tau + 0.5 * u * tau * tau, 0.0), ds)
        sd = max(0.0, v0 + u * tau)
        dq = pts[i + 1] - pts[i]
        return pts[i] + dq * (d / ds), dq * (sd / ds)


@dataclass(frozen=True, slots=True)
class Trajectory:
    """Joint positions and velocities over time: timed polylines one after the other, at rest
    between them."""

    pieces: tuple[_Piece, ...]
    speed: float

    @property
    def duration(self) -> float:
        return self.pieces[-1].t0 + self.pieces[-1].duration

    @property
    def start(self) -> np.ndarray:
        return self.pieces[0].points[0].copy()

    @property
    def end(self) -> np.ndarray:
        return self.pieces[-1].points[-1].copy()

    @property
    def stops(self) -> list[float]:
        """The moments the arm is at rest: each piece's start, and the end."""
        return [p.t0 for p in self.pieces] + [self.duration]

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) at time t (clamped to [0, duration])."""
        for piece in self.pieces:
            if t < piece.t0 + piece.duration:
                return piece.state(t - piece.t0)
        last = self.pieces[-1]
        return last.points[-1].copy(), np.zeros(last.points.shape[1])

    def positions(self, dt: float) -> np.ndarray:
        """Positions every ``dt`` seconds, the end included: what a controller would execute."""
        n = max(1, math.ceil(self.duration / dt))
        return np.array([self.sample(min(k * dt, self.duration))[0] for k in range(n + 1)])

    def peak_acceleration(self) -> np.ndarray:
        """Each joint's largest |q̈| between points (the curvature's share at points aside)."""
        peak = np.zeros(self.pieces[0].points.shape[1])
        for p in self.pieces:
            ds = np.diff(p.s)
            if len(ds) == 0:
                continue
            u = np.diff(p.x) / (2 * ds)
            d = np.diff(p.points, axis=0) / ds[:, None]
            peak = np.maximum(peak, np.max(np.abs(d * u[:, None]), axis=0))
        return peak


def _dense(path: np.ndarray, caps: np.ndarray | None, step: float
           ) -> tuple[np.ndarray, np.ndarray | None]:
    """The path with edges of at most ``step`` (rad) and no zero-length edge; between two
    points the lower of their caps. At least three points, so that a short move has room to ramp."""
    keep = [0]
    for k in range(1, len(path)):
        if np.linalg.norm(path[k] - path[keep[-1]]) > 1e-9:
            keep.append(k)
    path = path[keep]
    cap = caps[keep] if caps is not None else None
    pts: list[np.ndarray] = [path[:1]]
    cps: list[np.ndarray] = [cap[:1]] if cap is not None else []
    for k in range(len(path) - 1):
        n = max(2 if len(path) == 2 else 1, math.ceil(np.linalg.norm(path[k + 1] - path[k]) / step))
        f = np.arange(1, n + 1)[:, None] / n
        pts.append(path[k] + f * (path[k + 1] - path[k]))
        if cap is not None:
            inner = np.full(n, min(cap[k], cap[k + 1]))  # between two points: the lower
            inner[-1] = cap[k + 1]
            cps.append(inner)
    return np.vstack(pts), (np.concatenate(cps) if cap is not None else None)


def _time_piece(points: np.ndarray, v: np.ndarray, a: np.ndarray, caps: np.ndarray | None,
                t0: float, sharp: bool) -> _Piece:
    ds = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    d = np.diff(points, axis=0) / ds[:, None]  # unit edge directions
    n = len(points)
    before = np.vstack([d[:1], d])  # the edge into each point (the first: its own)
    after = np.vstack([d, d[-1:]])
    c = (before + after) / 2  # tangent at each point
    half = np.concatenate([[ds[0]], (ds[:-1] + ds[1:]) / 2, [ds[-1]]])
    turn = np.linalg.norm(after - before, axis=1)
    # a corner, not a sampled curve: taken at rest (its curvature spent standing still)
    corner = turn > _CORNER if sharp else np.zeros(n, dtype=bool)
    e = np.where(corner[:, None], 0.0, (after - before) / half[:, None])  # curvature
    e[0] = e[-1] = 0.0
    # velocity: on both edges at each point
    tang = np.maximum(np.abs(before), np.abs(after))
    with np.errstate(divide="ignore"):
        x_max = np.min(np.where(tang > _EPS, (v / np.maximum(tang, _EPS)) ** 2, np.inf), axis=1)
    # acceleration: -a ≤ c u + e x ≤ a for every joint, i.e. u ∈ [-A - B x, A - B x]
    small = np.abs(c) < 1e-9
    A = np.where(small, np.inf, a / np.where(small, 1.0, np.abs(c)))
    B = np.where(small, 0.0, e / np.where(small, 1.0, c))
    with np.errstate(divide="ignore", invalid="ignore"):
        # a joint the path does not move along: its curvature alone bounds x
        x_max = np.minimum(x_max, np.min(np.where(small & (np.abs(e) > _EPS),
                                                  a / np.abs(e), np.inf), axis=1))
        # u's interval is empty beyond the x where some lower bound meets some upper one
        diff = B[:, None, :] - B[:, :, None]
        pair = np.where(diff > _EPS, (A[:, :, None] + A[:, None, :]) / diff, np.inf)
    x_max = np.minimum(x_max, np.nan_to_num(pair, nan=np.inf).min(axis=(1, 2)))
    if caps is not None:
        x_max = np.minimum(x_max, np.square(caps))
    x_max[0] = x_max[-1] = 0.0
    x_max[corner] = 0.0
    A_l, B_l = A.tolist(), B.tolist()
    # along each edge (a straight line) the joints accelerate as d u: |d u| ≤ a
    edge_u = np.min(a / np.maximum(np.abs(d), _EPS), axis=1).tolist()
    x = x_max.tolist()
    x[0] = 0.0
    for i in range(n - 1):  # forward: as hard as allowed
        hi = min(ai - bi * x[i] for ai, bi in zip(A_l[i], B_l[i], strict=True))
        x[i + 1] = max(0.0, min(x[i + 1], x[i] + 2 * ds[i] * min(hi, edge_u[i])))
    for i in range(n - 1, 0, -1):  # backward: braking as late as allowed
        lo = max(-ai - bi * x[i] for ai, bi in zip(A_l[i], B_l[i], strict=True))
        x[i - 1] = max(0.0, min(x[i - 1], x[i] - 2 * ds[i - 1] * max(lo, -edge_u[i - 1])))
    xs = np.array(x)
    root = np.sqrt(xs)
    with np.errstate(divide="ignore"):
        dt = np.where(root[:-1] + root[1:] > _EPS, 2 * ds / (root[:-1] + root[1:]),
                      2 * np.sqrt(ds / np.min(a)))
    return _Piece(t0, np.concatenate([[0.0], np.cumsum(dt)]), s, xs, points)


def time_parameterise(
    paths: Sequence[np.ndarray],
    vmax: Sequence[float],
    speed: float = 1.0,
    *,
    amax: Sequence[float] | None = None,
    ramp_time: float = 0.3,
    caps: Sequence[np.ndarray | None] | None = None,
    step: float = 0.02,
    sharp: bool = True,
) -> Trajectory:
    """The fastest timing of ``paths`` (each from rest to rest) within the joint limits.

    Joint speeds are at most ``speed`` × ``vmax``; accelerations at most ``speed`` ×
    ``amax`` (default: ``vmax / ramp_time``, full speed reached in ``ramp_time`` seconds
    whatever the override, as a KUKA override does). ``caps`` gives, per path, the
    largest path speed (rad/s along the path, L2) at each of its points, or None.

    With ``sharp`` a point where the path turns by more than 0.1 rad is a corner, taken at
    rest (a planner's waypoint); without, the paths are sampled curves (a straight
    Cartesian move is curved in joint space) and only their curvature slows the motion.
    """
    if not 0 < speed <= 1:
        raise ValueError(f"speed must be in (0, 1], got {speed}")
    v = np.asarray(vmax, dtype=float) * speed
    a = (np.asarray(amax, dtype=float) if amax is not None else v / speed / ramp_time) * speed
    pieces: list[_Piece] = []
    t0 = 0.0
    for k, path in enumerate(paths):
        pts = np.asarray(path, dtype=float)
        cap = caps[k] if caps is not None else None
        if len(pts) < 2 or np.max(np.linalg.norm(pts - pts[0], axis=1)) <= 1e-9:
            continue
        dense, dcap = _dense(pts, None if cap is None else np.asarray(cap, dtype=float), step)
        piece = _time_piece(dense, v, a, dcap, t0, sharp)
        pieces.append(piece)
        t0 += piece.duration
    if not pieces:
        first = np.asarray(paths[0], dtype=float)[:1] if paths else np.zeros((1, len(v)))
        pieces.append(_Piece(0.0, np.zeros(2), np.array([0.0, 1.0]), np.zeros(2),
                             np.vstack([first, first])))
    return Trajectory(tuple(pieces), speed)


def parabolic_blend(a: np.ndarray, p: np.ndarray, b: np.ndarray, step: float = 0.01
                    ) -> np.ndarray:
    """The quadratic Bézier from ``a`` to ``b`` about the corner ``p`` (tangent to ``a``–``p``
    and ``p``–``b`` at its ends), sampled about every ``step`` rad and finely enough that no
    sample turns as sharply as a corner (:func:`time_parameterise` takes it moving)."""
    r = float(np.linalg.norm(p - a))
    turn = float(np.linalg.norm((b - p) / np.linalg.norm(b - p) - (p - a) / r))
    m = max(4, math.ceil(2 * r / step), math.ceil(turn / (_CORNER / 2)))
    tau = np.linspace(0.0, 1.0, m + 1)[:, None]
    return (1 - tau) ** 2 * a + 2 * (1 - tau) * tau * p + tau**2 * b


def blend_corners(path: np.ndarray, radii: Sequence[float], *, step: float = 0.01
                  ) -> tuple[np.ndarray, list[np.ndarray | None]]:
    """``path`` with each inner corner ``k`` replaced by a parabolic blend that leaves the
    corner ``radii[k - 1]`` rad before it and rejoins the path as far after (at most 45 %
    of either edge): a path an arm can follow without stopping. Returns the new polyline
    and each corner's blend (None where its radius is 0: the corner stays sharp), for the
    caller to check; the straight parts are parts of the original edges."""
    pts = np.asarray(path, dtype=float)
    if len(pts) < 3:
        return pts.copy(), []
    out: list[np.ndarray] = [pts[:1]]
    curves: list[np.ndarray | None] = []
    for k in range(1, len(pts) - 1):
        p_in, p, p_out = pts[k - 1], pts[k], pts[k + 1]
        l_in, l_out = float(np.linalg.norm(p - p_in)), float(np.linalg.norm(p_out - p))
        r = min(float(radii[k - 1]), 0.45 * l_in, 0.45 * l_out)
        if r <= 1e-6 or l_in < 1e-9 or l_out < 1e-9:
            out.append(p[None])
            curves.append(None)
            continue
        curve = parabolic_blend(p - r * (p - p_in) / l_in, p, p + r * (p_out - p) / l_out,
                                step)
        out.append(curve)
        curves.append(curve)
    out.append(pts[-1:])
    return np.vstack(out), curves

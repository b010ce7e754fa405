"""Which cases Bullet steps: those near the gripper or moving; the rest sleep.

A full pallet's load costs a millisecond a physics step whether it moves or not. While the
arm works at a trolley nothing touches it, so :func:`doze`, called before each physics
motion, puts the cases at rest away from the gripper to sleep. Bullet steps a sleeping
group of touching cases no more until something awake (the arm, the held case, a moving
case) touches one of them, and then wakes the whole group. Bullet's own rule (2 s of
stepped stillness) is off: only :func:`doze` puts cases to sleep.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
import pybullet as p

__all__ = ["AWAKE_RADIUS", "SLEEP_MOTION", "doze", "keep_awake", "wake"]

SLEEP_MOTION = 1e-9
"""Bullet's own sleep threshold for the cases (a sum of squared speeds, m²/s² and rad²/s²,
held for 2 s of stepped time): never reached, in effect."""

AWAKE_RADIUS = 1.2
"""Cases whose centre is nearer the gripper's flange than this (m) are never put to sleep:
what the arm is about to touch is simulated from the first step."""


def doze(c: Any, bodies: Iterable[int], near: np.ndarray, lin: float = 0.005,
         ang: float = 0.05) -> None:
    """Put ``bodies`` at rest (slower than ``lin`` m/s and ``ang`` rad/s) farther than
    :data:`AWAKE_RADIUS` from ``near`` to sleep (``c``: the Bullet client)."""
    for body in bodies:
        pos, _ = c.getBasePositionAndOrientation(body)
        if np.linalg.norm(np.asarray(pos) - near) < AWAKE_RADIUS:
            continue
        v, w = c.getBaseVelocity(body)
        if np.linalg.norm(v) < lin and np.linalg.norm(w) < ang:
            c.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_SLEEP)


def keep_awake(c: Any, body: int, links: Iterable[int]) -> None:
    """``body`` (the arm) never sleeps: awake, it wakes what it touches."""
    for idx in [-1, *links]:
        c.changeDynamics(body, idx, activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING)


def wake(c: Any, bodies: Iterable[int]) -> None:
    """Wake ``bodies``: what a constraint or a removal changes must be stepped."""
    for body in bodies:
        c.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_WAKE_UP)

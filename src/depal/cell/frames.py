"""Rigid transforms in the robot frame: the one pose type every part of the cell shares.

Quaternions follow PyBullet's (x, y, z, w) order; Pinocchio does the conversions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

__all__ = ["Pose", "frame_with_z", "rot_z"]


@dataclass(frozen=True, slots=True)
class Pose:
    """A rigid transform (rotation matrix + translation) in the robot frame unless stated."""

    rotation: np.ndarray
    translation: np.ndarray

    @staticmethod
    def from_matrix(m: np.ndarray) -> Pose:
        return Pose(np.array(m[:3, :3], dtype=float), np.array(m[:3, 3], dtype=float))

    @staticmethod
    def from_quaternion(position: Sequence[float], quat_xyzw: Sequence[float]) -> Pose:
        x, y, z, w = quat_xyzw
        q = pin.Quaternion(w, x, y, z)
        q.normalize()
        return Pose(np.array(q.matrix()), np.array(position, dtype=float))

    @property
    def matrix(self) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = self.rotation, self.translation
        return m

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """(x, y, z, w), PyBullet's order."""
        q = pin.Quaternion(self.rotation)
        return (float(q.x), float(q.y), float(q.z), float(q.w))

    def __matmul__(self, other: Pose) -> Pose:
        rot = self.rotation
        return Pose(rot @ other.rotation, rot @ other.translation + self.translation)

    def inverse(self) -> Pose:
        rt = self.rotation.T
        return Pose(rt, -rt @ self.translation)

    def translated(self, offset: Sequence[float]) -> Pose:
        """The same rotation, moved by ``offset`` in the parent frame."""
        return Pose(self.rotation, self.translation + np.asarray(offset, dtype=float))

    def to_se3(self) -> pin.SE3:
        return pin.SE3(self.rotation, self.translation)


def rot_z(yaw: float) -> np.ndarray:
    """Rotation about z by ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def frame_with_z(z: Sequence[float], x_hint: Sequence[float] = (1.0, 0.0, 0.0)) -> np.ndarray:
    """A rotation whose z axis is ``z`` and whose x axis is as near ``x_hint`` as possible."""
    zz = np.asarray(z, dtype=float)
    zz = zz / np.linalg.norm(zz)
    hint = np.asarray(x_hint, dtype=float)
    if abs(float(hint @ zz)) > 0.99:
        hint = np.array([0.0, 1.0, 0.0]) if abs(zz[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = hint - (hint @ zz) * zz
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(zz, x), zz])

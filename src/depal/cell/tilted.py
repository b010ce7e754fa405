"""Cases lying tilted: their top face measured from the points, the pad laid on it, the case
levelled once lifted.

A case a collapse left leaning on a neighbour does not stand upright, which the box fit
(:mod:`depal.cell.box_fit`) assumes: its fit sees only the upper strip of a slanted top,
and a pad coming straight down meets that face at the tilt's angle, which the suction
cannot seal. Here the face is fitted as a plane (its normal, centre and extents), the
upright model the rest of the cell plans with is widened to the whole tilted case, and
the vertical pad comes onto the face along its normal. Once the case is lifted clear, the
wrist turns the pad back to vertical about the TCP: the face it holds turns level, and the
case hangs upright as every other held case does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from depal.cell.box_fit import canonical, dominant_plane, min_area_rect
from depal.cell.frames import Pose, frame_with_z
from depal.selection.cases import Box

__all__ = ["LEVEL_DEG", "MAX_TILT_DEG", "TiltedTop", "levelled", "tilted_top"]

LEVEL_DEG = 5.0
"""A top within this many degrees of level is level: the pad comes straight down (the
suction seals up to 10°, and the plane fit's own error is about a degree)."""

MAX_TILT_DEG = 45.0
"""Beyond this the face the pad would take is more a side than a top."""

MIN_FACE_POINTS = 40


@dataclass(frozen=True, slots=True)
class TiltedTop:
    """The top face of a case lying tilted (robot frame, m)."""

    centre: np.ndarray
    normal: np.ndarray
    """Unit, outward (up and sideways)."""
    axis: np.ndarray
    """Unit, in the face: its first extent runs along it."""
    extent: tuple[float, float]
    """Along ``axis`` and across it, as far as the points show."""
    depth: float
    """How far the case reaches below the face (its height along the normal), as far as
    the points show."""

    @property
    def tilt_deg(self) -> float:
        return math.degrees(math.acos(min(1.0, float(self.normal[2]))))

    def rotation(self) -> np.ndarray:
        """The case's frame: x along ``axis``, z along the outward normal."""
        return np.column_stack([self.axis, np.cross(self.normal, self.axis), self.normal])

    def pose(self) -> Pose:
        """The case's centre and frame."""
        r = self.rotation()
        return Pose(r, self.centre - r[:, 2] * self.depth / 2)

    def size(self) -> tuple[float, float, float]:
        return self.extent[0], self.extent[1], self.depth

    def spec(self) -> tuple[tuple[float, float, float], tuple[float, ...], tuple[float, ...]]:
        """(size, position, quaternion xyzw): the case as a collision-scene body."""
        pose = self.pose()
        return self.size(), tuple(float(v) for v in pose.translation), pose.quaternion

    def corners(self) -> np.ndarray:
        """The 8 corners of the tilted case (the face, and the face ``depth`` below it)."""
        r = self.rotation()
        hx, hy = self.extent[0] / 2, self.extent[1] / 2
        out = []
        for dz in (0.0, -self.depth):
            for sx in (-1, 1):
                for sy in (-1, 1):
                    out.append(self.centre + r @ np.array([sx * hx, sy * hy, dz]))
        return np.array(out)

    def upright(self, box: Box) -> Box:
        """``box`` (the upright fit) widened to hold the whole tilted case: what the
        planning scene and the dependency graph see of it. Its bottom stays the fit's
        (what it rests on); its yaw is the face axis's."""
        c = self.corners()
        yaw = math.atan2(float(self.axis[1]), float(self.axis[0]))
        rz = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        local = c[:, :2] @ rz
        lo, hi = local.min(axis=0), local.max(axis=0)
        mid = rz @ ((lo + hi) / 2)
        bottom = box.center[2] - box.size[2] / 2
        top = max(float(c[:, 2].max()), bottom + 0.05)
        yaw, ext = canonical(yaw, hi - lo)
        return box.model_copy(update={
            "size": (float(ext[0]), float(ext[1]), top - bottom),
            "center": (float(mid[0]), float(mid[1]), (top + bottom) / 2),
            "yaw": yaw})


def tilted_top(points: np.ndarray, *, min_points: int = MIN_FACE_POINTS,
               tol: float = 0.008) -> TiltedTop | None:
    """The case's top face when it lies tilted between :data:`LEVEL_DEG` and
    :data:`MAX_TILT_DEG`; None when it is level (or plumb), or too little is seen.

    The face is the plane most of the upward-facing points lie on; its extents are the
    smallest rectangle around them in the plane, its depth the farthest point below it.
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) < min_points:
        return None
    plane = dominant_plane(pts, tol=tol, upward=math.cos(math.radians(MAX_TILT_DEG)))
    if plane is None:
        return None
    normal, on = plane
    if int(on.sum()) < min_points:
        return None
    tilt = math.degrees(math.acos(min(1.0, float(normal[2]))))
    if tilt < LEVEL_DEG:
        return None
    face = pts[on]
    # the face's own axes: u along its steepest slope's horizontal, v level
    down = np.array([0.0, 0.0, -1.0])
    slope = down - (down @ normal) * normal
    u = slope / np.linalg.norm(slope)
    v = np.cross(normal, u)
    origin = face.mean(axis=0)
    uv = np.column_stack([(face - origin) @ u, (face - origin) @ v])
    centre_uv, yaw, ext = min_area_rect(uv)
    axis = math.cos(yaw) * u + math.sin(yaw) * v
    centre = origin + centre_uv[0] * u + centre_uv[1] * v
    depth = float(np.max((centre - pts) @ normal))
    return TiltedTop(centre, normal, axis, (float(ext[0]), float(ext[1])), max(depth, 0.05))


def levelled(top: TiltedTop, tcp: Pose, box: Box) -> tuple[Box, Pose]:
    """What a pad at ``tcp`` on ``top`` holds (``box``, as perceived), as it will be once
    the wrist turns the pad down: the upright case under the level TCP, and that TCP
    (same point, z down, its x as near the tilted TCP's as a level frame allows).

    The pad holds the case rigidly, so the case in the TCP's frame is the same tilted or
    level: the held belief built from these two is right at every turn of the wrist."""
    level = Pose(frame_with_z((0.0, 0.0, -1.0), tcp.rotation[:, 0]), tcp.translation)
    upright = level @ (tcp.inverse() @ top.pose())
    rot = upright.rotation
    yaw = math.atan2(float(rot[1, 0]), float(rot[0, 0]))
    centre = tuple(float(x) for x in upright.translation)
    return box.model_copy(update={"size": top.size(), "center": centre, "yaw": yaw}), level

"""The cell's static bodies in a PyBullet world: floor, pedestal, pallet, trolleys, shelf.

Both the physics world (:mod:`depal.cell.world`) and every collision scene of the planner
(:func:`depal.cell.planning.planning_scene`) are built from the same layout by
:func:`build_static` and :func:`load_robot`, so that what is planned against is what is
simulated (planning scenes inflate every obstacle by a margin).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pybullet as p

from depal.cell.frames import rot_z
from depal.cell.layout import PANEL, WALL, CellLayout, StorageSpec

__all__ = [
    "COLOURS",
    "RobotHandle",
    "StaticScene",
    "build_static",
    "load_robot",
]


COLOURS: dict[str, tuple[float, float, float, float]] = {
    "floor": (0.82, 0.82, 0.80, 1.0),
    "pedestal": (0.3, 0.3, 0.32, 1.0),
    "pallet": (0.72, 0.55, 0.33, 1.0),
    "trolley": (0.2, 0.62, 0.32, 1.0),
    "shelf": (0.35, 0.45, 0.62, 1.0),
    "reader": (0.95, 0.8, 0.1, 1.0),
    "camera": (0.1, 0.1, 0.12, 1.0),
    "beam": (0.55, 0.55, 0.58, 1.0),
}


@dataclass(slots=True)
class StaticScene:
    """The bodies every world of the cell shares; ``names`` maps body id → what it is."""

    bodies: list[int] = field(default_factory=list)
    names: dict[int, str] = field(default_factory=dict)
    floor: int = -1
    pedestal: int = -1


def _static_box(
    c: Any, scene: StaticScene, name: str, centre: Sequence[float], size: Sequence[float],
    colour: str, yaw: float = 0.0, visual: bool = True, inflate: float = 0.0,
) -> int:
    half = [s / 2 for s in size]
    shape = c.createCollisionShape(p.GEOM_BOX, halfExtents=[h + inflate for h in half])
    vis = -1
    if visual:
        vis = c.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=COLOURS[colour])
    quat = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    body = int(c.createMultiBody(0.0, shape, vis, list(centre), list(quat)))
    scene.bodies.append(body)
    scene.names[body] = name
    return body


HALL_M = 10.0
"""How far (m) the floor runs on beyond the cell on every side."""


def build_static(
    c: Any, layout: CellLayout, *, visual: bool = True, inflate: float = 0.0
) -> StaticScene:
    """Floor, pedestal, pallet base, storage units, reader and camera as static boxes.

    One body per panel: with compound bodies, distance queries were measured to miss
    collisions. ``inflate`` grows every collision shape (a planning clearance).
    """
    s = StaticScene()
    box = functools.partial(_static_box, visual=visual, inflate=inflate)
    fz = layout.floor_z
    (x0, x1), (y0, y1) = layout.cell.x, layout.cell.y
    # the hall's floor runs on beyond the cell: a case flung out lands on it
    s.floor = box(c, s, "floor", ((x0 + x1) / 2, (y0 + y1) / 2, fz - 0.01),
                  (x1 - x0 + 2 * HALL_M, y1 - y0 + 2 * HALL_M, 0.02), "floor")
    ped = layout.robot.pedestal
    s.pedestal = box(c, s, "pedestal", ped.center, ped.size, "pedestal")
    box(c, s, "pallet", layout.pallet.center, layout.pallet.size, "pallet")
    for unit in layout.storage:
        _build_unit(c, s, unit, fz, visual, inflate)
    r = layout.reader
    # a post, and on it the scanner head: 8 cm deep, its window on the face toward `normal`
    head_d = 0.08
    head_lo = r.window_z - r.window[1] / 2 - 0.02
    n = r.normal
    head = np.array(r.center) - n * head_d / 2
    box(c, s, f"{r.id}/post", (head[0], head[1], (fz + head_lo) / 2),
                (0.1, 0.1, head_lo - fz), "beam")
    box(c, s, f"{r.id}/head", (head[0], head[1], r.window_z),
                (head_d, r.window[0] + 0.04, r.window[1] + 0.04), "reader",
                yaw=float(np.arctan2(n[1], n[0])))
    for k, cam in enumerate([layout.camera, *layout.extra_cameras]):
        name = "camera" if k == 0 else f"camera{k + 1}"
        box(c, s, name, cam.position, (0.09, 0.25, 0.07), "camera")
        if cam.beam_z is not None:
            box(c, s, f"{name}/beam", (cam.position[0], (y0 + y1) / 2, cam.beam_z),
                        (0.12, y1 - y0, 0.1), "beam")
            drop = cam.beam_z - 0.05 - cam.position[2]
            if drop > 0:
                box(c, s, f"{name}/rod",
                    (cam.position[0], cam.position[1], cam.position[2] + drop / 2),
                    (0.03, 0.03, drop), "beam")
    return s


def _build_unit(
    c: Any, s: StaticScene, unit: StorageSpec, fz: float, visual: bool, inflate: float
) -> None:
    w, d, h = unit.size
    rot = rot_z(unit.yaw)
    origin = np.array([unit.center[0], unit.center[1], fz])
    colour = unit.kind

    def panel(name: str, local: Sequence[float], size: Sequence[float]) -> None:
        _static_box(c, s, f"{unit.id}/{name}", origin + rot @ np.asarray(local), size, colour,
                    yaw=unit.yaw, visual=visual, inflate=inflate)

    for k, level in enumerate(unit.levels):
        panel(f"level{k + 1}", (0.0, 0.0, level - PANEL / 2), (w, d, PANEL))
    if unit.roof:
        panel("roof", (0.0, 0.0, h - PANEL / 2), (w, d, PANEL))
    for side in (-1, 1):
        panel(f"side{side:+d}", (side * (w / 2 - WALL / 2), 0.0, h / 2), (WALL, d, h))
    panel("back", (0.0, d / 2 - WALL / 2, h / 2), (w - 2 * WALL, WALL, h))
    inner_w = w - 2 * WALL - (unit.columns - 1) * WALL
    cw = inner_w / unit.columns
    z0 = unit.levels[0]
    for j in range(1, unit.columns):
        x = -w / 2 + WALL + j * (cw + WALL) - WALL / 2
        panel(f"divider{j}", (x, -WALL / 2, (z0 + h) / 2), (WALL, d - WALL, h - z0))


@dataclass(frozen=True, slots=True)
class RobotHandle:
    body: int
    joints: list[int]
    links: dict[str, int]


def link_boxes(c: Any, body: int) -> list[np.ndarray]:
    """The corners (8, 3) of each link's collision box of ``body`` as it stands (its
    axis-aligned bounding box for a link of another shape): what may hide things from a
    camera."""
    parts = []
    local = np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    for link in range(-1, c.getNumJoints(body)):
        if link < 0:
            com_pos, com_orn = c.getBasePositionAndOrientation(body)
        else:
            com_pos, com_orn = c.getLinkState(body, link, computeForwardKinematics=1)[:2]
        box = next((sh for sh in c.getCollisionShapeData(body, link) if sh[2] == p.GEOM_BOX),
                   None)
        if box is None:
            lo, hi = c.getAABB(body, link)
            parts.append(np.array([(x, y, z) for x in (lo[0], hi[0])
                                   for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]))
            continue
        # a collision shape's frame is given relative to the link's centre of mass
        pos, orn = c.multiplyTransforms(com_pos, com_orn, box[5], box[6])
        rot = np.array(c.getMatrixFromQuaternion(orn)).reshape(3, 3)
        parts.append(np.asarray(pos) + (local * np.asarray(box[3]) / 2) @ rot.T)
    return parts


def load_robot(c: Any, layout: CellLayout, scene: StaticScene) -> RobotHandle:
    """The KR60 on its pedestal: fixed base, self-collision between non-adjacent links."""
    flags = p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
    body = int(c.loadURDF(str(layout.urdf_path), [0, 0, 0], [0, 0, 0, 1], useFixedBase=True,
                          flags=flags))
    joints, links = [], {}
    for j in range(c.getNumJoints(body)):
        info = c.getJointInfo(body, j)
        links[info[12].decode()] = j
        if info[2] == p.JOINT_REVOLUTE:
            joints.append(j)
    # the base stands on the pedestal: that contact is not a collision
    for other in (scene.floor, scene.pedestal):
        c.setCollisionFilterPair(body, other, -1, -1, 0)
    return RobotHandle(body, joints, links)

"""The simulated KR60 cell in PyBullet: layout, scene, suction, driving, collapses, skills.

:class:`CellLayout` reads ``robots/cell.json`` (DESIGN §6.1: pallet, 6 trolleys, a shelf,
a barcode reader, an overhead RGB-D camera, 5 × 5 m). :class:`Cell` is the physics world:
cases are dynamic bodies, everything else static; suction is a fixed constraint between
pad and case; the arm is driven kinematically and physics is stepped only where contacts
matter (lifting, placing, settling), which keeps a run faster than real time.
:class:`CellRobot` is what the store task's ``kr60_*`` primitives will call: approach,
grasp, to_reader, transfer, release, each planned (OMPL) in a separate collision scene.
Imports PyBullet, Pinocchio and OMPL (through depal.kinematics and depal.planning).
"""

from __future__ import annotations

import functools
import json
import math
import time
import zlib
from collections.abc import Callable, Generator, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Concatenate, Literal, ParamSpec

import numpy as np
import pybullet as p
from pybullet_utils.bullet_client import BulletClient
from pydantic import BaseModel, ConfigDict, Field

from depal.kinematics import (
    KR60,
    ROBOTS_DIR,
    TCP_FRAMES,
    GraspSolution,
    KR60GraspCheck,
    Pose,
    rot_z,
)
from depal.models import Box, GraspMode, Pallet
from depal.planning import (
    BodySpec,
    CollisionScene,
    JointPlanner,
    PlannerSettings,
    Trajectory,
    time_parameterise,
)

__all__ = [
    "Cell",
    "CellLayout",
    "CellRobot",
    "Compartment",
    "MotionReport",
    "Steps",
    "complete",
    "load_layout",
    "planning_scene",
]

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]

PANEL = 0.03
"""Thickness (m) of shelf plates."""
WALL = 0.02
"""Thickness (m) of side walls, back walls and dividers."""
PAD_LINKS = {GraspMode.VERTICAL: "pad_vertical", GraspMode.HORIZONTAL: "pad_horizontal"}
GRIPPER_LINKS = ("flange", "gripper", "pad_vertical", "pad_horizontal", "tcp_vertical",
                 "tcp_horizontal")


# -- layout -----------------------------------------------------------------------------------


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PedestalSpec(_Spec):
    center: Vec3
    size: Vec3


class RobotSpec(_Spec):
    urdf: str
    pedestal: PedestalSpec
    home: tuple[float, float, float, float, float, float]


class PalletSpec(_Spec):
    center: Vec3
    size: Vec3


class StorageSpec(_Spec):
    """A trolley or shelf: open towards the robot (unit −y), filled from the front (or the top)."""

    id: str
    kind: Literal["trolley", "shelf"]
    center: Vec2
    yaw: float
    size: Vec3 = Field(description="width (across the opening), depth, height")
    levels: list[float] = Field(min_length=1, description="shelf-surface heights above the floor")
    columns: int = Field(default=1, ge=1)
    roof: bool = False


class ReaderSpec(_Spec):
    """A scan window looking up: a case held above it, within ``range``, is read."""

    id: str
    center: Vec2
    window_z: float
    window: Vec2
    range: Vec2


class CameraSpec(_Spec):
    position: Vec3
    target: Vec3
    up: Vec3 = (0.0, 0.0, 1.0)
    fov_deg: float = 58.0
    width: int = 320
    height: int = 240
    near: float = 0.1
    far: float = 6.0
    beam_z: float | None = None
    """Height of the overhead beam the camera hangs from (an obstacle too); None for no beam."""


class CellBounds(_Spec):
    x: Vec2
    y: Vec2


class CellLayout(_Spec):
    """``robots/cell.json``: where everything stands, in the robot frame (m, rad)."""

    comment: str | None = Field(default=None, alias="_comment")
    cell: CellBounds
    floor_z: float
    robot: RobotSpec
    pallet: PalletSpec
    storage: list[StorageSpec]
    reader: ReaderSpec
    camera: CameraSpec
    source: Path | None = Field(default=None, exclude=True)

    @property
    def urdf_path(self) -> Path:
        base = self.source.parent if self.source is not None else ROBOTS_DIR
        return base / self.robot.urdf

    @property
    def home(self) -> np.ndarray:
        return np.array(self.robot.home, dtype=float)

    def compartments(self) -> dict[str, Compartment]:
        """Every compartment by id (``trolley1/1`` …), bottom level first."""
        out: dict[str, Compartment] = {}
        for unit in self.storage:
            for comp in _unit_compartments(unit, self.floor_z):
                out[comp.id] = comp
        return out


def load_layout(path: str | Path | None = None) -> CellLayout:
    """Read a cell layout (default ``robots/cell.json``)."""
    src = Path(path) if path is not None else ROBOTS_DIR / "cell.json"
    data = json.loads(src.read_text(encoding="utf-8"))
    return CellLayout.model_validate({**data, "source": src})


@dataclass(frozen=True, slots=True)
class Compartment:
    """The free inner volume of one compartment, as a box in its unit's axes."""

    id: str
    unit: str
    center: np.ndarray
    """World centre of the inner volume."""
    size: np.ndarray
    """Inner extents along the unit's x (across), y (depth), z (up)."""
    yaw: float
    open_top: bool
    wall_top: float
    """World z of the unit's walls: what a case must clear to come in from above."""

    @property
    def rotation(self) -> np.ndarray:
        return rot_z(self.yaw)

    @property
    def inward(self) -> np.ndarray:
        """World direction from the opening into the unit (the unit's +y)."""
        return self.rotation[:, 1]

    @property
    def floor_z(self) -> float:
        return float(self.center[2] - self.size[2] / 2)

    def local(self, points: np.ndarray) -> np.ndarray:
        """Points (n, 3) in the compartment's axes, relative to its centre."""
        return (np.atleast_2d(points) - self.center) @ self.rotation

    def contains(self, corners: np.ndarray, tol: float = 0.005) -> bool:
        """Whether every point (a case's corners) lies inside, ``tol`` allowed on each side."""
        loc = self.local(corners)
        half = self.size / 2 + tol
        top = np.inf if self.open_top else half[2]
        return bool(
            np.all(np.abs(loc[:, :2]) <= half[:2]) and np.all(loc[:, 2] >= -half[2])
            and np.all(loc[:, 2] <= top)
        )


def _unit_compartments(unit: StorageSpec, floor_z: float) -> list[Compartment]:
    w, d, h = unit.size
    rot = rot_z(unit.yaw)
    origin = np.array([unit.center[0], unit.center[1], floor_z])
    inner_w = w - 2 * WALL - (unit.columns - 1) * WALL
    cw = inner_w / unit.columns
    depth = d - WALL
    comps = []
    index = 1
    for k, level in enumerate(unit.levels):
        if k + 1 < len(unit.levels):
            top_of = unit.levels[k + 1] - PANEL
        else:
            top_of = h - (PANEL if unit.roof else 0.0)
        open_top = k + 1 == len(unit.levels) and not unit.roof
        for j in range(unit.columns):
            x = -w / 2 + WALL + j * (cw + WALL) + cw / 2
            local = np.array([x, -d / 2 + depth / 2, (level + top_of) / 2])
            comps.append(Compartment(
                id=f"{unit.id}/{index}", unit=unit.id, center=origin + rot @ local,
                size=np.array([cw, depth, top_of - level]), yaw=unit.yaw, open_top=open_top,
                wall_top=floor_z + h,
            ))
            index += 1
    return comps


# -- static scene -----------------------------------------------------------------------------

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


def build_static(
    c: Any, layout: CellLayout, *, visual: bool = True, inflate: float = 0.0
) -> StaticScene:
    """Floor, pedestal, pallet base, storage units, reader and camera as static boxes.

    One body per panel: STACK-NOTES measured that compound bodies make distance queries
    miss collisions. ``inflate`` grows every collision shape (a planning clearance).
    """
    s = StaticScene()
    box = functools.partial(_static_box, visual=visual, inflate=inflate)
    fz = layout.floor_z
    (x0, x1), (y0, y1) = layout.cell.x, layout.cell.y
    s.floor = box(c, s, "floor", ((x0 + x1) / 2, (y0 + y1) / 2, fz - 0.01),
                          (x1 - x0, y1 - y0, 0.02), "floor")
    ped = layout.robot.pedestal
    s.pedestal = box(c, s, "pedestal", ped.center, ped.size, "pedestal")
    box(c, s, "pallet", layout.pallet.center, layout.pallet.size, "pallet")
    for unit in layout.storage:
        _build_unit(c, s, unit, fz, visual, inflate)
    r = layout.reader
    head_h = 0.08
    box(c, s, f"{r.id}/post", (r.center[0], r.center[1], (fz + r.window_z - head_h) / 2),
                (0.1, 0.1, r.window_z - head_h - fz), "beam")
    box(c, s, f"{r.id}/head", (r.center[0], r.center[1], r.window_z - head_h / 2),
                (r.window[0] + 0.04, r.window[1] + 0.04, head_h), "reader")
    cam = layout.camera
    box(c, s, "camera", cam.position, (0.09, 0.25, 0.07), "camera")
    if cam.beam_z is not None:
        box(c, s, "camera/beam", (cam.position[0], (y0 + y1) / 2, cam.beam_z),
                    (0.12, y1 - y0, 0.1), "beam")
        drop = cam.beam_z - 0.05 - cam.position[2]
        if drop > 0:
            box(c, s, "camera/rod", (cam.position[0], cam.position[1], cam.position[2] + drop / 2),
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


def planning_scene(
    layout: CellLayout | None = None, *, robot: KR60 | None = None, margin: float = 0.005
) -> CollisionScene:
    """A fresh DIRECT world with the arm and the static cell (collision shapes only).

    Every obstacle is ``margin`` larger than in the cell: the clearance planned motions keep.
    """
    layout = layout or load_layout()
    c = BulletClient(connection_mode=p.DIRECT)
    statics = build_static(c, layout, visual=False, inflate=margin)
    handle = load_robot(c, layout, statics)
    return CollisionScene(c, handle.body, handle.joints, handle.links, statics.bodies,
                          home=layout.home, margin=margin)


# -- the simulation -------------------------------------------------------------------------

BOX_DENSITY = 200.0
"""kg/m³ assumed for a case without a weight (a packed cardboard case)."""


@dataclass(slots=True)
class Held:
    """The case on a pad: which, by which module, and where it sits relative to the pad."""

    box: str
    mode: GraspMode
    constraint: int
    tcp_to_box: Pose
    """The case's pose in the TCP frame, fixed at grasp time."""
    com_offset: tuple[Any, Any]
    """The case's pose in the pad link's centre-of-mass frame (the constraint's frame)."""


@dataclass(frozen=True, slots=True)
class GraspAttempt:
    """Whether the suction holds, and why not (the pad off the face, the wrong face...)."""

    ok: bool
    reason: str | None = None


def _quat_matrix(quat: Sequence[float]) -> np.ndarray:
    return np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)


class Cell:
    """The cell in a PyBullet world of its own: arm, static furniture, cases as dynamic bodies.

    ``time`` is simulated seconds. The arm is kinematic: its joints are set, never
    simulated, so physics is spent only on the cases. The same seed and the same calls
    give the same world (PyBullet is deterministic; ``rng`` is the only randomness).
    """

    def __init__(
        self,
        layout: CellLayout | None = None,
        *,
        seed: int = 0,
        gui: bool = False,
        time_step: float = 1.0 / 240.0,
        friction: float = 0.6,
    ) -> None:
        self.layout = layout or load_layout()
        self.bc = BulletClient(connection_mode=p.GUI if gui else p.DIRECT)
        c = self.bc
        c.setGravity(0, 0, -9.81)
        c.setTimeStep(time_step)
        self.time_step = time_step
        self.friction = friction
        self.static = build_static(c, self.layout)
        self.robot = load_robot(c, self.layout, self.static)
        self.joints = self.robot.joints
        self.links = self.robot.links
        self.rng = np.random.default_rng(seed)
        self.time = 0.0
        self.boxes: dict[str, int] = {}
        self.specs: dict[str, Box] = {}
        self.handled: set[str] = set()
        """Cases the robot took: their moves are not collapses."""
        self.held: Held | None = None
        self._snapshot: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.robot_contacts = 0
        """Physics steps in which the arm touched a case it does not hold."""
        self._compartments = self.layout.compartments()
        self._stepping = False
        self._forces = [1e6] * len(self.joints)
        self._q_cmd: list[float] = []
        self._qd_cmd: list[float] = []
        self.set_arm(self.layout.home)

    def close(self) -> None:
        self.bc.disconnect()

    # -- cases -----------------------------------------------------------------------------

    def load_pallet(self, pallet: Pallet | Iterable[Box]) -> None:
        """Add the cases as dynamic bodies (mass from ``weight``, else 200 kg/m³)."""
        c = self.bc
        for box in pallet.boxes if isinstance(pallet, Pallet) else pallet:
            half = [s / 2 for s in box.size]
            mass = box.weight or BOX_DENSITY * box.size[0] * box.size[1] * box.size[2]
            tint = (zlib.crc32(box.id.encode()) % 1000) / 1000.0
            colour = (0.72 + 0.12 * tint, 0.56 + 0.1 * tint, 0.36 + 0.08 * (1 - tint), 1.0)
            shape = c.createCollisionShape(p.GEOM_BOX, halfExtents=half)
            vis = c.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=colour)
            half_yaw = box.yaw / 2
            body = int(c.createMultiBody(mass, shape, vis, list(box.center),
                                         [0, 0, math.sin(half_yaw), math.cos(half_yaw)]))
            c.changeDynamics(body, -1, lateralFriction=self.friction, restitution=0.0,
                             activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING)
            self.boxes[box.id] = body
            self.specs[box.id] = box

    def remove_box(self, box_id: str) -> None:
        if self.held is not None and self.held.box == box_id:
            self.release()
        self.bc.removeBody(self.boxes.pop(box_id))
        self.specs.pop(box_id)
        self._snapshot.pop(box_id, None)

    def box_pose(self, box_id: str) -> tuple[np.ndarray, np.ndarray]:
        pos, quat = self.bc.getBasePositionAndOrientation(self.boxes[box_id])
        return np.array(pos), np.array(quat)

    def box_state(self, box_id: str) -> Box:
        """The case as a depal Box at its simulated pose: upright, turned by a yaw.

        The case axis nearest the vertical is the Box's z: a case that fell on its side
        is a Box with its sizes swapped. What tilt remains is dropped (:meth:`tilt` says
        how much).
        """
        pos, quat = self.box_pose(box_id)
        rot = _quat_matrix(quat)
        spec = self.specs[box_id]
        up = int(np.argmax(np.abs(rot[2, :])))
        size = spec.size
        if up != 2:
            across = (up + 1) % 3, (up + 2) % 3
            size = (spec.size[across[0]], spec.size[across[1]], spec.size[up])
            x_axis = rot[:, across[0]]
        else:
            x_axis = rot[:, 0]
        yaw = math.atan2(x_axis[1], x_axis[0])
        return spec.model_copy(update={"center": tuple(float(v) for v in pos), "yaw": yaw,
                                       "size": size})

    def tilt(self, box_id: str) -> float:
        """Degrees between the vertical and the case axis nearest it (0: standing on a face)."""
        rot = _quat_matrix(self.box_pose(box_id)[1])
        return math.degrees(math.acos(min(1.0, float(np.max(np.abs(rot[2, :]))))))

    def corners(self, box_id: str) -> np.ndarray:
        pos, quat = self.box_pose(box_id)
        half = np.array(self.specs[box_id].size) / 2
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return pos + (signs * half) @ _quat_matrix(quat).T

    def body_specs(self, exclude: Iterable[str] = ()) -> dict[str, BodySpec]:
        """Every case's (size, position, quaternion), for a :class:`CollisionScene`."""
        skip = set(exclude)
        out: dict[str, BodySpec] = {}
        for box_id in self.boxes:
            if box_id not in skip:
                pos, quat = self.box_pose(box_id)
                out[box_id] = (self.specs[box_id].size, tuple(pos), tuple(quat))
        return out

    # -- settling and collapses ---------------------------------------------------------------

    def step(self, seconds: float) -> None:
        """Run physics for ``seconds`` with the arm where it is."""
        for _ in range(max(0, round(seconds / self.time_step))):
            self._step()

    def _step(self) -> None:
        """One physics step with the arm held exactly at its commanded joints (kinematic)."""
        c = self.bc
        body, joints = self.robot.body, self.joints
        c.resetJointStatesMultiDof(body, joints, [[v] for v in self._q_cmd],
                                   [[v] for v in self._qd_cmd])
        c.setJointMotorControlArray(body, joints, p.POSITION_CONTROL,
                                    targetPositions=self._q_cmd, targetVelocities=self._qd_cmd,
                                    forces=self._forces)
        c.stepSimulation()
        self.time += self.time_step

    def settle(
        self, max_s: float = 3.0, min_s: float = 0.2, lin: float = 0.005, ang: float = 0.05
    ) -> float:
        """Step until every case is slower than ``lin`` m/s and ``ang`` rad/s; returns seconds."""
        c = self.bc
        t0 = self.time
        every = max(1, round(0.05 / self.time_step))
        while self.time - t0 < max_s:
            for _ in range(every):
                self._step()
            if self.time - t0 < min_s:
                continue
            still = True
            for body in self.boxes.values():
                v, w = c.getBaseVelocity(body)
                if np.linalg.norm(v) > lin or np.linalg.norm(w) > ang:
                    still = False
                    break
            if still:
                break
        return self.time - t0

    def snapshot(self) -> None:
        """Remember every case's pose: the reference for :meth:`moved_boxes`."""
        self._snapshot = {k: self.box_pose(k) for k in self.boxes}

    def moved_boxes(self, pos_tol: float = 0.02, rot_tol_deg: float = 5.0) -> list[str]:
        """Cases that moved more than 2 cm or turned more than 5° since :meth:`snapshot`,
        without being handled: collapses (DESIGN §5 ``collapses``)."""
        held = self.held.box if self.held is not None else None
        out = []
        cos_tol = math.cos(math.radians(rot_tol_deg) / 2)
        for box_id, (pos0, quat0) in self._snapshot.items():
            if box_id in self.handled or box_id == held or box_id not in self.boxes:
                continue
            pos, quat = self.box_pose(box_id)
            dot = abs(float(np.dot(quat, quat0)))  # cos(half the rotation angle)
            if np.linalg.norm(pos - pos0) > pos_tol or dot < cos_tol:
                out.append(box_id)
        return sorted(out)

    # -- the arm ----------------------------------------------------------------------------

    def set_arm(self, q: Sequence[float], qd: Sequence[float] | None = None) -> None:
        """Command the joints (and put them there); physics steps keep them there."""
        self._q_cmd = [float(v) for v in q]
        self._qd_cmd = [0.0] * len(self.joints) if qd is None else [float(v) for v in qd]
        self.bc.resetJointStatesMultiDof(self.robot.body, self.joints, [[v] for v in self._q_cmd],
                                         [[v] for v in self._qd_cmd])
        if self.held is not None and not self._stepping:
            self._carry()

    def arm(self) -> np.ndarray:
        """The commanded configuration (the arm is kinematic: it is also the actual one)."""
        return np.array(self._q_cmd)

    def link_pose(self, link: str) -> Pose:
        """The URDF frame of ``link`` (not its centre of mass)."""
        ls = self.bc.getLinkState(self.robot.body, self.links[link], computeForwardKinematics=1)
        return Pose.from_quaternion(ls[4], ls[5])

    def tcp_pose(self, mode: GraspMode | str) -> Pose:
        return self.link_pose(TCP_FRAMES[GraspMode(mode)])

    def _carry(self) -> None:
        """Put the held case where its constraint wants it (used when not stepping physics)."""
        assert self.held is not None
        c = self.bc
        ls = c.getLinkState(self.robot.body, self.links[PAD_LINKS[self.held.mode]],
                            computeForwardKinematics=1)
        pos, orn = c.multiplyTransforms(ls[0], ls[1], *self.held.com_offset)
        body = self.boxes[self.held.box]
        c.resetBasePositionAndOrientation(body, pos, orn)
        c.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0])

    def drive(self, traj: Trajectory, *, physics: bool, kinematic_dt: float = 0.1) -> None:
        """Move the arm along ``traj``; simulated time advances by its duration.

        With ``physics`` every time step sets the joints (position and velocity) and steps
        the world, so a held case is carried by its constraint and pushes what it meets.
        Without, the arm jumps every ``kinematic_dt`` and a held case is carried along
        directly: for free motions, where nothing touches.
        """
        for _ in self.drive_steps(traj, physics=physics, kinematic_dt=kinematic_dt):
            pass

    def drive_steps(
        self,
        traj: Trajectory,
        *,
        physics: bool,
        kinematic_dt: float = 0.1,
        slice_s: float = math.inf,
        stop_at: float | None = None,
    ) -> Iterator[float]:
        """:meth:`drive` in slices of at most ``slice_s`` simulated seconds.

        Yields the seconds each slice took, so that a caller (an executive primitive) can
        let the same time pass on its clock, and can stop between slices: the arm is then
        where the trajectory is at that moment, still moving (see :meth:`brake`). With
        ``stop_at`` the drive ends at that moment of the trajectory (rounded up to a step).
        The slices do exactly what one :meth:`drive` does.
        """
        dur = traj.duration
        end_t = dur if stop_at is None else min(dur, max(0.0, stop_at))
        c = self.bc
        step = self.time_step if physics else kinematic_dt
        n = max(1, math.ceil(dur / step - 1e-9))
        n_end = n if end_t >= dur else min(n, max(1, math.ceil(end_t / step - 1e-9)))
        per = n if math.isinf(slice_s) else max(1, round(slice_s / step))
        k = 0
        while k < n_end:
            k1 = min(n_end, k + per)
            t0 = self.time
            if physics:
                held_body = self.boxes[self.held.box] if self.held is not None else None
                bodies = self._box_bodies()
                self._stepping = True
                try:
                    for j in range(k + 1, k1 + 1):
                        q, qd = traj.sample(min(j * step, dur))
                        self._q_cmd, self._qd_cmd = q.tolist(), qd.tolist()
                        self._step()
                        for pt in c.getContactPoints(bodyA=self.robot.body):
                            if pt[2] in bodies and pt[2] != held_body:
                                self.robot_contacts += 1
                                break
                finally:
                    self._stepping = False
                if k1 == n:
                    self._q_cmd, self._qd_cmd = traj.end.tolist(), [0.0] * len(self.joints)
            else:
                for j in range(k + 1, k1 + 1):
                    self.set_arm(traj.sample(min(j * step, dur))[0])
                if k1 == n:
                    self.set_arm(traj.end)
                self.time += min(k1 * step, dur) - min(k * step, dur)
            k = k1
            yield self.time - t0

    def brake(
        self, traj: Trajectory, t: float, *, physics: bool, ramp: float = 0.3,
        kinematic_dt: float = 0.1,
    ) -> float:
        """Bring the arm, moving along ``traj`` at its moment ``t``, to rest; returns seconds.

        The arm stays on the trajectory's path (which was checked free of collisions) and
        slows down evenly over ``ramp`` seconds, the time the joints take to reach full
        speed: a safe stop, not a jump. A held case stays held.
        """
        dur = traj.duration
        _, qd0 = traj.sample(min(t, dur))
        if t >= dur or not np.any(np.abs(qd0) > 1e-9):
            self._qd_cmd = [0.0] * len(self.joints)
            return 0.0
        t_start = self.time

        def warp(s: float) -> tuple[np.ndarray, np.ndarray]:
            tau = min(dur, t + s - s * s / (2 * ramp))
            q, qd = traj.sample(tau)
            return q, qd * max(0.0, 1.0 - s / ramp)

        step = self.time_step if physics else kinematic_dt
        n = max(1, math.ceil(ramp / step - 1e-9))
        if physics:
            self._stepping = True
            try:
                for j in range(1, n + 1):
                    q, qd = warp(min(j * step, ramp))
                    self._q_cmd, self._qd_cmd = q.tolist(), qd.tolist()
                    self._step()
            finally:
                self._stepping = False
        else:
            for j in range(1, n + 1):
                self.set_arm(warp(min(j * step, ramp))[0])
            self.time += ramp
        self.set_arm(warp(ramp)[0])
        return self.time - t_start

    def _box_bodies(self) -> set[int]:
        return set(self.boxes.values())

    # -- suction ----------------------------------------------------------------------------

    def grasp(self, box_id: str, mode: GraspMode | str, *, max_gap: float = 0.015,
              max_angle_deg: float = 10.0) -> GraspAttempt:
        """Switch on the ``mode`` pad: it holds ``box_id`` if it lies on the right face.

        Vertical must be on the top face, horizontal on a side face; the pad normal within
        ``max_angle_deg`` of the face's inward normal, the pad centre within ``max_gap`` of
        the face plane and inside the face. Holding is a fixed constraint at the current
        relative pose of the two centre-of-mass frames, strong enough for 60 kg.
        """
        mode = GraspMode(mode)
        if self.held is not None:
            return GraspAttempt(False, f"already holding {self.held.box}")
        if box_id not in self.boxes:
            return GraspAttempt(False, f"no case {box_id}")
        tcp = self.tcp_pose(mode)
        normal = tcp.rotation[:, 2]
        pos, quat = self.box_pose(box_id)
        rot = _quat_matrix(quat)
        half = np.array(self.specs[box_id].size) / 2
        # the face whose outward normal opposes the pad normal
        best = None
        for axis in range(3):
            for sign in (1, -1):
                n_out = sign * rot[:, axis]
                score = -float(n_out @ normal)
                if best is None or score > best[0]:
                    best = (score, axis, sign, n_out)
        assert best is not None
        score, axis, sign, n_out = best
        if score < math.cos(math.radians(max_angle_deg)):
            return GraspAttempt(False, "pad not aligned with a face")
        vertical_face = abs(float(n_out[2])) > math.cos(math.radians(max_angle_deg))
        if mode is GraspMode.VERTICAL and not (vertical_face and n_out[2] > 0):
            return GraspAttempt(False, "vertical pad must be on the top face")
        side_tol = math.sin(math.radians(max_angle_deg))
        if mode is GraspMode.HORIZONTAL and abs(float(n_out[2])) > side_tol:
            return GraspAttempt(False, "horizontal pad must be on a side face")
        centre = pos + sign * half[axis] * rot[:, axis]
        rel = tcp.translation - centre
        gap = float(rel @ n_out)
        if not -0.005 <= gap <= max_gap:
            return GraspAttempt(False, f"pad {gap * 1000:.0f} mm from the face")
        for other in range(3):
            if other != axis and abs(float(rel @ rot[:, other])) > half[other]:
                return GraspAttempt(False, "pad centre off the face")
        c = self.bc
        pad = self.links[PAD_LINKS[mode]]
        ls = c.getLinkState(self.robot.body, pad, computeForwardKinematics=1)
        inv_pos, inv_orn = c.invertTransform(ls[0], ls[1])
        rel_pos, rel_orn = c.multiplyTransforms(inv_pos, inv_orn, list(pos), list(quat))
        body = self.boxes[box_id]
        cid = c.createConstraint(self.robot.body, pad, body, -1, p.JOINT_FIXED, [0, 0, 0],
                                 rel_pos, [0, 0, 0], rel_orn, [0, 0, 0, 1])
        c.changeConstraint(cid, maxForce=20000.0)
        for name in GRIPPER_LINKS:  # the case rests on the pad: no contact fight
            c.setCollisionFilterPair(self.robot.body, body, self.links[name], -1, 0)
        tcp_to_box = tcp.inverse() @ Pose.from_quaternion(pos, quat)
        self.held = Held(box_id, mode, cid, tcp_to_box, (rel_pos, rel_orn))
        self.handled.add(box_id)
        return GraspAttempt(True)

    def release(self) -> str | None:
        """Switch the suction off; returns the case let go (None when nothing was held)."""
        if self.held is None:
            return None
        c = self.bc
        c.removeConstraint(self.held.constraint)
        body = self.boxes[self.held.box]
        for name in GRIPPER_LINKS:
            c.setCollisionFilterPair(self.robot.body, body, self.links[name], -1, 1)
        box_id = self.held.box
        self.held = None
        return box_id

    # -- places -----------------------------------------------------------------------------

    @property
    def compartments(self) -> dict[str, Compartment]:
        return self._compartments

    def in_compartment(self, box_id: str, compartment: str, tol: float = 0.005) -> bool:
        return self._compartments[compartment].contains(self.corners(box_id), tol)

    def compartment_of(self, box_id: str) -> str | None:
        corners = self.corners(box_id)
        return next((k for k, v in self._compartments.items() if v.contains(corners)), None)

    def reader_reads(self, box_id: str) -> bool:
        """Whether the reader sees the case: its bottom face over the window, within range."""
        r = self.layout.reader
        corners = self.corners(box_id)
        bottom = float(corners[:, 2].min())
        lo, hi = r.range
        if not lo <= bottom - r.window_z <= hi:
            return False
        pos, quat = self.box_pose(box_id)
        rot = _quat_matrix(quat)
        if abs(float(rot[2, 2])) < math.cos(math.radians(30)):
            return False  # tilted: the bottom face does not face the window
        local = rot.T @ (np.array([r.center[0], r.center[1], pos[2]]) - pos)
        half = np.array(self.specs[box_id].size) / 2
        return bool(abs(local[0]) <= half[0] and abs(local[1]) <= half[1])


# -- the arm's skills -------------------------------------------------------------------------


@dataclass(slots=True)
class MotionReport:
    """What one skill did: success, simulated seconds, planning seconds, why not."""

    ok: bool
    sim_s: float = 0.0
    plan_s: float = 0.0
    """Wall seconds spent working the motion out (IK, collision checks, OMPL)."""
    reason: str | None = None
    trajectories: list[Trajectory] = field(default_factory=list)
    dropped: bool = False
    """The case fell off the pad on the way (a transfer told to drop it, ``--fault-drop``)."""

    def fail(self, reason: str) -> MotionReport:
        self.ok, self.reason = False, reason
        return self


Steps = Generator[float, None, MotionReport]
"""A skill as steps: it yields the simulated seconds each slice of motion took and returns
its :class:`MotionReport`. An executive primitive yields the same seconds on its clock."""

_P = ParamSpec("_P")


def _skill(
    steps: Callable[Concatenate[CellRobot, _P], Steps],
) -> Callable[Concatenate[CellRobot, _P], Steps]:
    """Set the report's ``sim_s`` (the simulated time the whole skill took) and ``plan_s``.

    ``plan_s`` is the wall time the skill spent working out its motion (IK, collision
    checks, OMPL): all its computing, less simulating (driving, waiting, settling) and
    less the time it was suspended between slices.
    """

    @functools.wraps(steps)
    def run(self: CellRobot, *args: _P.args, **kwargs: _P.kwargs) -> Steps:
        t0, sim_wall0 = self.cell.time, self.sim_wall
        gen = steps(self, *args, **kwargs)
        busy = 0.0
        try:
            while True:
                start = time.perf_counter()
                try:
                    dt = next(gen)
                except StopIteration as stop:
                    report: MotionReport = stop.value
                    break
                finally:
                    busy += time.perf_counter() - start
                yield dt
        finally:
            gen.close()
        report.sim_s = self.cell.time - t0
        report.plan_s = max(0.0, busy - (self.sim_wall - sim_wall0))
        return report

    return run


def complete(steps: Steps) -> MotionReport:
    """Run a skill's steps to their end at once (nobody shares the time) and report."""
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value  # type: ignore[no-any-return]


@dataclass(slots=True)
class _Motion:
    """The trajectory being driven and how far it got: what a safe stop brakes along."""

    traj: Trajectory
    t: float
    physics: bool


@dataclass(frozen=True, slots=True)
class _Took:
    """How the held case was taken: the way back, to put it down where it was."""

    box: str
    frame: str
    pregrasp: Pose
    lines: tuple[np.ndarray, ...]


class CellRobot:
    """The KR60's skills in a :class:`Cell`: the motions behind the ``kr60_*`` primitives.

    Each skill plans in its own :class:`CollisionScene` (synced with the simulator's cases
    before each plan), drives the result in the cell, and reports simulated and planning
    time. Free motions run at ``speed`` × the joint limits; straight moves near cases at
    most ``fine_speed``. Seeds: every IK restart and OMPL query draws from ``seed`` and a
    query counter, so the same calls give the same motions.

    Every skill comes twice: ``approach(...)`` does it at once and returns the report;
    ``approach_steps(...)`` is a generator that drives in slices of at most ``slice_s``
    simulated seconds, yielding each slice's seconds, so that an executive can share the
    time with other primitives and stop it between slices (:meth:`stop`).
    """

    SUCTION_S = 0.3
    """Seconds for the vacuum to build up (or vent), whatever the speed."""
    READ_S = 1.0
    """Seconds the reader needs once the case is in place."""
    FRONT_INSET = 0.02
    """How far (m) a case placed from the front goes past the opening."""

    def __init__(
        self,
        cell: Cell,
        *,
        speed: float = 1.0,
        fine_speed: float = 0.25,
        seed: int = 0,
        settings: PlannerSettings | None = None,
        robot: KR60 | None = None,
        slice_s: float = 0.5,
    ) -> None:
        self.cell = cell
        self.kr60 = robot or KR60(cell.layout.urdf_path)
        self.scene = planning_scene(cell.layout, robot=self.kr60)
        lower, upper = self.kr60.lower.copy(), self.kr60.upper.copy()
        for i in (3, 5):  # IK folds A4/A6 into ±π; leave room for straight moves around it
            lower[i], upper[i] = max(lower[i], -1.5 * math.pi), min(upper[i], 1.5 * math.pi)
        self.planner = JointPlanner(self.scene, lower, upper, settings)
        self.grasps = KR60GraspCheck(self.kr60, self.scene, seed=seed)
        self.speed = speed
        self.fine_speed = min(speed, fine_speed)
        self.seed = seed
        self.slice_s = slice_s
        self.sim_wall = 0.0
        """Wall seconds spent simulating (driving, waiting, settling), for ``plan_s``."""
        self.queries = 0
        self.motion: _Motion | None = None
        """The motion under way between two slices (None at rest)."""
        self._pending: tuple[str, GraspSolution] | None = None
        self._approached: tuple[str, GraspSolution] | None = None
        self._took: _Took | None = None
        self._insert: np.ndarray | None = None

    def _next_seed(self) -> int:
        self.queries += 1
        return self.seed * 100_003 + self.queries

    def _sync(self) -> None:
        held = self.cell.held.box if self.cell.held is not None else None
        self.scene.set_bodies(self.cell.body_specs(exclude=[held] if held else []))
        if held is None:
            self.scene.clear_held()
        elif not self.scene.holding:
            h = self.cell.held
            assert h is not None
            off = h.tcp_to_box
            self.scene.set_held(self.cell.specs[held].size, TCP_FRAMES[h.mode],
                                (off.translation, off.quaternion))

    def _free(self, paths: list[np.ndarray]) -> Trajectory:
        return time_parameterise(paths, self.kr60.vmax, self.speed)

    def _fine(self, line: np.ndarray) -> Trajectory:
        return time_parameterise([line], self.kr60.vmax, self.fine_speed, stop_at_corners=False)

    # -- where time passes: every slice is yielded ---------------------------------------------

    def _drive(
        self, report: MotionReport, traj: Trajectory, physics: bool, stop_at: float | None = None
    ) -> Iterator[float]:
        motion = _Motion(traj, 0.0, physics)
        self.motion = motion
        slices = self.cell.drive_steps(traj, physics=physics, slice_s=self.slice_s,
                                       stop_at=stop_at)
        while True:
            start = time.perf_counter()
            dt = next(slices, None)
            self.sim_wall += time.perf_counter() - start
            if dt is None:
                break
            motion.t += dt
            yield dt
        if stop_at is None or motion.t >= traj.duration - 1e-9:
            self.motion = None  # arrived; otherwise still moving, for a brake
        report.trajectories.append(traj)

    def _wait(self, seconds: float) -> Iterator[float]:
        """Let ``seconds`` pass with the arm still (physics on: the vacuum, the reader)."""
        left = max(0, round(seconds / self.cell.time_step))
        per = max(1, round(self.slice_s / self.cell.time_step))
        while left > 0:
            n = min(left, per)
            t0, start = self.cell.time, time.perf_counter()
            for _ in range(n):
                self.cell._step()
            left -= n
            self.sim_wall += time.perf_counter() - start
            yield self.cell.time - t0

    def _settle(self, max_s: float) -> Iterator[float]:
        start = time.perf_counter()
        dt = self.cell.settle(max_s=max_s)
        self.sim_wall += time.perf_counter() - start
        yield dt

    def _move(
        self, report: MotionReport, q_goal: Sequence[float],
        ignore: frozenset[int] = frozenset(), stop_fraction: float | None = None,
    ) -> Iterator[float]:
        """Plan from the arm's configuration to ``q_goal`` and drive there (no physics)."""
        self._sync()
        plan = self.planner.plan(self.cell.arm(), q_goal, seed=self._next_seed(), ignore=ignore)
        if not plan.ok:
            report.fail(f"no motion: {plan.reason}")
            return
        traj = self._free([plan.path])
        stop_at = None if stop_fraction is None else stop_fraction * traj.duration
        yield from self._drive(report, traj, physics=False, stop_at=stop_at)

    # -- a safe stop ---------------------------------------------------------------------------

    def stop(self) -> float:
        """Bring the arm to rest after an interrupted skill; a held case stays held.

        The arm brakes along the path it was on (see :meth:`Cell.brake`); the next skill
        starts from where it stops. Returns the simulated seconds braking took.
        """
        motion, self.motion = self.motion, None
        self._pending = None  # an interrupted approach is not an approach
        if motion is None:
            return 0.0
        return self.cell.brake(motion.traj, motion.t, physics=motion.physics)

    # -- moving about --------------------------------------------------------------------------

    @_skill
    def move_to_steps(self, q_goal: Sequence[float],
                      ignore: frozenset[int] = frozenset()) -> Steps:
        """Plan from the arm's configuration to ``q_goal`` and drive there (no physics)."""
        report = MotionReport(True)
        yield from self._move(report, q_goal, ignore)
        return report

    def move_to(self, q_goal: Sequence[float], ignore: frozenset[int] = frozenset()
                ) -> MotionReport:
        return complete(self.move_to_steps(q_goal, ignore))

    def home_steps(self) -> Steps:
        return self.move_to_steps(self.cell.layout.home)

    def home(self) -> MotionReport:
        return complete(self.home_steps())

    # -- kr60_approach -----------------------------------------------------------------------

    @_skill
    def approach_steps(self, box_id: str, mode: GraspMode | str | None = None) -> Steps:
        """Move to the pre-grasp of ``box_id`` and straight onto its face (vertical first)."""
        report = MotionReport(True)
        if self.cell.held is not None:
            return report.fail(f"holding {self.cell.held.box}")
        self._sync()
        box = self.cell.box_state(box_id)
        modes = [GraspMode(mode)] if mode is not None else list(GraspMode)
        q_now = self.cell.arm()
        sol = None
        for m in modes:
            sol = self.grasps.solve(box, m, q_ref=q_now)
            if sol is not None:
                break
        if sol is None:
            return report.fail("no reachable collision-free grasp")
        ignore = self.scene.box_bodies([box_id])
        yield from self._move(report, sol.q_pregrasp)
        if not report.ok:
            return report
        line = self.kr60.cartesian_path(sol.q_pregrasp, sol.target.frame, sol.target.grasp)
        if line is None or not self.scene.path_free(line, ignore=ignore):
            return report.fail("approach line blocked")
        self._approached = (box_id, sol)
        yield from self._drive(report, self._fine(line), physics=False)
        self._pending = (box_id, sol)
        return report

    def approach(self, box_id: str, mode: GraspMode | str | None = None) -> MotionReport:
        return complete(self.approach_steps(box_id, mode))

    # -- kr60_grasp --------------------------------------------------------------------------

    @_skill
    def grasp_steps(self, lift: float | None = None) -> Steps:
        """Suction on, then lift the case clear of its neighbours (physics on), and settle.

        When the lift is blocked the case stays held where it was: the caller decides
        (:meth:`back_off` lets it go and backs away).
        """
        report = MotionReport(True)
        if self._pending is None:
            return report.fail("no approach done")
        box_id, sol = self._pending
        attempt = self.cell.grasp(box_id, sol.target.mode)
        if not attempt.ok:
            return report.fail(attempt.reason or "grasp failed")
        self._pending = None
        yield from self._wait(self.SUCTION_S)
        # the case starts on its support, maybe against neighbours (within the scene's
        # margin): sliding along them while lifting is not a collision
        self._sync()
        q = self.cell.arm()
        ignore = self.scene.held_contacts(q)
        frame = sol.target.frame
        tcp = self.kr60.fk(q, frame)
        if sol.target.mode is GraspMode.VERTICAL:
            rise = self._clearance(box_id) if lift is None else lift
            options = [[tcp.translated((0, 0, rise))]]
        else:
            # off the support, then out of the row: its whole depth and 5 cm more, so that
            # nothing overhanging is in the way; less when the arm cannot fold that far
            depth = float(np.ptp(self.cell.corners(box_id) @ sol.target.approach))
            up = np.array([0.0, 0.0, 0.015])
            pulls = [depth + 0.05, 0.2, 0.12] if lift is None else [lift]
            options = [[tcp.translated(up), tcp.translated(up - sol.target.approach * d)]
                       for d in pulls]
        lines = self._lines(q, frame, options, ignore)
        if lines is None:
            return report.fail("lift blocked")
        self._took = _Took(box_id, frame, sol.target.pregrasp, tuple(lines))
        for line in lines:
            yield from self._drive(report, self._fine(line), physics=True)
        yield from self._settle(1.5)
        return report

    def grasp(self, lift: float | None = None) -> MotionReport:
        return complete(self.grasp_steps(lift))

    def _lines(
        self, q: np.ndarray, frame: str, options: list[list[Pose]], ignore: frozenset[int]
    ) -> list[np.ndarray] | None:
        """The first option (a chain of straight moves) the arm can follow without collision."""
        for goals in options:
            lines, qa = [], q
            for goal in goals:
                line = self.kr60.cartesian_path(qa, frame, goal)
                if line is None or not self.scene.path_free(line, ignore=ignore):
                    break
                lines.append(line)
                qa = line[-1]
            else:
                return lines
        return None

    def _clearance(self, box_id: str) -> float:
        """How far to lift: above the tops of the neighbouring cases, 5 cm at least."""
        corners = self.cell.corners(box_id)
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        top = lo[2]
        for other in self.cell.boxes:
            if other == box_id:
                continue
            oc = self.cell.corners(other)
            olo, ohi = oc.min(axis=0), oc.max(axis=0)
            near = np.all(olo[:2] < hi[:2] + 0.05) and np.all(ohi[:2] > lo[:2] - 0.05)
            if near:
                top = max(top, float(ohi[2]))
        return float(min(0.6, max(0.05, top - lo[2] + 0.03)))

    # -- after a failed grasp: let go and back away ---------------------------------------------

    @_skill
    def back_off_steps(self) -> Steps:
        """Suction off (if on) and straight back to the pre-grasp: after a grasp that failed.

        The case stays where it is (a blocked lift has not moved it).
        """
        report = MotionReport(True)
        approached, self._approached = self._approached, None
        self._pending = None
        self._took = None
        if self.cell.held is not None:
            self.cell.release()
            self.scene.clear_held()
            yield from self._wait(self.SUCTION_S)
        if approached is None:
            return report
        box_id, sol = approached
        self._sync()
        line = self.kr60.cartesian_path(self.cell.arm(), sol.target.frame, sol.target.pregrasp)
        ignore = self.scene.box_bodies([box_id])
        if line is None or not self.scene.path_free(line, ignore=ignore):
            return report.fail("cannot back off the case")
        yield from self._drive(report, self._fine(line), physics=False)
        return report

    def back_off(self) -> MotionReport:
        return complete(self.back_off_steps())

    # -- kr60_to_reader ----------------------------------------------------------------------

    @_skill
    def to_reader_steps(self) -> Steps:
        """Hold the case over the reader's window, turned about z as the arm allows."""
        report = MotionReport(True)
        held = self.cell.held
        if held is None:
            return report.fail("nothing held")
        r = self.cell.layout.reader
        self._sync()
        box_now = Pose.from_quaternion(*self.cell.box_pose(held.box))
        frame = TCP_FRAMES[held.mode]
        corners = self.cell.corners(held.box)
        h = float(corners[:, 2].max() - corners[:, 2].min())
        centre = np.array([r.center[0], r.center[1], r.window_z + 0.1 + h / 2])
        q_now = self.cell.arm()
        yaws = (0.0, math.pi / 2, -math.pi / 2, math.pi, math.pi / 4, -math.pi / 4)
        for k, yaw in enumerate(yaws):
            case = Pose(rot_z(yaw) @ box_now.rotation, centre)
            tcp = case @ held.tcp_to_box.inverse()
            for q in self._ik_answers(tcp, frame, q_now, self.seed + 17 * k, tries=3):
                yield from self._move(report, q)
                if report.ok:
                    yield from self._wait(self.READ_S)
                    return report
                report.ok, report.reason = True, None
        return report.fail("reader out of reach")

    def to_reader(self) -> MotionReport:
        return complete(self.to_reader_steps())

    # -- kr60_transfer -----------------------------------------------------------------------

    @_skill
    def transfer_steps(self, compartment: str, drop_at: float | None = None) -> Steps:
        """Carry the held case into ``compartment``: a planned move, then straight in (physics on).

        A vertically held case goes in from above when the compartment is open on top; a
        horizontally held case goes in from the front, pad facing into the unit, until its
        front face is just inside the opening. The case is turned about z by quarter turns
        to fit and goes where there is room (:meth:`spots`: on the floor beside the cases
        already there, else on top of one); it stops 1 cm above what it will stand on.

        ``drop_at`` (a fraction of the planned move) makes the suction fail on the way: the
        case is let go there, the arm brakes and the case falls (``report.dropped``).
        """
        report = MotionReport(True)
        held = self.cell.held
        if held is None:
            return report.fail("nothing held")
        comp = self.cell.compartments.get(compartment)
        if comp is None:
            return report.fail(f"no compartment {compartment}")
        self._sync()
        frame = TCP_FRAMES[held.mode]
        size = np.array(self.cell.specs[held.box].size)
        box_now = Pose.from_quaternion(*self.cell.box_pose(held.box))
        q_now = self.cell.arm()
        from_top = held.mode is GraspMode.VERTICAL and comp.open_top
        fitted = False
        for k, (case_rot, ext) in enumerate(self._orientations(held, box_now, comp, size)):
            spots = self.spots(comp, ext, held.box, from_top)
            fitted = fitted or bool(spots)
            for s, (centre, clear_z) in enumerate(spots):
                if from_top:
                    rise = max(0.1, clear_z + 0.05 - (centre[2] - ext[2] / 2))
                    pre_offset = np.array([0.0, 0.0, rise])
                else:
                    # pushed in from the front: the wrist stands only 12 cm behind the pad,
                    # close under the shelf above
                    pre_offset = -comp.inward * (ext[1] + 0.07)
                place = Pose(case_rot, centre) @ held.tcp_to_box.inverse()
                pre = place.translated(pre_offset)
                seed = self.seed + 31 * k + 1009 * s
                for q_place in self._ik_answers(place, frame, q_now, seed):
                    q_pre = self.kr60.ik(pre, frame, q0=q_place, axis_free=False, restarts=0)
                    if q_pre is None or self.scene.in_collision(q_pre):
                        continue
                    line = self.kr60.cartesian_path(q_pre, frame, place)
                    if line is None or not self.scene.path_free(line):
                        continue
                    if drop_at is not None:
                        yield from self._move(report, q_pre, stop_fraction=drop_at)
                        if report.ok:
                            yield from self._drop(report)
                            return report
                    else:
                        yield from self._move(report, q_pre)
                    if not report.ok:
                        report.ok, report.reason = True, None
                        continue
                    yield from self._drive(report, self._fine(line), physics=True)
                    self._insert = line
                    return report
        if not fitted:
            return report.fail(f"no room for the case in {compartment}")
        return report.fail(f"cannot place in {compartment}")

    def transfer(self, compartment: str, drop_at: float | None = None) -> MotionReport:
        return complete(self.transfer_steps(compartment, drop_at))

    def _drop(self, report: MotionReport) -> Iterator[float]:
        """The suction fails: the case falls from where it is, the arm brakes, all settles."""
        self.cell.release()
        self.scene.clear_held()
        self._took = None
        self._approached = None
        motion, self.motion = self.motion, None
        if motion is not None:
            start = time.perf_counter()
            dt = self.cell.brake(motion.traj, motion.t, physics=True)
            self.sim_wall += time.perf_counter() - start
            yield dt
        yield from self._settle(3.0)
        report.dropped = True
        report.fail("dropped in transit")

    def spots(
        self, comp: Compartment, ext: np.ndarray, held: str, from_top: bool
    ) -> list[tuple[np.ndarray, float]]:
        """Where in ``comp`` a case of extents ``ext`` (unit axes) can go, best first.

        Each spot is (world centre, the height its way in must clear). Trolleys and
        shelves are filled horizontally: on the compartment floor first, from the unit's
        −x side across and from the back forwards, each case 2 cm from its neighbours;
        then on top of a case, centred over it as far as the walls allow (as a person would
        stack them).
        """
        half = comp.size / 2
        room = half[:2] - ext[:2] / 2 - 0.01
        if np.any(room < 0):
            return []
        floor = -half[2]
        gap = 0.02
        others: list[tuple[np.ndarray, np.ndarray]] = []  # local (lo, hi) of cases inside
        for box_id in self.cell.boxes:
            if box_id == held:
                continue
            loc = comp.local(self.cell.corners(box_id))
            lo, hi = loc.min(axis=0), loc.max(axis=0)
            centre = (lo + hi) / 2
            if np.all(np.abs(centre[:2]) <= half[:2] + 0.02) and hi[2] > floor - 0.02 and (
                comp.open_top or lo[2] < half[2]
            ):
                others.append((lo, hi))
        clear_z = max([comp.wall_top] + [float(comp.center[2] + hi[2]) for _, hi in others])
        front_y = -half[1] + self.FRONT_INSET + ext[1] / 2
        xs = {0.0, -float(room[0]), float(room[0])}
        ys = {0.0, -float(room[1]), float(room[1])} if from_top else {front_y}
        for lo, hi in others:  # right beside each case already there
            xs |= {float(hi[0]) + gap + ext[0] / 2, float(lo[0]) - gap - ext[0] / 2}
            if from_top:
                ys |= {float(hi[1]) + gap + ext[1] / 2, float(lo[1]) - gap - ext[1] / 2}
        xs = {x for x in xs if abs(x) <= room[0] + 1e-9}
        ys = {y for y in ys if abs(y) <= room[1] + 1e-9}
        top = np.inf if comp.open_top else half[2] - 0.02

        def overlapping(x: float, y: float) -> list[tuple[np.ndarray, np.ndarray]]:
            lo = np.array([x - ext[0] / 2, y - ext[1] / 2]) - 0.005
            hi = np.array([x + ext[0] / 2, y + ext[1] / 2]) + 0.005
            return [(olo, ohi) for olo, ohi in others
                    if np.all(olo[:2] < hi) and np.all(ohi[:2] > lo)]

        def world(x: float, y: float, support: float) -> np.ndarray:
            local = np.array([x, y, support + ext[2] / 2 + 0.01])
            return comp.center + comp.rotation @ local

        on_floor = [(x, y) for x in xs for y in ys if not overlapping(x, y)]
        on_floor.sort(key=lambda xy: (round(xy[0], 4), -xy[1]))
        out = [(world(x, y, floor), clear_z) for x, y in on_floor
               if floor + ext[2] <= top][:8]
        stacked = []
        for lo, hi in others if from_top else []:
            # centred over the case, or shifted away from the walls as far as its centre
            # stays 3 cm inside the top it rests on
            mid, reach = (lo[:2] + hi[:2]) / 2, (hi[:2] - lo[:2]) / 2 - 0.03
            x, y = (float(v) for v in np.clip(mid, -room, room))
            support = float(hi[2])
            if np.any(np.abs(np.array([x, y]) - mid) > reach) or support + ext[2] > top:
                continue
            under = overlapping(x, y)
            # it rests on this case alone: nothing under it reaches as high
            if any(ohi[2] > support + 1e-3 for _, ohi in under) or sum(
                    ohi[2] > support - 0.02 for _, ohi in under) != 1:
                continue
            stacked.append((support, x, -y, world(x, y, support)))
        stacked.sort(key=lambda c: (round(c[0], 4), round(c[1], 4), c[2]))
        return out + [(centre, clear_z) for *_, centre in stacked[:4]]

    def _ik_answers(
        self, pose: Pose, frame: str, q_now: np.ndarray, seed: int, tries: int = 6
    ) -> Iterator[np.ndarray]:
        """Distinct collision-free 6-D IK answers for ``pose``: from the arm now, then random."""
        seen: list[np.ndarray] = []
        for k in range(tries):
            q = self.kr60.ik(pose, frame, q0=q_now if k == 0 else None, axis_free=False,
                             seed=seed + 7919 * k, restarts=8 if k == 0 else 4)
            if q is None:
                if k == 0:
                    return  # not even with restarts: out of reach
                continue
            if any(np.allclose(q, s, atol=1e-3) for s in seen):
                continue
            seen.append(q)
            if not self.scene.in_collision(q):
                yield q

    def _orientations(
        self, held: Held, box_now: Pose, comp: Compartment, size: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Upright case rotations for the place, with the case's extents in the unit's axes."""
        rot_c = comp.rotation
        # the case's current yaw relative to the unit, snapped to quarter turns (upright)
        x_axis = box_now.rotation[:, 0]
        rel = math.atan2(float(x_axis @ rot_c[:, 1]), float(x_axis @ rot_c[:, 0]))
        if held.mode is GraspMode.VERTICAL:
            yaws = [rel + k * math.pi / 2 for k in (0, 1, -1, 2)]
            snapped = [round(y / (math.pi / 2)) * (math.pi / 2) for y in yaws]
            order = sorted(set(snapped), key=lambda y: abs(math.remainder(y - rel, 2 * math.pi)))
        else:
            # the pad normal (in the case frame) must point into the unit
            n_case = box_now.rotation.T @ (box_now @ held.tcp_to_box.inverse()).rotation[:, 2]
            ang_n = math.atan2(n_case[1], n_case[0])
            order = [-ang_n + math.pi / 2]  # unit +y is at angle π/2 in the unit's axes
        out = []
        for yaw in order:
            rot = rot_c @ rot_z(yaw)
            ext = np.abs(rot_z(yaw)) @ size
            out.append((rot, ext))
        return out

    # -- kr60_release ------------------------------------------------------------------------

    @_skill
    def release_steps(self) -> Steps:
        """Suction off, let the case settle, and back out the way the case came in."""
        report = MotionReport(True)
        if self.cell.held is None:
            return report.fail("nothing held")
        self.cell.release()
        self.scene.clear_held()
        self._took = None
        self._approached = None
        yield from self._wait(self.SUCTION_S)
        yield from self._settle(1.5)
        if self._insert is not None:
            line, self._insert = self._insert, None
            yield from self._drive(report, self._fine(line[::-1]), physics=False)
        return report

    def release(self) -> MotionReport:
        return complete(self.release_steps())

    # -- after a store that failed with a case held: put it back -------------------------------

    @_skill
    def put_back_steps(self) -> Steps:
        """Put the held case down where it was taken from, and back away.

        For a store that cannot go on (the reader cannot read it, it has no target, its
        compartment is full): the way back is the lift reversed. When there is no way back
        the case is let go where it is and the report says so.
        """
        report = MotionReport(True)
        held = self.cell.held
        if held is None:
            return report
        took, self._took = self._took, None
        self._approached = None
        self._insert = None
        if took is not None and took.box == held.box and took.lines:
            yield from self._move(report, took.lines[-1][-1])
            if report.ok:
                for line in reversed(took.lines):
                    yield from self._drive(report, self._fine(line[::-1]), physics=True)
                self.cell.release()
                self.scene.clear_held()
                yield from self._wait(self.SUCTION_S)
                yield from self._settle(1.5)
                self._sync()
                back = self.kr60.cartesian_path(self.cell.arm(), took.frame, took.pregrasp)
                ignore = self.scene.box_bodies([held.box])
                if back is not None and self.scene.path_free(back, ignore=ignore):
                    yield from self._drive(report, self._fine(back), physics=False)
                return report
        self.cell.release()
        self.scene.clear_held()
        yield from self._wait(self.SUCTION_S)
        yield from self._settle(3.0)
        return report.fail("no way back: the case was let go where it was")

    def put_back(self) -> MotionReport:
        return complete(self.put_back_steps())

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
import zlib
from collections.abc import Callable, Iterable, Iterator, Sequence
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
        """The case as a depal Box at its simulated pose (yaw of its x axis; tilt is dropped)."""
        pos, quat = self.box_pose(box_id)
        rot = _quat_matrix(quat)
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        spec = self.specs[box_id]
        return spec.model_copy(update={"center": tuple(float(v) for v in pos), "yaw": yaw})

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
        dur = traj.duration
        c = self.bc
        if physics:
            n = max(1, math.ceil(dur / self.time_step - 1e-9))
            held_body = self.boxes[self.held.box] if self.held is not None else None
            bodies = self._box_bodies()
            self._stepping = True
            try:
                for k in range(1, n + 1):
                    q, qd = traj.sample(min(k * self.time_step, dur))
                    self._q_cmd, self._qd_cmd = q.tolist(), qd.tolist()
                    self._step()
                    for pt in c.getContactPoints(bodyA=self.robot.body):
                        if pt[2] in bodies and pt[2] != held_body:
                            self.robot_contacts += 1
                            break
            finally:
                self._stepping = False
            self._q_cmd, self._qd_cmd = traj.end.tolist(), [0.0] * len(self.joints)
        else:
            n = max(1, math.ceil(dur / kinematic_dt))
            for k in range(1, n + 1):
                self.set_arm(traj.sample(min(k * kinematic_dt, dur))[0])
            self.set_arm(traj.end)
            self.time += dur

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
    reason: str | None = None
    trajectories: list[Trajectory] = field(default_factory=list)

    def fail(self, reason: str) -> MotionReport:
        self.ok, self.reason = False, reason
        return self


_P = ParamSpec("_P")


def _timed(
    skill: Callable[Concatenate[CellRobot, _P], MotionReport],
) -> Callable[Concatenate[CellRobot, _P], MotionReport]:
    """Set the report's ``sim_s`` to the simulated time the whole skill took."""

    @functools.wraps(skill)
    def run(self: CellRobot, *args: _P.args, **kwargs: _P.kwargs) -> MotionReport:
        t0 = self.cell.time
        report = skill(self, *args, **kwargs)
        report.sim_s = self.cell.time - t0
        return report

    return run


class CellRobot:
    """The KR60's skills in a :class:`Cell`: the motions behind the ``kr60_*`` primitives.

    Each skill plans in its own :class:`CollisionScene` (synced with the simulator's cases
    before each plan), drives the result in the cell, and reports simulated and planning
    time. Free motions run at ``speed`` × the joint limits; straight moves near cases at
    most ``fine_speed``. Seeds: every IK restart and OMPL query draws from ``seed`` and a
    query counter, so the same calls give the same motions.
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
        self.queries = 0
        self._pending: tuple[str, GraspSolution] | None = None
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

    def _run(self, report: MotionReport, traj: Trajectory, physics: bool) -> None:
        self.cell.drive(traj, physics=physics)
        report.trajectories.append(traj)

    @_timed
    def move_to(self, q_goal: Sequence[float], report: MotionReport | None = None,
                ignore: frozenset[int] = frozenset()) -> MotionReport:
        """Plan from the arm's configuration to ``q_goal`` and drive there (no physics)."""
        report = report or MotionReport(True)
        self._sync()
        plan = self.planner.plan(self.cell.arm(), q_goal, seed=self._next_seed(), ignore=ignore)
        report.plan_s += plan.plan_s
        if not plan.ok:
            return report.fail(f"no motion: {plan.reason}")
        self._run(report, self._free([plan.path]), physics=False)
        return report

    def home(self) -> MotionReport:
        return self.move_to(self.cell.layout.home)

    # -- kr60_approach -----------------------------------------------------------------------

    @_timed
    def approach(self, box_id: str, mode: GraspMode | str | None = None) -> MotionReport:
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
        self.move_to(sol.q_pregrasp, report)
        if not report.ok:
            return report
        line = self.kr60.cartesian_path(sol.q_pregrasp, sol.target.frame, sol.target.grasp)
        if line is None or not self.scene.path_free(line, ignore=ignore):
            return report.fail("approach line blocked")
        self._run(report, self._fine(line), physics=False)
        self._pending = (box_id, sol)
        return report

    # -- kr60_grasp --------------------------------------------------------------------------

    @_timed
    def grasp(self, lift: float | None = None) -> MotionReport:
        """Suction on, then lift the case clear of its neighbours (physics on), and settle.

        When the lift is blocked the case stays held where it was: the caller decides.
        """
        report = MotionReport(True)
        if self._pending is None:
            return report.fail("no approach done")
        box_id, sol = self._pending
        attempt = self.cell.grasp(box_id, sol.target.mode)
        if not attempt.ok:
            return report.fail(attempt.reason or "grasp failed")
        self._pending = None
        self.cell.step(self.SUCTION_S)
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
        for line in lines:
            self._run(report, self._fine(line), physics=True)
        self.cell.settle(max_s=1.5)
        return report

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

    # -- kr60_to_reader ----------------------------------------------------------------------

    @_timed
    def to_reader(self) -> MotionReport:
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
                self.move_to(q, report)
                if report.ok:
                    self.cell.step(self.READ_S)
                    return report
                report.ok, report.reason = True, None
        return report.fail("reader out of reach")

    # -- kr60_transfer -----------------------------------------------------------------------

    @_timed
    def transfer(self, compartment: str) -> MotionReport:
        """Carry the held case into ``compartment``: a planned move, then straight in (physics on).

        A vertically held case goes in from above when the compartment is open on top (to
        its centre), else from the front; a horizontally held case goes in from the front,
        pad facing into the unit, until its front face is just inside the opening. The case
        is turned about z by quarter turns to fit; it stops 1 cm above the compartment floor.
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
        for k, (case_rot, ext) in enumerate(self._orientations(held, box_now, comp, size)):
            too_tall = not comp.open_top and ext[2] > comp.size[2] - 0.02
            if np.any(ext[:2] > comp.size[:2] - 0.02) or too_tall:
                continue  # does not fit this way round (open-top: it may stand out)
            centre = comp.center.copy()
            centre[2] = comp.floor_z + ext[2] / 2 + 0.01
            from_top = held.mode is GraspMode.VERTICAL and comp.open_top
            if from_top:
                rise = comp.wall_top + 0.05 - (centre[2] - ext[2] / 2)
                pre_offset = np.array([0.0, 0.0, rise])
            else:
                # pushed in from the front, its front face just inside the opening: the
                # wrist stands only 12 cm behind the pad, close under the shelf above
                inset = comp.size[1] / 2 - self.FRONT_INSET - ext[1] / 2
                centre -= comp.inward * inset
                pre_offset = -comp.inward * (ext[1] + 0.07)
            place = Pose(case_rot, centre) @ held.tcp_to_box.inverse()
            pre = place.translated(pre_offset)
            for q_place in self._ik_answers(place, frame, q_now, self.seed + 31 * k):
                q_pre = self.kr60.ik(pre, frame, q0=q_place, axis_free=False, restarts=0)
                if q_pre is None or self.scene.in_collision(q_pre):
                    continue
                line = self.kr60.cartesian_path(q_pre, frame, place)
                if line is None or not self.scene.path_free(line):
                    continue
                self.move_to(q_pre, report)
                if not report.ok:
                    report.ok, report.reason = True, None
                    continue
                self._run(report, self._fine(line), physics=True)
                self._insert = line
                return report
        return report.fail(f"cannot place in {compartment}")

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

    @_timed
    def release(self) -> MotionReport:
        """Suction off, let the case settle, and back out the way the case came in."""
        report = MotionReport(True)
        if self.cell.held is None:
            return report.fail("nothing held")
        self.cell.release()
        self.scene.clear_held()
        self.cell.step(self.SUCTION_S)
        self.cell.settle(max_s=1.5)
        if self._insert is not None:
            self._run(report, self._fine(self._insert[::-1]), physics=False)
            self._insert = None
        return report

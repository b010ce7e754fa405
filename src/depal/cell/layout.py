"""The cell file (``robots/cell.json``) as models: pallet, trolleys, shelf, reader, camera.

:class:`CellLayout` is what a site edits to describe its cell; :class:`Compartment` is the
free inner volume of one trolley or shelf compartment, where cases are stored. Pure data
and geometry: no simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from depal.cell.frames import rot_z
from depal.errors import DataError, read_json

__all__ = [
    "ROBOTS_DIR",
    "CameraSpec",
    "CellBounds",
    "CellLayout",
    "Compartment",
    "GripperSpec",
    "PalletSpec",
    "PedestalSpec",
    "ReaderSpec",
    "RobotSpec",
    "StorageSpec",
    "load_layout",
]


ROBOTS_DIR = Path(str(files("depal").joinpath("robots")))
"""The packaged ``robots/`` folder (``src/depal/robots/``; the checkout's top-level ``robots/``
links to it): the URDF and the cell layout are data, not code (``depal paths robots``)."""

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]

PANEL = 0.03
"""Thickness (m) of shelf plates."""
WALL = 0.02
"""Thickness (m) of side walls, back walls and dividers."""




class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PedestalSpec(_Spec):
    center: Vec3
    size: Vec3


class RobotSpec(_Spec):
    urdf: str
    pedestal: PedestalSpec
    home: tuple[float, float, float, float, float, float]
    payload_kg: float = Field(default=60.0, gt=0.0, le=1000.0)
    """What the arm may carry at its flange: the gripper and the case together."""
    force_guard_n: float = Field(default=800.0, gt=0.0, le=100000.0)
    """The arm's collision detection in moves near cases (lift, insert, put back): a
    contact force above this on the arm or the held case stops the move."""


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
    unreachable: list[int] = Field(
        default_factory=list,
        description="compartment numbers the arm cannot fill: never used as a location")


class ReaderSpec(_Spec):
    """A scan window looking sideways: a label held facing it, within ``range`` of it and
    inside the window's extent, is read."""

    id: str
    center: Vec2
    window_z: float
    """Height of the window's centre."""
    window: Vec2
    """Width and height of the window (m)."""
    range: Vec2
    """Nearest and farthest a label may be from the window (m)."""
    facing: Vec2 | None = None
    """The direction (x, y) the window looks; None: toward the robot's base."""
    dwell_s: float = Field(default=0.2, ge=0.0, le=10.0)
    """Seconds a face is held still before the window (a fixed-mount scanner decodes in
    tens of milliseconds; the rest lets the case stop swinging)."""

    @property
    def normal(self) -> np.ndarray:
        """Unit vector the window looks along (horizontal)."""
        d = np.array(self.facing if self.facing is not None
                     else (-self.center[0], -self.center[1]), dtype=float)
        return d / np.linalg.norm(d)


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
    depth_noise: float = Field(default=0.003, ge=0.0, le=0.1)
    """Depth noise σ (m) at 2 m; it grows with the square of the distance."""
    dropout: float = Field(default=0.01, ge=0.0, lt=1.0)
    """Share of depth pixels the sensor drops (no reading)."""


class GripperSpec(_Spec):
    """The suction gripper: how much each module's foam pad holds (defaults: a 160 mm
    square foam pad on cardboard at −60 kPa)."""

    pad: Vec2 = (0.16, 0.16)
    """Each module's pad, width × height (m)."""
    vacuum_kpa: float = Field(default=60.0, gt=0.0, le=100.0)
    """The vacuum under the pad (kPa below ambient)."""
    efficiency: float = Field(default=0.5, gt=0.0, le=1.0)
    """The share of vacuum × area a foam pad holds on cardboard (leaks, the foam's give)."""
    friction: float = Field(default=0.5, gt=0.0, le=1.5)
    """Pad on cardboard: what holds a load along the face (a side grasp's weight)."""
    body: Vec2 = (0.18, 0.18)
    """The gripper's own footprint (m): no pad is larger."""
    vacuum_s: float = Field(default=0.3, ge=0.0, le=10.0)
    """Seconds from the valve opening to a vacuum that holds; it opens 1 cm before contact."""
    vent_s: float = Field(default=0.1, ge=0.0, le=10.0)
    """Seconds a blow-off pulse takes to let go (the rest of the venting goes on while the
    arm retreats)."""

    @model_validator(mode="after")
    def _pad_fits(self) -> GripperSpec:
        if any(p <= 0 for p in self.pad):
            raise ValueError(f"pad: {self.pad[0]:g} × {self.pad[1]:g} m must be positive")
        if self.pad[0] > self.body[0] or self.pad[1] > self.body[1]:
            raise ValueError(f"pad: {self.pad[0]:g} × {self.pad[1]:g} m is larger than the "
                             f"gripper ({self.body[0]:g} × {self.body[1]:g} m)")
        return self


class CellBounds(_Spec):
    x: Vec2
    y: Vec2


class ComputeSpec(_Spec):
    """What the cell's computer takes per unit of work: its thinking as simulated time.

    Defaults measured on a 2-core x86-64 machine by ``benchmarks/bench_compute.py``
    (least squares over the work of three whole runs); set them for a faster computer.
    """

    check_s: float = Field(default=3.0e-5, ge=0.0, le=1.0)
    """One collision check of the arm (and the held case) in the planning scene."""
    ik_step_s: float = Field(default=3.5e-5, ge=0.0, le=1.0)
    """One iteration of the IK solver."""
    frame_s: float = Field(default=0.024, ge=0.0, le=10.0)
    """Rendering and segmenting one camera frame."""
    pixel_s: float = Field(default=7.3e-6, ge=0.0, le=1.0)
    """Fitting one pixel of a segment (back-projection, plane, rectangle)."""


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
    extra_cameras: list[CameraSpec] = Field(default_factory=list)
    """More cameras looking at the pallet (across it from the robot, say): vision fuses
    their frames with the main camera's, and sees the sides and tops it cannot."""
    gripper: GripperSpec = GripperSpec()
    compute: ComputeSpec = ComputeSpec()
    exception_location: str = Field(
        description="where a case goes whose barcode names no product (a reachable compartment)")
    source: Path | None = Field(default=None, exclude=True)

    @model_validator(mode="after")
    def _locations_exist(self) -> CellLayout:
        comps = self.compartments()
        for unit in self.storage:
            numbers = {int(c.rpartition("/")[2]) for c in comps if c.startswith(unit.id + "/")}
            for n in unit.unreachable:
                if n not in numbers:
                    raise ValueError(f"{unit.id}: unreachable compartment {n} does not exist "
                                     f"(it has {min(numbers)}..{max(numbers)})")
        if self.exception_location not in comps:
            raise ValueError(f"exception_location {self.exception_location!r} is no compartment "
                             f"of this cell (one of {', '.join(comps)})")
        if self.exception_location not in self.locations():
            raise ValueError(f"exception_location {self.exception_location!r} is marked "
                             "unreachable")
        return self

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

    def locations(self) -> dict[str, Compartment]:
        """The compartments cases may be stored in: all but those marked unreachable."""
        out: dict[str, Compartment] = {}
        for unit in self.storage:
            skip = {f"{unit.id}/{n}" for n in unit.unreachable}
            for comp in _unit_compartments(unit, self.floor_z):
                if comp.id not in skip:
                    out[comp.id] = comp
        return out

    def under(self, x: float, y: float) -> str:
        """What stands under a point of the floor plan: a storage unit's id, ``the
        pallet`` or ``the floor`` (where a case let go there falls)."""
        for unit in self.storage:
            c, s = math.cos(unit.yaw), math.sin(unit.yaw)
            dx, dy = x - unit.center[0], y - unit.center[1]
            u, v = c * dx + s * dy, -s * dx + c * dy
            if abs(u) <= unit.size[0] / 2 and abs(v) <= unit.size[1] / 2:
                return unit.id
        (px, py, _), (sx, sy, _) = self.pallet.center, self.pallet.size
        if abs(x - px) <= sx / 2 and abs(y - py) <= sy / 2:
            return "the pallet"
        return "the floor"

    def unit_of(self, location: str) -> StorageSpec:
        """The trolley or shelf a compartment belongs to (a trolley is exchanged whole)."""
        unit = location.partition("/")[0]
        return next(s for s in self.storage if s.id == unit)


def load_layout(path: str | Path | None = None) -> CellLayout:
    """Read a cell layout (default ``robots/cell.json``); :class:`DataError` says what is wrong."""
    src = Path(path) if path is not None else ROBOTS_DIR / "cell.json"
    try:
        data = read_json(src)
    except DataError as exc:
        raise DataError(exc.format(str(src)).splitlines()) from None
    if not isinstance(data, dict):
        raise DataError(f"{src}: a cell layout is a JSON object")
    try:
        return CellLayout.model_validate({**data, "source": src})
    except ValidationError as exc:
        problems = []
        for error in exc.errors():
            where = ".".join(str(part) for part in error["loc"])
            message = str(error["msg"]).removeprefix("Value error, ")
            problems.append(f"{src}: {where + ': ' if where else ''}{message}")
        raise DataError(problems) from None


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

"""Where a pad takes a case, and whether the KR60 can: grasp targets and the reachability check.

:func:`grasp_poses` gives the pose on the top face (vertical module) or the front face
(horizontal module) and the pre-grasp standing off it. :class:`KR60GraspCheck` is
Algorithm 1's grasp check backed by the arm: the geometric rules first, then IK at the
grasp and pre-grasp, then collisions in a planning scene.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from depal.cell.frames import Pose, frame_with_z, rot_z
from depal.cell.kinematics import CONTACT_GAP, KR60, STANDOFF, TCP_FRAMES
from depal.cell.planning import CollisionScene, box_pose, planning_scene
from depal.cell.tilted import TiltedTop
from depal.selection.cases import Box, GraspMode
from depal.selection.graph import DependencyGraph

__all__ = [
    "GraspSolution",
    "GraspTarget",
    "KR60GraspCheck",
    "box_faces",
    "front_face",
    "grasp_poses",
    "kr60_grasp_check",
]


# -- grasp targets ---------------------------------------------------------------------------


def box_faces(box: Box) -> dict[str, tuple[np.ndarray, np.ndarray, tuple[float, float]]]:
    """The box's faces: name → (centre, outward normal, (half width, half height)).

    Names are in the box frame (``+x``, ``-x``, ``+y``, ``-y``, ``top``, ``bottom``); yaw
    turns them into the robot frame.
    """
    c = np.asarray(box.center, dtype=float)
    hx, hy, hz = (s / 2 for s in box.size)
    rot = rot_z(box.yaw)
    ex, ey = rot[:, 0], rot[:, 1]
    ez = np.array([0.0, 0.0, 1.0])
    return {
        "+x": (c + hx * ex, ex, (hy, hz)),
        "-x": (c - hx * ex, -ex, (hy, hz)),
        "+y": (c + hy * ey, ey, (hx, hz)),
        "-y": (c - hy * ey, -ey, (hx, hz)),
        "top": (c + hz * ez, ez, (hx, hy)),
        "bottom": (c - hz * ez, -ez, (hx, hy)),
    }


def front_face(box: Box) -> str:
    """The side face that looks most towards the robot (smallest normal x): the −x face at yaw 0."""
    faces = box_faces(box)
    return min(("+x", "-x", "+y", "-y"), key=lambda k: (float(faces[k][1][0]), k))


@dataclass(frozen=True, slots=True)
class GraspTarget:
    """Where a pad goes to take a box: the grasp pose, the pre-grasp, and the frame to move."""

    mode: GraspMode
    frame: str
    """The URDF frame that must reach ``grasp`` (``tcp_vertical`` or ``tcp_horizontal``)."""
    face: str
    grasp: Pose
    """On the face centre (``CONTACT_GAP`` off it), z axis into the face."""
    pregrasp: Pose
    """``STANDOFF`` back along the approach direction: where planned motions end."""

    @property
    def approach(self) -> np.ndarray:
        return self.grasp.rotation[:, 2]


def grasp_poses(box: Box, mode: GraspMode | str, standoff: float = STANDOFF,
                tilted: TiltedTop | None = None) -> GraspTarget:
    """The grasp target of ``box`` in ``mode``.

    Vertical: the top face's centre, pad normal down (along the face's normal when the
    case lies ``tilted``). Horizontal: the front face's centre (the −x face at yaw 0, the
    one toward the robot), pad normal into it (+x at yaw 0). The spin about the normal is
    a preference (x along the box's x for vertical grasps; for horizontal ones x up, which
    points the flange down); the IK may turn it.
    """
    mode = GraspMode(mode)
    if mode is GraspMode.VERTICAL and tilted is not None:
        approach = -tilted.normal
        grasp = Pose(frame_with_z(approach, tilted.axis), tilted.centre - CONTACT_GAP * approach)
        return GraspTarget(mode, TCP_FRAMES[mode], "top", grasp,
                           grasp.translated(-standoff * approach))
    faces = box_faces(box)
    if mode is GraspMode.VERTICAL:
        face = "top"
        centre, normal, _ = faces[face]
        hint = rot_z(box.yaw)[:, 0]
    else:
        face = front_face(box)
        centre, normal, _ = faces[face]
        hint = np.array([0.0, 0.0, 1.0])  # tcp_horizontal x up: the flange points down
    approach = -normal
    rot = frame_with_z(approach, hint)
    grasp = Pose(rot, centre - CONTACT_GAP * approach)
    return GraspTarget(mode, TCP_FRAMES[mode], face, grasp, grasp.translated(-standoff * approach))


# -- reachability as a GraspCheck -------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class GraspSolution:
    """A reachable, collision-free grasp: the configurations at the pre-grasp and on the face."""

    target: GraspTarget
    q_pregrasp: np.ndarray
    q_grasp: np.ndarray


class KR60GraspCheck:
    """A :class:`~depal.selection.grasping.GraspCheck` backed by the arm: geometry, IK, collisions.

    It first asks :func:`~depal.selection.grasping.geometric_grasp`'s questions (never a
    supporting box; vertical when nothing covers the top, horizontal when nothing is in
    front), then for each allowed mode, vertical first, looks for an IK solution at the
    grasp and pre-grasp poses whose arm collides with nothing in ``scene`` (the other boxes
    are copied into it; the box itself may touch the pad) and whose joint move between them
    is clean.
    """

    def __init__(
        self,
        robot: KR60 | None = None,
        scene: CollisionScene | None = None,
        *,
        seed: int = 0,
        restarts: int = 10,
        attempts: int = 8,
        q_ref: Sequence[float] | None = None,
    ) -> None:
        self.robot = robot or KR60()
        self.attempts = attempts
        self._scene = scene
        self.seed = seed
        self.restarts = restarts
        self.q_ref = None if q_ref is None else np.asarray(q_ref, dtype=float)
        self.tilted: Mapping[str, TiltedTop] = {}
        """Cases lying tilted, by their top face (set it to the knowledge's): the vertical
        pad takes that face, and nothing takes them from the side."""

    @property
    def scene(self) -> CollisionScene:
        if self._scene is None:
            self._scene = planning_scene(robot=self.robot)
        return self._scene

    def _set_boxes(self, boxes: Sequence[Box]) -> None:
        """The scene's cases: each as perceived, a tilted one as its top face says."""
        specs = {}
        for b in boxes:
            tilted = self.tilted.get(b.id)
            specs[b.id] = (b.size, *box_pose(b)) if tilted is None else tilted.spec()
        self.scene.set_bodies(specs)

    def modes(self, box: Box, graph: DependencyGraph) -> list[GraspMode]:
        """The modes the geometry allows, preferred first."""
        if graph.supports_another(box.id):
            return []
        out = []
        if not graph.covered_from_above(box.id):
            out.append(GraspMode.VERTICAL)
        if not graph.occluded(box.id) and box.id not in self.tilted:
            out.append(GraspMode.HORIZONTAL)
        return out

    def solve(
        self,
        box: Box,
        mode: GraspMode,
        boxes: Sequence[Box] | None = None,
        q_ref: Sequence[float] | None = None,
    ) -> GraspSolution | None:
        """IK + collision check for one mode, first IK seed ``q_ref`` (the arm now).

        ``boxes``, when given, become the scene's cases; otherwise the scene is used as is.
        """
        scene = self.scene
        if boxes is not None:
            self._set_boxes(boxes)
        target = grasp_poses(box, mode, tilted=self.tilted.get(box.id))
        if q_ref is None:
            q_ref = self.q_ref if self.q_ref is not None else scene.home
        robot, frame = self.robot, target.frame
        seed = self.seed + (zlib.crc32(f"{box.id}/{mode}".encode()) & 0xFFFF)
        first = robot.ik(target.grasp, frame, q0=q_ref, seed=seed, restarts=self.restarts)
        if first is None:
            return None  # the 5-D task failed from every start: out of reach
        ignore = scene.box_bodies([box.id])
        for q_g in self._candidates(target, first, q_ref, seed):
            if scene.in_collision(q_g, ignore=ignore):
                continue
            # keep the spin the IK reached for the pre-grasp and the straight approach, so
            # that they are pure translations
            reached = robot.fk(q_g, frame).rotation
            actual = replace(
                target,
                grasp=Pose(reached, target.grasp.translation),
                pregrasp=Pose(reached, target.pregrasp.translation),
            )
            q_p = robot.ik(actual.pregrasp, frame, q0=q_g, axis_free=False, restarts=0)
            if q_p is None or scene.in_collision(q_p):
                continue
            if not scene.motion_free(q_p, q_g, ignore=ignore):
                continue
            return GraspSolution(actual, q_p, q_g)
        return None

    def _candidates(
        self, target: GraspTarget, first: np.ndarray, q_ref: Sequence[float], seed: int
    ) -> Iterator[np.ndarray]:
        """IK answers to try, preferred first.

        The pad's spin decides what the wrist hits: first the four quarter turns of the
        target frame (box-aligned for vertical grasps, the one nearest the arm first;
        flange down first for horizontal ones), then the 5-D answer found, then more 5-D
        answers from other random starts.
        """
        robot, frame = self.robot, target.frame
        spins = []
        for k, spin in enumerate((0.0, math.pi / 2, -math.pi / 2, math.pi)):
            pose = Pose(target.grasp.rotation @ rot_z(spin), target.grasp.translation)
            q = robot.ik(pose, frame, q0=q_ref, axis_free=False, seed=seed + k, restarts=3)
            if q is not None:
                spins.append(q)
        if target.mode is GraspMode.VERTICAL:
            # the spin the arm reaches soonest first: the wrist turns no more than it must
            # (a side grasp keeps the flange down first: it is what places in a compartment)
            spins.sort(key=lambda q: robot.travel_time(q_ref, q))
        yield from spins
        yield first
        for k in range(1, self.attempts):
            q = robot.ik(target.grasp, frame, near=q_ref, seed=seed + 7919 * k,
                         restarts=self.restarts)
            if q is not None:
                yield q

    def __call__(self, box: Box, boxes: Sequence[Box], graph: DependencyGraph) -> GraspMode | None:
        return next(self.feasible(box, boxes, graph), None)

    def feasible(self, box: Box, boxes: Sequence[Box], graph: DependencyGraph
                 ) -> Iterator[GraspMode]:
        """Every mode the arm can take ``box`` in, preferred first (the next is solved only
        when asked for: the caller may find the first one has no place for the case)."""
        modes = self.modes(box, graph)
        if not modes:
            return
        self._set_boxes(boxes)
        for mode in modes:
            if self.solve(box, mode) is not None:
                yield mode


_DEFAULT_CHECK: KR60GraspCheck | None = None


def kr60_grasp_check(box: Box, boxes: Sequence[Box], graph: DependencyGraph) -> GraspMode | None:
    """:class:`KR60GraspCheck` on the default cell (``robots/cell.json``), built on first use."""
    global _DEFAULT_CHECK
    if _DEFAULT_CHECK is None:
        _DEFAULT_CHECK = KR60GraspCheck()
    return _DEFAULT_CHECK(box, boxes, graph)

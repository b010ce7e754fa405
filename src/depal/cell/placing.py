"""Where and how the arm puts a case into a compartment: spots, upright turns, arm poses.

:class:`PlacePlanner` answers before the lift whether a case as perceived has a place in
its location (:meth:`~PlacePlanner.place_for`), whether a compartment can take a case at
all (:meth:`~PlacePlanner.can_reach`), and gives the transfer its ways in, best first
(:meth:`~PlacePlanner.options`): a free spot (:mod:`depal.cell.placement`), the case
turned upright to fit, IK answers at the place and the pre-place, a collision-free
straight line in. It plans; :class:`~depal.cell.robot.CellRobot` drives.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from depal.cell.frames import Pose, rot_z
from depal.cell.grasps import KR60GraspCheck, grasp_poses
from depal.cell.kinematics import KR60, TCP_FRAMES
from depal.cell.knowledge import Knowledge
from depal.cell.layout import Compartment
from depal.cell.placement import facing_the_reader, place_spots, upright_orientations
from depal.cell.planning import CollisionScene
from depal.cell.world import Cell
from depal.selection.cases import Box, GraspMode

__all__ = ["FRONT_INSET", "PlacePlanner"]

FRONT_INSET = 0.02
"""How far (m) a case placed from the front goes past the opening."""


class PlacePlanner:
    """The placing half of the arm's planning, over the robot's own scene and IK."""

    def __init__(
        self, cell: Cell, kr60: KR60, scene: CollisionScene, grasps: KR60GraspCheck,
        knowledge: Knowledge, *, seed: int, sync: Callable[[], None],
    ) -> None:
        self.cell = cell
        self.kr60 = kr60
        self.scene = scene
        self.grasps = grasps
        self.knowledge = knowledge
        self.seed = seed
        self.sync = sync
        """Brings the scene up to date with the cell (the robot's)."""

    def options(
        self, mode: GraspMode, tcp_to_box: Pose, box_now: Pose, size: np.ndarray,
        comp: Compartment, box_id: str,
    ) -> Iterator[tuple[np.ndarray, np.ndarray] | None]:
        """Ways to put a case held so into ``comp``, best first: (pre-place configuration,
        the straight line in). ``None`` marks each spot the case fits before its ways."""
        frame = TCP_FRAMES[mode]
        q_now = self.cell.arm()
        from_top = mode is GraspMode.VERTICAL and comp.open_top
        around = [self.knowledge.corners(b) for b in self.knowledge.ids() if b != box_id]
        for k, (case_rot, ext) in enumerate(upright_orientations(mode, tcp_to_box, box_now, comp,
                                                                  size)):
            spots = place_spots(comp, ext, around, from_top=from_top,
                                front_inset=FRONT_INSET)
            for s, (centre, clear_z) in enumerate(spots):
                yield None
                if from_top:
                    rise = max(0.1, clear_z + 0.05 - (centre[2] - ext[2] / 2))
                    pre_offset = np.array([0.0, 0.0, rise])
                else:
                    # pushed in from the front: the wrist stands only 12 cm behind the pad,
                    # close under the shelf above
                    pre_offset = -comp.inward * (ext[1] + 0.07)
                place = Pose(case_rot, centre) @ tcp_to_box.inverse()
                pre = place.translated(pre_offset)
                seed = self.seed + 31 * k + 1009 * s
                for q_place in self.ik_answers(place, frame, q_now, seed):
                    q_pre = self.kr60.ik(pre, frame, q0=q_place, axis_free=False, restarts=0)
                    if q_pre is None or self.scene.in_collision(q_pre):
                        continue
                    line = self.kr60.cartesian_path(q_pre, frame, place)
                    if line is None or not self.scene.path_free(line):
                        continue
                    yield q_pre, line

    def can_reach(self, compartment: str) -> bool:
        """Whether the arm can put a reference case (30 × 30 × 20 cm, taken from the
        pallet's front) into the empty ``compartment`` in some grasp mode."""
        comp = self.cell.compartments[compartment]
        pallet = self.cell.layout.pallet
        centre = np.array([pallet.center[0] - pallet.size[0] / 2 + 0.15, pallet.center[1], 0.1])
        size = np.array([0.3, 0.3, 0.2])
        box_pose = Pose(np.eye(3), centre)
        for mode in GraspMode:
            ref = Box(id="reference", size=(0.3, 0.3, 0.2), center=tuple(centre))
            tcp_to_box = grasp_poses(ref, mode).grasp.inverse() @ box_pose
            for option in self.options(mode, tcp_to_box, box_pose, size, comp, ""):
                if option is not None:
                    return True
        return False

    def place_for(self, box: Box, mode: GraspMode | str, compartment: str) -> str | None:
        """Before the lift: whether ``box`` (as perceived), taken in ``mode``, can be put into
        ``compartment`` — a free spot and an arm pose to go in by. None when it can, else why.

        The grasp is the one the approach would make, and the case is checked as if held so
        (the free motion to the compartment is planned after the lift).
        """
        comp = self.cell.compartments.get(compartment)
        if comp is None:
            return f"no compartment {compartment}"
        mode = GraspMode(mode)
        if self.cell.held is not None:
            return "holding a case already"
        self.sync()
        sol = self.grasps.solve(box, mode, q_ref=self.cell.arm())
        if sol is None:
            return "no reachable collision-free grasp"
        box, tcp = self.knowledge.as_held(box, sol.target.grasp, mode)  # a tilted one levelled
        box_pose = Pose(rot_z(box.yaw), np.asarray(box.center, dtype=float))
        tcp_to_box = tcp.inverse() @ box_pose
        self.scene.set_held(box.size, TCP_FRAMES[mode],
                            (tcp_to_box.translation, tcp_to_box.quaternion))
        fitted = False
        try:
            for option in self.options(mode, tcp_to_box, box_pose, np.array(box.size), comp,
                                       box.id):
                if option is not None:
                    return None
                fitted = True
        finally:
            self.scene.clear_held()
        return f"no room for the case in {compartment}" if not fitted else (
            f"cannot place in {compartment}")

    def reader_face(self, shown: Sequence[int], seed: int) -> int | None:
        """The held case's side face (0–3: its −x, −y, +x, +y) to show the reader next, or
        None when all were shown. The face vision saw the label on (not decoded) first;
        faces it saw without a label last (it may have misjudged one); among the rest,
        the one the arm reaches soonest, the wrist kept away from the ends of its range."""
        held = self.knowledge.held
        if held is None:
            return None
        bare = [np.asarray(n) for n in held.bare]
        normals = {0: (-1.0, 0.0, 0.0), 1: (0.0, -1.0, 0.0), 2: (1.0, 0.0, 0.0),
                   3: (0.0, 1.0, 0.0)}
        left = [k for k in range(4) if k not in shown]
        if held.label is not None:  # vision saw the label there, and could not decode it
            there = [k for k in left if float(np.dot(held.label, normals[k])) > 0.95]
            if there:
                return there[0]
        unseen = [k for k in left if not any(float(n @ normals[k]) > 0.95 for n in bare)]
        todo = unseen or left
        if len(todo) <= 1:
            return todo[0] if todo else None
        frame = TCP_FRAMES[held.mode]
        q_now = self.cell.arm()
        tcp_now = self.kr60.fk(q_now, frame)
        believed = self.knowledge.held_at(tcp_now)

        def cost(k: int) -> float:
            case_rot, centre = facing_the_reader(believed.pose.rotation, believed.size, k,
                                                 self.cell.layout.reader)
            tcp = Pose(case_rot, centre) @ held.tcp_to_box.inverse()
            q = next(self.ik_answers(tcp, frame, q_now, seed + k, tries=1), None)
            if q is None:
                return math.inf
            return self.kr60.travel_time(q_now, q) + 0.1 * abs(float(q[5]))

        return min(todo, key=cost)

    def ik_answers(
        self, pose: Pose, frame: str, q_now: np.ndarray, seed: int, tries: int = 6
    ) -> Iterator[np.ndarray]:
        """Distinct collision-free 6-D IK answers for ``pose``: from the arm now, then random."""
        seen: list[np.ndarray] = []
        for k in range(tries):
            q = self.kr60.ik(pose, frame, q0=q_now if k == 0 else None, near=q_now,
                             axis_free=False,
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

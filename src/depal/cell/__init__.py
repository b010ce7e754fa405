"""The simulated KR60 cell: layout, kinematics, physics, planning, suction, perception, skills.

The modules import one way, each only from those before it:
``frames`` (poses), ``box_fit`` (cases from depth points) and ``timing`` (time-optimal
timing of joint paths) → ``layout`` (the cell file) and ``knowledge`` (what the cell
believes) → ``kinematics`` (Pinocchio), ``placement`` (free spots in a compartment) and
``compute`` (the cell computer's time) → ``scene`` (static PyBullet bodies) →
``planning`` (collision checks, OMPL) → ``world`` (the physics world), ``motion``
(what a skill reports) and ``escape`` (out of a collision) → ``grasps`` (grasp targets and
checks) and ``suction`` → ``perception`` (camera and vision) and ``placing`` (where and
how a case goes into a compartment) → ``robot`` (the arm's skills).

The names most used are importable from here (``from depal.cell import Cell, CellRobot``);
each is loaded on first use, so ``import depal.cell`` alone costs nothing.
"""

from __future__ import annotations

import importlib
from typing import Any

_HOMES = {
    "Pose": "frames",
    "CellLayout": "layout",
    "Compartment": "layout",
    "load_layout": "layout",
    "KR60": "kinematics",
    "CollisionScene": "planning",
    "JointPlanner": "planning",
    "Trajectory": "timing",
    "planning_scene": "planning",
    "time_parameterise": "timing",
    "Cell": "world",
    "KR60GraspCheck": "grasps",
    "grasp_poses": "grasps",
    "Perception": "perception",
    "VisionSystem": "perception",
    "CellRobot": "robot",
    "MotionReport": "motion",
    "Steps": "motion",
    "complete": "motion",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'depal.cell' has no attribute {name!r}")
    return getattr(importlib.import_module(f"depal.cell.{home}"), name)

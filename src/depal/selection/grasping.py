"""Graspability: can the gripper take this box now, and how? A pluggable check.

Algorithm 1 asks a :class:`GraspCheck` about boxes in score order until one answers
with a :class:`~depal.selection.cases.GraspMode`. The default, :func:`geometric_grasp`,
looks only at the boxes; a kinematic check (KR60 reachability, collision-free approach)
has the same signature and can wrap it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

from depal.selection.cases import GraspMode

if TYPE_CHECKING:
    from depal.selection.cases import Box
    from depal.selection.graph import DependencyGraph

__all__ = ["GraspCheck", "geometric_grasp"]


class GraspCheck(Protocol):
    """Returns how ``box`` can be grasped among ``boxes`` (G built over them), or None."""

    def __call__(
        self, box: Box, boxes: Sequence[Box], graph: DependencyGraph
    ) -> GraspMode | None: ...


def geometric_grasp(box: Box, boxes: Sequence[Box], graph: DependencyGraph) -> GraspMode | None:
    """Free approach from above, else from the front (−x); never a box that supports another.

    Vertical is preferred: its suction module takes the top face and needs no side clearance.
    """
    if graph.supports_another(box.id):
        return None
    if not graph.covered_from_above(box.id):
        return GraspMode.VERTICAL
    if not graph.occluded(box.id):
        return GraspMode.HORIZONTAL
    return None

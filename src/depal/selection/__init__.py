"""The paper's box selection (its §II-C), pure: no simulator, IK or planner is imported.

``cases`` (boxes, requests) and ``pallet`` (a load, checked by ``validation``) are the
data; ``geometry`` and ``graph`` build the dependency graph G; ``scores`` holds h, l and
s; ``algorithm1`` is Algorithm 1 and what it returns; ``grasping`` is the grasp-check
protocol it asks (the cell plugs in its arm); ``generator`` makes random pallets and
``stability`` measures the pillars a removal order leaves.
"""

from depal.selection.algorithm1 import (
    BoxScore,
    SelectionJSON,
    SelectionResult,
    score_order,
    select,
)
from depal.selection.cases import Box, GraspMode, Request, make_requests
from depal.selection.generator import PalletSpec, generate_pallet
from depal.selection.graph import DependencyGraph, build_graph
from depal.selection.grasping import GraspCheck, geometric_grasp
from depal.selection.pallet import Pallet, load_pallet, parse_pallet
from depal.selection.scores import combined_score, position_priority, request_priority
from depal.selection.stability import PillarCounter

__all__ = [
    "Box",
    "BoxScore",
    "DependencyGraph",
    "GraspCheck",
    "GraspMode",
    "Pallet",
    "PalletSpec",
    "PillarCounter",
    "Request",
    "SelectionJSON",
    "SelectionResult",
    "build_graph",
    "combined_score",
    "generate_pallet",
    "geometric_grasp",
    "load_pallet",
    "make_requests",
    "parse_pallet",
    "position_priority",
    "request_priority",
    "score_order",
    "select",
]

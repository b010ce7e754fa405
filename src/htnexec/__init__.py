"""htnexec: an HTN-like executive with live annotated trees.

Tasks are written as the paper's ``schema(task(X), <(subtask, precondition), ...>,
postcondition).`` predicates, allocated at run time as trees whose nodes are kept
enabled / disabled / accomplished against a world, and executed by dispatching
concrete primitives to pluggable backends. Nothing here knows about robots.
"""

from .backends import Backend, Context, PrimitiveSpec, primitive
from .clock import SimClock, WallClock
from .errors import (
    BackendError,
    ConfigurationError,
    Diagnostic,
    ExecutionError,
    HtnError,
    SchemaError,
    SchemaSemanticError,
    SchemaSyntaxError,
    TaskError,
    WorldError,
)
from .events import Event, EventKind, EventRecorder
from .executive import Executive, RunResult
from .repository import Repository
from .tree import Node, NodeState, Tree
from .world import World

__all__ = [
    "Backend",
    "BackendError",
    "ConfigurationError",
    "Context",
    "Diagnostic",
    "Event",
    "EventKind",
    "EventRecorder",
    "ExecutionError",
    "Executive",
    "HtnError",
    "Node",
    "NodeState",
    "PrimitiveSpec",
    "Repository",
    "RunResult",
    "SchemaError",
    "SchemaSemanticError",
    "SchemaSyntaxError",
    "SimClock",
    "TaskError",
    "Tree",
    "WallClock",
    "World",
    "WorldError",
    "primitive",
]
__version__ = "0.1.0"

"""depal: the depalletizing plugin of htnexec — the paper's box selection, the KR60 cell,
the logistics link, the case studies.

The package is laid out by part of the system:

- ``depal.selection`` — the box selection, pure (no simulator): cases, pallets, graph G,
  scores, Algorithm 1, grasp-check protocol, pallet generator, stability;
- ``depal.cell`` — the simulated KR60 cell (PyBullet, Pinocchio, OMPL), in layers;
- ``depal.logistics`` — the database of products, manifest, requests and store log;
- ``depal.primitives`` (the store task's backend), ``depal.depalletizer`` (Algorithm 1
  as a primitive) and ``depal.run`` (the main job, ``depal run``);
- ``depal.experiments`` — the paper's case studies, plots and reports;
- ``depal.cli`` — the ``depal`` command.

The names most used are importable from here (``from depal import Box, select``); each is
loaded on first use, so ``import depal`` alone loads nothing heavy.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_HOMES = {
    **dict.fromkeys(
        ("Box", "GraspMode", "Request", "make_requests"), "depal.selection.cases"),
    **dict.fromkeys(("Pallet", "load_pallet", "parse_pallet"), "depal.selection.pallet"),
    **dict.fromkeys(("SelectionResult", "select"), "depal.selection.algorithm1"),
    **dict.fromkeys(("DependencyGraph", "build_graph"), "depal.selection.graph"),
    **dict.fromkeys(("PalletSpec", "generate_pallet"), "depal.selection.generator"),
    **dict.fromkeys(("DataError", "DepalError"), "depal.errors"),
    **dict.fromkeys(("LogisticsDB", "LogisticsError"), "depal.logistics.database"),
    **dict.fromkeys(("Cell", ), "depal.cell.world"),
    **dict.fromkeys(("CellRobot", ), "depal.cell.robot"),
    **dict.fromkeys(("load_layout", ), "depal.cell.layout"),
    **dict.fromkeys(("KR60Backend", ), "depal.primitives"),
    **dict.fromkeys(
        ("DepalletizingRun", "RunConfig", "RunSummary", "ScheduledRequest"),
        "depal.run"),
    **dict.fromkeys(("run_table1",), "depal.experiments.table1"),
    **dict.fromkeys(("run_case2",), "depal.experiments.case2"),
}

__all__ = ["__version__", *sorted(_HOMES)]


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'depal' has no attribute {name!r}")
    return getattr(importlib.import_module(home), name)


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOMES})

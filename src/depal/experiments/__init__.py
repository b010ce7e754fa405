"""The paper's case studies as reproducible, seeded experiments, with their plots and reports.

``episode`` (one pallet to the end in each modality, the storing engines), ``table1``
(case study 1), ``case2`` (case study 2), ``case2_physics`` (case study 2 in the simulated
cell), ``stability`` (the strategies against what they leave standing, with
``load_physics``), ``executive_engine`` (the same episodes driven through htnexec and the
task files), ``plots`` and ``report``. Importing the package loads no simulator.
"""

from depal.experiments.case2 import Case2Result, run_case2
from depal.experiments.case2_physics import Case2PhysicsResult, run_case2_physics
from depal.experiments.episode import (
    DirectEngine,
    EpisodeResult,
    Modality,
    RequestSpec,
    StoringEngine,
    run_episode,
)
from depal.experiments.stability import StabilityResult, run_stability
from depal.experiments.table1 import PAPER_TABLE1, Table1Result, run_table1

__all__ = [
    "PAPER_TABLE1",
    "Case2PhysicsResult",
    "Case2Result",
    "DirectEngine",
    "EpisodeResult",
    "Modality",
    "RequestSpec",
    "StabilityResult",
    "StoringEngine",
    "Table1Result",
    "run_case2",
    "run_case2_physics",
    "run_episode",
    "run_stability",
    "run_table1",
]

"""The paper's case studies as reproducible, seeded experiments, with their plots and reports.

``episode`` (one pallet to the end in each modality, the storing engines), ``table1``
(case study 1), ``case2`` (case study 2), ``executive_engine`` (the same episodes driven
through htnexec and the task files), ``plots`` and ``report``.
"""

from depal.experiments.case2 import Case2Result, run_case2
from depal.experiments.episode import (
    DirectEngine,
    EpisodeResult,
    Modality,
    RequestSpec,
    StoringEngine,
    run_episode,
)
from depal.experiments.table1 import PAPER_TABLE1, Table1Result, run_table1

__all__ = [
    "PAPER_TABLE1",
    "Case2Result",
    "DirectEngine",
    "EpisodeResult",
    "Modality",
    "RequestSpec",
    "StoringEngine",
    "Table1Result",
    "run_case2",
    "run_episode",
    "run_table1",
]

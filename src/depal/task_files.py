"""Where the store and select_box task files are found: the project's ``tasks/`` folder.

The main job and the case studies' executive engine both load them from here;
``DEPAL_TASKS`` points elsewhere (an installed wheel has no source tree).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["default_tasks"]


def default_tasks() -> Path:
    """The project's ``tasks/`` folder (store and select_box), next to ``src/``.

    ``DEPAL_TASKS`` points elsewhere (an installed wheel has no source tree).
    """
    env = os.environ.get("DEPAL_TASKS")
    path = Path(env) if env else Path(__file__).resolve().parents[2] / "tasks"
    if not path.is_dir():
        from htnexec import ConfigurationError

        raise ConfigurationError(
            f"task folder {path} not found: set DEPAL_TASKS to the folder holding store.schema"
        )
    return path

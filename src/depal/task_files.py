"""Where the store and select_box task files are found: the package's ``tasks/`` folder.

The main job and the case studies' executive engine both load them from here. They are
package data (``src/depal/tasks/``; the checkout's top-level ``tasks/`` is a link to it),
so an installed wheel finds them as an editable checkout does; ``DEPAL_TASKS`` points
elsewhere.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

__all__ = ["PACKAGED_TASKS", "default_tasks"]

PACKAGED_TASKS = Path(str(files("depal").joinpath("tasks")))
"""The task files shipped with depal (``depal paths tasks`` prints it)."""


def default_tasks() -> Path:
    """The task folder (store and select_box): ``DEPAL_TASKS`` if set, else the packaged one."""
    env = os.environ.get("DEPAL_TASKS")
    path = Path(env) if env else PACKAGED_TASKS
    if not path.is_dir():
        from htnexec import ConfigurationError

        raise ConfigurationError(
            f"task folder {path} not found: set DEPAL_TASKS to the folder holding store.schema"
        )
    return path

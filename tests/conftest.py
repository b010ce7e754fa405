from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"

os.environ.setdefault("NO_COLOR", "1")


@pytest.fixture
def tasks_dir() -> Path:
    return TASKS

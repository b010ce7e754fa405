"""The pytest plugin: task files are test items, and runs of them are fixtures.

Installed with htnexec (the ``pytest11`` entry point), so in any project:

- ``pytest FOLDER`` collects every ``.schema`` file as an item that runs
  ``htnexec check`` on it: a file with errors fails at its file and line, a clean
  one passes (turn it off with ``htnexec_check_schema = false`` in the ini file);
- the ``task_run`` fixture makes :class:`~htnexec.testing.TaskRun` objects (an
  executive over task files with a scripted backend, on the simulated clock) and
  closes them after the test.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from .repository import Repository
from .testing import TaskRun

__all__ = ["SchemaFile", "SchemaItem", "task_run"]


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addini("htnexec_check_schema", type="bool", default=True,
                  help="collect .schema files as tests that run `htnexec check` (htnexec)")
    parser.addini("htnexec_strict", type="bool", default=False,
                  help="warnings in .schema files fail their test too (htnexec)")


def pytest_collect_file(parent: pytest.Collector, file_path: Path) -> pytest.Collector | None:
    if file_path.suffix == ".schema" and parent.config.getini("htnexec_check_schema"):
        return SchemaFile.from_parent(parent, path=file_path)
    return None


class SchemaFile(pytest.File):
    """A task file: one item, ``check``."""

    def collect(self) -> Iterator[pytest.Item]:
        yield SchemaItem.from_parent(self, name="check")


class SchemaCheckFailed(Exception):
    """The diagnostics of a task file that does not check clean."""


class SchemaItem(pytest.Item):
    """``htnexec check`` on one file, as a test."""

    def runtest(self) -> None:
        repo = Repository.collect(self.path)
        strict = self.config.getini("htnexec_strict")
        bad = [d for d in repo.diagnostics if d.severity == "error" or strict]
        if bad:
            raise SchemaCheckFailed("\n".join(d.format(caret=True) for d in bad))

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException],
                     style: Any = None) -> str:
        if isinstance(excinfo.value, SchemaCheckFailed):
            return str(excinfo.value)
        return super().repr_failure(excinfo)

    def reportinfo(self) -> tuple[Path, int | None, str]:
        return self.path, None, f"htnexec check {self.path.name}"


@pytest.fixture
def task_run() -> Iterator[Any]:
    """``task_run(paths, script, world=..., ...)`` → a :class:`~htnexec.testing.TaskRun`."""
    made: list[TaskRun] = []

    def make(*args: Any, **kwargs: Any) -> TaskRun:
        run = TaskRun(*args, **kwargs)
        made.append(run)
        return run

    yield make
    for run in made:
        run.close()

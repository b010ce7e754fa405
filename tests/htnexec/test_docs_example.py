"""The complete backend example that opens docs/executive.md runs, and says what it says."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "executive.md"


def _first_python_block() -> str:
    match = re.search(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    assert match, "docs/executive.md has no python example"
    return match.group(1)


def test_the_backend_example_of_the_executive_page_runs_as_printed():
    code = _first_python_block()
    for needed in ("ctx.args", "ctx.world", "yield 1.5", "async def", "resources=",
                   "retries=", "preemptible=", "on_cancel=", "def sense("):
        assert needed in code, f"the example no longer shows {needed}"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(DOC), "exec"), {"__name__": "docs_example"})
    expected = re.search(r"^# (True .*)$", code, re.M)
    assert expected, "the example's expected output comment is missing"
    assert out.getvalue().strip() == expected.group(1)

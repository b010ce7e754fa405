"""Both commands explain themselves: help text on every option, and --version."""

from __future__ import annotations

import argparse
import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _options_without_help(parser: argparse.ArgumentParser, path: str) -> list[str]:
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                missing += _options_without_help(sub, f"{path} {name}")
        elif action.help is None:
            missing.append(f"{path} {'/'.join(action.option_strings) or action.dest}")
    return missing


@pytest.mark.parametrize("module", ["htnexec.cli", "depal.cli"])
def test_every_option_has_help_text(module):
    parser = importlib.import_module(module)._parser()
    assert _options_without_help(parser, parser.prog) == []


@pytest.mark.parametrize("command", ["htnexec", "depal"])
def test_version(command):
    proc = subprocess.run([sys.executable, "-m", f"{command}.cli" if command == "htnexec"
                           else command, "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and re.fullmatch(rf"{command} \d+\.\d+\.\d+\n", proc.stdout)


def test_docs_and_help_stand_alone():
    """No page, docstring or help text sends a user to a file outside this repository."""
    outside = re.compile(r"DESIGN\.md|STACK-NOTES|the brief|\.\./shared")
    files = [*ROOT.glob("docs/*.md"), ROOT / "README.md", *ROOT.glob("src/**/*.py")]
    hits = [f"{f.relative_to(ROOT)}:{n}" for f in files
            for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1)
            if outside.search(line)]
    assert hits == []

"""The figures are written (their content is looked at by people, in docs/results.md)."""

from __future__ import annotations

from pathlib import Path

from depal.cli import main

PNG = b"\x89PNG"


def test_priority_map(tmp_path: Path) -> None:
    out = tmp_path / "fig4.png"
    assert main(["plot", "priority", "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == PNG


def test_case2_and_table1_plots(tmp_path: Path) -> None:
    fig10, fig8 = tmp_path / "fig10.png", tmp_path / "fig8.png"
    assert main(["experiment", "case2", "--plot", str(fig10)]) == 0
    assert main(["experiment", "table1", "--runs", "1", "--plot", str(fig8)]) == 0
    assert fig10.read_bytes()[:4] == PNG and fig8.read_bytes()[:4] == PNG


def test_import_depal_does_not_import_matplotlib() -> None:
    import subprocess
    import sys

    code = "import sys, depal.cli, depal.selection, depal.experiments; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"

"""User strings (case ids, barcodes, file names, reasons) print as text, never as rich
markup or emoji codes: ``[/x]`` raised MarkupError, ``[bold red]b1[/]`` printed a red b1."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from rich.console import Console

from depal.cli import main
from depal.display import literal

SRC = Path(__file__).resolve().parents[2] / "src"
CLOSE = "[/x]"
STYLED = "[bold red]b1[/]"
EMOJI = ":thumbs_up:"


def case(box_id: str, y: float, **fields: object) -> dict:
    return {"id": box_id, "size": [0.3, 0.3, 0.2], "center": [1.2, y, 0.1], **fields}


@pytest.fixture
def pallet(tmp_path: Path) -> str:
    path = tmp_path / "[bold]PALLET.json"  # a file name cannot hold [/...]
    path.write_text(json.dumps({"boxes": [
        case(CLOSE, -0.4, barcode="[red]8001[/red]"),
        case(STYLED, 0.0),
        case(EMOJI, 0.4, barcode="8001234567804"),
    ]}))
    return str(path)


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_select_prints_ids_literally(capsys: pytest.CaptureFixture[str], pallet: str) -> None:
    code, out, err = run(capsys, "select", "--pallet", pallet, "--request", f"{STYLED}:0.5")
    assert (code, err) == (0, "")
    for text in (CLOSE, STYLED, EMOJI, f"{STYLED} (requested, p=0.5)"):
        assert text in out
    assert "👍" not in out
    assert "selected: " in out and " → " in out


def test_db_show_prints_ids_literally(
    capsys: pytest.CaptureFixture[str], pallet: str, tmp_path: Path
) -> None:
    db = str(tmp_path / "[dim]db.sqlite")
    assert run(capsys, "db", "init", "--db", db)[0] == 0
    code, out, err = run(capsys, "db", "import-manifest", pallet, "--db", db)
    assert code == 0 and CLOSE in err and STYLED in err
    assert run(capsys, "request", CLOSE, "--priority", "0.5", "--db", db)[0] == 0
    from depal.logistics.database import LogisticsDB

    with LogisticsDB(db) as opened:
        opened.record_stored(STYLED, "[red]8001[/red]", "trolley1/2", 12.0)
        opened.set_run(pallet=pallet)
    code, out, err = run(capsys, "db", "show", "--db", db)
    assert (code, err) == (0, "")
    for text in (db, CLOSE, STYLED, "[red]8001[/red]", f"{CLOSE}→?", EMOJI, pallet):
        assert text in out, text


def test_case2_and_generate_print_literally(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    line = tmp_path / "line.json"
    line.write_text(json.dumps({"boxes": [
        case("b1", -0.4), case(STYLED, 0.0), case(CLOSE, 0.4)]}))
    code, out, err = run(capsys, "experiment", "case2", "--pallet", str(line))
    assert (code, err) == (0, "")
    assert STYLED in out and CLOSE in out
    tex = tmp_path / "tex.json"  # matplotlib's mathtext would choke on an id like $\foo$
    tex.write_text(json.dumps({"boxes": [case("b1", -0.4), case("$\\foo$", 0.0)]}))
    plot = tmp_path / "fig10.png"
    code, _, err = run(capsys, "experiment", "case2", "--pallet", str(tex), "--plot", str(plot))
    assert (code, err) == (0, "") and plot.stat().st_size > 0
    out_file = str(tmp_path / "[bold]gen :thumbs_up:.json")
    code, out, _ = run(capsys, "generate", "--seed", "1", "--cases", "3", "--out", out_file)
    assert code == 0 and out.startswith(f"{out_file}: 3 boxes")


def test_the_run_summary_prints_ids_literally() -> None:
    from depal.cli.run import _Printer

    record = SimpleNamespace(id=STYLED, barcode="[red]x[/red]", target=CLOSE, grasp="vertical",
                             recognised_by=EMOJI, cycle_s=1.0, plan_s=0.1, attempts=1)
    summary = SimpleNamespace(
        per_box=[record], failed=[(CLOSE, f"blocked by {STYLED}")], sim_time_s=1.0,
        wall_time_s=1.0, stored=1, boxes=2, collapses=1, collapsed=[CLOSE], exchanges=[],
        speed=1.0, mean_cycle_s=1.0, stopped=f"stopped: {CLOSE}")
    buffer = io.StringIO()
    _Printer(Console(file=buffer, width=200, highlight=False)).summary(summary)  # type: ignore[arg-type]
    out = buffer.getvalue()
    for text in (STYLED, "[red]x[/red]", CLOSE, EMOJI, f"blocked by {STYLED}", "not stored",
                 f"({CLOSE})", f"stopped: {CLOSE}"):
        assert text in out, text


def test_depal_run_prints_ids_literally(tmp_path: Path) -> None:
    path = tmp_path / "PALLET.json"
    path.write_text(json.dumps({"boxes": [case(CLOSE, -0.2), case(STYLED, 0.2)]}))
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    done = subprocess.run([sys.executable, "-m", "depal.cli", "run", "--pallet", str(path)],
                          capture_output=True, text=True, env=env, timeout=600)
    assert "MarkupError" not in done.stderr and "Traceback" not in done.stderr
    assert CLOSE in done.stdout and STYLED in done.stdout


def test_literal_keeps_text_and_styles_only_what_is_asked() -> None:
    text = literal("box ", (STYLED, "bold"), f" {EMOJI}")
    assert text.plain == f"box {STYLED} {EMOJI}"
    buffer = io.StringIO()
    Console(file=buffer, force_terminal=True, color_system="standard").print(text)
    assert STYLED in buffer.getvalue() and "👍" not in buffer.getvalue()


def test_cases_whose_ids_are_not_plain_names_are_stored(tmp_path):
    """Ids with a dash or markup are quoted in the task (store("b-1")), not lost."""
    import json
    import subprocess
    import sys

    pallet = tmp_path / "p.json"
    subprocess.run([sys.executable, "-m", "depal", "generate", "--seed", "3", "--cases", "2",
                    "--out", str(pallet)], check=True, capture_output=True)
    data = json.loads(pallet.read_text())
    for box, new in zip(data["boxes"], ["b-1", "[/x]"], strict=True):
        box["id"] = new
    pallet.write_text(json.dumps(data))
    proc = subprocess.run([sys.executable, "-m", "depal", "run", "--pallet", str(pallet)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "stored 2 of 2 boxes" in proc.stdout and "[/x]" in proc.stdout

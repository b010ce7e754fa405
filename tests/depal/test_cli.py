"""The depal command: JSON contracts, people's output, exit codes, never a traceback."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from depal.cli import main

from .conftest import EXAMPLES

FIG5 = str(EXAMPLES / "fig5.json")


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_select_json_contract(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(
        capsys, "select", "--pallet", FIG5, "--request", "b4:0.8", "--w", "0.5", "--json"
    )
    assert code == 0
    data = json.loads(out)
    assert set(data) == {"w", "boxes", "edges", "order", "selected"}
    assert data["w"] == 0.5
    b4 = next(b for b in data["boxes"] if b["id"] == "b4")
    assert b4["l"] == 0.8
    assert b4["s"] == pytest.approx(0.5 * 0.8 + 0.5 * b4["h"])
    assert b4["graspable"] is False
    assert ["b4", "b6"] in data["edges"]
    assert data["order"][:4] == ["b7", "b6", "b5", "b4"]
    assert data["selected"] == "b7"


def test_select_for_people(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "select", "--pallet", FIG5, "--request", "b4:0.8")
    assert code == 0
    assert "b4 (requested, p=0.8)" in out
    assert "b4 → b6  (rest)" in out
    assert "selected: b7 (vertical grasp)" in out


def test_bad_pallet_is_one_line_per_problem(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    bad = tmp_path / "PALLET.json"
    bad.write_text(
        json.dumps(
            {
                "boxes": [
                    {"id": "b3", "size": [0.4, 0.3, 0], "center": [1, 0, 0.1]},
                    {"id": "b4", "size": [0.4, 0.3, 0.2], "center": [1, 0]},
                ]
            }
        )
    )
    code, out, err = run(capsys, "select", "--pallet", str(bad))
    assert code == 1 and out == ""
    assert err.splitlines() == [
        f"{bad}: box b3: size[2] must be > 0",
        f"{bad}: box b4: center must have 3 items",
    ]


def test_missing_file_and_bad_requests_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "select", "--pallet", "nope.json")
    assert code == 1 and err.startswith("nope.json: cannot read")
    code, _, err = run(capsys, "select", "--pallet", FIG5, "--request", "b9:0.5")
    assert (code, err) == (1, "request b9: box not on the pallet\n")
    code, _, err = run(capsys, "select", "--pallet", FIG5, "--request", "b1:1.5")
    assert (code, err) == (1, "request b1: priority 1.5 must be in [0, 1]\n")
    code, _, err = run(capsys, "select", "--pallet", FIG5, "--w", "2")
    assert (code, err) == (1, "w: 2.0 must be in [0, 1]\n")


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["select"],
        ["select", "--pallet", FIG5, "--request", "b1"],
        ["select", "--pallet", FIG5, "--request", "b1:high"],
        ["experiment", "table1", "--runs", "0"],
        ["experiment", "table1", "--weights", "a,b"],
        ["experiment", "case2", "--physics", "--speed", "0"],
        ["run", "--request", "b1"],
        ["run", "--request", "b1=2"],
        ["run", "--request", "b1=0.5@"],
        ["run", "--broker", "localhost:1883"],
        ["run", "--cell", "c1"],
        ["request", "b1", "--priority", "0.2", "--cell", "c1"],
        ["frobnicate"],
    ],
)
def test_usage_errors_exit_2(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    code, _, err = run(capsys, *argv)
    assert code == 2 and "Traceback" not in err and err


def test_schema_pallet(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "schema", "pallet")
    schema = json.loads(out)
    assert code == 0 and "boxes" in schema["properties"]
    box = schema["$defs"]["Box"]
    assert box["additionalProperties"] is False
    assert set(box["required"]) == {"id", "size", "center"}
    code, out, _ = run(capsys, "schema", "selection")
    assert code == 0 and "selected" in json.loads(out)["properties"]


def test_generate_writes_a_valid_pallet(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out_file = tmp_path / "p.json"
    assert run(capsys, "generate", "--seed", "3", "--out", str(out_file))[0] == 0
    code, out, _ = run(capsys, "select", "--pallet", str(out_file), "--json")
    assert code == 0 and json.loads(out)["selected"]


def test_case2_json_contract(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "experiment", "case2", "--json", "-")
    assert code == 0
    data = json.loads(out)
    assert data["w"] == 0.2 and data["requests"] == {"b1": 0.2}
    assert len(data["h_only"]["order"]) == 10 and data["h_only"]["order"][-1] == "b1"
    assert data["h_plus_l"]["order"].index("b1") == 7


def test_case2_for_people(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "experiment", "case2")
    assert code == 0
    assert "b1: stored 10th by h alone, 8th with the request (2 actions earlier)" in out


def test_table1_json_contract(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    target = tmp_path / "t1.json"
    code, out, _ = run(
        capsys,
        "experiment",
        "table1",
        "--runs",
        "2",
        "--weights",
        "0.5",
        "--seed",
        "4",
        "--json",
        str(target),
    )
    assert code == 0 and "2 runs per w" in out
    data = json.loads(target.read_text())
    assert data["runs"] == 2 and data["seed"] == 4
    (row,) = data["rows"]
    assert set(row) == {"w", "h_only", "h_plus_l"} and row["w"] == 0.5
    assert set(row["h_only"]) == {"avg", "std", "n"}
    assert row["h_only"]["n"] == row["h_plus_l"]["n"] > 0


def test_table1_weight_out_of_range_is_bad_data(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "experiment", "table1", "--weights", "0.5,1.5", "--runs", "1")
    assert (code, err) == (1, "w: 1.5 must be in [0, 1]\n")


ROOT = Path(__file__).resolve().parents[2]


def test_paths_name_the_package_data_the_checkout_links_to(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.delenv("DEPAL_TASKS", raising=False)
    for what in ("tasks", "robots", "data"):
        code, out, err = run(capsys, "paths", what)
        assert (code, err) == (0, "")
        assert Path(out.strip()).resolve() == ROOT / "src" / "depal" / what
    assert (ROOT / "tasks").resolve() == (ROOT / "src" / "depal" / "tasks").resolve()
    assert (ROOT / "robots").resolve() == (ROOT / "src" / "depal" / "robots").resolve()
    code, out, _ = run(capsys, "paths")
    assert code == 0 and [line.split()[0] for line in out.splitlines()] == [
        "tasks", "robots", "data"]
    monkeypatch.setenv("DEPAL_TASKS", str(tmp_path))  # what depal run would load
    assert run(capsys, "paths", "tasks")[:2] == (0, f"{tmp_path}\n")
    monkeypatch.setenv("DEPAL_TASKS", str(tmp_path / "missing"))
    code, _, err = run(capsys, "paths", "tasks")
    assert code == 1 and "task folder" in err and "not found" in err

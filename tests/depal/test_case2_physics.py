"""``depal experiment case2 --physics``: the real cell stores the line on one trolley.

One run of the whole stack at full speed (PyBullet, the cameras, the reader, the
executive) through the CLI, shared by the tests that read its JSON and its table.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path
from typing import Any

import pytest

from depal.cli import main
from depal.errors import DataError
from depal.experiments.case2_physics import (
    PAPER_ACTIONS_EARLIER,
    one_trolley_catalogue,
    trolley_locations,
    with_labels,
)
from depal.selection.pallet import load_pallet

ROOT = Path(__file__).resolve().parents[2]
CASE2 = ROOT / "examples" / "pallets" / "case2.json"

TOP_KEYS = {"w", "requests", "pallet", "trolley", "locations", "exchange_time_s", "seed",
            "labels", "paper", "predicted", "runs"}
RUN_KEYS = {"speed", "order", "requested", "mean_cycle_s", "per_case_s", "sim_time_s",
            "wall_time_s", "stored", "all_in_trolley", "cases", "misplaced", "exchanges",
            "summary"}
REQUESTED_KEYS = {"box", "priority", "stored_s", "per_store_s", "place", "place_h_only",
                  "place_predicted", "actions_earlier", "as_in_paper"}
CASE_KEYS = {"id", "target", "stored_s", "cycle_s", "let_go_in", "recognised_by"}
SUMMARY_KEYS = {"boxes", "stored", "failed", "speed", "sim_time_s", "wall_time_s",
                "collapses", "collapsed", "exchanges", "exchange_log", "requests", "per_box"}


@pytest.fixture(scope="module")
def full_speed(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict[str, Any], str]:
    """(exit status, the JSON, the people's output) of the experiment at speed 1.0."""
    out = tmp_path_factory.mktemp("case2") / "case2.json"
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        code = main(["experiment", "case2", "--physics", "--speed", "1", "--json", str(out)])
    return code, json.loads(out.read_text(encoding="utf-8")), text.getvalue()


@pytest.mark.slow
def test_json_shape(full_speed: tuple[int, dict[str, Any], str]) -> None:
    code, data, _ = full_speed
    assert code == 0
    assert set(data) == TOP_KEYS
    assert data["w"] == 0.2 and data["requests"] == {"b1": 0.2}
    assert data["paper"] == {"speed": 0.04, "time_to_request_s": 1196.0,
                             "mean_cycle_s": 148.0, "actions_earlier": 2}
    assert data["predicted"]["h_only"][-1] == "b1"
    assert data["predicted"]["h_plus_l"].index("b1") == 7
    (run,) = data["runs"]
    assert set(run) == RUN_KEYS and run["speed"] == 1.0
    assert set(run["summary"]) == SUMMARY_KEYS
    (req,) = run["requested"]
    assert set(req) == REQUESTED_KEYS
    assert all(set(case) == CASE_KEYS for case in run["cases"])
    assert run["exchanges"] == run["summary"]["exchanges"]
    assert run["per_case_s"] == pytest.approx(run["sim_time_s"] / 10, abs=1e-3)
    assert 0 < req["stored_s"] <= run["sim_time_s"]


@pytest.mark.slow
def test_every_case_in_the_one_trolley(full_speed: tuple[int, dict[str, Any], str]) -> None:
    _, data, _ = full_speed
    (run,) = data["runs"]
    assert data["trolley"] == "trolley4" and data["locations"] == ["trolley4/2"]
    assert run["stored"] == 10 and run["summary"]["failed"] == []
    assert sorted(run["order"]) == sorted(data["predicted"]["h_only"])
    for case in run["cases"]:
        assert case["target"] in data["locations"], case
        assert case["let_go_in"], case  # the arm let it go inside (what the cell knows)
    assert run["misplaced"] == {}  # and the simulator agrees
    assert run["all_in_trolley"]
    for record in run["summary"]["per_box"]:
        assert record["target"] in data["locations"]


@pytest.mark.slow
def test_b1_stored_before_its_h_only_place(full_speed: tuple[int, dict[str, Any], str]) -> None:
    _, data, _ = full_speed
    (run,) = data["runs"]
    (req,) = run["requested"]
    assert req["box"] == "b1" and req["place_h_only"] == 10
    assert req["place"] == run["order"].index("b1") + 1
    assert req["place"] < req["place_h_only"]  # the request moved it forward
    assert req["actions_earlier"] == req["place_h_only"] - req["place"]
    assert req["as_in_paper"] == (req["actions_earlier"] == PAPER_ACTIONS_EARLIER)
    (met,) = run["summary"]["requests"]
    assert met["made_s"] == 0.0 and met["met_s"] == req["stored_s"]


@pytest.mark.slow
def test_for_people(full_speed: tuple[int, dict[str, Any], str]) -> None:
    _, data, text = full_speed
    assert "time to b1 stored" in text and "19'56''" in text and "2'28''" in text
    assert "Storing order" in text and "cell at 1" in text
    place = data["runs"][0]["requested"][0]["place"]
    assert f"speed 1: b1 stored {place}th, 10th by h alone" in text


def test_catalogue_sends_every_case_to_the_trolley() -> None:
    pallet = load_pallet(CASE2)
    catalogue = one_trolley_catalogue(pallet, ["trolley4/2"])
    assert len(catalogue.products) == 10
    assert {p.location for p in catalogue.products} == {"trolley4/2"}
    assert {p.barcode_prefix for p in catalogue.products} == {b.barcode for b in pallet.boxes}
    spread = one_trolley_catalogue(pallet, ["t/1", "t/2"])
    assert [p.location for p in spread.products][:4] == ["t/1", "t/2", "t/1", "t/2"]
    unlabelled = pallet.model_copy(update={"boxes": [
        pallet.boxes[0].model_copy(update={"barcode": None})]})
    with pytest.raises(DataError, match="b1: barcode missing"):
        one_trolley_catalogue(unlabelled, ["trolley4/2"])


def test_trolley_and_labels() -> None:
    from depal.cell.layout import load_layout

    layout = load_layout()
    assert trolley_locations(layout, "trolley4") == ["trolley4/2"]
    with pytest.raises(DataError, match="no such trolley"):
        trolley_locations(layout, "shelf1")
    pallet = load_pallet(CASE2)
    assert {b.label_face for b in with_labels(pallet, "front").boxes} == {"-x"}
    assert with_labels(pallet, "seeded") is pallet


@pytest.mark.parametrize("argv", [
    ["--speed", "1"],  # physics options without --physics
    ["--physics", "--plot", "x.png"],
    ["--physics", "--speed", "0"],
    ["--physics", "--speed", "fast"],
    ["--physics", "--labels", "back"],
])
def test_usage_errors(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    assert main(["experiment", "case2", *argv]) == 2
    err = capsys.readouterr().err
    assert err and "Traceback" not in err


def test_bad_trolley_no_traceback(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["experiment", "case2", "--physics", "--trolley", "shelf1"]) == 1
    err = capsys.readouterr().err
    assert "no such trolley" in err and "Traceback" not in err

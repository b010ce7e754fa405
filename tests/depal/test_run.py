"""depal run end to end: the real cell (PyBullet, Pinocchio, OMPL) and SQLite, no mocks.

Small built-in pallets (2-4 cases) keep each run to a few seconds of wall time.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("pybullet")
pytest.importorskip("pinocchio")
pytest.importorskip("ompl")

from depal.cli import main
from depal.cli import run as run_cli
from depal.logistics.database import LogisticsDB
from depal.run import (
    DEFAULT_BOXES,
    DEFAULT_SEED,
    DepalletizingRun,
    RunConfig,
    builtin_pallet,
)
from depal.selection.pallet import Pallet
from htnexec import EventKind

SUMMARY_KEYS = ["boxes", "stored", "failed", "speed", "sim_time_s", "wall_time_s", "collapses",
                "collapsed", "exchanges", "exchange_log", "requests", "per_box"]
PER_BOX_KEYS = ["id", "barcode", "target", "grasp", "recognised_by", "cycle_s", "plan_s",
                "attempts", "perceive_s", "phases"]


def quiet(_text: str) -> None:
    pass


def run_job(config: RunConfig, events: list | None = None):
    """Run to the end; returns (summary, where each case stands, the cell's check)."""
    on_event = events.append if events is not None else None
    with DepalletizingRun(config, on_event=on_event, warn=quiet) as job:
        summary = job.run()
        inside = {r.id: job.cell.in_compartment(r.id, r.target) for r in summary.per_box}
        return summary, inside, job


def test_a_small_pallet_is_stored_case_by_case_into_its_compartments(tmp_path):
    db_path = tmp_path / "run.sqlite"
    summary, inside, job = run_job(RunConfig(seed=0, boxes=3, db=db_path))
    # every case stored, each inside the compartment the database gives for its barcode
    assert summary.ok and summary.stored == summary.boxes == 3
    assert all(inside.values()), inside
    # the cell decided "stored" from where it let each case go (its encoders), and the
    # simulator agrees for each one
    assert job.backend.misplaced == {}
    for rec in summary.per_box:
        assert job.backend.let_go_in(rec.id, rec.target)
        other = next(k for k in job.cell.compartments if k != rec.target)
        assert not job.backend.let_go_in(rec.id, other)
    data = summary.to_json()
    assert list(data) == SUMMARY_KEYS
    assert isinstance(data["boxes"], int) and isinstance(data["stored"], int)
    assert data["failed"] == [] and data["collapses"] == 0 and data["speed"] == 1.0
    assert data["wall_time_s"] > 0 and 15 < data["sim_time_s"] < 100
    with LogisticsDB(db_path) as db:
        shown = db.show()
        for row in data["per_box"]:
            assert list(row) == PER_BOX_KEYS
            assert row["grasp"] in ("vertical", "horizontal")
            assert row["recognised_by"] in ("vision", "reader")
            assert row["target"] == db.target_for(row["barcode"])
            assert 3 < row["cycle_s"] < 30 and row["plan_s"] >= 0 and row["attempts"] == 1
            # the phases are the cycle's own time: the arm's skills, its waits for the
            # computer among them (the rest: the logistics system's answer)
            phases = row["phases"]
            assert {"approach", "descend", "grasp", "lift", "transfer", "insert",
                    "release", "retreat"} <= set(phases), phases
            assert phases.get("plan", 0.0) == row["plan_s"] and row["perceive_s"] >= 0
            assert 0.9 * row["cycle_s"] < sum(phases.values()) <= row["cycle_s"] + 0.01
        assert [s["id"] for s in shown["stored"]] == [r["id"] for r in data["per_box"]]
        assert shown["pending"] == []
        assert db.run_info()["status"] == "done"
    # the cycles follow one another on the simulated clock
    times = [s["time"] for s in shown["stored"]]
    assert times == sorted(times) and times[-1] <= data["sim_time_s"] + 5e-4  # (rounded)
    json.dumps(data)  # JSON all the way down


def _labelled(faces: dict[str, str], boxes: int = 2) -> Pallet:
    """The built-in pallet with the labels on the faces given."""
    return Pallet(boxes=[b.model_copy(update={"label_face": faces.get(b.id, b.label_face)})
                         for b in builtin_pallet(0, boxes).boxes])


def test_a_label_vision_cannot_read_sends_the_case_to_the_reader():
    events: list = []
    pallet = _labelled({"b1": "-x", "b2": "-x"})  # both toward the robot and the camera
    summary, inside, _ = run_job(RunConfig(pallet=pallet, seed=0, recognise_by_size=False,
                                           unreadable=frozenset({"b1"})), events)
    by_id = {r.id: r for r in summary.per_box}
    assert summary.ok and all(inside.values())
    assert by_id["b1"].recognised_by == "reader" and by_id["b1"].barcode
    assert by_id["b2"].recognised_by == "vision"
    started = [e.primitive for e in events if e.kind is EventKind.STARTED]
    assert started.count("kr60_to_reader") == 1 and started.count("read_barcode") == 1
    # the query for the target waits for the reader: it follows read_barcode(b1)
    order = [(e.primitive, e.path.rsplit("(", 1)[-1]) for e in events
             if e.kind is EventKind.STARTED]
    assert order.index(("read_barcode", "b1)")) < order.index(("ask_target", "b1)"))


def test_a_case_no_label_recognised_is_recognised_by_its_size_and_weight():
    # b1's label cannot be read, but no other product on the pallet has its size and
    # weight: weighed once lifted, it is known without the reader, and goes where its
    # product goes
    events: list = []
    pallet = _labelled({"b1": "-x", "b2": "-x"})
    summary, inside, _ = run_job(RunConfig(pallet=pallet, seed=0,
                                           unreadable=frozenset({"b1"})), events)
    by_id = {r.id: r for r in summary.per_box}
    assert summary.ok and all(inside.values())
    assert by_id["b1"].by_size and by_id["b1"].recognised_by == "vision"
    assert by_id["b1"].barcode == next(b.barcode for b in pallet.boxes if b.id == "b1")
    assert not by_id["b2"].by_size
    assert [e for e in events if e.primitive == "kr60_to_reader"] == []
    # the same case and a second product of its size and weight: two answers, so the
    # reader decides the first one taken; the other is then the one product left of them
    b1 = next(b for b in pallet.boxes if b.id == "b1")
    b2 = next(b for b in pallet.boxes if b.id == "b2")
    twin = b1.model_copy(update={"id": "b9", "barcode": b2.barcode,
                                 "center": (b1.center[0], b1.center[1] - 0.45, b1.center[2])})
    events = []
    summary, inside, _ = run_job(RunConfig(pallet=Pallet(boxes=[b1, twin]), seed=0,
                                           unreadable=frozenset({"b1", "b9"})), events)
    assert summary.ok and all(inside.values())
    first, second = sorted(summary.per_box, key=lambda r: r.stored_at)
    assert first.recognised_by == "reader" and not first.by_size
    assert second.by_size and {first.barcode, second.barcode} == {b1.barcode, b2.barcode}


def test_the_reader_is_shown_the_sides_the_camera_did_not_see_bare_until_it_reads():
    # b1's label on its +y side, away from the camera; the camera saw its −x side whole
    # without a label, so that side is not shown: the others in turn until the read
    events: list = []
    pallet = _labelled({"b1": "+y", "b2": "-x"})
    summary, inside, job = run_job(RunConfig(pallet=pallet, seed=0, recognise_by_size=False),
                                   events)
    by_id = {r.id: r for r in summary.per_box}
    assert summary.ok and all(inside.values())
    assert by_id["b1"].recognised_by == "reader"
    shown = [e for e in events if e.kind is EventKind.STARTED and e.primitive == "read_barcode"]
    faces = by_id["b1"].faces_shown  # 0–3: its −x, −y, +x, +y (as perceived)
    assert len(shown) == len(faces) <= 3 and 0 not in faces
    assert len(set(faces)) == len(faces)  # no side shown twice


def test_a_label_no_scanner_can_read_sends_the_case_to_the_exception_location():
    pallet = Pallet(boxes=[b.model_copy(update={"label_readable": b.id != "b1",
                                                "label_face": "-x"})
                           for b in builtin_pallet(0, 2).boxes])
    config = RunConfig(pallet=pallet, seed=0, recognise_by_size=False)
    with DepalletizingRun(config, warn=quiet) as job:
        summary = job.run()
        assert job.cell.compartment_of("b1") == job.cell.layout.exception_location
        notices = [n["kind"] for n in job.db.notices() if n["box"] == "b1"]
    assert summary.ok and "exception" in notices
    assert {r.id: r.target for r in summary.per_box}["b1"] == "shelf1/4"


def test_a_request_through_the_database_makes_its_case_come_earlier(tmp_path):
    # two rows of two cases; vision reads the labels of the front row only (the paper's
    # rule: a request steers the selection once its case is recognised)
    pallet = builtin_pallet(0, 4)
    plain, _, _ = run_job(RunConfig(pallet=pallet, seed=0))
    order = [r.id for r in plain.per_box]
    last = order[1]  # the front row's second case
    db_path = tmp_path / "req.sqlite"
    with LogisticsDB(db_path) as db:  # as `depal db import-manifest` and `depal request` do
        db.load_catalogue()
        db.import_manifest(pallet)
        db.request(last, 1.0)
    asked, inside, _ = run_job(RunConfig(db=db_path, seed=0))
    asked_order = [r.id for r in asked.per_box]
    assert asked.ok and all(inside.values())
    assert sorted(asked_order) == sorted(order)
    assert asked_order.index(last) == 0, (order, asked_order)
    with LogisticsDB(db_path) as db:
        (request,) = db.show()["requests"]
    assert request["box"] == last and request["made"] == 0.0 and request["met"] > 0


def test_a_killed_run_resumes_and_stores_every_case_once(tmp_path):
    db_path = tmp_path / "resume.sqlite"
    # killed in the middle of the second case's motions: one case stored
    first, _, _ = run_job(RunConfig(seed=0, boxes=4, db=db_path, max_sim_s=14.0))
    assert first.stored == 1 and first.stopped
    with LogisticsDB(db_path) as db:
        assert db.run_info()["status"] == "stopped"
        assert len(db.pending()) == 3
    # nothing but the database: the pallet is its manifest less the stored case
    second, inside, job = run_job(RunConfig(db=db_path, resume=True))
    assert second.boxes == 3 and second.stored == 3 and second.ok and all(inside.values())
    assert job.stored_before == [first.per_box[0].id]
    with LogisticsDB(db_path) as db:
        stored = [s["id"] for s in db.show()["stored"]]
        times = [s["time"] for s in db.show()["stored"]]
    assert sorted(stored) == ["b1", "b2", "b3", "b4"] and len(set(stored)) == 4
    assert times == sorted(times)  # the resumed clock goes on from the last record
    # a second resume finds nothing left
    third, _, _ = run_job(RunConfig(db=db_path, resume=True))
    assert third.boxes == 0 and third.stored == 0 and third.ok


def test_a_case_dropped_in_transit_is_perceived_and_taken_again():
    # seed 1 with a 30 % chance per transfer: one case drops once, near the pallet
    summary, inside, _ = run_job(RunConfig(seed=1, boxes=4, fault_drop=0.3))
    attempts = {r.id: r.attempts for r in summary.per_box}
    assert summary.ok and all(inside.values()), summary.failed
    assert sorted(attempts.values()) == [1, 1, 1, 2], attempts
    dropped = next(r for r in summary.per_box if r.attempts == 2)
    assert dropped.drops == 1


def test_a_case_with_no_product_goes_to_the_exception_location_with_a_warning():
    pallet = builtin_pallet(0, 3)
    boxes = [b.model_copy(update={"barcode": "9990000000001"}) if b.id == "b3" else b
             for b in pallet.boxes]
    warnings: list[str] = []
    with DepalletizingRun(RunConfig(pallet=Pallet(boxes=boxes)), warn=warnings.append) as job:
        summary = job.run()
        exception = job.cell.layout.exception_location
        assert summary.ok and summary.stored == 3
        assert job.cell.compartment_of("b3") == exception
        notices = job.db.notices()
    assert warnings == ["box b3: barcode 9990000000001 has no product (no target)",
                        f"barcode 9990000000001 names no product: b3 goes to {exception}"]
    (rec,) = [r for r in summary.per_box if r.id == "b3"]
    assert rec.target == exception
    assert [(n["kind"], n["box"], n["location"]) for n in notices] == [
        ("unknown_product", "b3", exception)]


def test_the_same_seed_gives_the_same_event_log_and_summary():
    runs = []
    for _ in range(2):
        events: list = []
        summary, _, _ = run_job(RunConfig(seed=2, boxes=3), events)
        data = summary.to_json()
        data.pop("wall_time_s")
        runs.append(([e.to_dict() for e in events], data))
    (events_a, summary_a), (events_b, summary_b) = runs
    assert summary_a == summary_b
    assert len(events_a) == len(events_b) > 100
    assert events_a == events_b


def test_cancelling_a_motion_is_a_safe_stop_that_keeps_the_case_held():
    config = RunConfig(seed=0, boxes=2, unreadable=frozenset({"b1"}), recognise_by_size=False)
    events: list = []
    with DepalletizingRun(config, on_event=events.append, warn=quiet) as job:
        ex = job.executive
        ex.allocate("depalletize(pallet)")

        def on_the_way_to_the_reader() -> bool:  # moving, not waiting for its plan
            return job.robot.motion is not None and any(
                n.name == "kr60_to_reader" and n.job is not None for n in ex.nodes())

        ex.run(until=on_the_way_to_the_reader)
        assert on_the_way_to_the_reader() and job.robot.motion is not None
        box, tree = job.loop.current
        ex.deallocate(tree, "test")  # pre-empts kr60_to_reader mid-motion
        # the arm braked to rest on its path, the case is still on the pad
        assert job.robot.motion is None
        assert job.cell.held is not None and job.cell.held.box == box
        assert [e.primitive for e in events if e.kind is EventKind.CANCELLED] == [
            "kr60_to_reader"]
        # the run goes on: the case is put back where it was, the other one is stored,
        # and then the case whose task was cancelled is taken again and stored too
        summary = job.run()
    assert summary.stored == 2 and summary.failed == []
    order = [r.id for r in sorted(summary.per_box, key=lambda r: r.stored_at)]
    assert order[-1] == box and job.backend.records[box].attempts == 2
    assert job.cell.held is None


def test_depal_run_prints_lines_and_writes_the_summary(tmp_path, capsys):
    out = tmp_path / "SUMMARY.json"
    assert main(["run", "--boxes", "2", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert list(data) == SUMMARY_KEYS and data["stored"] == 2 == data["boxes"]
    printed = capsys.readouterr().out
    lines = [line for line in printed.splitlines() if " stored " in line]
    assert len(lines) == 2 and all("\x1b" not in line for line in lines)
    assert "stored 2 of 2 boxes" in printed and "mean cycle" in printed


def test_depal_run_usage_errors(capsys):
    assert main(["run", "--resume"]) == 2
    assert "--resume needs --db" in capsys.readouterr().err
    assert main(["run", "--pallet", "x.json", "--boxes", "3"]) == 2
    assert main(["run", "--speed", "0"]) == 2
    assert main(["run", "--fault-drop", "1.5"]) == 2
    assert (run_cli.DEFAULT_SEED, run_cli.DEFAULT_BOXES) == (DEFAULT_SEED, DEFAULT_BOXES)


@pytest.mark.slow
def test_the_default_run_stores_its_eight_cases_well_within_a_minute(tmp_path):
    out = tmp_path / "SUMMARY.json"
    start = time.perf_counter()
    assert main(["run", "--json", str(out)]) == 0
    wall = time.perf_counter() - start
    data = json.loads(out.read_text())
    assert data["boxes"] == data["stored"] == DEFAULT_BOXES and data["failed"] == []
    assert wall < 40


@pytest.mark.slow
def test_a_process_killed_mid_run_resumes_from_the_database(tmp_path):
    db_path = tmp_path / "kill.sqlite"
    cmd = [sys.executable, "-m", "depal.cli", "run", "--boxes", "4", "--db", str(db_path)]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
                            text=True)
    assert proc.stdout is not None
    for line in proc.stdout:  # kill it as soon as the first case is stored
        if " stored " in line:
            proc.send_signal(signal.SIGKILL)
            break
    proc.wait(timeout=60)
    with LogisticsDB(db_path) as db:
        before = [s["id"] for s in db.show()["stored"]]
    assert 1 <= len(before) < 4
    again = subprocess.run([*cmd[:4], "--resume", "--db", str(db_path)], capture_output=True,
                           text=True, timeout=120, env=env)
    assert again.returncode == 0, again.stderr
    with LogisticsDB(db_path) as db:
        stored = [s["id"] for s in db.show()["stored"]]
        assert db.pending() == []
    assert stored[: len(before)] == before and sorted(stored) == ["b1", "b2", "b3", "b4"]


def test_examples_run_default_is_a_script_that_runs():
    script = Path(__file__).resolve().parents[2] / "examples" / "run_default.py"
    assert script.is_file()
    source = script.read_text()
    compile(source, str(script), "exec")
    assert "RunConfig" in source and "DepalletizingRun" in source

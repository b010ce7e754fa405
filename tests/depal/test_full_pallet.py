"""A pallet emptied as it arrives: full locations exchanged, cases that wait their turn,
given-up cases that still hold what rests on them, side grasps, bad layouts and catalogues.
The real cell (PyBullet, Pinocchio, OMPL) and SQLite, no mocks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("pinocchio")
pytest.importorskip("ompl")

from depal.cell.layout import ROBOTS_DIR, load_layout
from depal.errors import DataError
from depal.logistics.database import LogisticsDB
from depal.run import DepalletizingRun, RunConfig, builtin_pallet
from depal.selection.pallet import Pallet
from htnexec import EventKind

from .conftest import box

SPAGHETTI = "8001234567804"  # one product line: trolley1/2


def _one_product(boxes: int) -> Pallet:
    return Pallet(boxes=[b.model_copy(update={"barcode": SPAGHETTI})
                         for b in builtin_pallet(0, boxes).boxes])


def _run(config: RunConfig, events: list | None = None):
    with DepalletizingRun(config, on_event=events.append if events is not None else None,
                          warn=lambda _t: None) as job:
        summary = job.run()
        return summary, job.db.notices(), job


def test_a_full_location_is_reported_and_its_trolley_exchanged_before_more_is_taken():
    summary, notices, _ = _run(RunConfig(pallet=_one_product(8), exchange_time=20.0,
                                         read_chance=1.0))
    assert summary.ok, summary.failed
    assert len(summary.exchanges) >= 1
    kinds = [(n["kind"], n["location"]) for n in notices]
    assert kinds[:2] == [("location_full", "trolley1/2"), ("exchanged", "trolley1")]
    first = summary.exchanges[0]
    assert first.unit == "trolley1" and first.done_s == pytest.approx(first.full_s + 20.0)
    # the place is found before the lift: a case with no place now is not taken now (the
    # check is made without the arm's actual hold: in a nearly full compartment a case
    # may still find no way in once lifted, and is then put back and taken again)
    # (a case read only at the reader learns its location there: it may be put back once)
    # (as may one recognised by its size and weight, which it is weighed for: once lifted)
    assert sum(r.attempts > 1 for r in summary.per_box
               if r.recognised_by == "vision" and not r.by_size) <= 1
    assert all(r.attempts <= 2 for r in summary.per_box)
    assert summary.exchanges[0].location == "trolley1/2" and notices[0]["box"] not in {
        r.id for r in summary.per_box if r.stored_at < first.full_s}
    # the arm waited for the empty trolley: the next store ends after the exchange
    stored_after = [r.stored_at for r in summary.per_box if r.stored_at > first.full_s]
    assert stored_after and min(stored_after) > first.done_s
    assert summary.to_json()["exchanges"] == len(summary.exchanges)


def test_an_unread_case_that_finds_its_location_full_goes_back_and_waits_its_turn():
    pallet = _one_product(7)
    everyone = frozenset(b.id for b in pallet.boxes)
    summary, notices, job = _run(RunConfig(pallet=pallet, unreadable=everyone,
                                           exchange_time=15.0, recognise_by_size=False))
    assert summary.ok, summary.failed
    assert all(r.recognised_by == "reader" for r in summary.per_box)
    assert any(n["kind"] == "location_full" for n in notices)
    # the case whose target was full once it was read was put back, and taken again
    retaken = [r for r in summary.per_box if r.attempts == 2]
    assert retaken, [(r.id, r.attempts) for r in summary.per_box]
    assert summary.collapses == 0


def test_a_case_under_a_given_up_case_is_never_lifted():
    base = box("base", (1.0, -0.2, 0.0), (1.4, 0.2, 0.3))
    top = box("top", (1.05, -0.15, 0.3), (1.35, 0.15, 0.5))
    side = box("side", (1.0, 0.3, 0.0), (1.3, 0.6, 0.25))
    boxes = [b.model_copy(update={"barcode": SPAGHETTI}) for b in (base, top, side)]
    events: list = []
    with DepalletizingRun(RunConfig(pallet=Pallet(boxes=boxes)), warn=lambda _t: None,
                          on_event=events.append) as job:
        job.executive.world.set("top", "given_up", "scripted: too heavy for the pad")
        summary = job.run()
    approached = {e.path.rsplit("(", 1)[-1].rstrip(")") for e in events
                  if e.kind is EventKind.STARTED and e.primitive == "kr60_approach"}
    assert approached == {"side"}
    assert [r.id for r in summary.per_box] == ["side"]
    left = dict(summary.failed)
    assert left == {"top": "scripted: too heavy for the pad", "base": "carries top: never lifted"}
    assert summary.collapses == 0


def _mid_under_a_bridge(beside: list) -> tuple:
    """"bridge" on "left" and what stands right of "mid" (``beside``), given up
    (scripted); "mid" under it, its top covered, its front free, labels toward the robot
    (vision reads mid's: under its pad, no reader could). The run's summary, and where
    mid ended."""
    boxes = [box("left", (1.0, -0.45, 0.0), (1.4, -0.15, 0.32)), *beside,
             box("mid", (0.9, -0.12, 0.0), (1.15, 0.12, 0.2)),
             box("bridge", (1.0, -0.36, 0.32), (1.4, 0.36, 0.47))]
    boxes = [b.model_copy(update={"barcode": SPAGHETTI, "label_face": "-x"}) for b in boxes]
    with DepalletizingRun(RunConfig(pallet=Pallet(boxes=boxes)), warn=lambda _t: None) as job:
        job.executive.world.set("bridge", "given_up", "scripted: no face a pad can hold")
        summary = job.run()
        return summary, job.cell.compartment_of("mid")


def test_a_case_whose_top_is_covered_is_taken_from_the_side():
    summary, mid_in = _mid_under_a_bridge([box("right", (1.0, 0.15, 0.0), (1.4, 0.45, 0.32))])
    assert mid_in == "trolley1/2"
    assert [(r.id, r.grasp) for r in summary.per_box] == [("mid", "horizontal")]
    assert sorted(dict(summary.failed)) == ["bridge", "left", "right"]
    assert summary.collapses == 0


def test_a_case_taken_from_the_side_comes_out_under_a_neighbour_overhanging_it_closely():
    # "shim" (on "right") overhangs mid's edge by 5 mm, 15 mm over its top (seen
    # overlapping it by 1.6 cm): raised off the pallet, mid is as close to it as the
    # planner's margin; it slides past it (seed 5's b2 was left after nine lifts blocked
    # that way)
    summary, mid_in = _mid_under_a_bridge([box("right", (1.0, 0.15, 0.0), (1.4, 0.45, 0.215)),
                                           box("shim", (1.0, 0.115, 0.215), (1.4, 0.45, 0.32))])
    assert mid_in == "trolley1/2"
    assert [(r.id, r.grasp) for r in summary.per_box] == [("mid", "horizontal")]
    assert summary.collapses == 0


def _layout_file(tmp_path: Path, **changes: object) -> Path:
    data = json.loads((ROBOTS_DIR / "cell.json").read_text(encoding="utf-8"))
    for key, value in changes.items():
        if key == "storage_unreachable":
            for unit in data["storage"]:
                unit["unreachable"] = value
        else:
            data[key] = value
    data["robot"]["urdf"] = str(ROBOTS_DIR / data["robot"]["urdf"])
    path = tmp_path / "cell.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def test_a_layout_with_an_unmarked_location_out_of_reach_is_refused(tmp_path):
    path = _layout_file(tmp_path, storage_unreachable=[])
    config = RunConfig(seed=0, boxes=2, layout=load_layout(path))
    with pytest.raises(DataError) as err:
        DepalletizingRun(config)
    assert any("trolley1/1 is out of the arm's reach" in p and str(path) in p
               for p in err.value.problems)


def test_a_layout_naming_a_missing_exception_location_is_refused(tmp_path):
    path = _layout_file(tmp_path, exception_location="trolley9/1")
    with pytest.raises(DataError) as err:
        load_layout(path)
    assert "exception_location 'trolley9/1' is no compartment" in str(err.value.problems)


def test_a_catalogue_naming_a_location_the_cell_lacks_is_refused(tmp_path):
    catalogue = tmp_path / "products.json"
    catalogue.write_text(json.dumps({"products": [
        {"barcode_prefix": "800", "location": "trolley7/2"},
        {"barcode_prefix": "801", "location": "trolley1/1"}]}), encoding="utf-8")
    db_path = tmp_path / "depal.sqlite"
    with LogisticsDB(db_path) as db:
        db.load_catalogue(catalogue)
    with pytest.raises(DataError) as err:
        DepalletizingRun(RunConfig(seed=0, boxes=2, db=db_path))
    problems = err.value.problems
    assert any("location trolley7/2 is no compartment" in p for p in problems)
    assert any("location trolley1/1 is marked unreachable" in p for p in problems)


def test_a_case_over_the_payload_is_left_and_reported():
    # 40 kg and the 29 kg gripper make more than the KR60's 60 kg; 8 kg is fine
    boxes = [box("heavy", (1.0, -0.35, 0.0), (1.4, -0.05, 0.25)),
             box("light", (1.0, 0.05, 0.0), (1.4, 0.35, 0.25))]
    boxes = [b.model_copy(update={"barcode": code, "weight": kg, "label_face": "+z"})
             for b, code, kg in zip(boxes, ("8001234567804", "8001234567811"), (40.0, 8.0),
                                    strict=True)]
    summary, _, job = _run(RunConfig(pallet=Pallet(boxes=boxes), read_chance=1.0))
    left = dict(summary.failed)
    assert list(left) == ["heavy"] and left["heavy"].startswith("over the payload: 40.0 kg")
    assert [r.id for r in summary.per_box] == ["light"]
    assert job.cell.tool_mass == pytest.approx(29.0, abs=0.1)


def test_a_held_case_with_no_way_into_its_empty_location_waits_to_be_taken_another_way():
    # taken from the side, an unread case is read at the reader and sent to the exception
    # shelf, which that grasp cannot reach into: the shelf is empty, so it is not full (no
    # exchange) and the case is not given up (it would hold up every case under it): it
    # goes back, and the check before its next lift tries every grasp mode for the shelf
    from types import SimpleNamespace

    from htnexec import World

    with DepalletizingRun(RunConfig(pallet=builtin_pallet(0, 2)), warn=lambda _t: None) as job:
        world = World()
        job.loop._no_place(SimpleNamespace(world=world), "b1", "shelf1/4",
                           "cannot place in shelf1/4")
        assert world.get("b1", "deferred") and not world.get("b1", "given_up")
        assert job.loop.exchanges == [] and job.db.notices() == []


def test_what_stands_on_a_side_of_a_case_the_camera_did_not_see_rests_on_it():
    # the taller case beside it hides the lower case's -y side, and rests on the strip
    # the camera did not see: G must not let the lower case be lifted first (on one
    # pallet that lift dragged 11 cases down)
    from depal.cell.perception import BoxView, Perception

    lower = box("b1", (0.91, 0.49, 0.0), (1.32, 0.79, 0.167))  # seen 5 cm short at -y
    taller = box("b2", (1.26, 0.08, 0.167), (1.69, 0.45, 0.393))
    with DepalletizingRun(RunConfig(pallet=builtin_pallet(0, 2)), warn=lambda _t: None) as job:
        def view(key, hidden):
            return BoxView(key, 900, 1000, 0, 0, True, False, "top", hidden)

        job.loop.perception = Perception(
            [lower, taller], ["b1", "b2"], [],
            {"b1": view("b1", (False, False, True, False)),
             "b2": view("b2", (False, False, False, False))})
        assert job.loop._graph([lower, taller]).resting_on("b1") == ["b2"]
        # seen whole, or recognised (its size laid from the manifest), it is taken as seen
        job.loop.perception.views["b1"] = view("b1", (False, False, False, False))
        assert job.loop._graph([lower, taller]).resting_on("b1") == []


def test_a_case_standing_on_what_no_camera_sees_rests_on_every_case_under_it():
    # "top" is believed 12 cm above the case seen under it: an unseen case (under "top",
    # its faces hidden) carries it, and may stand on "base" or "side"
    from depal.unseen import over_unseen

    base = box("base", (0.9, -0.6, 0.0), (1.3, -0.2, 0.275))
    side = box("side", (0.9, -0.2, 0.0), (1.3, 0.2, 0.275))
    top = box("top", (0.9, -0.48, 0.395), (1.37, -0.03, 0.51))
    far = box("far", (1.4, -0.6, 0.0), (1.7, -0.2, 0.3))  # not under it
    assert sorted(over_unseen([base, side, top, far], 0.0)) == [("base", "top"),
                                                               ("side", "top")]
    # standing on what is seen (within 3 cm), or on the pallet: nothing added
    seated = box("top", (0.9, -0.48, 0.29), (1.37, -0.03, 0.41))
    assert over_unseen([base, side, seated, far], 0.0) == []
    assert over_unseen([box("low", (0.9, -0.6, 0.01), (1.3, -0.2, 0.2)), far], 0.0) == []


def test_what_stands_behind_the_face_of_a_case_seen_only_from_the_front_rests_on_it():
    # seed 7's b21, seen only by its front, was taken as 0.2 m deep (0.47 m in truth):
    # b31, standing on its back half, was not on it in G and fell when b21 was lifted
    from depal.cell.perception import BoxView, Perception

    front = box("b21", (0.906, -0.516, 0.242), (1.106, -0.046, 0.518))
    behind = box("b31", (1.230, -0.413, 0.510), (1.701, -0.033, 0.726))
    with DepalletizingRun(RunConfig(pallet=builtin_pallet(0, 2)), warn=lambda _t: None) as job:
        job.loop.perception = Perception(
            [front, behind], ["b21", "b31"], [],
            {"b21": BoxView("b21", 900, 1000, 0, 0, True, False, "front",
                            (True, True, False, False)),
             "b31": BoxView("b31", 900, 1000, 0, 0, True, True, "top")})
        assert job.loop._graph([front, behind]).resting_on("b21") == ["b31"]


def test_a_case_seen_sinking_into_the_top_under_it_rests_on_it():
    # seed 1's b23, its bottom inferred from a side 1.3 cm too low, sank into b17's top
    # and b14's: G had no rest edge, b17 was pulled out from under it and dragged it off
    from depal.selection.graph import build_graph
    from depal.unseen import sunk_into

    b17 = box("b17", (1.22, -0.49, 0.26), (1.70, -0.10, 0.533))
    b14 = box("b14", (1.41, -0.09, 0.40), (1.69, 0.21, 0.54))
    b23 = box("b23", (1.45, -0.13, 0.52), (1.70, 0.35, 0.64))
    beside = box("beside", (1.0, -0.49, 0.26), (1.225, -0.10, 0.55))  # same layer, taller
    boxes = [b17, b14, b23, beside]
    assert build_graph(boxes).resting_on("b17") == []  # the exact-box graph misses it
    assert sorted(sunk_into(boxes)) == [("b14", "b23"), ("b17", "b23")]
    with DepalletizingRun(RunConfig(pallet=builtin_pallet(0, 2)), warn=lambda _t: None) as job:
        job.loop.perception = None
        graph = job.loop._graph(boxes)
        assert graph.resting_on("b17") == ["b23"] and graph.supports_another("b17")
        assert graph.resting_on("beside") == []
    # deeper than 3 cm is not a misjudged bottom: no edge
    assert sunk_into([b17, box("deep", (1.45, -0.13, 0.49), (1.70, 0.35, 0.64))]) == []


def test_a_case_believed_to_pass_through_the_top_of_a_lower_one_rests_on_it():
    # seed 10's b15, tilted 3° onto the edge of b9's top: its bottom unseen, it was
    # believed to stand 25 cm lower, through b9's corner; b9 was lifted and b15 fell off
    from depal.unseen import passes_through

    b9 = box("b9", (1.254, -0.800, 0.189), (1.696, -0.323, 0.361))
    b15 = box("b15", (1.296, -0.362, 0.103), (1.689, 0.049, 0.444))
    assert passes_through([b9, b15]) == [("b9", "b15")]
    with DepalletizingRun(RunConfig(pallet=builtin_pallet(0, 2)), warn=lambda _t: None) as job:
        job.loop.perception = None
        assert job.loop._graph([b9, b15]).supports_another("b9")
    # neighbours whose footprints seem to meet by a centimetre (vision's noise): nothing
    beside = box("beside", (1.254, -0.333, 0.0), (1.696, 0.1, 0.6))
    assert passes_through([b9, beside]) == []


def test_a_held_case_with_no_way_back_to_the_pallet_is_stored_in_the_exception_location():
    # a case was lifted and carried away, and its store could not go on; meanwhile the
    # camera came to believe its way back is filled from the lift's end up: it is not dropped where the
    # arm stands, it goes to the exception location, stored there with a notice
    from depal.cell.motion import complete

    with DepalletizingRun(RunConfig(pallet=builtin_pallet(0, 3)), warn=lambda _t: None) as job:
        world, robot, cell = job.executive.world, job.robot, job.cell
        job.loop.perceive(world)
        top = max(job.loop.perception.boxes, key=lambda b: b.center[2] + b.size[2] / 2)
        assert robot.approach(top.id, "vertical").ok and robot.grasp().ok
        assert robot.home().ok  # carried away before its store failed
        lo = top.center[2] - top.size[2] / 2
        (x0, y0, _), (x1, y1, _) = (np.asarray(top.center) - np.asarray(top.size) / 2,
                                    np.asarray(top.center) + np.asarray(top.size) / 2)
        robot.knowledge.pallet["ghost"] = box("ghost", (x0, y0, lo + 0.005), (x1, y1, lo + 0.9))
        report = complete(robot.put_back_steps(let_go=False))
        assert not report.ok and cell.held is not None and cell.held.box == top.id
        robot.knowledge.pallet.pop("ghost")
        for _ in job.loop._to_exception(world, top.id, str(report.reason)):
            pass
        location = cell.layout.exception_location
        assert cell.held is None and job.backend.stored == [top.id]
        assert cell.in_compartment(top.id, location) and world.get(top.id, "stored")
        assert [(n["kind"], n["box"]) for n in job.db.notices()] == [("exception", top.id)]


def test_a_case_thrown_off_the_pallet_out_of_view_is_reported_for_an_operator():
    # a collapse throws a case seen on the pallet behind it, onto the floor where no
    # camera looks: the run says when and where it was last seen, and asks an operator
    with DepalletizingRun(RunConfig(pallet=builtin_pallet(0, 3)), warn=lambda _t: None) as job:
        world, cell = job.executive.world, job.cell
        job.loop.perceive(world)
        top = max(job.loop.perception.boxes, key=lambda b: b.center[2] + b.size[2] / 2)
        cell.bc.resetBasePositionAndOrientation(cell.boxes[top.id], [2.3, 0.0, 0.3],
                                                [0.0, 0.0, 0.0, 1.0])
        summary = job.run()
        notices = job.db.notices()
    failed = dict(summary.failed)
    assert set(failed) == {top.id} and len(summary.per_box) == 2
    x, y, z = top.center
    assert failed[top.id] == (f"not seen by the cameras since 0 s, when it stood at "
                              f"({x:.2f}, {y:.2f}, {z:.2f}): fallen off the pallet, or "
                              "hidden; for an operator")
    assert [(n["kind"], n["box"]) for n in notices] == [("operator", top.id)]


def test_the_cell_looks_again_when_the_arm_hides_part_of_any_case_not_only_the_chosen():
    # a case seen in part may be believed off what it stands on (seed 19's b21, its
    # manifest footprint laid over the corner the arm left in view, came to be believed
    # 13 cm off b12, and b12 was lifted from under it): before a case is chosen from a
    # frame, the arm must hide none of them, in any camera
    boxes = [box("near", (1.0, -0.75, 0.0), (1.3, -0.45, 0.25)),
             box("far", (1.3, 0.45, 0.0), (1.6, 0.75, 0.4)),
             box("mid", (1.4, -0.15, 0.0), (1.7, 0.15, 0.2))]
    with DepalletizingRun(RunConfig(pallet=Pallet(boxes=boxes)), warn=lambda _t: None) as job:
        world, robot, loop = job.executive.world, job.robot, job.loop
        loop.perceive(world)
        assert not loop._arm_in_the_way()  # at home
        assert robot.approach("near").ok and robot.back_off().ok  # the arm over "near"
        world.set("near", "given_up", "scripted")  # it stays in G, but is not chosen
        per = loop.perceive(world)
        chosen = loop._select(world).selected
        assert per.views["near"].by_arm and chosen is not None and chosen != "near"
        assert not per.views[chosen].by_arm
        assert loop._arm_in_the_way()
        assert robot.clear_view(loop._hides).ok
        per = loop.perceive(world)
        assert not loop._arm_in_the_way() and not per.views["near"].by_arm

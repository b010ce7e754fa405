"""The arm recovers: out of a collision, after a back-off that cannot be made; every
compartment is either reachable or marked so. Scripted faults on the real cell."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("pinocchio")
pytest.importorskip("ompl")

from depal.cell import Cell, CellRobot, load_layout

from .conftest import box, look, settled_cell

_cell = settled_cell


def _into_the_case(robot: CellRobot, depth: float) -> np.ndarray:
    """The arm pushed ``depth`` further along its last approach: the pad inside the case."""
    line = robot._last_line
    assert line is not None
    q_end = robot.kr60.fk(line[-1], "tcp_vertical")
    inside = robot.kr60.ik(q_end.translated((0.0, 0.0, -depth)), "tcp_vertical", q0=line[-1],
                           axis_free=False, restarts=0)
    assert inside is not None
    return inside


def _on_top_of_a():
    """One case "a", seen by the camera; the arm's pad just put on its top."""
    cell = _cell([box("a", (1.0, -0.2, 0.0), (1.3, 0.2, 0.25))])
    robot = CellRobot(cell, seed=0)
    look(robot)  # what the skills know of the cases is what the camera saw
    assert robot.approach("a", "vertical").ok
    return cell, robot


def test_an_arm_that_starts_inside_a_case_escapes_and_goes_on() -> None:
    cell, robot = _on_top_of_a()
    cell.set_arm(_into_the_case(robot, 0.06))  # a fault: the pad 6 cm into the case
    robot._sync()
    assert robot.scene.in_collision(cell.arm())
    report = robot.home()
    assert report.ok, report.reason
    assert np.allclose(cell.arm(), cell.layout.home, atol=1e-6)
    assert robot.escapes == 1


def test_a_back_off_that_cannot_go_straight_back_escapes_instead() -> None:
    cell, robot = _on_top_of_a()
    # a fault: a case falls onto the arm's way back (between the pad and the pre-grasp)
    tcp = cell.tcp_pose("vertical").translation
    cell.load_pallet([box("lid", (tcp[0] - 0.15, tcp[1] - 0.15, tcp[2] + 0.05),
                          (tcp[0] + 0.15, tcp[1] + 0.15, tcp[2] + 0.1))])
    # the arm hides it from the camera: the cell is told (a test script's knowledge)
    robot.knowledge.pallet["lid"] = cell.box_state("lid")
    cell.set_arm(_into_the_case(robot, 0.04))
    report = robot.back_off()
    assert report.ok, report.reason
    assert robot.escapes == 1
    robot._sync()
    assert not robot.scene.in_collision(cell.arm())
    assert robot.home().ok


def test_every_compartment_is_reachable_or_marked_unreachable() -> None:
    layout = load_layout()
    cell = Cell(layout, seed=0)
    robot = CellRobot(cell, seed=0)
    look(robot)  # what the skills know of the cases is what the camera saw
    usable = layout.locations()
    marked = set(layout.compartments()) - set(usable)
    assert marked, "the default cell marks its lower compartments"
    for comp in layout.compartments():
        # a mark is true: the arm cannot fill a marked compartment in either grasp mode
        assert robot.placing.can_reach(comp) == (comp in usable), comp
    cell.close()


@pytest.mark.parametrize("comp", sorted(load_layout().locations()))
def test_a_case_can_be_stored_in_each_usable_compartment(comp: str) -> None:
    cell = _cell([box("a", (1.0, -0.15, 0.0), (1.3, 0.15, 0.2))])
    robot = CellRobot(cell, seed=0)
    look(robot)  # what the skills know of the cases is what the camera saw
    steps = [robot.approach("a"), robot.grasp(), robot.transfer(comp), robot.release()]
    assert all(s.ok for s in steps), [s.reason for s in steps]
    assert cell.compartment_of("a") == comp


def test_a_blocked_lift_lets_the_case_go_and_backs_away() -> None:
    cell, robot = _on_top_of_a()
    # a fault: two beams hang over the case's edges, beside the gripper, too close to
    # lift it even 5 cm
    pad = cell.tcp_pose("vertical").translation
    cell.load_pallet([box("over", (0.95, 0.15, pad[2] + 0.03), (1.35, 0.3, pad[2] + 0.06)),
                      box("over2", (0.95, -0.3, pad[2] + 0.03), (1.35, -0.15, pad[2] + 0.06))])
    for beam in ("over", "over2"):
        cell.bc.changeDynamics(cell.boxes[beam], -1, mass=0.0)  # fixed: beams, not cases
        robot.knowledge.pallet[beam] = cell.box_state(beam)  # hidden by the arm: told
    before = cell.box_pose("a")[0]
    report = robot.grasp()
    assert not report.ok and report.reason == "lift blocked"
    assert robot.back_off().ok
    assert cell.held is None
    assert np.allclose(cell.box_pose("a")[0], before, atol=0.01)
    robot._sync()
    assert not robot.scene.in_collision(cell.arm())


def test_a_put_back_onto_a_case_that_moved_under_it_stops_at_the_force_guard() -> None:
    # "a" taken and lifted; meanwhile a case "b" comes to stand where "a" stood, higher:
    # lowering "a" the whole way would crush it into "b"
    cell, robot = _on_top_of_a()
    assert robot.grasp().ok
    cell.load_pallet([box("b", (1.0, -0.2, 0.0), (1.3, 0.2, 0.12))])
    cell.settle()
    b_before = cell.box_pose("b")[0]
    report = robot.put_back()
    assert report.ok, report.reason
    assert [what for _, what, _ in robot.trips] == ["b"]
    assert robot.trips[0][2] > cell.layout.robot.force_guard_n
    assert cell.held is None  # let go where it stopped, on top of "b"
    cell.settle()
    assert np.linalg.norm(cell.box_pose("b")[0] - b_before) < 0.02
    assert cell.box_pose("a")[0][2] > 0.12  # it rests on "b"
    # the pad backed off the top it let go of, from where that top came to rest (not to
    # the pre-grasp, which is lower now: through the case)
    top = max(cell.corners("a")[:, 2])
    assert cell.tcp_pose("vertical").translation[2] > top + 0.05
    robot._sync()
    assert not robot.scene.in_collision(cell.arm())


def test_a_put_back_stopped_well_above_where_the_case_was_taken_keeps_it_held() -> None:
    # as above, but the caller may send the case elsewhere (``let_go=False``): stopped
    # 12 cm up, it is not let go there (seed 12's b24, stopped 30 cm up on a neighbour,
    # fell off the pallet); the depalletizer takes it to the exception location
    from depal.cell.motion import complete

    cell, robot = _on_top_of_a()
    assert robot.grasp(lift=0.3).ok
    cell.load_pallet([box("b", (1.0, -0.2, 0.0), (1.3, 0.2, 0.12))])
    cell.settle()
    b_before = cell.box_pose("b")[0]
    report = complete(robot.put_back_steps(let_go=False))
    assert not report.ok and "above where it was taken" in str(report.reason)
    assert cell.held is not None and cell.held.box == "a"
    assert [what for _, what, _ in robot.trips] == ["b"]
    cell.settle()
    assert np.linalg.norm(cell.box_pose("b")[0] - b_before) < 0.02
    assert cell.box_pose("a")[0][2] > 0.12 + 0.125  # still held, over "b"


def test_a_put_back_from_the_lifts_end_lowers_the_case_the_way_it_came() -> None:
    # "a" lifted, and its store cannot go on before the arm moves; the cell believes a
    # neighbour where the held case is (a case dragged up with it, seen before the lift):
    # the lift reversed is the way back, felt by the force guard; no plan, no escape that
    # would drag the held case through the load
    cell, robot = _on_top_of_a()
    assert robot.grasp().ok
    lo = cell.box_state("a").center[2] - 0.125
    robot.knowledge.pallet["dragged"] = box("dragged", (1.2, -0.2, lo + 0.01),
                                            (1.45, 0.2, lo + 0.1))
    robot._sync()
    assert robot.scene.in_collision(cell.arm())
    report = robot.put_back()
    assert report.ok, report.reason
    assert robot.escapes == 0 and report.phases["put_back"] < 1.0
    assert cell.held is None
    cell.settle()
    assert np.linalg.norm(cell.box_pose("a")[0] - (1.15, 0.0, 0.125)) < 0.01


def test_a_put_back_whose_way_back_looks_taken_comes_down_from_above_and_feels_its_way() -> None:
    # "a" taken, lifted and carried away; the camera then believes something stands where
    # the held case was at the lift's end (a belief, not a body): the way back to it is
    # "in collision", so the case comes down onto it from above, the force guard feeling
    # what is really there
    cell, robot = _on_top_of_a()
    assert robot.grasp().ok
    lift_end = cell.arm()
    lo = cell.box_state("a").center[2] - 0.125  # the held case's bottom
    assert robot.home().ok
    robot.knowledge.pallet["ghost"] = box("ghost", (1.0, -0.2, lo + 0.005),
                                          (1.3, 0.2, lo + 0.04))
    robot._sync()
    assert robot.scene.in_collision(lift_end)  # the lift's end, as the cell now believes
    report = robot.put_back()
    assert report.ok, report.reason
    assert report.phases["put_back"] > 0.5  # back, over and down again: longer than the lift
    # nothing real was in the way: the guard felt only the pallet, as the case reached it
    assert cell.held is None and {what for _, what, _ in robot.trips} <= {"pallet"}
    cell.settle()
    assert np.linalg.norm(cell.box_pose("a")[0] - (1.15, 0.0, 0.125)) < 0.02


def test_a_pad_that_finds_no_face_to_seal_on_feels_on_until_it_meets_it() -> None:
    cell = _cell([box("a", (1.0, -0.2, 0.0), (1.3, 0.2, 0.25))])
    robot = CellRobot(cell, seed=0)
    look(robot)
    # a fault: vision put the top 2.5 cm higher than it is, so the pad stops short of it
    seen = robot.knowledge.pallet["a"]
    robot.knowledge.pallet["a"] = seen.model_copy(update={
        "center": (seen.center[0], seen.center[1], seen.center[2] + 0.0125),
        "size": (seen.size[0], seen.size[1], seen.size[2] + 0.025)})
    assert robot.approach("a", "vertical").ok
    gap = cell.tcp_pose("vertical").translation[2] - (cell.box_pose("a")[0][2] + 0.125)
    assert gap > 0.02  # beyond what the suction seals across
    report = robot.grasp()
    assert report.ok, report.reason
    assert robot.creeps == 1
    assert cell.held is not None and cell.held.box == "a"


def test_an_insert_stopped_well_short_of_its_spot_comes_out_and_goes_elsewhere() -> None:
    # seed 11: a case the cell had placed moved, unseen, under the next case's spot; the
    # guard stopped that case 25 cm above its spot and it was let go there: it fell onto
    # the other and slid out of the trolley. Here a case the cell does not know of stands
    # where the first spot is
    cell = settled_cell([box("c", (1.02, -0.33, 0.0), (1.37, -0.07, 0.22)),
                         box("ghost", (1.06, -1.40, 0.55), (1.40, -1.07, 0.75))])
    robot = CellRobot(cell, speed=1.0, seed=3)
    look(robot)
    assert "ghost" not in robot.knowledge.ids()  # the cameras do not see into trolleys
    steps = [robot.approach("c"), robot.grasp(), robot.transfer("trolley4/2"), robot.release()]
    assert all(s.ok for s in steps), [s.reason for s in steps]
    assert robot.felt >= 1  # stopped above the ghost, out again, another spot
    assert any(k.startswith("felt/") for k in robot.knowledge.placed)
    assert cell.in_compartment("c", "trolley4/2")
    assert cell.box_pose("c")[0][2] - 0.11 < 0.56  # on the compartment's floor
    assert cell.moved_boxes(exclude=["c"]) == []
    cell.close()

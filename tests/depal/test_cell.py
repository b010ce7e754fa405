"""The simulated cell: layout, a full pick and place, suction rules, collapses, the camera."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("pinocchio")
pytest.importorskip("ompl")

from depal.cell import Cell, CellRobot, load_layout, suction
from depal.cell.perception import VisionSystem
from depal.selection.cases import GraspMode

from .conftest import box, look, settled_cell

# a small pallet: two cases side by side, one on the left one, one behind
SMALL = [
    box("a", (1.0, -0.35, 0.0), (1.4, -0.05, 0.25)),
    box("b", (1.0, -0.03, 0.0), (1.4, 0.27, 0.25)),
    box("c", (1.02, -0.33, 0.25), (1.37, -0.07, 0.47)),
    box("d", (1.45, -0.3, 0.0), (1.85, 0.1, 0.3)),
]


_cell = settled_cell


def test_layout_is_the_papers_cell() -> None:
    layout = load_layout()
    (x0, x1), (y0, y1) = layout.cell.x, layout.cell.y
    assert (x1 - x0, y1 - y0) == (5.0, 5.0)
    kinds = [u.kind for u in layout.storage]
    assert kinds.count("trolley") == 6 and kinds.count("shelf") == 1
    assert all(abs(u.center[1]) > 1.0 for u in layout.storage if u.kind == "trolley")  # sides
    shelf = next(u for u in layout.storage if u.kind == "shelf")
    assert shelf.center[0] < -1.0  # at the rear
    comps = layout.compartments()
    assert len(comps) == 6 * 2 + 4 and "trolley2/1" in comps
    for comp in comps.values():
        # open towards the robot: the inward direction points away from the base
        assert float(comp.inward[:2] @ comp.center[:2]) > 0
        assert x0 < comp.center[0] < x1 and y0 < comp.center[1] < y1
    cam = layout.camera
    assert 0.0 < cam.position[0] < layout.pallet.center[0] - layout.pallet.size[0] / 2
    assert cam.target[0] > cam.position[0]  # between robot and pallet, facing it


def test_pick_from_the_top_and_place_into_a_trolley() -> None:
    cell = _cell(SMALL)
    robot = CellRobot(cell, speed=1.0, seed=3)
    look(robot)  # what the skills know of the cases is what the camera saw
    cell.labels["c"] = "+x"  # its label on the side away from the robot
    steps = [robot.approach("c"), robot.grasp()]
    assert all(s.ok for s in steps), [s.reason for s in steps]
    assert cell.held is not None and cell.held.mode is GraspMode.VERTICAL
    # the cell does not know where the label is: it shows the sides in turn (−x, −y, +x)
    shown = [robot.to_reader(turn) for turn in range(3)]
    assert all(s.ok for s in shown), [s.reason for s in shown]
    assert cell.reader_reads("c")
    steps += shown
    steps += [robot.transfer("trolley4/2"), robot.release()]
    assert all(s.ok for s in steps), [s.reason for s in steps]
    # the case ends inside the compartment, nothing else moved, the arm touched nothing
    assert cell.in_compartment("c", "trolley4/2")
    assert cell.compartment_of("c") == "trolley4/2"
    assert cell.moved_boxes(exclude=["c"]) == []
    assert cell.robot_contacts == 0
    assert cell.held is None
    total = sum(s.sim_s for s in steps)
    assert total == pytest.approx(cell.time - 1.0, abs=1.5)  # less the initial settle
    assert 3.0 < total < 30.0


def test_horizontal_grasp_from_the_front_face() -> None:
    cell = _cell([box("base", (1.1, -0.25, 0.0), (1.5, 0.25, 0.3)),
                  box("up", (1.15, -0.2, 0.3), (1.45, 0.15, 0.52))])
    robot = CellRobot(cell, seed=1)
    look(robot)  # what the skills know of the cases is what the camera saw
    assert robot.approach("up", "horizontal").ok
    tcp = cell.tcp_pose("horizontal")
    assert tcp.rotation[:, 2] @ np.array([1.0, 0.0, 0.0]) > 0.999  # pad normal +x
    assert robot.grasp().ok
    assert robot.transfer("trolley1/2").ok and robot.release().ok
    assert cell.in_compartment("up", "trolley1/2")
    assert cell.moved_boxes(exclude=["up"]) == []


def test_suction_needs_the_pad_on_the_right_face() -> None:
    cell = _cell([box("a", (1.0, -0.2, 0.0), (1.3, 0.2, 0.25))])
    robot = CellRobot(cell, seed=0)
    look(robot)  # what the skills know of the cases is what the camera saw
    assert robot.approach("a", "vertical").ok
    # the vertical pad lies on the top face; the horizontal one is elsewhere
    refused = suction.grasp(cell, "a", "horizontal")
    assert not refused.ok and refused.reason is not None
    assert cell.held is None
    assert suction.grasp(cell, "a", "vertical").ok
    assert cell.held is not None and cell.held.box == "a"
    assert not suction.grasp(cell, "a", "vertical").ok  # already holding
    # a held case follows the pad (the constraint acts in physics steps)
    z0 = cell.box_pose("a")[0][2]
    q = cell.arm()
    q[1] -= 0.1  # A2 back: the flange rises
    cell.set_arm(q)
    cell.step(0.5)
    assert cell.box_pose("a")[0][2] > z0 + 0.02
    assert suction.release(cell) == "a" and cell.held is None
    far = Cell(seed=0)
    far.load_pallet([box("z", (1.5, 0.4, 0.0), (1.8, 0.7, 0.2))])
    assert not suction.grasp(far, "z", "vertical").ok  # the pad is nowhere near


def test_collapse_is_detected_when_a_support_is_removed() -> None:
    cell = _cell([box("under", (1.2, -0.2, 0.0), (1.6, 0.2, 0.3)),
                  box("over", (1.25, -0.15, 0.3), (1.55, 0.15, 0.5)),
                  box("aside", (1.2, 0.3, 0.0), (1.5, 0.6, 0.3))])
    assert cell.moved_boxes() == []
    cell.remove_box("under")  # as if it had been pulled out without lifting "over" first
    cell.settle(max_s=2.0)
    assert cell.moved_boxes() == ["over"]
    # only what the caller names (the case it handled, the stored ones) is left out
    assert cell.moved_boxes(exclude=["over"]) == []


def test_a_load_put_to_sleep_wakes_where_a_case_is_pulled_from_under_another() -> None:
    import pybullet as p

    cell = _cell([box("under", (1.2, -0.2, 0.0), (1.6, 0.2, 0.3)),
                  box("over", (1.25, -0.15, 0.3), (1.55, 0.15, 0.5)),
                  box("aside", (1.2, 0.3, 0.0), (1.5, 0.6, 0.3))])
    cell.doze()  # all at rest: Bullet steps none of them now
    body = cell.boxes["under"]
    cell.grip(body)  # what a grasp does: the case taken is woken
    start = cell.box_pose("under")[0]
    cid = cell.bc.createConstraint(body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                   start.tolist())
    for k in range(240):  # pulled out towards -y in a second
        cell.bc.changeConstraint(cid, (start + np.array([0.0, -0.7 * k / 240, 0.02])).tolist(),
                                 maxForce=5000)
        cell._step()
    cell.bc.removeConstraint(cid)
    cell.settle(max_s=2.0)
    # what stood on it woke and went with it; what nothing touched slept on
    assert cell.box_pose("under")[0][1] < start[1] - 0.6
    assert cell.moved_boxes(exclude=["under"]) == ["over"]
    assert cell.box_pose("over")[0][1] < -0.2


def test_same_seed_same_world() -> None:
    poses = []
    for _ in range(2):
        cell = _cell(SMALL, seed=7)
        robot = CellRobot(cell, seed=7)
        look(robot)  # what the skills know of the cases is what the camera saw
        assert robot.approach("c").ok and robot.grasp().ok
        poses.append((cell.time, cell.arm(), {k: cell.box_pose(k)[0] for k in cell.boxes}))
        cell.close()
    (t1, q1, p1), (t2, q2, p2) = poses
    assert t1 == t2 and np.array_equal(q1, q2)
    assert all(np.array_equal(p1[k], p2[k]) for k in p1)


def test_camera_sees_front_cases_not_hidden_ones() -> None:
    # "hidden" stands behind "front" (taller) and under "lid", which rests on "front" only
    cell = _cell([
        box("front", (1.0, -0.3, 0.0), (1.4, 0.3, 0.4)),
        box("hidden", (1.41, -0.15, 0.0), (1.71, 0.15, 0.3)),
        box("lid", (1.0, -0.3, 0.4), (1.75, 0.3, 0.6)),
        box("side", (1.0, -0.8, 0.0), (1.4, -0.5, 0.3)),
    ])
    assert cell.moved_boxes() == []
    # labels: on the faces toward the robot, on the lid's top, on the side case's far side
    cell.labels.update({"front": "-x", "hidden": "-x", "lid": "+z", "side": "+x"})
    # the main camera alone, on the robot's side of the pallet
    vision = VisionSystem.for_cell(cell, seed=0, others=())
    seen = vision.perceive(cell)
    assert seen.detected == ["front", "lid", "side"]
    assert seen.views["hidden"].pixels == 0
    # recognised exactly when its label is in view: not the side case's, facing away
    assert seen.recognised == ["front", "lid"]
    assert seen.views["side"].label_expected == 0
    by_id = {b.id: b for b in seen.boxes}
    assert set(by_id) == {"front", "lid", "side"}
    assert np.allclose(by_id["side"].center, (1.2, -0.65, 0.15), atol=0.01)
    # the camera across the pallet sees the far sides: the hidden case's face under the
    # lid's overhang, and the side case's label
    both = VisionSystem.for_cell(cell, seed=0).perceive(cell)
    assert both.detected == ["front", "hidden", "lid", "side"]
    hidden = next(b for b in both.boxes if b.id == "hidden")
    assert both.views["hidden"].fit == "front"  # its far face only: its depth unknown
    assert hidden.center[0] + hidden.size[0] / 2 == pytest.approx(1.71, abs=0.02)
    assert hidden.center[1] == pytest.approx(0.0, abs=0.02)
    assert both.recognised == ["front", "lid", "side"]
    cell.labels["side"] = "-x"
    assert VisionSystem.for_cell(cell, seed=0, others=()).perceive(cell).recognised == [
        "front", "lid", "side"]
    never = VisionSystem.for_cell(cell, seed=0, read_chance=0.0, others=()).perceive(cell)
    assert never.recognised == [] and never.detected == seen.detected
    assert all(b.barcode is None for b in never.boxes)


def test_poses_come_from_depth_seeded_and_within_a_centimetre() -> None:
    cell = _cell(SMALL)
    runs = [VisionSystem.for_cell(cell, seed=5, read_chance=0.5).perceive(cell) for _ in range(2)]
    assert runs[0].recognised == runs[1].recognised
    assert [b.center for b in runs[0].boxes] == [b.center for b in runs[1].boxes]
    other = VisionSystem.for_cell(cell, seed=6, read_chance=0.5).perceive(cell)
    assert [b.center for b in other.boxes] != [b.center for b in runs[0].boxes]  # noise drawn
    truth = {k: cell.box_state(k) for k in cell.boxes}
    assert {b.id for b in runs[0].boxes} == {"a", "b", "c", "d"}
    assert runs[0].views["a"].fit == "front"  # its top is under c; its depth is a guess
    for b in runs[0].boxes:
        t = truth[b.id]
        front_only = runs[0].views[b.id].fit == "front"
        tol = 0.02 if front_only else 0.01
        assert abs(b.center[2] + b.size[2] / 2 - t.center[2] - t.size[2] / 2) < tol, b.id
        if front_only and b.barcode is None:  # no manifest tells its depth
            continue
        assert np.hypot(b.center[0] - t.center[0], b.center[1] - t.center[1]) < 0.01, b.id
        assert abs(math.remainder(b.yaw - t.yaw, math.pi / 2)) < math.radians(2), b.id


def test_a_case_with_a_corner_under_a_trolley_shelf_slides_out_before_it_rises() -> None:
    # knocked askew, "askew" stands with a corner 3 cm into trolley1, under its upper
    # shelf (0.55 m): a straight rise would lift the shelf
    cell = settled_cell([box("base", (1.0, 0.3, 0.0), (1.5, 1.0, 0.2)),
                         box("askew", (1.05, 0.6, 0.2), (1.45, 1.08, 0.5))])
    robot = CellRobot(cell, seed=1)
    look(robot)
    assert robot.approach("askew", "vertical").ok
    report = robot.grasp()
    assert report.ok, report.reason
    lift = robot._took.lines  # out from under the shelf, then up
    start, slid, top = (robot.kr60.fk(q, "tcp_vertical").translation
                        for q in (lift[0][0], lift[0][-1], lift[-1][-1]))
    assert len(lift) == 2 and slid[1] < start[1] - 0.03 and slid[2] < start[2] + 0.02
    assert top[2] > slid[2] + 0.03  # then up (as far as the trolley beside it lets it)
    assert cell.moved_boxes(exclude=["askew"]) == []
    cell.close()


def _over_the_pallet():
    """SMALL seen from home, then the arm over it (c approached, backed off): the cell,
    the robot, the cameras and whether solids stand between them and a case seen."""
    from depal.cell.label_reading import box_corners

    cell = _cell(SMALL)
    robot = CellRobot(cell, speed=1.0, seed=3)
    look(robot)
    vision = VisionSystem.for_cell(cell)
    regions = [box_corners(b) for b in robot.knowledge.pallet.values()]

    def hides(parts: list[np.ndarray]) -> bool:
        return any(cam.blocks_view(parts, regions) for cam in vision.cameras)

    assert robot.approach("c").ok and robot.back_off().ok
    return cell, robot, vision, hides


def test_the_arm_steps_out_of_the_cameras_way_nearby_not_home() -> None:
    cell, robot, vision, hides = _over_the_pallet()
    assert hides(cell.arm_parts())
    q_now, home = cell.arm(), np.asarray(cell.layout.home)
    q = robot.clear_view_pose(hides)
    assert q is not None and not hides(robot.scene.arm_parts(q))
    # sooner reached than home, where the arm used to go (A1 half a turn away)
    reach = robot.kr60.vmax
    assert np.max(np.abs(q - q_now) / reach) < 0.6 * np.max(np.abs(home - q_now) / reach)
    assert robot.clear_view(hides).ok
    assert not hides(cell.arm_parts())  # the view the cell gets now is whole
    assert not any(v.by_arm for v in vision.update(cell, robot.knowledge).views.values())
    assert cell.moved_boxes() == []


def test_a_case_seen_inside_the_arm_does_not_keep_it_from_stepping_out_of_the_way() -> None:
    # a frame taken with the arm over the load may show a case where the arm stands, fitted
    # around it (seed 17's b20, 8 cm into the arm's base link): every later plan failed
    # "stuck in collision", and the rest of the pallet was reported unseen
    cell, robot, _, hides = _over_the_pallet()
    # the ghost around the first link's box (which only A1 turns): no small step of the
    # joints gets the arm out of it
    first = robot.scene.arm_parts(cell.arm())[1]
    lo, hi = first.min(axis=0), first.max(axis=0)
    robot.knowledge.pallet["ghost"] = box("ghost", tuple(lo + 0.05), tuple(hi - 0.05))
    robot._sync()
    assert robot.scene.in_collision(cell.arm())
    assert robot.clear_view(hides).ok
    assert not hides(cell.arm_parts())
    cell.close()


def test_a_case_the_arm_hides_whole_from_the_main_camera_is_seen_behind_the_arm() -> None:
    from depal.cell.camera import capture

    cell = _cell(SMALL)
    robot = CellRobot(cell, speed=1.0, seed=3)
    look(robot)
    vision = VisionSystem.for_cell(cell)
    assert robot.approach("c").ok  # the pad on c: the arm over all of it in the main camera
    main, other = (capture(cell, cam).segmentation == cell.boxes["c"] for cam in vision.cameras)
    assert not main.any() and other.any()
    view = vision.update(cell, robot.knowledge).views["c"]
    assert view.by_arm  # what the other camera sees of it lies behind the arm
    cell.close()


def test_a_case_dropped_on_the_way_is_reported_over_what_it_fell() -> None:
    layout = load_layout()
    assert layout.under(1.3, 0.0) == "the pallet"
    assert layout.under(1.05, -1.43) == "trolley4"
    assert layout.under(-1.55, 0.5) == "shelf1"  # turned a quarter: its width along y
    assert layout.under(2.5, 2.0) == "the floor"
    cell = _cell(SMALL)
    robot = CellRobot(cell, speed=1.0, seed=3)
    look(robot)
    assert robot.approach("c").ok and robot.grasp().ok
    report = robot.transfer("trolley4/2", drop_at=0.97)  # the suction fails nearly there
    assert report.dropped and robot.dropped_at is not None
    assert layout.under(*robot.dropped_at[:2]) == "trolley4"

"""The cell knows what its camera tells it: poses and sizes fitted to noisy depth, the
planning scene made of perceived cases, never of the simulator's bodies."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("pinocchio")

from depal.cell.box_fit import face_tilt, fit_top, lay_footprint
from depal.cell.camera import DepthNoise
from depal.cell.layout import ROBOTS_DIR, load_layout
from depal.cell.perception import VisionSystem
from depal.cell.robot import CellRobot
from depal.cell.world import Cell
from depal.errors import DataError
from depal.selection.generator import PalletSpec, generate_pallet

from .conftest import box, look, settled_cell


def _rectangle_points(yaw: float, size=(0.4, 0.3), step=0.009, z=0.5) -> np.ndarray:
    g = np.mgrid[-0.5:0.5:step, -0.5:0.5:step].reshape(2, -1).T
    c, s = math.cos(yaw), math.sin(yaw)
    local = g @ np.array([[c, -s], [s, c]])
    inside = (np.abs(local[:, 0]) < size[0] / 2) & (np.abs(local[:, 1]) < size[1] / 2)
    pts = g[inside] + (1.2, 0.3)
    return np.column_stack([pts, np.full(len(pts), z)])


@pytest.mark.parametrize("yaw_deg", [0.0, 2.0, -7.0, 25.0])
def test_a_top_face_gives_its_yaw_centre_and_footprint(yaw_deg: float) -> None:
    fit = fit_top(_rectangle_points(math.radians(yaw_deg)))
    assert fit is not None
    assert abs(math.degrees(math.remainder(fit.yaw - math.radians(yaw_deg), math.pi / 2))) < 1.0
    assert np.allclose(fit.center_xy, (1.2, 0.3), atol=0.005)
    assert np.allclose(sorted(fit.footprint), (0.3, 0.4), atol=0.01)
    assert fit.top_z == pytest.approx(0.5)


def test_a_side_a_taller_case_covers_a_third_of_is_hidden() -> None:
    # a case standing on the +x end of this top, over its first third along y (seed 14's
    # b22 on b14: the top seen there ends where it begins, the fitted edge short of the
    # real one, and b14 was lifted with b22 and the case on it still on top)
    top = _rectangle_points(0.0, size=(0.3, 0.6))  # x 1.05..1.35, y 0..0.6

    def covered(samples: np.ndarray, _z: float) -> np.ndarray:
        return (samples[:, 0] > 1.35) & (samples[:, 1] < 0.25)

    fit = fit_top(top, occluded=covered)
    assert fit is not None
    turned = abs(fit.yaw) > math.pi / 4  # canonical: its x may run along y
    assert fit.occluded == ((False, False, False, True) if turned
                            else (False, True, False, False))


def test_lines_of_a_top_face_seen_through_gaps_are_not_taken_for_a_face() -> None:
    # a case under two others: its front rim, and a line of its top through the gap
    # between them (as on a pallet where this fit once made a box 15 cm off the pallet)
    rim = np.column_stack([np.full(60, 0.91), np.linspace(-0.26, 0.15, 60), np.full(60, 0.59)])
    slit = np.column_stack([np.linspace(0.91, 1.26, 40), np.full(40, -0.048), np.full(40, 0.59)])
    front = np.column_stack([np.full(300, 0.908), np.tile(np.linspace(-0.26, 0.15, 30), 10),
                             np.repeat(np.linspace(0.31, 0.57, 10), 30)])
    assert fit_top(np.vstack([rim, slit, front])) is None
    # the same face seen whole is a face
    whole = _rectangle_points(0.0, size=(0.36, 0.41), z=0.59)
    assert fit_top(np.vstack([whole, front])) is not None


def test_a_case_lying_tilted_is_told_from_an_upright_one_by_its_faces() -> None:
    rng = np.random.default_rng(5)
    top = _rectangle_points(0.3)  # level, seen from above
    front = np.column_stack([np.full(200, 1.0), rng.uniform(0.2, 0.4, 200),
                             rng.uniform(0.3, 0.5, 200)])  # plumb, a side in view
    upright = np.vstack([top, front]) + rng.normal(0.0, 0.003, (len(top) + 200, 3))
    assert face_tilt(upright) < 2.0
    for deg in (15.0, 30.0):  # the same top, turned about the y axis
        t = math.radians(deg)
        turn = np.array([[math.cos(t), 0.0, math.sin(t)], [0.0, 1.0, 0.0],
                         [-math.sin(t), 0.0, math.cos(t)]])
        tilted = (top - top.mean(axis=0)) @ turn.T + rng.normal(0.0, 0.003, top.shape)
        assert face_tilt(tilted) == pytest.approx(deg, abs=2.0)
    assert face_tilt(top[:10]) is None


def test_a_case_bridging_two_cases_stands_on_them_though_each_holds_little_of_it() -> None:
    from depal.cell.box_fit import BoxFit, rect_corners
    from depal.cell.camera import Camera

    vision = VisionSystem(Camera.from_spec(load_layout().camera),
                          pallet=((0.9, 1.7), (-0.8, 0.8), 0.0))

    def top(x, y, sx, sy, z_top, low):
        return BoxFit(np.array([x, y]), 0.0, np.array([sx, sy]), z_top, low, 100)

    upper = top(1.3, 0.0, 0.4, 0.4, 0.35, 0.20)  # its bottom edge hidden by what is in front
    corners = rect_corners(upper.center_xy, 0.0, upper.footprint - 0.02)
    # two cases 20 cm tall under its two edges, each under a tenth of it
    fits = {"u": upper, "l": top(1.06, 0.0, 0.16, 0.4, 0.2, 0.0),
            "r": top(1.54, 0.0, 0.16, 0.4, 0.2, 0.0)}
    assert vision._support("u", upper, corners, fits) == pytest.approx(0.2)
    # under one edge only, a neighbour's perceived edge: not what it stands on
    del fits["r"]
    assert vision._support("u", upper, corners, fits) == pytest.approx(0.0)


def test_a_known_footprint_grows_away_from_the_side_seen_whole() -> None:
    # seen 0.2 along x with its −x side hidden: the case reaches further towards −x
    ext, shift = lay_footprint(np.array([0.2, 0.3]), (True, False, False, False), (0.3, 0.4))
    assert np.allclose(ext, (0.4, 0.3))  # turned: 0.3 seen whole along y must match
    assert shift[0] == pytest.approx(-0.1) and shift[1] == 0.0


def test_a_generated_pallet_is_perceived_to_a_centimetre_once_read() -> None:
    pallet = generate_pallet(4, PalletSpec(height_z=1.0))
    # every label on top: vision reads every case whose top it sees
    pallet = pallet.model_copy(update={"boxes": [
        b.model_copy(update={"label_face": "+z"}) for b in pallet.boxes]})
    cell = Cell(seed=4)
    cell.load_pallet(pallet)
    vision = VisionSystem.for_cell(cell, seed=4, read_chance=1.0, manifest=pallet.boxes)
    per = vision.perceive(cell)
    # a case with another on it shows part of its top: where it reaches under that one is
    # ambiguous until it is uncovered (the cell never takes it before)
    truth = {k: cell.box_state(k) for k in cell.boxes}
    covered = {k for k, b in truth.items() for o in truth.values()
               if o.id != k and abs(o.center[2] - o.size[2] / 2 - b.center[2] - b.size[2] / 2)
               < 0.02 and all(abs(o.center[i] - b.center[i]) < (o.size[i] + b.size[i]) / 2
                              for i in (0, 1))}
    read = [b for b in per.boxes if b.id in per.recognised and per.views[b.id].fit == "top"
            and b.id not in covered]
    assert len(read) >= 5
    for b in read:
        t = cell.box_state(b.id)
        assert math.dist(b.center, t.center) < 0.02, b.id
        assert abs(math.remainder(b.yaw - t.yaw, math.pi / 2)) < math.radians(2), b.id
    # nothing believed much shorter than it is (a case set down into what is under it)
    for b in per.boxes:
        assert b.size[2] > cell.box_state(b.id).size[2] - 0.03, b.id
    cell.close()


def test_the_planning_scene_holds_what_the_camera_saw_not_the_simulator() -> None:
    # "hidden" stands behind the taller "front" and under "lid": the main camera cannot
    # see it (and here it is the only one)
    cell = settled_cell([
        box("front", (1.0, -0.3, 0.0), (1.4, 0.3, 0.4)),
        box("hidden", (1.41, -0.15, 0.0), (1.71, 0.15, 0.3)),
        box("lid", (1.0, -0.3, 0.4), (1.75, 0.3, 0.6)),
    ])
    robot = CellRobot(cell, seed=0)
    look(robot, others=())
    robot._sync()
    assert "hidden" not in robot.scene.box_ids()
    assert {"front", "lid"} <= set(robot.scene.box_ids())
    # the scene's copy of "lid" stands where vision put it (within noise of the truth,
    # never exactly there)
    body = robot.scene.box_bodies(["lid"])
    pos, _ = robot.scene.client.getBasePositionAndOrientation(next(iter(body)))
    perceived = robot.knowledge.pallet["lid"].center
    assert np.allclose(pos, perceived)
    assert not np.allclose(perceived, cell.box_state("lid").center, atol=1e-6)
    cell.close()


def test_depth_noise_is_seeded_and_drops_pixels() -> None:
    rng = [np.random.default_rng(3) for _ in range(2)]
    depth = np.full((40, 40), 2.0)
    a, b = (DepthNoise(0.003, 0.1).apply(depth, r) for r in rng)
    assert np.array_equal(a, b, equal_nan=True)
    assert 0.05 < np.isnan(a).mean() < 0.15
    assert 0.002 < np.nanstd(a) < 0.004


def _refused(tmp_path, change) -> str:
    """The problems ``load_layout`` reports for the default cell file with ``change`` made."""
    data = json.loads((ROBOTS_DIR / "cell.json").read_text(encoding="utf-8"))
    change(data)
    data["robot"]["urdf"] = str(ROBOTS_DIR / data["robot"]["urdf"])
    path = tmp_path / "cell.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(DataError) as err:
        load_layout(path)
    return str(err.value.problems)


def test_a_negative_depth_noise_is_refused_naming_the_field(tmp_path) -> None:
    problems = _refused(tmp_path, lambda d: d["camera"].update(depth_noise=-0.001))
    assert "camera.depth_noise" in problems


def _heavy_case_taken_at(offset_y: float, kg: float = 40.0):
    """A ``kg`` case (0.6 m wide) taken with the pad ``offset_y`` off its centre (the cell
    told so), carried to a trolley: the transfer's report."""
    heavy = box("heavy", (1.0, -0.3, 0.0), (1.4, 0.3, 0.3)).model_copy(update={"weight": kg})
    cell = settled_cell([heavy])
    robot = CellRobot(cell, seed=0)
    look(robot)
    seen = robot.knowledge.pallet["heavy"]
    # the cell believes the case stands off to the side: its pad lands off its centre
    robot.knowledge.pallet["heavy"] = seen.model_copy(update={
        "center": (seen.center[0], seen.center[1] + offset_y, seen.center[2]),
        "size": (seen.size[0], 0.1, seen.size[2]), "weight": kg})
    assert robot.approach("heavy", "vertical").ok
    lift = robot.grasp()
    return robot, lift


def test_a_heavy_case_taken_centrally_holds() -> None:
    robot, lift = _heavy_case_taken_at(0.0)
    assert lift.ok, lift.reason
    assert robot.cell.held is not None


def test_a_heavy_case_taken_at_its_edge_slips() -> None:
    # 40 kg 25 cm off the pad's centre: the moment peels the 160 mm pad off
    robot, lift = _heavy_case_taken_at(0.25)
    assert not lift.ok and lift.reason.startswith("slips: ")
    assert robot.cell.held is None


def test_the_wrist_measures_where_a_misjudged_case_hangs_and_the_arm_carries_it_so() -> None:
    # 20 kg taken 15 cm off its centre, the cell believing it central: it holds at rest
    # and would peel off at full speed; the wrist's torque tells how far off it hangs
    robot, lift = _heavy_case_taken_at(0.15, kg=20.0)
    assert lift.ok, lift.reason
    assert robot.knowledge.held.lever == pytest.approx(0.15, abs=0.01)
    assert robot.knowledge.held_offset() == robot.knowledge.held.lever
    move = robot.transfer("trolley1/2")
    assert move.ok and not move.dropped, move.reason
    assert robot.cell.held is not None


def test_a_case_vision_misplaced_is_recentred_where_the_wrist_says_it_hangs() -> None:
    # vision puts a case 8 cm off where it stands (seed 9's b14 was 12.5 cm off: placed by
    # that belief, it met a neighbour's top high above its spot and fell beside it); the
    # pad lands 8 cm off the case's centre, and the wrist's torque says where it hangs
    case = box("case", (1.0, -0.3, 0.0), (1.4, 0.3, 0.3)).model_copy(update={"weight": 12.0})
    cell = settled_cell([case])
    robot = CellRobot(cell, seed=0)
    look(robot)
    seen = robot.knowledge.pallet["case"]
    robot.knowledge.pallet["case"] = seen.model_copy(update={
        "center": (seen.center[0] + 0.05, seen.center[1] + 0.06, seen.center[2])})
    assert robot.approach("case", "vertical").ok and robot.grasp().ok
    assert robot.knowledge.recentred == 1
    believed = robot.knowledge.held_at(robot.tcp_now()).pose.translation
    true = cell.box_pose("case")[0]
    assert np.hypot(*(believed - true)[:2]) < 0.01  # was 0.078
    assert robot.transfer("trolley1/2").ok and robot.release().ok
    cell.settle()
    assert cell.in_compartment("case", "trolley1/2")


def test_a_case_vision_placed_well_is_not_moved_by_the_wrists_noise() -> None:
    case = box("case", (1.0, -0.3, 0.0), (1.4, 0.3, 0.3)).model_copy(update={"weight": 2.0})
    cell = settled_cell([case])
    robot = CellRobot(cell, seed=0)
    look(robot)
    assert robot.approach("case", "vertical").ok and robot.grasp().ok
    assert robot.knowledge.recentred == 0


def test_a_label_face_outside_the_five_is_refused_naming_the_field() -> None:
    from depal.selection.pallet import parse_pallet

    with pytest.raises(DataError) as err:
        parse_pallet({"boxes": [{"id": "b1", "size": [0.3, 0.3, 0.3],
                                     "center": [1.2, 0.0, 0.15], "label_face": "up"}]})
    assert "box b1: label_face" in str(err.value.problems) and "'+z'" in str(err.value.problems)


def test_a_pad_larger_than_the_gripper_is_refused_naming_the_field(tmp_path) -> None:
    problems = _refused(tmp_path, lambda d: d.update(gripper={"pad": [0.3, 0.3]}))
    assert "gripper: pad: 0.3 × 0.3 m is larger than the gripper" in problems


def _perceived(cell: Cell, box_id: str, **options):
    per = VisionSystem.for_cell(cell, seed=0, **options).perceive(cell)
    return next(b for b in per.boxes if b.id == box_id), per.views[box_id]


def test_the_camera_across_the_pallet_sees_the_top_a_taller_case_hides() -> None:
    # from the robot's side, "tall" hides the near half of "low"'s top
    cell = settled_cell([
        box("tall", (1.0, -0.3, 0.0), (1.3, 0.3, 0.7)),
        box("low", (1.32, -0.2, 0.0), (1.7, 0.2, 0.25)),
    ])
    main, view = _perceived(cell, "low", others=())
    assert view.fit == "top" and view.hidden[0]  # its −x side: behind "tall"
    assert min(main.size[:2]) < 0.25  # believed half as deep as it is
    fused, view = _perceived(cell, "low")
    assert sorted(fused.size[:2]) == pytest.approx([0.38, 0.4], abs=0.02)
    assert fused.center[:2] == pytest.approx((1.51, 0.0), abs=0.01)
    cell.close()


def test_a_case_under_another_seen_from_both_sides_has_its_depth_measured() -> None:
    cell = settled_cell([
        box("under", (1.0, -0.2, 0.0), (1.7, 0.2, 0.3)),
        box("lid", (0.95, -0.3, 0.3), (1.75, 0.3, 0.5)),
    ])
    main, view = _perceived(cell, "under", others=())
    assert view.fit == "front" and main.size[0] < 0.3  # its depth a guess
    fused, view = _perceived(cell, "under")
    assert view.fit == "front" and not any(view.hidden)
    assert fused.size[0] == pytest.approx(0.7, abs=0.03)
    assert fused.center[:2] == pytest.approx((1.35, 0.0), abs=0.02)
    cell.close()


def test_a_side_seen_whole_before_stays_when_only_the_view_of_it_is_lost() -> None:
    from depal.cell.knowledge import Knowledge

    knowledge = Knowledge()
    whole = box("b", (1.0, 0.3, 0.3), (1.38, 0.84, 0.63))
    knowledge.observe([whole], hidden={"b": (False, False, False, False)})
    # later its -y half is behind something nearer the cameras: seen 0.26 wide
    part = box("b", (1.0, 0.58, 0.3), (1.38, 0.84, 0.63))
    knowledge.observe([part], hidden={"b": (False, False, True, False)})
    assert knowledge.pallet["b"].size == pytest.approx(whole.size)
    assert knowledge.hidden["b"] == (False, False, False, False)
    # the case moved (its top is lower now): what is seen now is what it is
    fallen = box("b", (1.0, 0.58, 0.2), (1.38, 0.84, 0.53))
    knowledge.observe([fallen], hidden={"b": (False, False, True, False)})
    assert knowledge.pallet["b"].size == pytest.approx(fallen.size)


def test_a_case_seen_smaller_where_it_stood_is_the_same_case_seen_less() -> None:
    # seed 14's b14: 0.31 x 0.59, its +x side under a neighbour; then a frame that saw a
    # corner of it, no side bordering on what hid the rest: it did not shrink
    from depal.cell.knowledge import Knowledge

    knowledge = Knowledge()
    whole = box("b", (0.90, 0.21, 0.32), (1.21, 0.79, 0.48))
    knowledge.observe([whole], hidden={"b": (False, True, False, False)})
    corner = box("b", (0.90, 0.58, 0.17), (1.01, 0.80, 0.48))
    knowledge.observe([corner], hidden={"b": (False, False, False, False)})
    assert knowledge.pallet["b"].size == pytest.approx(whole.size)
    assert knowledge.pallet["b"].center == pytest.approx(whole.center)
    assert knowledge.hidden["b"] == (False, True, False, False)
    # seen whole again, larger: that is what it is
    larger = box("b", (0.90, 0.21, 0.32), (1.43, 0.79, 0.48))
    knowledge.observe([larger], hidden={"b": (False, False, False, False)})
    assert knowledge.pallet["b"].size == pytest.approx(larger.size)


def test_a_case_seen_by_its_face_then_by_its_top_is_what_its_top_shows() -> None:
    # seed 5's b12: its front, half hidden, was fitted 13 cm off along the face and kept
    # when its top came into view (the top lay inside it), its hidden +y side with it; the
    # cases on that side were lifted with it
    from depal.cell.knowledge import Knowledge

    knowledge = Knowledge()
    face = box("b12", (1.236, -0.934, 0.0), (1.691, -0.489, 0.32))
    knowledge.observe([face], hidden={"b12": (False, False, False, False)},
                      front_only=["b12"])
    top = box("b12", (1.229, -0.798, 0.0), (1.699, -0.498, 0.313))
    knowledge.observe([top], hidden={"b12": (False, False, False, True)})
    assert knowledge.pallet["b12"].center == pytest.approx(top.center)
    assert knowledge.hidden["b12"] == (False, False, False, True)
    # a top seen less again keeps the top seen before
    knowledge.observe([box("b12", (1.229, -0.798, 0.0), (1.45, -0.55, 0.313))],
                      hidden={"b12": (False, True, False, True)})
    assert knowledge.pallet["b12"].center == pytest.approx(top.center)


def test_a_case_put_back_that_tipped_over_forgets_the_height_measured_of_it() -> None:
    # seed 11's b10: measured 0.176 m tall at the reader, put back, it tipped onto its end;
    # seen again with that height laid over it, it was carried 21 cm shorter than it stood
    from depal.cell.frames import Pose
    from depal.cell.knowledge import Knowledge
    from depal.selection.cases import GraspMode

    knowledge = Knowledge()
    case = box("b10", (0.91, -0.80, 0.0), (1.34, -0.41, 0.176))
    knowledge.observe([case])
    tcp = Pose(np.diag([1.0, -1.0, -1.0]), np.array([1.125, -0.605, 0.178]))
    for seen_top, kept in ((0.176, True), (0.39, False)):
        knowledge.heights["b10"] = 0.176
        knowledge.hold(case, tcp, GraspMode.VERTICAL)
        knowledge.put_back(tcp)  # set down where it was taken
        seen = box("b10", (0.91, -0.80, 0.0), (1.34, -0.41, seen_top + 0.02))
        if not kept:  # on its end: a smaller footprint, taller
            seen = box("b10", (1.04, -0.80, 0.0), (1.21, -0.37, seen_top))
        got = knowledge.measured(seen)
        assert (got.size[2] == pytest.approx(0.176)) is kept
        assert ("b10" in knowledge.heights) is kept
    # dropped: where and how it lies only the camera can tell
    knowledge.heights["b10"] = 0.176
    knowledge.hold(case, tcp, GraspMode.VERTICAL)
    knowledge.let_go()
    assert "b10" not in knowledge.heights


def test_a_held_case_measured_shorter_than_believed_keeps_its_top_on_the_pad() -> None:
    # seen from above with no bottom edge in view, its height only bounded (0.35 m): the
    # station's height sensor finds its bottom 0.162 m under its top, twice over
    from depal.cell.frames import Pose
    from depal.cell.knowledge import Knowledge
    from depal.selection.cases import GraspMode

    knowledge = Knowledge()
    seen = box("b", (1.0, -0.2, 0.575), (1.49, 0.14, 0.925))
    tcp = Pose(np.diag([1.0, -1.0, -1.0]), np.array([1.245, -0.03, 0.927]))  # pad down
    knowledge.hold(seen, tcp, GraspMode.VERTICAL)
    for _ in range(2):
        knowledge.learn_bottom(0.763, tcp)
        corners = knowledge.held_at(tcp).corners()
        assert corners[:, 2].max() == pytest.approx(0.925, abs=1e-6)  # the top stays
        assert corners[:, 2].min() == pytest.approx(0.763, abs=1e-6)
    assert knowledge.held.size[2] == pytest.approx(0.162)


def test_the_reader_station_measures_the_side_it_is_shown() -> None:
    from depal.cell.frames import Pose
    from depal.cell.knowledge import Knowledge
    from depal.selection.cases import GraspMode

    knowledge = Knowledge()
    # vision saw 0.2 of a case 0.45 deep along x (its +x part hidden behind a neighbour)
    seen = box("b", (1.0, -0.1, 0.3), (1.2, 0.1, 0.5))
    knowledge.observe([seen])
    tcp = Pose(np.eye(3), np.array([1.1, 0.0, 0.5]))
    knowledge.hold(seen, tcp, GraspMode.VERTICAL)
    # the case held at the station: its +x side (turn 2) toward a window at x = 2.0
    # that looks along -x; the true +x side stands at x = 1.45, 0.55 m in front of it
    knowledge.learn_face(2, 0.55, tcp, (2.0, 0.0), (-1.0, 0.0))
    now = knowledge.held_at(tcp)
    lo, hi = now.corners().min(axis=0), now.corners().max(axis=0)
    assert hi[0] == pytest.approx(1.45) and lo[0] == pytest.approx(1.0)  # the -x side stays
    assert knowledge.held.size == pytest.approx((0.45, 0.2, 0.2))
    # within the sensor's noise: nothing changes
    knowledge.learn_face(2, 0.553, tcp, (2.0, 0.0), (-1.0, 0.0))
    assert knowledge.held.size == pytest.approx((0.45, 0.2, 0.2))


def test_a_case_vision_read_the_label_of_takes_the_manifests_size_when_held() -> None:
    from depal.cell.frames import Pose
    from depal.cell.knowledge import Knowledge, products
    from depal.selection.cases import GraspMode

    knowledge = Knowledge()
    truth = box("b", (1.0, -0.1, 0.3), (1.45, 0.25, 0.5)).model_copy(
        update={"barcode": "8001234567897", "weight": 7.5})
    knowledge.manifest = products([truth])
    seen = box("b", (1.0, -0.1, 0.3), (1.4, 0.1, 0.5)).model_copy(
        update={"barcode": "8001234567897"})
    knowledge.observe([seen], hidden={"b": (False, True, False, True)})  # +x, +y hidden
    tcp = Pose(np.eye(3), np.array([1.2, 0.0, 0.5]))
    knowledge.hold(seen, tcp, GraspMode.VERTICAL)
    assert knowledge.held.size == pytest.approx((0.45, 0.35, 0.2))
    assert knowledge.held.box.weight == 7.5
    lo = knowledge.held_at(tcp).corners().min(axis=0)
    assert lo[:2] == pytest.approx((1.0, -0.1))  # it grows away from the sides seen whole


def test_a_case_seen_in_part_is_carried_as_if_its_centre_were_as_far_off_as_it_may_be() -> None:
    from depal.cell.frames import Pose
    from depal.cell.knowledge import Knowledge
    from depal.selection.cases import GraspMode

    knowledge = Knowledge()
    knowledge.manifest = {"8001234567897": box("m", (0, 0, 0), (0.6, 0.4, 0.3))}
    seen = box("b", (1.0, -0.1, 0.3), (1.2, 0.1, 0.5))
    knowledge.observe([seen], hidden={"b": (False, True, False, False)})  # +x hidden
    tcp = Pose(np.eye(3), np.array([1.1, 0.0, 0.5]))
    knowledge.hold(seen, tcp, GraspMode.VERTICAL)
    # it may be 0.6 long: its centre up to 0.2 m past the pad along +x
    assert knowledge.held_offset() == pytest.approx(0.2)
    # the reader station measured its +x side: the centre is where the cell believes it
    knowledge.learn_face(2, 0.55, tcp, (2.0, 0.0), (-1.0, 0.0))
    assert knowledge.held_offset() == pytest.approx(0.125)


def test_a_case_fallen_beside_the_pallet_stands_on_the_floor() -> None:
    # seed 11's b10 fell off onto its end beside the pallet: believed to stand on the
    # pallet's top, it was carried 15 cm shorter than it stood and hit a shelf's board
    cell = settled_cell([
        box("deck", (1.2, -0.2, 0.0), (1.5, 0.2, 0.2)),
        box("fallen", (0.70, -0.15, -0.15), (0.88, 0.15, 0.25)),
    ])
    fallen, _ = _perceived(cell, "fallen")
    assert fallen.size[2] == pytest.approx(0.40, abs=0.02)
    assert fallen.center[2] - fallen.size[2] / 2 == pytest.approx(-0.15, abs=0.02)
    deck, _ = _perceived(cell, "deck")  # one on the deck still stands on the deck
    assert deck.center[2] - deck.size[2] / 2 == pytest.approx(0.0, abs=0.01)
    cell.close()

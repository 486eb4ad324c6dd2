"""The camera model behind the parallax correction: the calibration recovers the camera from the
floor markers, the nightstand's top (0.7 m up) is placed through its own plane, and an old
homography-only calibration says why it cannot place the robot instead of placing it wrong."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from test_vision_support import (
    _calibration,
    angle_error,
    empty_frames,
    grid,
    iou,
    markers,
    perception,
    renderer,
    room,
    truth_grid,
)

from host.vision.background import Reference
from host.vision.calibration import CalibrationError, CalibrationWarning, FloorCalibration
from host.vision.marker import detect_markers
from host.vision.perception import RoomPerception
from host.vision.robot import NotSeen, RobotPose, marker_pose
from sim_devices.camera.pinhole import PinholeCamera, widest_focal
from sim_devices.camera.render import ROBOT_MARKER_ID, TOP_HEIGHT, Renderer, Scene


def _room_points(z: float) -> np.ndarray:
    w, h = room().width, room().height
    xs, ys = np.linspace(0.3, w - 0.3, 9), np.linspace(0.3, h - 0.3, 7)
    return np.array([[x, y] for x in xs for y in ys]), z


# -- (a) the camera from the floor markers -------------------------------------------------------
@pytest.mark.parametrize(("night", "bound"), [(False, 0.01), (True, 0.03)])
def test_calibration_recovers_focal_length_and_camera_height_within_a_few_percent(night, bound):
    """Four frames of the empty room each, three sensor-noise draws; by day (when an installer
    calibrates) within 1 %, in the dim night frames within 3 %."""
    truth = renderer().camera
    for seed in (0, 1, 2):
        r = Renderer(room(), seed=seed)
        frames = [r.render(Scene(t=9.0 * k, robot=None, person=None, night=night))
                  for k in range(4)]  # fmt: skip
        cam = FloorCalibration.from_markers(frames, markers()).camera
        assert cam is not None and not cam.intrinsics.configured
        f_err = abs(cam.intrinsics.f - truth.f) / truth.f
        h_err = abs(cam.height - truth.height) / truth.height
        where = np.linalg.norm(cam.centre - truth.centre)
        print(f"\ncamera ({'night' if night else 'day'}, seed {seed}): f "
              f"{cam.intrinsics.f:.1f} px (true {truth.f:.0f}, {f_err:.1%}), height "
              f"{cam.height:.3f} m (true {truth.height}, {h_err:.1%}), centre off by "
              f"{where * 100:.1f} cm, tilt {cam.tilt_deg:.1f} deg (true "
              f"{truth.tilt_deg:.1f})")  # fmt: skip
        assert f_err < bound and h_err < bound and where < 2 * bound * truth.height
        assert abs(cam.tilt_deg - truth.tilt_deg) < 0.5


def test_top_plane_homography_matches_the_true_one_over_the_room(held):
    pts, z = _room_points(TOP_HEIGHT)
    seen_px = renderer().to_px(pts, z)
    err = np.hypot(*(_calibration().to_floor(seen_px, z) - pts).T)
    print(f"\ntop plane ({z} m) through the calibrated camera: error max {err.max() * 100:.2f} cm")
    # the README's 0.2 cm (`make bench`), with room for another camera draw
    held("the top's plane through the calibrated camera: error max", err.max(), "<", 0.005, "m")


def test_configured_intrinsics_override_the_estimate_and_round_trip(tmp_path):
    truth = renderer().camera
    intr = {"focal_px": truth.f, "principal_point": [truth.cx, truth.cy]}
    calib = FloorCalibration.from_markers(empty_frames(), markers(), intrinsics=intr)
    assert calib.camera.intrinsics.f == truth.f and calib.camera.intrinsics.configured
    assert abs(calib.camera.height - truth.height) < 0.02
    path = tmp_path / "room.json"
    calib.save(path)
    assert json.loads(path.read_text())["camera"]["floor"]["camera"]["focal_source"] == "configured"
    back = FloorCalibration.load(path)
    pts, z = _room_points(TOP_HEIGHT)
    assert np.abs(back.to_px(pts, z) - calib.to_px(pts, z)).max() < 1e-6


def test_a_camera_looking_straight_down_asks_for_its_focal_length():
    w, h = room().width, room().height
    cam = PinholeCamera.look_at((w / 2, h / 2, 2.6), (w / 2, h / 2, 0.0), f=1.0)
    floor = np.array([(0, 0, 0), (w, 0, 0), (w, h, 0), (0, h, 0)], dtype=float)
    cam = cam.with_focal(math.floor(widest_focal(cam, floor, 8.0)))
    image = Renderer(room(), seed=4, camera=cam).render(Scene(t=0.0, robot=None, person=None))
    with pytest.raises(CalibrationError, match="focal_px"):
        FloorCalibration.from_markers(image, markers())
    given = FloorCalibration.from_markers(image, markers(), intrinsics={"focal_px": cam.f})
    assert abs(given.camera.height - 2.6) < 0.03


# -- (b) the parallax is real, and corrected -----------------------------------------------------
def test_parallax_of_the_top_is_tens_of_cm_at_the_edge_and_our_pose_is_within_5cm():
    p = perception()
    calib = _calibration()
    errors = []
    # Near the walls, far from the camera's nadir (about (2.1, 2.6)): where the parallax is large.
    for x, y, th in [(0.6, 0.6, 0.0), (4.4, 0.5, 2.0), (2.5, 0.5, -1.0), (3.3, 2.3, 0.7)]:
        frame = renderer().render(Scene(t=5.0, robot=(x, y, th), person=None))
        corners = detect_markers(frame, {ROBOT_MARKER_ID})[ROBOT_MARKER_ID]
        fx, fy, _, side = marker_pose(corners, calib, 0.0)  # the top taken to be on the floor
        p.locator.last = None
        seen = p.process(frame).robot
        assert isinstance(seen, RobotPose), seen
        naive = math.hypot(fx - x, fy - y)
        ours = math.hypot(seen.x - x, seen.y - y)
        errors.append((x, y, naive, ours, side))
        assert ours <= 0.05 and math.degrees(angle_error(seen.theta, th)) <= 5.0
    for x, y, naive, ours, side in errors:
        print(f"\nrobot at ({x}, {y}): through the floor homography {naive * 100:.0f} cm "
              f"off (marker looks {side:.2f} m), through the top's plane "
              f"{ours * 100:.2f} cm")  # fmt: skip
    assert max(e[2] for e in errors) > 0.30  # tens of centimetres at the room's edge
    assert min(e[2] for e in errors) > 0.10


def test_background_difference_agrees_once_the_box_outline_is_predicted():
    seen = (
        perception()
        .process(renderer().render(Scene(t=5.0, robot=(4.4, 0.5, 2.0), person=None)))
        .robot
    )
    assert isinstance(seen, RobotPose)
    assert math.hypot(seen.blob_xy[0] - 4.4, seen.blob_xy[1] - 0.5) < 0.05


# -- (c) an old, homography-only calibration -----------------------------------------------------
def _old_file(tmp_path) -> str:
    path = tmp_path / "room.json"
    old = {"H": _calibration().H.tolist(), "rms_px": 0.3}  # the format before the camera model
    path.write_text(json.dumps({"camera": {"url": "http://cam", "floor": old}}))
    return path


def test_old_homography_only_file_loads_with_a_warning_and_the_robot_is_not_seen(tmp_path):
    path = _old_file(tmp_path)
    with pytest.warns(CalibrationWarning, match="parallax") as caught:
        calib = FloorCalibration.load(path)
    assert str(path) in str(caught[0].message) and "re-run the calibration" in str(
        caught[0].message
    )
    assert not calib.has_camera
    with pytest.raises(CalibrationError, match="parallax"):
        calib.to_px([[1.0, 1.0]], TOP_HEIGHT)
    p = RoomPerception(calib, grid(), Reference(empty_frames()), markers())
    seen = p.process(renderer().render(Scene(t=5.0, robot=(2.5, 1.2, 0.3), person=None)))
    # Never a pose off by the parallax: "not seen", saying why and what to do.
    assert isinstance(seen.robot, NotSeen)
    assert "camera model" in seen.robot.reason and "re-run" in seen.robot.reason
    # The floor itself is as good as ever: the obstacle map still works.
    assert iou(p.static, truth_grid()) >= 0.9
    # Without the robot's outline it could not be kept out of the background: none is learnt.
    assert p.upkeep is None


def test_old_file_with_the_image_size_added_recovers_the_camera(tmp_path):
    path = _old_file(tmp_path)
    doc = json.loads(path.read_text())
    doc["camera"]["floor"]["image_size"] = [640, 480]
    path.write_text(json.dumps(doc))
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibrationWarning)
        calib = FloorCalibration.load(path)
    truth = renderer().camera
    assert abs(calib.camera.height - truth.height) / truth.height < 0.03
    p = RoomPerception(calib, grid(), Reference(empty_frames()), markers())
    seen = p.process(renderer().render(Scene(t=5.0, robot=(2.5, 1.2, 0.3), person=None))).robot
    assert isinstance(seen, RobotPose) and math.hypot(seen.x - 2.5, seen.y - 1.2) < 0.05


def test_saved_calibration_keeps_the_camera(tmp_path):
    path = tmp_path / "room.json"
    _calibration().save(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibrationWarning)
        back = FloorCalibration.load(path)
    cam, orig = back.camera, _calibration().camera
    assert cam.intrinsics.f == pytest.approx(orig.intrinsics.f)
    assert np.allclose(cam.centre, orig.centre)
    assert json.loads(path.read_text())["camera"]["floor"]["camera"]["height_m"] == pytest.approx(
        orig.height
    )


# -- (d) configured intrinsics are checked, never trusted blindly --------------------------------
@pytest.mark.parametrize("k", [0.8, 1.25, 2.0])
def test_a_wrong_configured_focal_length_is_refused_saying_both_values(k):
    """20-25 % off put the robot 15-23 cm out with good confidence; x2 (a datasheet value for
    another resolution) 41 cm.  The floor's perspective gives f too: they must agree."""
    f = renderer().camera.f
    with pytest.raises(CalibrationError, match=r"configured focal_px .* floor markers") as e:
        FloorCalibration.from_markers(empty_frames(), markers(), intrinsics={"focal_px": f * k})
    assert f"{f * k:.1f}" in str(e.value) and "remove 'intrinsics'" in str(e.value)
    # Within a few percent it is taken as given (a real lens is not exactly its datasheet).
    ok = FloorCalibration.from_markers(empty_frames(), markers(), intrinsics={"focal_px": f * 1.03})
    assert ok.camera.intrinsics.configured


def test_a_wrong_focal_length_in_a_config_file_is_refused_on_load(tmp_path):
    f = renderer().camera.f
    doc = {
        "H": _calibration().H.tolist(),
        "intrinsics": {"focal_px": 2 * f},
        "image_size": [640, 480],
    }
    with pytest.raises(CalibrationError, match="camera.floor: configured focal_px"):
        FloorCalibration.from_dict(doc)


def test_a_camera_that_fits_the_markers_much_worse_than_the_homography_is_refused(monkeypatch):
    """Where f cannot be estimated (the view too straight down for it), the reprojection still
    tells a wrong camera: 4.6 px rms where the homography fits to 0.4 px."""
    from host.vision import calibration
    from host.vision.camera import CameraError

    def no_estimate(*_a, **_k):
        raise CameraError("too straight down")

    monkeypatch.setattr(calibration.CameraModel, "estimate", staticmethod(no_estimate))
    f = renderer().camera.f
    with pytest.raises(CalibrationError, match=r"reprojects the floor markers with .* px rms"):
        FloorCalibration.from_markers(empty_frames(), markers(), intrinsics={"focal_px": 2 * f})


def test_a_saved_camera_that_does_not_reproduce_the_saved_homography_is_refused(tmp_path):
    path = tmp_path / "room.json"
    _calibration().save(path)
    doc = json.loads(path.read_text())
    doc["camera"]["floor"]["camera"]["focal_px"] *= 1.25  # edited by hand / another file's
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationError, match="does not reproduce the floor homography"):
        FloorCalibration.load(path)


def test_the_plane_check_looks_where_the_markers_are_and_keeps_their_box(tmp_path):
    """H (8 parameters) and the camera (7) are two fits of the same corners: beyond the markers
    both extrapolate and drift apart with no error in either (a random room's draw failed its
    own fresh calibration by 1.1 px at an image corner).  The check compares them over the
    markers' pixel box, which is saved with the calibration; a file without it is checked over
    the whole image, and a hand edit is still refused either way."""
    from host.vision import calibration as C

    calib = _calibration()
    corners = np.concatenate(list(detect_markers(empty_frames()[0]).values()))
    u0, v0, u1, v1 = calib.fit_px
    assert u0 < u1 and v0 < v1
    assert u0 == pytest.approx(corners[:, 0].min(), abs=2) and v1 == pytest.approx(
        corners[:, 1].max(), abs=2)  # fmt: skip
    C._check_plane(calib.H, calib.camera, calib.fit_px)  # the two fits agree over the box
    i = calib.camera.intrinsics
    assert 2 * i.cx > u1 and 2 * i.cy > v1  # ... which is inside the image, not all of it
    path = tmp_path / "room.json"
    calib.save(path)
    doc = json.loads(path.read_text())
    assert doc["camera"]["floor"]["fit_px"] == pytest.approx(list(calib.fit_px))
    assert FloorCalibration.load(path).fit_px == pytest.approx(calib.fit_px)
    doc["camera"]["floor"]["camera"]["focal_px"] *= 1.25  # still refused over the box
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationError, match="apart over the floor markers"):
        FloorCalibration.load(path)
    doc["camera"]["floor"]["fit_px"] = [500, 10, 100, 400]
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationError, match=r"fit_px = \[500, 10, 100, 400\]: must be"):
        FloorCalibration.load(path)
    del doc["camera"]["floor"]["fit_px"]  # an older file: the whole image
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationError, match="apart over the image"):
        FloorCalibration.load(path)

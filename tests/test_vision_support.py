"""Shared set-up for the vision tests (an emulated room, its renderer, a calibrated perception),
and the floor calibration's own tests."""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest

from host.vision.background import Reference
from host.vision.calibration import (
    CalibrationError,
    CalibrationWarning,
    FloorCalibration,
    FloorMarkerSpec,
)
from host.vision.floorgrid import FloorWarp, GridSpec
from host.vision.perception import RoomPerception
from sim_devices.camera.render import Renderer, Scene, default_floor_markers
from sim_devices.world.room import Room, default_room

CELL = 0.02
ROBOT_CLEARANCE = 0.42  # the P3-AT's half diagonal plus a little: random poses off furniture


@functools.cache
def room() -> Room:
    return default_room()


@functools.cache
def renderer(seed: int = 1) -> Renderer:
    return Renderer(room(), seed=seed)


def markers() -> list[FloorMarkerSpec]:
    return [FloorMarkerSpec(m.id, m.x, m.y, m.size) for m in default_floor_markers(room())]


def grid() -> GridSpec:
    return GridSpec(room().width, room().height, CELL)


def empty_frames(n: int = 4) -> list[np.ndarray]:
    return [renderer().render(Scene(t=0.0, robot=None, person=None)) for _ in range(n)]


@functools.cache
def _calibration() -> FloorCalibration:
    return FloorCalibration.from_markers(empty_frames(), markers())


def perception() -> RoomPerception:
    """A fresh perception (its tracker state is per test); the calibration is shared.  The bed is
    its keep-out zone, as the room config would give it."""
    return RoomPerception(_calibration(), grid(), Reference(empty_frames()), markers(),
                          keep_out=[room().bed.rect.corners()])  # fmt: skip


def truth_grid(obstacles: dict | None = None) -> np.ndarray:
    """Renderer.obstacle_mask projected onto the floor grid with the renderer's true homography."""
    r = renderer()
    return FloorWarp(r.H, grid()).to_grid(r.obstacle_mask(obstacles))


def free_pose(rng: np.random.Generator) -> tuple[float, float, float]:
    while True:
        x, y = rng.uniform(0.3, room().width - 0.3), rng.uniform(0.3, room().height - 0.3)
        if room().clearance(x, y, ROBOT_CLEARANCE) > 0:
            return x, y, float(rng.uniform(-math.pi, math.pi))


def angle_error(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


# -- floor calibration --------------------------------------------------------------------------
def _grid_points() -> np.ndarray:
    w, h = room().width, room().height
    return np.array([[x, y] for x in np.linspace(0, w, 11) for y in np.linspace(0, h, 9)])


@pytest.mark.parametrize("night", [False, True])
def test_markers_calibrate_the_floor_to_within_a_centimetre(night):
    """From one frame by day; at night from the four that `calibrate camera` grabs: one noisy
    night frame now and then puts a corner a pixel or two out, and the camera model and the
    homography then disagree by up to 3 px over the markers (refused, rightly: in 40 single
    night frames the worst was 3.1 px, in 40 sets of four 0.23 px)."""
    frames = [renderer().render(Scene(t=20.0 + 0.25 * k, robot=None, person=None, night=night))
              for k in range(4 if night else 1)]  # fmt: skip
    calib = FloorCalibration.from_markers(frames, markers())
    pts = _grid_points()
    err = np.hypot(*(calib.to_floor(renderer().to_px(pts)) - pts).T)
    assert err.max() < 0.01, err.max()  # over the whole room, corners included
    assert calib.rms_px < 1.0


def test_four_configured_points_calibrate_too():
    floor = np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 4.0], [0.0, 4.0]])
    points = [{"floor": f.tolist(), "pixel": p.tolist()}
              for f, p in zip(floor, renderer().to_px(floor), strict=True)]  # fmt: skip
    calib = FloorCalibration.from_dict({"points": points, "image_size": [640, 480]})
    pts = _grid_points()
    assert np.abs(calib.to_px(pts) - renderer().to_px(pts)).max() < 0.05
    # Exact points: the camera, and so the plane of the nightstand's top, come out exact too.
    assert np.abs(calib.to_px(pts, 0.7) - renderer().to_px(pts, 0.7)).max() < 0.05
    # Without the image size there is no principal point, so no camera: said, not hidden.
    with pytest.warns(CalibrationWarning, match="parallax"):
        floor_only = FloorCalibration.from_dict({"points": points})
    assert not floor_only.has_camera


def test_calibration_saves_into_its_section_and_keeps_the_rest(tmp_path):
    path = tmp_path / "room.json"
    path.write_text(json.dumps({"bed": {"width_m": 0.9}, "camera": {"url": "http://cam"}}))
    calib = _calibration()
    calib.save(path)
    doc = json.loads(path.read_text())
    assert doc["bed"] == {"width_m": 0.9} and doc["camera"]["url"] == "http://cam"
    back = FloorCalibration.load(path)
    assert np.allclose(back.H, calib.H) and back.rms_px == pytest.approx(calib.rms_px)


def test_calibration_refuses_a_frame_without_markers_and_a_config_without_one(tmp_path):
    dark = np.zeros((480, 640, 3), np.uint8)
    with pytest.raises(CalibrationError, match="need at least two"):
        FloorCalibration.from_markers(dark, markers())
    (tmp_path / "c.json").write_text("{}")
    with pytest.raises(CalibrationError, match="no 'camera.floor'"):
        FloorCalibration.load(tmp_path / "c.json")

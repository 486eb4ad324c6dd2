"""The robot's pose from rendered frames: accuracy by day and night, tracking, and "not seen"."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from test_vision_support import angle_error, free_pose, perception, renderer

from host.vision.robot import NotSeen, RobotPose
from sim_devices.camera.render import TOP_HEIGHT, Scene

DAY_FRAMES, NIGHT_LIT_FRAMES, NIGHT_DARK_FRAMES = 240, 80, 40


def _sweep(n: int, seed: int, night: bool, light: tuple[float, float]) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    p = perception()
    pos, blob, head, missed = [], [], [], 0
    for _ in range(n):
        x, y, th = free_pose(rng)
        scene = Scene(t=float(rng.uniform(0, 90)), robot=(x, y, th), person=None, night=night,
                      light=float(rng.uniform(*light)))  # fmt: skip
        p.locator.last = None  # independent poses: no tracking window to lean on
        seen = p.process(renderer().render(scene)).robot
        if not isinstance(seen, RobotPose):
            missed += 1
            continue
        pos.append(math.hypot(seen.x - x, seen.y - y))
        blob.append(math.hypot(seen.blob_xy[0] - x, seen.blob_xy[1] - y))
        head.append(math.degrees(angle_error(seen.theta, th)))
    return {"pos": np.array(pos), "blob": np.array(blob), "head": np.array(head),
            "seen": np.array(len(pos) / n)}  # fmt: skip


def _report(name: str, r: dict[str, np.ndarray]) -> None:
    print(
        f"\n{name}: seen {float(r['seen']):.0%}, "
        f"position median {np.median(r['pos']) * 100:.2f} cm "
        f"(max {r['pos'].max() * 100:.2f}), background-difference centroid median "
        f"{np.median(r['blob']) * 100:.2f} cm, heading median {np.median(r['head']):.2f} deg "
        f"(max {r['head'].max():.2f})"
    )


def _hold_readme_accuracy(r: dict[str, np.ndarray], held, when: str) -> None:
    """The README's figures (position median 0.12-0.15 cm, max 0.8 cm; heading median
    0.35-0.41 deg, max 2.2 deg) with a margin for other seeds, not an order of magnitude: nine
    other sweeps (seeds 101-103 of each) gave medians of 0.11-0.16 cm and 0.32-0.42 deg, maxima
    of 0.36-0.79 cm and 1.2-2.2 deg."""
    held(f"robot pose ({when}): position error median", np.median(r["pos"]), "<=", 0.003, "m")
    held(f"robot pose ({when}): position error max", r["pos"].max(), "<=", 0.015, "m")
    held(f"robot pose ({when}): heading error median", np.median(r["head"]), "<=", 0.8, "deg")
    held(f"robot pose ({when}): heading error max", r["head"].max(), "<=", 3.0, "deg")


def test_pose_by_day_with_lighting_drift_is_right(held):
    r = _sweep(DAY_FRAMES, seed=11, night=False, light=(0.0, 0.0))
    _report("day", r)
    assert r["seen"] == 1.0
    _hold_readme_accuracy(r, held, "by day")
    assert np.median(r["blob"]) <= 0.05  # the paper's way (background subtraction) agrees


def test_pose_at_night_with_the_light_ring(held):
    r = _sweep(NIGHT_LIT_FRAMES, seed=12, night=True, light=(0.3, 1.0))
    _report("night, light ring on", r)
    assert r["seen"] >= 0.95
    _hold_readme_accuracy(r, held, "night, lit")


def test_pose_at_night_without_the_light_is_seen_and_right(held):
    r = _sweep(NIGHT_DARK_FRAMES, seed=13, night=True, light=(0.0, 0.0))
    _report("night, light off", r)
    # Contrast enhancement alone must find the marker: a sweep that saw nothing would hold
    # nothing, so the rate is part of the claim.
    assert r["seen"] >= 0.9
    _hold_readme_accuracy(r, held, "night, unlit")


def test_tracking_a_moving_robot_uses_the_window_and_stays_accurate():
    p = perception()
    errs = []
    for k in range(40):
        x, y, th = 2.0 + 0.03 * k, 1.6 + 0.01 * k, 0.4 + 0.02 * k  # ~0.4 m/s at 12 fps
        seen = p.process(renderer().render(Scene(t=k / 12, robot=(x, y, th), person=None))).robot
        assert isinstance(seen, RobotPose), seen
        errs.append((math.hypot(seen.x - x, seen.y - y), angle_error(seen.theta, th)))
    e = np.array(errs)
    assert e[:, 0].max() < 0.05 and math.degrees(e[:, 1].max()) < 5.0


def test_no_robot_in_the_room_is_not_seen():
    seen = perception().process(renderer().render(Scene(t=3.0, robot=None, person=None))).robot
    assert isinstance(seen, NotSeen) and "marker" in seen.reason


@pytest.mark.parametrize("x", [-0.6, -0.41, 5.41])
def test_robot_out_of_view_is_not_seen_or_right(x):
    seen = perception().process(renderer().render(Scene(t=3.0, robot=(x, 2.0, 0.3), person=None)))
    r = seen.robot
    assert isinstance(r, NotSeen) or math.hypot(r.x - x, r.y - 2.0) < 0.05


def test_occluded_marker_is_not_seen():
    frame = renderer().render(Scene(t=3.0, robot=(2.5, 2.0, 0.3), person=None))
    # Someone leaning over the nightstand: a 0.25 m disc over its top (where the camera sees it).
    u, v = renderer().to_px(np.array([[2.5, 2.0]]), TOP_HEIGHT)[0]
    r = np.linalg.norm(renderer().to_px(np.array([[2.75, 2.0]]), TOP_HEIGHT)[0] - (u, v))
    cv2.circle(frame, (int(u), int(v)), int(r), (90, 110, 200), -1)
    assert isinstance(perception().process(frame).robot, NotSeen)


def test_a_marker_without_a_robot_under_it_is_not_taken_for_the_robot():
    with_robot = renderer().render(Scene(t=3.0, robot=(2.5, 2.0, 0.3), person=None))
    frame = renderer().render(Scene(t=3.0, robot=None, person=None))
    # The marker alone (a picture of it where the top was): paste the top, as the camera saw it.
    corners = [
        (2.5 + dx, 2.0 + dy) for dx, dy in ((-0.2, -0.2), (0.2, -0.2), (0.2, 0.2), (-0.2, 0.2))
    ]
    poly = np.round(renderer().to_px(np.array(corners), TOP_HEIGHT)).astype(np.int32)
    mask = np.zeros(frame.shape[:2], np.uint8)
    cv2.fillPoly(mask, [poly], 255)
    frame[mask > 0] = with_robot[mask > 0]
    seen = perception().process(frame).robot
    assert isinstance(seen, NotSeen) and "footprint" in seen.reason


def test_robot_beyond_the_wall_is_reported_with_low_confidence():
    seen = perception().process(
        renderer().render(Scene(t=3.0, robot=(-0.3, 2.0, 0.3), person=None))
    )
    r = seen.robot
    assert isinstance(r, NotSeen) or (
        math.hypot(r.x + 0.3, r.y - 2.0) < 0.05 and r.confidence < 0.6
    )


@pytest.mark.slow
def test_large_pose_sweep():
    for name, night, light, n in (("day", False, (0, 0), 2000), ("night lit", True, (0.3, 1), 600),
                                  ("night dark", True, (0, 0), 300)):  # fmt: skip
        r = _sweep(n, seed=99, night=night, light=light)
        _report(f"sweep {name}", r)
        assert r["seen"] >= 0.98 and r["pos"].max() <= 0.05 and r["head"].max() <= 5.0

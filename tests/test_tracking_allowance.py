"""The tracking allowance (the room's [planning] tracking_allowance_m): the follower cuts corners,
so a path keeps radius + margin + the allowance, and the robot's body then keeps the margin.

On the random nights' rooms (sim_devices/world/randomize.py, the chair pushed in), the room
gateway's planner plans from the base to both service points on the floor as a camera grid sees
it, and the robot's follower drives each path against a base with the P3-AT's limits (0.3 m/s^2
up, the 0.6 m/s^2 stop, 100 deg/s^2, the commands 0.1 s late); the body's true closest approach
is measured on the emulator's geometry.  Nights 14 and 23 were the ones whose corners the
follower cut deepest of random:0-49 (3.4 and 1.5 cm at 0.3 m/s) on the planner's first diagram;
on its exact transform's diagram (fewer nodes, other corners) nights 7 and 32 are: without the
allowance their bodies come to 3.8 and 3.9 cm of an obstacle, inside the 5 cm margin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from host.gateway.settings import TRACKING_ALLOWANCE_M
from host.planning.grid import GridFrame
from host.planning.metric import RoomPlanner
from host.robot.follower import PathFollower
from sim_devices.world import randomize
from sim_devices.world.geometry import Rect
from sim_devices.world.room import Room

CELL = 0.02  # the room config's [camera] cell_m
RADIUS, MARGIN = 0.35, 0.05  # the room config's [planning] robot_radius_m, margin_m
DT, LAG_STEPS, BRAKE = 0.02, 5, 0.6


def floor(room: Room, extra: list[Rect]) -> np.ndarray:
    """The obstacle grid: a cell is blocked when its centre is inside an obstacle (the thinnest
    the camera may see them) or on the room's edge."""
    nx, ny = int(room.width / CELL), int(room.height / CELL)
    px, py = np.meshgrid((np.arange(nx) + 0.5) * CELL, (np.arange(ny) + 0.5) * CELL)
    b = np.zeros((ny, nx), dtype=bool)
    for r in room.obstacles() + extra:
        c, s = math.cos(r.theta), math.sin(r.theta)
        dx, dy = (px - r.cx) * c + (py - r.cy) * s, -(px - r.cx) * s + (py - r.cy) * c
        b |= (np.abs(dx) <= r.w / 2) & (np.abs(dy) <= r.h / 2)
    b[0, :] = b[-1, :] = b[:, 0] = b[:, -1] = True
    return b


def _approach(a: float, target: float, up: float, down: float) -> float:
    rate = up if abs(target) > abs(a) else down
    return min(target, a + rate * DT) if target > a else max(target, a - rate * DT)


def closest(room: Room, extra: list[Rect], start: tuple, path: np.ndarray, max_v: float) -> float:
    """The body's true closest approach to anything while the follower drives `path` (m)."""
    f = PathFollower(
        max_v=max_v,
        max_w=math.radians(60),
        lookahead_m=0.35,
        max_accel=0.3,
        decel=0.25,
        lateral_accel=0.3,
        brake=BRAKE,
    )  # fmt: skip  (robot.toml's)
    x, y, th = start
    f.set_path([tuple(p) for p in path])
    v = w = t = 0.0
    lag = [(0.0, 0.0)] * LAG_STEPS
    best = math.inf
    while t < 60 and f.state not in ("arrived", "stopped"):
        lag.append(f.update(t, (x, y, th), t, t))
        vc, wc = lag.pop(0)
        v = _approach(v, vc, 0.3, BRAKE)
        w = _approach(w, wc, math.radians(100), math.radians(100))
        x, y, th = x + v * math.cos(th) * DT, y + v * math.sin(th) * DT, th + w * DT
        t += DT
        best = min(best, room.clearance(x, y, RADIUS, extra))
    assert f.state == "arrived", (f.state, f.reason, (x, y))
    return best


def night(seed: int) -> tuple[Room, list[Rect], tuple[float, float, float]]:
    d = randomize.scenario_dict(seed)
    room = Room.from_dict(d["room"])
    chair = d["obstacles"][0]
    return room, [Rect(chair["x"], chair["y"], chair["w"], chair["h"])], (
        room.base.x, room.base.y, room.base.theta)  # fmt: skip


@pytest.mark.parametrize("seed", [7, 14, 23, 32])
def test_the_body_keeps_the_margin_on_the_nights_that_cut_corners_deepest(seed: int, held):
    room, extra, start = night(seed)
    planner = RoomPlanner(floor(room, extra), GridFrame(CELL), RADIUS, MARGIN,
                          tracking=TRACKING_ALLOWANCE_M)  # fmt: skip
    for goal in randomize._bedside_points(room):
        path = planner.plan(start[:2], goal)
        assert path.found, (seed, goal, path.message)
        held(f"random:{seed} to {goal}: body's closest (m)",
             closest(room, extra, start, path.points, 0.3), ">=", MARGIN, "m")  # fmt: skip


def test_without_the_allowance_a_corner_cut_comes_inside_the_margin():
    """What the allowance is for: night 7's path kept only radius + margin, and the robot came
    closer than the margin on a corner (the follower, not the plan: the path itself kept it)."""
    room, extra, start = night(7)
    planner = RoomPlanner(floor(room, extra), GridFrame(CELL), RADIUS, MARGIN)
    path = planner.plan(start[:2], randomize._bedside_points(room)[0])
    assert path.found, path.message
    assert path.clearance >= RADIUS + MARGIN - CELL / 2
    assert closest(room, extra, start, path.points, 0.3) < MARGIN

"""A path replaced mid-drive by one that leaves the robot's heading (a replan round a chair pushed
into the way): the follower against a base with the P3-AT's limits (0.3 m/s^2 up, the 0.6 m/s^2
stop the gateway sets, 100 deg/s^2, the commands 0.1 s late), on the random nights that found it
(issue 11: random:3 and random:5 of the first draws, random:4 of the final ones; the room
gateway's plans, the robot's true start, the chair where it was pushed).  Before: an arc from
full speed carried the robot on towards the chair, to 1 cm of it and into it.
"""

from __future__ import annotations

import math

import pytest

from host.robot.follower import PathFollower
from sim_devices.world.geometry import Rect

ROBOT_RADIUS = 0.35
MARGIN = 0.05  # the room's [planning] margin_m: never closer than this
DT = 0.02
LAG_STEPS = 5  # the base answers 0.1 s late


BRAKE = 0.6  # robot.toml's [base] stop_decel_mps2


def _approach(a: float, target: float, up: float, down: float) -> float:
    rate = up if abs(target) > abs(a) else down
    return min(target, a + rate * DT) if target > a else max(target, a - rate * DT)


def drive(start, first, second, chair: Rect, switch, seconds: float = 14.0, max_v: float = 0.3):
    """Closest the robot's body comes to `chair` once `second` has replaced `first` (m).  The
    base speeds up at 0.3 m/s^2 and brakes at the 0.6 m/s^2 the robot gateway sets (SETA)."""
    # robot.toml's values
    f = PathFollower(max_v=max_v, max_w=math.radians(60), lookahead_m=0.35, max_accel=0.3,
                     decel=0.25, lateral_accel=0.3, brake=BRAKE)  # fmt: skip
    x, y, th = start
    f.set_path(first)
    v = w = travelled = t = 0.0
    lag = [(0.0, 0.0)] * LAG_STEPS
    closest, switched = math.inf, None
    while t < seconds:
        if switched is None and switch(x, travelled):
            f.set_path(second)
            switched = t
        lag.append(f.update(t, (x, y, th), t, t))
        vc, wc = lag.pop(0)
        v = _approach(v, vc, 0.3, BRAKE)
        w = _approach(w, wc, math.radians(100), math.radians(100))
        x, y, th = x + v * math.cos(th) * DT, y + v * math.sin(th) * DT, th + w * DT
        travelled += abs(v) * DT
        t += DT
        if switched is not None:
            closest = min(closest, chair.distance(x, y) - ROBOT_RADIUS)
    return closest


NIGHT_3 = ((4.474, 1.321, math.radians(123.4)),
           [(4.49, 1.31), (3.43, 1.78), (1.77, 1.03), (1.3, 1.35)],
           [(4.3, 1.46), (3.6, 2.46), (2.98, 2.48), (2.29, 1.37), (1.3, 1.35)],
           Rect(3.32, 1.453, 0.5, 0.5))  # fmt: skip
NIGHT_5 = ((3.37, 0.99, math.radians(170)), [(3.37, 0.99), (1.3, 1.35)],
           [(3.08, 1.09), (2.51, 0.51), (1.83, 0.49), (1.67, 0.54), (1.61, 0.57), (1.41, 0.75),
            (1.3, 1.35)], Rect(2.083, 1.183, 0.5, 0.5))  # fmt: skip


NIGHT_4 = ((3.73, 1.29, math.pi), [(3.73, 1.29), (1.3, 1.35)],
           [(3.41, 1.29), (3.25, 0.94), (2.33, 0.56), (2.23, 0.55), (2.19, 0.55), (1.3, 1.35)],
           Rect(2.396, 1.406, 0.5, 0.5))  # fmt: skip


@pytest.mark.parametrize("after_m", [0.1, 0.2, 0.25, 0.3, 0.35])
def test_a_replan_round_a_chair_ahead_keeps_the_margin(after_m):
    """random:3: the new path turns 31 deg off the robot's heading at 0.3 m/s."""
    closest = drive(*NIGHT_3, switch=lambda x, travelled: travelled > after_m)
    assert closest >= MARGIN, f"{closest:.3f} m from the chair (switch after {after_m} m)"


@pytest.mark.parametrize("at_x", [3.2, 3.15, 3.08, 3.0])
def test_a_sharper_replan_keeps_the_margin_too(at_x):
    """random:5: 55 deg off, round the chair's corner."""
    closest = drive(*NIGHT_5, switch=lambda x, travelled: x < at_x)
    assert closest >= MARGIN, f"{closest:.3f} m from the chair (switch at x = {at_x})"


@pytest.mark.parametrize("at_x", [3.38, 3.3])
def test_from_0_45_m_s_it_brakes_as_hard_as_the_base_stops(at_x):
    """random:4 (final draws): away from the person the robot drives faster; the new path came
    0.44 s after the chair, 65 deg off the heading.  Braking at the follower's comfortable
    0.3 m/s^2 took it to 3 cm of the chair; at the base's stop deceleration it keeps 9 cm."""
    closest = drive(*NIGHT_4, switch=lambda x, travelled: x < at_x, max_v=0.45)
    assert closest >= MARGIN, f"{closest:.3f} m from the chair (switch at x = {at_x})"


def test_a_new_path_straight_on_is_taken_without_braking():
    """The realignment is for a path that turns away: one that carries on (a shortcut, the same
    way with another end) is driven on at speed."""
    f = PathFollower(max_v=0.3, lookahead_m=0.35)
    x, t, slowest = 0.0, 0.0, math.inf
    f.set_path([(0.0, 0.0), (5.0, 0.0)])
    while t < 3.0:
        if abs(t - 1.5) < DT / 2:
            f.set_path([(x, 0.02), (4.0, 0.1)])  # a new path 1 deg off the heading
        v, _ = f.update(t, (x, 0.0, 0.0), t, t)
        if t > 1.5:
            slowest = min(slowest, v)
        x += v * DT
        t += DT
    assert slowest > 0.25

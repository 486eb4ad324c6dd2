"""Pure-core tests of host.robot: BaseSession (scripted bytes), PathFollower, PoseFusion."""

from __future__ import annotations

import math

import pytest

from host.radio.telemetry import follower_flags
from host.robot import follower as F
from host.robot.base import (
    CLOSED,
    OPENING,
    READY,
    SYNC0,
    BaseError,
    BaseSession,
    HandshakeTimeout,
    Lost,
    MotorsDisabled,
    Odometry,
)
from host.robot.base import TRANSITIONS as BASE_TABLE
from host.robot.follower import (
    HOLDING,
    HOLDING_TURN,
    TURNING,
    FollowerError,
    PathError,
    PathFollower,
)
from host.robot.follower import TRANSITIONS as FOLLOWER_TABLE
from host.robot.odometry import PoseFusion, compose, correction_for, wrap_angle
from protocol.wire import p2os


# == BaseSession ===================================================================================
def sip(x=0, y=0, th=0, flags=p2os.FLAG_MOTORS_ENABLED):
    return p2os.encode_sip({"xpos": x & 0x7FFF, "ypos": y & 0x7FFF, "thpos": th % 4096,
                            "battery": 130, "flags": flags})  # fmt: skip


def connected(**kw):
    s = BaseSession(**kw)
    s.poll(0.0)
    s.feed(p2os.sync0(), 0.01)
    s.poll(0.01)
    s.feed(p2os.sync1(), 0.02)
    s.poll(0.02)
    s.feed(p2os.encode_sync2_reply("R", "Pioneer", "p3at"), 0.03)
    s.poll(0.03)
    s.feed(sip(), 0.1)
    s.poll(0.1)
    s.events()
    assert s.ready
    return s


def test_handshake_steps_and_retries():
    s = BaseSession()
    assert s.poll(0.0) == p2os.close() + p2os.sync0()
    assert s.poll(0.2) == b""
    # A robot still open from an earlier host answers with SIPs, not echoes: ignored.
    s.feed(sip(), 0.3)
    assert s.state == SYNC0
    assert s.poll(0.5) == p2os.close() + p2os.sync0()
    (ev,) = s.events()
    assert isinstance(ev, HandshakeTimeout) and (ev.step, ev.attempt) == (SYNC0, 1)
    s.feed(p2os.sync1(), 0.55)  # out of order: ignored
    s.feed(p2os.sync0(), 0.6)
    assert s.poll(0.6) == p2os.sync1()
    s.feed(p2os.sync1()[:3], 0.61)  # split across reads
    s.feed(p2os.sync1()[3:], 0.62)
    assert s.poll(0.62) == p2os.sync2()
    s.feed(p2os.encode_sync2_reply("R", "Pioneer", "p3at"), 0.7)
    assert s.poll(0.7) == p2os.open_() + p2os.stop() + p2os.enable(1)
    assert s.state == OPENING
    assert s.poll(1.71) == p2os.close() + p2os.sync0()  # OPEN without a SIP: start again


def test_velocity_clamping_and_arguments():
    s = connected(max_v_mm_s=250, max_w_deg_s=40)
    s.set_velocity(-900, 100.4)
    assert s.velocity == (-250, 40)
    with pytest.raises(BaseError, match="finite"):
        s.set_velocity(float("nan"), 0)
    with pytest.raises(BaseError, match="watchdog"):
        BaseSession(keepalive_s=2.5)
    assert s.poll(0.2).endswith(p2os.vel(-250) + p2os.rvel(40))


def test_commands_before_ready_are_not_kept():
    s = BaseSession()
    s.set_velocity(200, 10)
    assert s.velocity == (0, 0)


def test_silence_is_lost_and_the_setpoint_forgotten():
    s = connected()
    s.set_velocity(200, 0)
    s.poll(0.2)
    s.feed(sip(), 0.5)
    s.poll(0.99)  # 0.49 s of silence: fine (a keep-alive goes out)
    assert s.state == READY
    assert s.poll(1.01) == p2os.close() + p2os.sync0()
    assert s.state == SYNC0 and s.stats.lost == 1
    lost = s.events()[-1]
    assert isinstance(lost, Lost) and lost.silent_s == pytest.approx(0.51)
    assert s.velocity == (0, 0)


def test_odometry_unwraps_and_motor_flag():
    s = connected()
    s.feed(sip(x=32767, y=1, th=2047), 0.2)  # -1 mm, 1 mm, 2047 units
    s.feed(sip(x=5, y=0x7FFE, th=2049), 0.3)  # +6, -3, +2 units (across +-pi)
    s.feed(sip(x=5, y=0x7FFE, th=2049, flags=0), 0.4)
    ev = s.events()
    odo = [e for e in ev if isinstance(e, Odometry)]
    assert (odo[0].x_mm, odo[0].y_mm) == (-1, 1)
    assert (odo[1].x_mm, odo[1].y_mm) == (5, -2)
    assert odo[1].theta == pytest.approx(2049 * p2os.ANGLE_UNIT_RAD)  # not -pi + ...
    assert odo[1].pose_m == (0.005, -0.002, odo[1].theta)
    assert [e for e in ev if isinstance(e, MotorsDisabled)]
    # The SIP's time is its arrival less its transmission time at 9600 baud.
    assert odo[0].t == pytest.approx(0.2 - len(sip()) * 10 / 9600)


# == PathFollower ==================================================================================
def fresh(f, now, pose):
    return f.update(now, pose, now, now)


def test_follower_drives_straight_and_steers_back_to_the_path():
    f = PathFollower()
    f.set_path([(0, 0), (3, 0)])
    v, w = fresh(f, 0.0, (0.0, 0.0, 0.0))
    assert v > 0 and w == pytest.approx(0.0)
    for k in range(1, 40):
        v, w = fresh(f, k * 0.1, (0.0, 0.0, 0.0))
    assert v == pytest.approx(f.max_v)
    v, w = fresh(f, 4.0, (1.0, 0.1, 0.0))  # left of the path: turn right
    assert w < 0
    g = PathFollower()
    g.set_path([(0, 0), (3, 0)])
    v, w = fresh(g, 0.0, (0.0, -0.1, 0.0))
    assert w > 0


def test_follower_turns_on_the_spot_towards_a_target_behind():
    f = PathFollower()
    f.set_path([(0, 0), (-2, 0)])
    v, w = fresh(f, 0.0, (0.0, 0.0, 0.2))
    assert v == 0.0 and w > 0


def test_from_a_standstill_a_path_off_the_heading_is_faced_on_the_spot_first():
    """More than START_ALIGN_RAD off: turn on the spot (speeding up at w_spinup, slowing at
    max_w_accel), then drive; within it: drive at once, steering on the way."""
    off = math.radians(15)
    f = PathFollower(max_w=1.0, max_w_accel=1.5, w_spinup=3.5)
    f.set_path([(0, 0), (3 * math.cos(off), 3 * math.sin(off))])
    th, ws, t = 0.0, [0.0], 0.0
    while True:
        v, w = fresh(f, t, (0.0, 0.0, th))
        if v > 0:
            break
        assert w > 0 and t < 3.0
        ws.append(w)
        th += w * 0.05
        t += 0.05
    steps = [b - a for a, b in zip(ws, ws[1:], strict=False)]
    assert ws[1] == pytest.approx(3.5 * 0.1)  # the first update (dt 0.1) at w_spinup, not 1.5
    assert all(d <= 3.5 * 0.1 + 1e-9 for d in steps)  # the first update's dt is 0.1
    # slowing a turn (and reversing one) at max_w_accel, speeding one up at w_spinup
    for w0, target, want in ((1.0, 0.0, 0.85), (0.2, 1.0, 0.55), (0.5, -1.0, 0.35),
                             (-0.2, -1.0, -0.55), (0.0, 0.1, 0.1)):  # fmt: skip
        f._w = w0
        assert f._ramp_w(target, 0.1) == pytest.approx(want), (w0, target)
    assert abs(off - th) <= F.START_ALIGN_RAD + 0.02
    g = PathFollower()
    near = math.radians(3)
    g.set_path([(0, 0), (3 * math.cos(near), 3 * math.sin(near))])
    v, w = fresh(g, 0.0, (0.0, 0.0, 0.0))
    assert v > 0 and w > 0


def test_a_short_path_to_a_goal_behind_abeam_is_backed_into_not_circled():
    """A goal within reverse_zone_m behind abeam: the backing arc is one the turn rate can
    follow (it used to clip w and not v, and circled the goal for ever at 120-135 degrees)."""
    for deg in (95, 120, 135, 160, 180):
        a = math.radians(deg)
        f = PathFollower(max_v=0.3, max_w=1.0)
        f.set_path([(0, 0), (0.1 * math.cos(a), 0.1 * math.sin(a))])
        x = y = th = t = 0.0
        while f.state != F.ARRIVED:
            assert t < 5.0, (deg, f.state, x, y)
            v, w = fresh(f, t, (x, y, th))
            x, y, th, t = (
                x + v * math.cos(th) * 0.05,
                y + v * math.sin(th) * 0.05,
                th + w * 0.05,
                t + 0.05,
            )
        assert math.hypot(x - 0.1 * math.cos(a), y - 0.1 * math.sin(a)) < f.goal_tol_m


def test_follower_ramps_within_the_acceleration_limits():
    f = PathFollower(max_accel=0.2)
    f.set_path([(0, 0), (3, 0)])
    last = 0.0
    for k in range(30):
        v, _ = fresh(f, k * 0.1, (0.0, 0.0, 0.0))
        assert v - last <= 0.2 * 0.1 + 1e-12
        last = v


def test_follower_holds_on_stale_pose_or_fix_and_resumes():
    f = PathFollower(max_pose_age_s=0.5, max_fix_age_s=2.0)
    f.set_path([(0, 0), (3, 0)])
    pose = (0.0, 0.0, 0.0)
    assert f.update(0.0, None, None, 0.0) == (0.0, 0.0) and f.reason == "no_pose"
    assert f.update(1.0, pose, 0.4, 1.0) == (0.0, 0.0) and f.reason == "pose_stale"
    assert f.update(1.1, pose, 1.1, None) == (0.0, 0.0) and f.reason == "no_fix"
    assert f.update(3.2, pose, 3.2, 1.1) == (0.0, 0.0) and f.reason == "fix_stale"
    assert f.state == "holding"
    v, _ = f.update(3.3, pose, 3.3, 3.2)
    assert v > 0 and f.state == "following"


def _changes(f):
    out = []
    for ev in f.events():
        assert isinstance(ev, F.FollowerChanged)
        out.append((ev.old, ev.new, ev.reason))
    return out


def test_follower_says_each_change_once_as_an_event():
    f = PathFollower(max_pose_age_s=0.5, max_fix_age_s=2.0)
    assert f.events() == () and f.update(0.0, None, None) == (0.0, 0.0) and f.events() == ()
    f.set_path([(0, 0), (3, 0)])
    assert _changes(f) == [("idle", "following", "")]
    pose = (0.0, 0.0, 0.0)
    for k in range(5):  # a hold that goes on is said once, when it began
        f.update(0.1 * k, pose, 0.1 * k, None)
    f.update(0.6, pose, 0.6, -5.0)  # its reason changed: said again
    assert _changes(f) == [("following", "holding", "no_fix"),
                           ("holding", "holding", "fix_stale")]  # fmt: skip
    f.update(0.7, pose, 0.7, 0.7)
    assert _changes(f) == [("holding", "following", "")]
    f.set_path([(0, 0), (2, 0)])  # a new path while following
    f.stop("motors_disabled")
    assert _changes(f) == [("following", "following", ""), ("following", "stopped",
                                                             "motors_disabled")]  # fmt: skip
    f.set_path([(0, 0), (1, 0), (1, 1)], goal_heading=-math.pi / 2)
    f.events()
    simulate(f, (0.0, 0.0, 0.0), 30.0)
    assert _changes(f) == [("following", "turning", ""), ("turning", "arrived", "")]
    f.set_path([(2, 2), (3, 2)])
    fresh(f, 99.0, (0.0, 0.0, 0.0))
    assert _changes(f)[-1] == ("following", "stopped", "off_path")


def test_follower_stops_off_path_far_start_and_on_command():
    f = PathFollower(max_off_path_m=0.3)
    f.set_path([(0, 0), (3, 0)])
    fresh(f, 0.0, (0.0, 0.0, 0.0))
    assert fresh(f, 0.1, (1.0, 0.5, 0.0)) == (0.0, 0.0)
    assert (f.state, f.reason) == ("stopped", "off_path")
    assert fresh(f, 0.2, (1.0, 0.0, 0.0)) == (0.0, 0.0)  # a new path is needed
    f.set_path([(2, 2), (3, 2)])
    assert fresh(f, 0.3, (0.0, 0.0, 0.0)) == (0.0, 0.0) and f.reason == "off_path"
    # refused for good: a pose that later comes near its start does not start it (a new path does)
    assert fresh(f, 0.35, (2.0, 2.0, 0.0)) == (0.0, 0.0) and f.state == "stopped"
    f.set_path([(0, 0), (3, 0)])
    fresh(f, 0.4, (0.0, 0.0, 0.0))
    f.stop()
    assert fresh(f, 0.5, (0.0, 0.0, 0.0)) == (0.0, 0.0)
    assert (f.state, f.reason) == ("stopped", "commanded")
    f2 = PathFollower()
    assert fresh(f2, 0.0, (0.0, 0.0, 0.0)) == (0.0, 0.0) and f2.reason == "no_path"


def test_follower_rejects_bad_paths():
    f = PathFollower()
    with pytest.raises(PathError, match="empty"):
        f.set_path([])
    with pytest.raises(PathError, match="point 1"):
        f.set_path([(0, 0), (1, float("nan"))])
    with pytest.raises(PathError, match="pair"):
        f.set_path([(0, 0, 0)])


def simulate(f, pose, seconds, dt=0.1):
    x, y, th = pose
    for k in range(int(seconds / dt)):
        v, w = fresh(f, k * dt, (x, y, th))
        x += v * dt * math.cos(th + w * dt / 2)
        y += v * dt * math.sin(th + w * dt / 2)
        th += w * dt
        if f.state == "arrived":
            break
    return x, y, th


def test_follower_arrives_and_makes_the_final_turn():
    f = PathFollower()
    f.set_path([(0, 0), (1, 0), (1, 1)], goal_heading=-math.pi / 2)
    x, y, th = simulate(f, (0.0, 0.0, 0.0), 30.0)
    assert f.state == "arrived"
    assert math.hypot(x - 1, y - 1) < f.goal_tol_m
    assert abs(wrap_angle(th + math.pi / 2)) < f.heading_tol_rad
    assert fresh(f, 99.0, (x, y, th)) == (0.0, 0.0)


def test_single_point_path_goes_from_where_the_robot_is():
    f = PathFollower()
    f.set_path([(0.5, 0.5)])
    x, y, _ = simulate(f, (0.0, 0.0, 0.0), 20.0)
    assert f.state == "arrived" and math.hypot(x - 0.5, y - 0.5) < f.goal_tol_m


def test_follower_held_in_its_final_turn_resumes_the_turn():
    f = PathFollower()
    f.set_path([(0, 0), (0.5, 0)], goal_heading=math.pi / 2)
    x, y, th = 0.0, 0.0, 0.0
    t = 0.0
    while f.state != TURNING and t < 20:
        v, w = fresh(f, t, (x, y, th))
        x += v * 0.1
        t += 0.1
    assert f.state == TURNING
    assert f.update(t, (x, y, th), t, None) == (0.0, 0.0)  # the camera lost the robot
    assert (f.state, f.reason) == (HOLDING_TURN, "no_fix")
    assert follower_flags(f.state) == follower_flags(HOLDING)  # the room sees "holding"
    v, w = fresh(f, t + 0.1, (x, y, th))
    assert f.state == TURNING and v == 0.0 and w > 0  # the turn goes on, not the way there


def test_each_machine_has_one_table_and_refuses_what_is_not_in_it():
    f = PathFollower()
    inputs = {k[1] for k in FOLLOWER_TABLE}
    for state in F.STATES:
        for what in inputs:
            f.state = state
            if (state, what) in FOLLOWER_TABLE:
                f._go(what, "r")
                assert f.state == FOLLOWER_TABLE[(state, what)] and f.reason == "r"
            else:
                with pytest.raises(FollowerError) as e:
                    f._go(what, "r")
                assert e.value.reason == "bad_transition" and what in str(e.value)
    s = BaseSession()
    inputs = {k[1] for k in BASE_TABLE}
    for state in {k[0] for k in BASE_TABLE} | {CLOSED}:
        for what in inputs:
            s.state = state
            if (state, what) in BASE_TABLE:
                s._go(what)
                assert s.state == BASE_TABLE[(state, what)]
            else:
                with pytest.raises(BaseError) as e:
                    s._go(what)
                assert e.value.reason == "bad_transition"
    # Errors say what was wrong in `reason`, not in their class name.
    with pytest.raises(PathError) as e:
        PathFollower().set_path([])
    assert e.value.reason == "bad_path"
    with pytest.raises(FollowerError) as e:
        PathFollower(max_v=0)
    assert e.value.reason == "bad_setting"
    with pytest.raises(BaseError) as e:
        BaseSession(max_v_mm_s=0)
    assert e.value.reason == "bad_argument"


# == PoseFusion ====================================================================================
def test_wrap_and_transforms():
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(7.0) == pytest.approx(7.0 - 2 * math.pi)
    corr = correction_for((2.0, 1.0, 1.0), (0.5, -0.2, 0.3))
    assert compose(corr, (0.5, -0.2, 0.3)) == pytest.approx((2.0, 1.0, 1.0))


def drive(f, until, v=0.3, start=0.0):
    t = start
    while t <= until + 1e-9:
        f.add_odometry(t, v * t, 0.0, 0.0)
        t += 0.1


def test_a_delayed_fix_is_compared_with_the_pose_at_its_time():
    f = PoseFusion(gain=1.0)
    drive(f, 1.0)
    f.add_fix(1.0, 0.3, 0.0, 0.0)  # world == odometry
    drive(f, 3.0, start=1.1)
    # A fix of t=2.8 (0.2 s old) that agrees with the odometry then moves nothing; compared
    # with the newest pose (0.9 m) it would look 6 cm short.
    assert f.add_fix(2.8, 0.84, 0.0, 0.0) == "accepted"
    assert f.last_innovation == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    assert f.pose == pytest.approx((0.9, 0.0, 0.0))
    assert f.fix_age(3.0) == pytest.approx(0.2)


def test_blending_by_confidence_and_position_only_fixes():
    f = PoseFusion(gain=0.5)
    drive(f, 1.0)
    f.add_fix(1.0, 0.3, 0.0, 0.0)
    assert f.add_fix(1.0, 0.4, 0.0, None, confidence=1.0) == "accepted"
    assert f.pose == pytest.approx((0.35, 0.0, 0.0))
    assert f.add_fix(1.0, 0.35, 0.1, 0.2, confidence=0.5) == "accepted"  # k = 0.25
    assert f.pose == pytest.approx((0.35, 0.025, 0.05))


def test_outliers_rejected_until_they_agree():
    f = PoseFusion(reinit_after=3)
    drive(f, 1.0)
    f.add_fix(1.0, 0.3, 0.0, 0.0)
    assert f.add_fix(1.0, 1.3, 0.0, 0.0) == "jump"
    assert f.add_fix(1.0, 0.3, 0.0, 2.0) == "jump"
    assert f.pose == pytest.approx((0.3, 0.0, 0.0))
    # Three agreeing fixes: the robot was really moved (kidnapped): start over from them.
    assert f.add_fix(1.0, 2.3, 0.0, 0.0) == "jump"
    assert f.add_fix(1.0, 2.3, 0.01, 0.0) == "jump"
    assert f.add_fix(1.0, 2.31, 0.0, 0.0) == "reinitialised"
    assert f.pose == pytest.approx((2.31, 0.0, 0.0))


def test_the_gate_grows_with_the_distance_driven():
    f = PoseFusion(gate_m=0.1, drift_per_m=0.1)
    drive(f, 1.0)
    f.add_fix(0.0, 0.0, 0.0, 0.0)
    # 0.3 m driven since the fix: 0.1 + 0.03 allowed.
    assert f.add_fix(1.0, 0.42, 0.0, 0.0) == "accepted"
    f2 = PoseFusion(gate_m=0.1, drift_per_m=0.1)
    drive(f2, 1.0)
    f2.add_fix(1.0, 0.3, 0.0, 0.0)
    assert f2.add_fix(1.0, 0.42, 0.0, 0.0) == "jump"


def test_rejections_name_their_reason():
    f = PoseFusion(history_s=1.0, max_lead_s=0.3)
    assert f.add_fix(0.0, 0, 0, 0) == "no_odometry"
    drive(f, 3.0)
    assert f.pose is None and f.fix_age(3.0) == math.inf
    assert f.add_fix(1.0, 0, 0, 0) == "too_old"
    assert f.add_fix(3.5, 0, 0, 0) == "future"
    assert f.add_fix(3.0, 0, 0, None) == "needs_heading"
    assert f.add_fix(3.0, 0, 0, 0, confidence=0.01) == "confidence"
    assert f.add_fix(3.0, float("nan"), 0, 0) == "not_finite"
    assert f.stats.rejected == {
        "no_odometry": 1, "too_old": 1, "future": 1, "needs_heading": 1, "confidence": 1,
        "not_finite": 1,
    }  # fmt: skip


def test_heading_unwraps_across_pi_in_the_history():
    f = PoseFusion(gain=1.0)
    f.add_odometry(0.0, 0.0, 0.0, math.pi - 0.1)
    f.add_odometry(1.0, 0.0, 0.0, -math.pi + 0.1)  # turned +0.2 rad, not -6.08
    f.add_fix(0.5, 0.0, 0.0, math.pi)
    assert f.pose[2] == pytest.approx(-math.pi + 0.1)


def test_fusion_keeps_history_s_of_a_fast_odometry_stream_and_interpolates_in_it() -> None:
    # 100 samples a second along x at 1 m/s: 200 in history_s, more than the ring starts with
    fusion = PoseFusion(history_s=2.0)
    for k in range(301):
        fusion.add_odometry(k / 100, k / 100, 0.0, 0.0)
    fusion.add_odometry(2.5, 9.0, 9.0, 0.0)  # out of order: ignored
    assert fusion.pose_time == 3.0 and fusion.odometry == (3.0, 0.0, 0.0)
    assert fusion.add_fix(0.9, 1.0, 0.0, 0.0) == "too_old"  # the oldest kept is t = 0.99
    x, y, th, s, turn = fusion._at(1.505)
    assert math.isclose(x, 1.505, abs_tol=1e-9) and y == 0.0 and th == 0.0 and turn == 0.0
    assert math.isclose(s, 1.505, abs_tol=1e-9)  # path length from the first sample ever kept
    assert fusion.add_fix(1.505, 1.505, 0.0, 0.0) == "initialised"
    assert fusion.pose == pytest.approx((3.0, 0.0, 0.0))

"""The emulated Pioneer P3-AT: its kinematics (pure) and its P2OS contract over a real pty.

The contract tests talk to the emulator the way the robot gateway will: pyserial on the symlink
path, packets built and parsed by protocol.wire.p2os, every read bounded by a timeout.
"""

from __future__ import annotations

import math
import os
import statistics
import time

import pytest
import serial

from protocol.wire import p2os, p2os_tools
from sim_devices.pioneer import PioneerEmulator
from sim_devices.robot_base import (
    BaseParams,
    DiscFootprint,
    Pose,
    RectFootprint,
    RobotBase,
    wrap_angle,
)

DT = 0.01


def run(base: RobotBase, seconds: float, record=None) -> None:
    for _ in range(int(round(seconds / DT))):
        base.step(DT)
        if record is not None:
            record.append(base.velocity)


def enabled_base(**kw) -> RobotBase:
    base = RobotBase(**kw)
    base.enable_motors(True)
    return base


# == kinematics (pure) ============================================================================
def test_straight_line_reaches_v_t_after_the_ramp():
    base = enabled_base()
    base.set_velocity(v=0.3)
    run(base, 5.0)
    # 1 s ramp at 0.3 m/s^2 covers 0.15 m; then 4 s at 0.3 m/s.
    pose = base.pose
    assert pose.x == pytest.approx(0.3 * 5.0 - 0.15, abs=0.005)
    assert pose.y == pytest.approx(0.0, abs=1e-9)
    assert pose.theta == pytest.approx(0.0, abs=1e-9)
    assert base.velocity[0] == pytest.approx(0.3)
    assert base.moving


def test_rotation_in_place():
    base = enabled_base()
    w = math.radians(90)
    base.set_velocity(w=w)
    run(base, 3.0)
    ramp = w / base.params.rot_accel  # 0.9 s at 100 deg/s^2
    expected = w * 3.0 - w * ramp / 2.0
    assert wrap_angle(base.pose.theta - expected) == pytest.approx(0.0, abs=0.01)
    assert math.hypot(base.pose.x, base.pose.y) < 1e-9
    assert base.vl == pytest.approx(-base.vr)
    assert base.velocity[1] == pytest.approx(w)


def test_acceleration_limits_are_respected():
    base = enabled_base()
    p = base.params
    speeds: list[tuple[float, float]] = []
    base.set_velocity(v=0.6, w=math.radians(60))
    run(base, 3.0, speeds)
    base.set_velocity(v=-0.4, w=math.radians(-60))  # reverse through zero
    run(base, 5.0, speeds)
    base.stop()
    run(base, 3.0, speeds)
    for (v0, w0), (v1, w1) in zip(speeds, speeds[1:], strict=False):
        assert abs(v1 - v0) <= max(p.accel, p.decel) * DT + 1e-9
        assert abs(w1 - w0) <= max(p.rot_accel, p.rot_decel) * DT + 1e-9
    assert speeds[299] == pytest.approx((0.6, math.radians(60)))
    assert speeds[799] == pytest.approx((-0.4, math.radians(-60)))
    assert speeds[-1] == (0.0, 0.0)
    assert not base.moving


def test_velocity_is_clipped_to_the_maxima_and_a_wheel_to_the_top_speed():
    base = enabled_base()
    base.set_velocity(v=5.0)
    run(base, 4.0)
    assert base.velocity[0] == pytest.approx(base.params.vel_max)
    base.set_limits(vel_max=9.0)  # SETV is capped at the top speed
    assert base.params.vel_max == base.params.top_vel
    base.set_velocity(v=1.2, w=math.radians(100))
    run(base, 6.0)
    assert max(abs(base.vl), abs(base.vr)) == pytest.approx(base.params.top_vel)


def test_vel2_drives_each_wheel():
    base = enabled_base()
    base.set_wheels(0.2, 0.4)
    run(base, 3.0)
    assert (base.vl, base.vr) == pytest.approx((0.2, 0.4))
    v, w = base.velocity
    assert v == pytest.approx(0.3)
    assert w == pytest.approx(0.2 / base.params.track_m)
    # Going on for a while at constant wheel speeds traces a circle of radius v / w.
    start = base.pose
    run(base, 2.0)
    r = v / w
    cx, cy = start.x - r * math.sin(start.theta), start.y + r * math.cos(start.theta)
    assert math.hypot(base.pose.x - cx, base.pose.y - cy) == pytest.approx(r, abs=1e-3)
    # VEL after VEL2 keeps the rotation the wheels amounted to.
    base.set_velocity(v=0.1)
    assert base.setpoint == ("vw", 0.1, pytest.approx(w))


def test_nothing_moves_with_the_motors_disabled():
    base = RobotBase()
    base.set_velocity(v=0.3, w=0.5)
    base.set_wheels(0.3, 0.3)
    run(base, 1.0)
    assert base.pose == Pose()
    base.enable_motors(True)
    run(base, 1.0)  # the commands given while disabled were not stored
    assert base.pose == Pose()


def test_hold_stops_and_resumes_the_old_setpoints():
    base = enabled_base()
    base.set_velocity(v=0.3)
    run(base, 2.0)
    base.hold = True
    run(base, 2.0)
    assert not base.moving
    assert base.setpoint == ("vw", 0.3, 0.0)
    base.hold = False
    run(base, 2.0)
    assert base.velocity[0] == pytest.approx(0.3)


def test_emergency_stop_is_quicker_than_stop():
    def stopping_distance(estop: bool) -> float:
        base = enabled_base()
        base.set_velocity(v=0.6)
        run(base, 3.0)
        x0 = base.pose.x
        base.emergency_stop() if estop else base.stop()
        run(base, 3.0)
        assert not base.moving
        return base.pose.x - x0

    assert stopping_distance(False) == pytest.approx(0.6**2 / (2 * 0.3), rel=0.02)
    assert stopping_distance(True) < 0.6**2 / (2 * 1.5)


@pytest.mark.parametrize("seed", range(8))
def test_odometry_drift_is_present_and_bounded(seed):
    base = enabled_base(seed=seed)
    base.set_velocity(v=0.5)
    while base.distance < 10.0:
        base.step(DT)
    true, odo = base.pose, base.odometry
    err = math.hypot(odo.x - true.x, odo.y - true.y)
    assert 0.001 * 10.0 < err < 0.05 * 10.0, (err, base.wheel_scale)
    # Turning in place drifts the odometric heading too.
    base = enabled_base(seed=seed)
    base.set_velocity(w=math.radians(90))
    run(base, 8.0)
    heading_err = abs(wrap_angle(base.odometry.theta - base.pose.theta))
    assert 1e-4 < heading_err < math.radians(30)


def test_odometry_is_reproducible_per_seed():
    def odometry(seed: int) -> Pose:
        base = enabled_base(seed=seed)
        base.set_velocity(v=0.4, w=0.2)
        run(base, 5.0)
        return base.odometry

    assert odometry(3) == odometry(3)
    assert odometry(3) != odometry(4)


def test_explicit_odometry_errors_are_used():
    base = enabled_base(
        params=BaseParams(wheel_scale=(0.01, 0.01), track_scale=0.0, odo_slip_sd=0.0)
    )
    base.set_velocity(v=0.5)
    while base.distance < 10.0:
        base.step(DT)
    assert base.odometry.x == pytest.approx(base.pose.x * 1.01, rel=1e-6)
    assert base.odometry.y == pytest.approx(0.0, abs=1e-9)


def test_collision_stalls_the_wheels_counts_once_and_does_not_move():
    wall = 0.5
    base = enabled_base(collides=lambda pose: pose.x + 0.35 > wall)
    base.params.footprint = DiscFootprint(0.35)
    base.set_velocity(v=0.3)
    run(base, 3.0)
    x_stop = base.pose.x
    assert x_stop + 0.35 <= wall
    assert base.stall_left and base.stall_right and base.stalled
    assert base.collisions == 1
    odo = base.odometry
    run(base, 2.0)  # still pushing: no motion, no new collision, encoders still
    assert base.pose.x == x_stop
    assert base.odometry == odo
    assert base.collisions == 1
    assert base.stalled_steps > 100
    base.set_velocity(v=-0.2)  # backing off frees it (once the pushing has ramped down)
    run(base, 2.0)
    assert not base.stalled
    assert base.pose.x < x_stop
    base.set_velocity(v=0.3)  # and a second push is a second collision
    run(base, 3.0)
    assert base.collisions == 2


def test_footprints():
    rect = RectFootprint()
    assert (rect.length, rect.width) == (0.626, 0.505)
    corners = rect.corners(Pose(1.0, 2.0, math.pi / 2))
    assert corners[0] == pytest.approx((1.0 - 0.2525, 2.0 + 0.313))
    assert rect.radius == pytest.approx(math.hypot(0.626, 0.505) / 2)
    assert BaseParams().footprint == rect
    assert BaseParams(footprint=DiscFootprint()).footprint.radius == 0.35


def test_the_world_can_move_the_robot_without_odometry_noticing():
    base = enabled_base()
    base.set_pose(Pose(2.0, 1.0, 0.5))
    assert base.pose == Pose(2.0, 1.0, 0.5)
    assert base.odometry == Pose()


def test_battery_drains_slowly():
    base = enabled_base()
    base.set_velocity(v=0.3)
    run(base, 60.0)
    assert 12.9 < base.battery_v < 13.0


# == contract over the pty ========================================================================
class Host:
    """What the gateway does: pyserial on the path, the P2OS codec, bounded reads."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.ser = serial.Serial(path, 9600, timeout=0.02)
        self.decoder = p2os.P2OSDecoder("server")
        self.pending: list[tuple[float, object]] = []

    def close(self) -> None:
        self.ser.close()

    def send(self, *packets: bytes) -> None:
        for pkt in packets:
            self.ser.write(pkt)
        self.ser.flush()

    def poll(self, seconds: float) -> list[tuple[float, object]]:
        """Every packet arriving within `seconds` (plus any already decoded), with arrival times."""
        out, self.pending = self.pending, []
        end = time.monotonic() + seconds
        while True:
            chunk = self.ser.read(self.ser.in_waiting or 1)
            now = time.monotonic()
            if chunk:
                out.extend((now, pkt) for pkt in self.decoder.feed(chunk))
            if now >= end:
                return out

    def expect(self, name: str, timeout: float = 1.0, **match):
        """The first packet called `name` (with fields matching `match`) within `timeout`."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            got = self.poll(0.01)
            for i, (_, pkt) in enumerate(got):
                if pkt.name == name and all(pkt.fields.get(k) == v for k, v in match.items()):
                    self.pending = got[i + 1 :] + self.pending
                    return pkt
        raise AssertionError(f"no {name} {match} within {timeout} s")

    def discard(self) -> None:
        """Forget what arrived while the test was not reading (stale SIPs)."""
        self.poll(0.0)
        self.pending = []
        self.ser.reset_input_buffer()
        self.decoder = p2os.P2OSDecoder("server")

    def sips(self, n: int, timeout: float = 5.0) -> list[tuple[float, dict]]:
        """The next n SIPs to arrive from now on, with their arrival times."""
        self.discard()
        out: list[tuple[float, dict]] = []
        end = time.monotonic() + timeout
        while len(out) < n:
            assert time.monotonic() < end, f"only {len(out)} of {n} SIPs within {timeout} s"
            out.extend((t, pkt.fields) for t, pkt in self.poll(0.02) if pkt.name == "SIP")
        return out[:n]

    def sip(self) -> dict:
        """The next SIP to arrive."""
        return self.sips(1, timeout=1.0)[0][1]

    def handshake(self) -> object:
        self.send(p2os.sync0())
        self.expect("SYNC0")
        self.send(p2os.sync1())
        self.expect("SYNC1")
        self.send(p2os.sync2())
        return self.expect("SYNC2")

    def connect(self, enable: bool = True) -> None:
        self.handshake()
        self.send(p2os.open_())
        self.expect("SIP")
        if enable:
            self.send(p2os.enable(1))

    def wait(self, seconds: float) -> None:
        """Sleep like a host: a PULSE every 0.5 s keeps the watchdog quiet."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            time.sleep(min(0.5, left))
            self.send(p2os.pulse())

    def silent(self, seconds: float) -> bool:
        return not self.poll(seconds)


@pytest.fixture
def make_robot(tmp_path):
    started: list[PioneerEmulator] = []
    hosts: list[Host] = []

    def make(**kw) -> tuple[PioneerEmulator, Host]:
        emu = PioneerEmulator(str(tmp_path / f"pioneer{len(started)}"), **kw).start()
        started.append(emu)
        host = Host(emu.path)
        hosts.append(host)
        return emu, host

    yield make
    for host in hosts:
        host.close()
    for emu in started:
        emu.stop()
        assert not os.path.lexists(emu.path)
        assert emu.stats()["error"] is None


def unwrap_th(values: list[int]) -> list[int]:
    out = [values[0]]
    for v in values[1:]:
        d = (v - out[-1]) % 4096
        out.append(out[-1] + (d - 4096 if d > 2048 else d))
    return out


def x_rate(sips: list[tuple[float, dict]]) -> float:
    """mm/s from the 15-bit wrapping xpos over the SIPs' nominal 100 ms spacing."""
    dx = (sips[-1][1]["xpos"] - sips[0][1]["xpos"]) % 0x8000
    return dx / (0.1 * (len(sips) - 1))


def test_sync_handshake_identifies_the_robot(make_robot):
    emu, host = make_robot(name="NightstandBase")
    assert emu.state == "wait_sync0"
    reply = host.handshake()
    assert reply.fields["name"] == "NightstandBase"
    assert reply.fields["class"] == "Pioneer"
    assert reply.fields["subclass"] == "p3at"
    assert reply.raw == p2os.encode_sync2_reply("NightstandBase", "Pioneer", "p3at")
    assert emu.state == "connected"
    assert host.silent(0.25)  # no SIPs before OPEN


def test_out_of_order_sync_and_garbage_restart_the_handshake(make_robot):
    emu, host = make_robot()
    host.send(p2os.sync1())  # out of order: restarts, nothing echoed
    assert host.silent(0.15)
    host.send(p2os.sync0())
    host.expect("SYNC0")
    host.send(p2os.sync2())  # skips SYNC1: back to the start
    assert host.silent(0.15)
    assert emu.state == "wait_sync0"
    host.send(p2os.sync0())
    host.expect("SYNC0")
    host.send(p2os.vel(100))  # not a SYNC at all
    assert host.silent(0.15)
    host.send(p2os.sync0())
    host.expect("SYNC0")
    host.send(p2os.sync0())  # SYNC0 again (a host that retried): taken as the new start
    host.expect("SYNC0")
    host.send(p2os.sync1())
    host.expect("SYNC1")
    host.send(p2os.sync2())
    assert host.expect("SYNC2").fields["subclass"] == "p3at"
    assert emu.stats()["handshake_restarts"] >= 3


def gaps_ms(times: list[float]) -> list[float]:
    return [(b - a) * 1000 for a, b in zip(times, times[1:], strict=False)]


def test_sips_every_100_ms(make_robot):
    emu, host = make_robot()
    host.handshake()
    host.send(p2os.open_())
    # Two windows of 30 intervals: a VM that freezes the whole process for > 10 ms once (seen
    # here about once in a few hundred intervals) must not fail the run, a bad schedule does.
    failures = []
    for _ in range(2):
        sips = host.sips(31, timeout=6.0)
        arrivals = gaps_ms([t for t, _ in sips])
        stamps = gaps_ms(emu.sip_times()[-31:])
        # The emulator's own schedule: absolute deadlines, so tight.
        assert abs(statistics.mean(stamps) - 100) < 3, stamps
        # What the host sees adds pty and scheduler jitter; its mean cannot drift either.
        assert abs(statistics.mean(arrivals) - 100) < 3, arrivals
        bad = [g for g in stamps if abs(g - 100) > 10] + [g for g in arrivals if abs(g - 100) > 25]
        if not bad:
            break
        failures.append(bad)
    else:
        raise AssertionError(f"SIP intervals out of bounds in both windows: {failures}")
    for _, f in sips:
        assert f["type"] == p2os.SIP_STOPPED
        assert f["flags"] & p2os.FLAG_MOTORS_ENABLED == 0
        assert f["battery"] == 130


def test_vel_moves_the_robot_at_the_commanded_speed(make_robot):
    emu, host = make_robot()
    host.connect()
    host.send(p2os.vel(300))
    host.wait(1.3)  # past the 1 s ramp
    sips = host.sips(11)
    assert 280 < x_rate(sips) < 320
    for _, f in sips:
        assert f["type"] == p2os.SIP_MOVING
        assert f["flags"] & p2os.FLAG_MOTORS_ENABLED
        assert 282 <= f["lvel"] <= 318 and 282 <= f["rvel"] <= 318  # +-1.5 % scale, noise
        assert f["stall_bumpers"] == 0
    assert emu.true_pose().x > 0.3
    assert emu.velocity()[0] == pytest.approx(0.3)
    host.send(p2os.stop())
    time.sleep(1.3)  # 1 s of deceleration
    f = host.sip()
    assert f["type"] == p2os.SIP_STOPPED and f["lvel"] == 0 and f["rvel"] == 0
    assert f["flags"] & p2os.FLAG_MOTORS_ENABLED  # STOP leaves the motors on


def test_rvel_turns_counter_clockwise_for_positive_values(make_robot):
    emu, host = make_robot()
    host.connect()
    host.send(p2os.rvel(45))
    time.sleep(0.6)
    th = unwrap_th([f["thpos"] for _, f in host.sips(8)])
    assert th[-1] - th[0] > 0.5 * math.radians(45) * 0.7 / p2os.ANGLE_UNIT_RAD
    assert emu.true_pose().theta > 0
    host.send(p2os.rvel(-45))
    time.sleep(1.2)  # decelerate through zero (0.9 s) and turn the other way
    th = unwrap_th([f["thpos"] for _, f in host.sips(5)])
    assert th[-1] < th[0]
    _, f = host.sips(1)[0]
    assert f["rotvel"] < 0 and f["rvel"] < 0 < f["lvel"]


def test_vel2_sets_the_wheel_speeds(make_robot):
    _, host = make_robot()
    host.connect()
    host.send(p2os_tools.vel2(200, 400))
    time.sleep(1.6)
    f = host.sip()
    assert 190 <= f["lvel"] <= 210 and 380 <= f["rvel"] <= 420
    assert f["rotvel"] > 0


def test_seto_zeroes_the_odometry(make_robot):
    emu, host = make_robot()
    host.connect()
    host.send(p2os.vel(400), p2os.rvel(20))
    time.sleep(1.5)
    f = host.sip()
    assert f["xpos"] > 100 and f["thpos"] > 0
    host.send(p2os.stop())
    time.sleep(1.6)
    host.send(p2os_tools.seto())
    time.sleep(0.05)
    f = host.sip()
    assert (f["xpos"], f["ypos"], f["thpos"]) == (0, 0, 0)
    assert emu.odometry() == Pose()
    assert emu.true_pose().x > 0.1  # the robot itself stayed where it was


def test_no_movement_without_enable(make_robot):
    emu, host = make_robot()
    host.connect(enable=False)
    host.send(p2os.vel(300), p2os.rvel(20), p2os_tools.vel2(100, 100))
    time.sleep(0.5)
    f = host.sip()
    assert f["flags"] & p2os.FLAG_MOTORS_ENABLED == 0
    assert f["type"] == p2os.SIP_STOPPED and (f["xpos"], f["thpos"]) == (0, 0)
    host.send(p2os.enable(1))
    time.sleep(0.5)
    f = host.sip()
    assert f["flags"] & p2os.FLAG_MOTORS_ENABLED
    assert f["type"] == p2os.SIP_STOPPED  # the earlier VEL was not stored
    assert emu.true_pose() == Pose()
    assert emu.command_counts()["VEL"] == 1


def test_estop_stops_hard_and_disables_the_motors(make_robot):
    emu, host = make_robot()
    host.connect()
    host.send(p2os.vel(500))
    time.sleep(1.8)
    host.send(p2os_tools.estop())
    time.sleep(0.4)  # 0.5 m/s at 2 m/s^2: 0.25 s
    f = host.sip()
    assert f["type"] == p2os.SIP_STOPPED
    assert f["flags"] & p2os.FLAG_MOTORS_ENABLED == 0
    assert not emu.motors_enabled


def test_watchdog_stops_the_robot_and_it_resumes_with_the_next_command(make_robot):
    emu, host = make_robot()
    host.connect()
    t_last = time.monotonic()  # this VEL is the last command for a while
    host.send(p2os.vel(200))
    time.sleep(1.0)
    assert host.sip()["type"] == p2os.SIP_MOVING
    while not emu.watchdog_tripped:
        assert time.monotonic() - t_last < 3.0, "watchdog did not trip"
        time.sleep(0.02)
    assert 1.9 < time.monotonic() - t_last < 2.3
    time.sleep(0.9)  # 0.2 m/s at 0.3 m/s^2
    f = host.sip()
    assert f["type"] == p2os.SIP_STOPPED and f["lvel"] == 0
    assert f["flags"] & p2os.FLAG_MOTORS_ENABLED  # stopped, not disabled
    host.send(p2os.pulse())  # commands resume: so does the old setpoint
    time.sleep(1.0)
    f = host.sip()
    assert f["type"] == p2os.SIP_MOVING and 190 <= f["lvel"] <= 210
    assert not emu.watchdog_tripped


def test_pulses_keep_the_watchdog_quiet(make_robot):
    emu, host = make_robot(watchdog_s=0.5)
    host.connect()
    host.send(p2os.vel(200))
    for _ in range(8):
        time.sleep(0.2)
        host.send(p2os.pulse())
    assert not emu.watchdog_tripped
    assert host.sip()["type"] == p2os.SIP_MOVING


def test_close_stops_the_sips(make_robot):
    emu, host = make_robot()
    host.connect()
    host.send(p2os.vel(200))
    host.send(p2os.close())
    time.sleep(0.15)  # what was already on the wire
    host.poll(0.0)
    assert host.silent(0.35)
    assert emu.state == "wait_sync0"
    assert not emu.motors_enabled
    host.handshake()  # and it can be connected again
    host.send(p2os.open_())
    host.expect("SIP")


def test_reconnect_after_a_disconnect_needs_a_new_handshake(make_robot):
    emu, host = make_robot(watchdog_s=0.5)
    host.connect()
    host.send(p2os.vel(200))
    time.sleep(0.5)
    emu.disconnect(1.0)
    with pytest.raises(serial.SerialException):
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            host.poll(0.05)
    host.close()
    end = time.monotonic() + 3.0
    while not os.path.exists(emu.path):
        assert time.monotonic() < end, "the port did not come back"
        time.sleep(0.02)
    assert emu.state == "wait_sync0"
    assert emu.watchdog_tripped  # nobody commanded it for > 0.5 s
    host = Host(emu.path)
    try:
        host.send(p2os.open_())  # = SYNC1 out of order: ignored
        assert host.silent(0.3)
        host.handshake()
        host.send(p2os.open_())
        host.expect("SIP")
        # OPEN counted as a command: the old VEL 200 is back, so hosts send STOP on reconnect.
        time.sleep(0.3)
        assert host.sip()["type"] == p2os.SIP_MOVING
        assert not emu.watchdog_tripped
        host.send(p2os.stop())
    finally:
        host.close()


def test_garbage_between_packets_is_ignored(make_robot):
    emu, host = make_robot()
    host.connect()
    host.send(b"\x00\xff\xfa\x13garbage\xfb\xfa\xfb\x09\x01\x02")  # incl. a bogus header
    host.send(p2os.vel(300))
    host.send(b"\xfa\xfb\x06\x0b\x3b\x2c\x01\x00\x00")  # VEL with a bad checksum
    host.send(b"noise" * 10)
    host.send(p2os.rvel(10))
    time.sleep(1.2)
    f = host.sip()
    assert f["type"] == p2os.SIP_MOVING
    counts = emu.command_counts()
    assert counts["VEL"] == 1 and counts["RVEL"] == 1
    errors = emu.stats()["decoder"]["errors"]
    assert errors.get("garbage", 0) >= 2 and errors.get("checksum", 0) + errors.get("count", 0) >= 1


def test_collision_shows_as_stall_bits_and_is_counted(make_robot):
    emu, host = make_robot()
    emu.set_collides(lambda pose: pose.x > 0.2)
    host.connect()
    host.send(p2os.vel(300))
    time.sleep(1.6)
    f = host.sip()
    assert f["stall_bumpers"] & p2os.STALL_LEFT and f["stall_bumpers"] & p2os.STALL_RIGHT
    assert f["type"] == p2os.SIP_STOPPED
    assert emu.collisions == 1 and emu.stalled
    assert emu.true_pose().x <= 0.2


def test_world_can_read_and_write_the_true_pose(make_robot):
    emu, host = make_robot(pose=Pose(1.0, 2.0, 0.0))
    assert emu.true_pose() == Pose(1.0, 2.0, 0.0)
    emu.set_true_pose(Pose(3.0, 1.0, math.pi / 2))
    host.connect()
    host.send(p2os.vel(300))
    time.sleep(1.0)
    pose = emu.true_pose()
    assert pose.x == pytest.approx(3.0, abs=1e-6) and pose.y > 1.05  # driving "north"
    assert emu.odometry().x > 0.05  # odometry knows only its own frame


def test_stop_is_clean(tmp_path):
    emu = PioneerEmulator(str(tmp_path / "p")).start()
    assert os.path.islink(emu.path)
    thread = emu._thread
    emu.stop()
    assert not thread.is_alive()
    assert not os.path.lexists(emu.path)

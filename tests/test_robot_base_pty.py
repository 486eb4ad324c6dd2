"""BaseSession + BaseSerial against the emulated Pioneer over its real pseudo-terminal.

Real time, every wait bounded: `pump(link, seconds, until)` steps the adapter (20 ms reads) until
the condition holds or the time is up.
"""

from __future__ import annotations

import math
import statistics
import time

import pytest

from host.robot.base import HANDSHAKE, BaseSession, Connected, HandshakeTimeout, Lost, Odometry
from host.robot.serial_io import BaseSerial
from sim_devices.faults import LinkFaults
from sim_devices.pioneer import PioneerEmulator
from sim_devices.robot_base import BaseParams

EXACT = BaseParams(wheel_scale=(0.0, 0.0), track_scale=0.0, odo_slip_sd=0.0, odo_rot_slip_sd=0.0)


def pump(link, seconds, until=None):
    events = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        events.extend(link.step())
        if until is not None and until(events):
            return events
    if until is not None:
        raise AssertionError(
            f"condition not met within {seconds} s: session {link.session.state}, "
            f"events {[e for e in events if not isinstance(e, Odometry)]}, "
            f"port error {link.last_error}"
        )
    return events


def named(events, cls):
    return [e for e in events if isinstance(e, cls)]


@pytest.fixture
def robot(tmp_path):
    started = []

    def make(session=None, **kw):
        kw.setdefault("params", EXACT)
        emu = PioneerEmulator(str(tmp_path / f"pioneer{len(started)}"), **kw).start()
        link = BaseSerial(emu.path, session)
        started.append((emu, link))
        pump(link, 3.0, lambda ev: link.session.ready)
        return emu, link

    yield make
    for emu, link in started:
        link.close()
        emu.stop()


def test_handshake_opens_and_enables_the_motors(robot):
    emu, link = robot()
    assert link.session.identity == {"name": "Nightstand", "class": "Pioneer", "subclass": "p3at"}
    pump(link, 0.3)
    assert emu.state == "open"
    assert emu.motors_enabled
    names = [c[1] for c in emu.commands()]
    # CLOSE first (recorded as an out-of-order SYNC2 by a robot that was waiting), then the
    # handshake, then OPEN with the explicit STOP before anything can move, ENABLE 1.
    assert names[:7] == ["SYNC2", "SYNC0", "SYNC1", "SYNC2", "OPEN", "STOP", "ENABLE"]
    odo = link.session.odometry
    assert odo is not None and odo.motors_enabled
    assert (odo.x_mm, odo.y_mm, odo.theta) == (0, 0, 0.0)
    assert 10.0 < odo.battery_v < 14.0


def test_the_gateways_brake_and_turn_rates_are_set_on_every_connect(robot):
    """robot.toml's stop_decel_mps2 and turn_accel_dps2 go out as SETA -mm/s^2 and SETRA
    +deg/s^2 after ENABLE; the base then brakes and speeds up its turns at them, and keeps its
    own rate for slowing a turn (the follower's stop profile is below it)."""
    emu, link = robot(session=BaseSession(decel_mm_s2=600, turn_accel_deg_s2=200))
    pump(link, 0.3)
    cmds = [(c[1], c[2].get("arg")) for c in emu.commands()]
    after = cmds[[n for n, _ in cmds].index("ENABLE") + 1 :]
    assert after[:2] == [("SETA", -600), ("SETRA", 200)], cmds
    emu.disconnect(0.6)  # the cable out and back: a new handshake sends them again
    pump(link, 4.0, lambda ev: named(ev, Connected))
    pump(link, 0.3)
    cmds = [(c[1], c[2].get("arg")) for c in emu.commands()]
    enables = [i for i, (n, _) in enumerate(cmds) if n == "ENABLE"]
    assert len(enables) >= 2 and cmds[enables[-1] + 1 : enables[-1] + 3] == [
        ("SETA", -600),
        ("SETRA", 200),
    ], cmds
    p = emu.base.params
    assert p.decel == pytest.approx(0.6) and p.accel == pytest.approx(0.3)
    assert p.rot_accel == pytest.approx(math.radians(200))
    assert p.rot_decel == pytest.approx(math.radians(100))


def test_a_turn_rate_beyond_the_p3ats_top_is_refused():
    for bad in (49, 301):
        with pytest.raises(ValueError, match=f"turn_accel_deg_s2 = {bad}: must be in 50..300"):
            BaseSession(turn_accel_deg_s2=bad)
    with pytest.raises(ValueError, match="turn_accel_deg_s2 must be a finite number, not '200'"):
        BaseSession(turn_accel_deg_s2="200")


def test_commanded_velocity_drives_the_odometry_past_the_watchdog(robot):
    emu, link = robot()
    link.session.set_velocity(250, 60)
    t0 = time.monotonic()
    # 3.6 s: past the robot's 2 s watchdog (only keep-alives are sent after the first VEL/RVEL)
    # and past half a turn, so theta must come out unwrapped beyond pi.
    events = pump(link, 3.6)
    assert not emu.watchdog_tripped
    v, w = emu.velocity()
    assert v == pytest.approx(0.25, abs=1e-3)
    assert w == pytest.approx(math.radians(60), abs=1e-3)
    odo = link.session.odometry
    assert odo.moving
    # About 10 SIPs a second, each stamped close to the time it was sent.
    sips = named(events, Odometry)
    # The speeds a SIP reports are the emulator's encoder counts over its last kinematics steps,
    # which a loaded machine's thread scheduling jitters: the median of the last second's SIPs.
    last = sips[-10:]
    assert statistics.median(s.v_mm_s for s in last) == pytest.approx(250, rel=0.03)
    assert statistics.median(s.w_rad_s for s in last) == pytest.approx(math.radians(60), rel=0.03)
    assert 28 <= len(sips) <= 42
    assert sips[-1].t == pytest.approx(time.monotonic(), abs=0.25)
    # The keep-alive: no gap of more than ~keepalive_s between commands the robot received.
    times = [c[0] for c in emu.commands() if c[0] >= t0]
    assert max(b - a for a, b in zip(times, times[1:], strict=False)) < 1.0  # watchdog: 2 s
    # The setpoint is repeated (not only PULSE) while it is non-zero.
    counts = emu.command_counts()
    assert counts["VEL"] >= 6 and counts["RVEL"] >= 6
    # Stopped, the unwrapped odometry must equal the robot's own (mm rounding only), with theta
    # beyond pi: more than half a turn was driven.
    link.session.set_velocity(0, 0)
    pump(link, 1.2)
    assert emu.velocity() == (0.0, 0.0)
    odo, truth = link.session.odometry, emu.odometry()
    assert odo.x_mm / 1000 == pytest.approx(truth.x, abs=0.002)
    assert odo.y_mm / 1000 == pytest.approx(truth.y, abs=0.002)
    assert odo.theta > math.pi
    assert math.remainder(odo.theta - truth.theta, 2 * math.pi) == pytest.approx(0, abs=0.01)


def test_velocity_is_clamped_and_only_sent_when_it_changes(robot):
    emu, link = robot()
    link.session.set_velocity(5000, -500)  # clamped to 300 mm/s, -60 deg/s
    assert link.session.velocity == (300, -60)
    pump(link, 0.2)
    before = emu.command_counts()
    for _ in range(10):
        link.session.set_velocity(300.2, -59.8)  # rounds to the same
        link.step()
    after = emu.command_counts()
    assert after.get("VEL") == before.get("VEL")
    sent = [c for c in emu.commands() if c[1] in ("VEL", "RVEL")]
    assert (sent[-2][2]["arg"], sent[-1][2]["arg"]) == (300, -60)


def test_close_stops_the_robot(robot):
    emu, link = robot()
    link.session.set_velocity(300, 0)
    pump(link, 1.5)
    assert emu.velocity()[0] > 0.25
    link.close()
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline and emu.velocity() != (0.0, 0.0):
        time.sleep(0.02)
    assert [c[1] for c in emu.commands()[-2:]] == ["STOP", "CLOSE"]
    assert emu.velocity() == (0.0, 0.0)
    assert emu.state == "wait_sync0"
    assert link.session.state == "closed"


def test_reconnects_after_a_disconnect_without_resuming_the_old_motion(robot):
    emu, link = robot()
    link.session.set_velocity(200, 0)
    pump(link, 1.0)
    emu.disconnect(0.6)
    events = pump(link, 4.0, lambda ev: named(ev, Connected))
    assert named(events, Lost), "the silence must be reported before reconnecting"
    assert link.port_errors + link.opens >= 2
    assert link.session.ready and link.session.velocity == (0, 0)
    pump(link, 0.8)
    # The robot's watchdog stopped it while unplugged; our first commands after the new
    # handshake are STOP / VEL 0, so the remembered 200 mm/s did not come back.
    assert emu.velocity()[0] == pytest.approx(0.0, abs=1e-3)
    assert emu.state == "open"
    # The odometry went on from where it was (no jump back to the robot's counters' origin).
    assert link.session.odometry.x_mm > 100


def test_a_silent_robot_is_detected_and_recovered(robot):
    faults = LinkFaults()
    emu, link = robot(faults=faults)
    pump(link, 0.3)
    faults.tx.drop = 1.0  # the robot still runs but nothing it sends arrives
    t_cut = time.monotonic()
    events = pump(link, 2.0, lambda ev: named(ev, HandshakeTimeout))
    lost = named(events, Lost)
    assert len(lost) == 1
    assert 0.5 <= lost[0].silent_s < 0.8
    assert link.session.state in HANDSHAKE and link.session.stats.lost == 1
    assert time.monotonic() - t_cut < 1.8
    faults.tx.drop = 0.0
    pump(link, 3.0, lambda ev: named(ev, Connected))
    assert link.session.ready

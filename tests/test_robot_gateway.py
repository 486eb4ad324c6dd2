"""`nightstand robot run` as a real process against the emulated home's ptys.

The test plays the room: a RadioEndpoint on the room XBee's pty, signed with the key that
`nightstand robot init --devices` wrote, sending HEARTBEAT, POSE_FIX (from the emulator's truth:
this is a test standing in for the room's camera), PERSON and paths.  The robot gateway learns
the room's radio address by itself (peer = "auto").  Every check is against the emulator's truth:
where the robot is, and what the Pioneer was last told (its setpoint, its watchdog).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from host import logs
from host.radio.endpoint import RadioEndpoint, RadioMessage
from host.radio.paths import PathSender
from host.radio.serial_io import RadioSerial
from host.radio.telemetry import stamp_ms
from host.statedir import read_key
from protocol.wire import messages as M
from sim_devices.home import Home
from sim_devices.nightstand_board import hand_mv
from sim_devices.xbee_radio import ROBOT_ADDR64

ROOT = Path(__file__).resolve().parent.parent
START = (0.5, 0.5)  # the paper scenario's base
GOAL = (2.6, 0.5)  # 2.1 m east, clear of the table and far from the bed
FIX_PERIOD_S = 0.1
BEAT_PERIOD_S = 0.2  # as the room gateway sends them (host/room/app.py HEARTBEAT_PERIOD_S)
PERSON_PERIOD_S = 0.5


def nightstand(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "host.cli", *args], cwd=ROOT, text=True,
                          capture_output=True, timeout=30, **kw)  # fmt: skip


class Robot:
    """The gateway process and its JSON log."""

    def __init__(self, folder: Path, *args: str) -> None:
        self.folder = folder
        self.log_path = folder / "stderr.log"
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "host.cli", "robot", "run", "--config",
             str(folder / "robot.toml"), *args],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=self._log,
        )  # fmt: skip

    def events(self, name: str | None = None) -> list[dict]:
        return logs.read_events(self.log_path, name)

    def status(self) -> dict:
        return json.loads((self.folder / "state" / "status.json").read_text())

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()
        return self.proc.returncode


class Room:
    """The room's side of the radio, played by the test."""

    def __init__(self, home: Home, key: bytes) -> None:
        self.home = home
        self.ep = RadioEndpoint(key, 1, {2: key}, ROBOT_ADDR64, peer="robot gateway")
        self.radio = RadioSerial(home.device_map()["devices"]["xbee_room"], self.ep)
        self.paths = PathSender(self.ep)
        self.sending = True  # False: the room is silent (a radio cut)
        self.fixing = True  # False: no POSE_FIX (the camera has lost the robot), the rest goes on
        self.pose: dict | None = None  # the last ROBOT_POSE
        self.person_at: tuple[float, float] | None = None  # where the room says the person is
        self.received: list[tuple[float, str, dict]] = []
        self._next = {"fix": 0.0, "beat": 0.0, "person": 0.0}

    def truth(self) -> tuple[float, float, float]:
        return self.home.world.robot_pose()

    def step(self) -> None:
        now = time.monotonic()
        if not self.sending:
            time.sleep(0.005)
            return
        for ev in self.radio.step():
            if self.paths.handle(ev, now):
                continue
            if isinstance(ev, RadioMessage):
                self.received.append((now, ev.name, ev.fields))
                if ev.name == "ROBOT_POSE":
                    self.pose = ev.fields
        self.paths.poll(now)
        self.paths.events()
        n = self._next
        if now >= n["beat"]:
            n["beat"] = now + BEAT_PERIOD_S
            self.ep.send("HEARTBEAT", {"t_ms": stamp_ms(now), "mission": M.MISSION_STATE_AT_BASE})
        if now >= n["fix"] and self.fixing:
            n["fix"] = now + FIX_PERIOD_S
            x, y, th = self.truth()
            self.ep.send("POSE_FIX", {"t_ms": stamp_ms(now), "x_mm": round(x * 1000),
                                      "y_mm": round(y * 1000),
                                      "theta_mrad": round(math.remainder(th, math.tau) * 1000),
                                      "confidence": 230})  # fmt: skip
        if now >= n["person"]:
            n["person"] = now + PERSON_PERIOD_S
            p = self.home.world.truth()["person"]
            if self.person_at is not None:
                (x, y), flags = self.person_at, 1
            elif p["x"] is not None:
                x, y, flags = p["x"], p["y"], 1
            else:  # in bed: the bed's centre, as the room's bed tracker would say
                bed = self.home.scenario.room.bed.rect
                x, y, flags = bed.cx, bed.cy, 3
            self.ep.send("PERSON", {"t_ms": stamp_ms(now), "x_mm": round(x * 1000),
                                    "y_mm": round(y * 1000), "flags": flags})  # fmt: skip
        self.radio.write(self.ep.poll(now))

    def run_until(self, cond, timeout: float, what: str) -> float:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.step()
            if cond():
                return time.monotonic()
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def send_path(self, points, max_speed: float = 0.5) -> int:
        return self.paths.send(points, time.monotonic(), max_speed=max_speed)

    def flags(self, path_id: int) -> int:
        p = self.pose
        return p["flags"] if p is not None and p["path_id"] == path_id else 0

    def close(self) -> None:
        self.radio.close()


def setpoint(home: Home) -> tuple[float, bool]:
    """What the emulated Pioneer was last told: (v m/s, braking on STOP) - the test's truth."""
    p = home.devices["pioneer"]
    with p._lock:
        return p.base._v_set, p.base._emergency


def wheel_speed(home: Home) -> float:
    """The emulated base's true forward speed (its wheels), m/s."""
    p = home.devices["pioneer"]
    with p._lock:
        return abs(p.base.vl + p.base.vr) / 2.0


def true_speed(room: Room, dt: float = 0.1) -> float:
    x0, y0, _ = room.truth()
    end = time.monotonic() + dt
    while time.monotonic() < end:
        room.step()
    x1, y1, _ = room.truth()
    return math.hypot(x1 - x0, y1 - y0) / dt


def init_robot(home: Home, tmp_path: Path) -> Path:
    """`nightstand robot init` on the emulated home's device map: the robot's folder."""
    devices = tmp_path / "devices.toml"
    devices.write_text(home.device_map_toml())
    r = nightstand("robot", "init", str(tmp_path / "robot"), "--devices", str(devices))
    assert r.returncode == 0, r.stderr
    return tmp_path / "robot"


@pytest.fixture
def rig(tmp_path):
    home = Home("paper").start()
    robot = room = None
    try:
        key = read_key(init_robot(home, tmp_path) / "radio.key")
        robot = Robot(tmp_path / "robot", "--log-level", "debug")  # base_command lines too
        room = Room(home, key)
        room.run_until(lambda: room.pose is not None, 15, "the first ROBOT_POSE")
        yield home, robot, room
    finally:
        if room is not None:
            room.close()
        if robot is not None:
            robot.stop()
        home.stop()


def drive_until_moving(room: Room, speed: float = 0.2) -> int:
    pid = room.send_path([START, GOAL])
    room.run_until(lambda: room.flags(pid) & M.ROBOT_POSE_FLAG_FOLLOWING, 5, "following")
    room.run_until(lambda: abs(setpoint(room.home)[0]) >= speed, 10, f"{speed} m/s")
    return pid


def test_drives_a_path_to_its_end_by_truth(rig, held):
    home, robot, room = rig
    pid = room.send_path([START, GOAL])
    room.run_until(lambda: room.flags(pid) & M.ROBOT_POSE_FLAG_ARRIVED, 25, "arrival")
    x, y, _ = room.truth()
    err = math.hypot(x - GOAL[0], y - GOAL[1])
    held("robot gateway: arrival from the goal (truth)", err, "<", 0.04, "m")
    assert home.world.truth()["collisions"] == 0
    trips = [e for e in robot.events("trip") if e["reason"] == "arrived"]
    assert trips and trips[-1]["path_id"] == pid
    avg = trips[-1]["avg_speed_mps"]
    print(f"trip of {trips[-1]['distance_m']} m in {trips[-1]['duration_s']} s: "
          f"average {avg} m/s (the demo's baseline: 0.17 m/s over 1.2 m); "
          f"arrival error {err * 100:.1f} cm")  # fmt: skip
    held("robot gateway: a 2.1 m trip's average speed", avg, ">", 0.32, "m/s")
    # ROBOT_POSE is stamped with the robot's monotonic clock, the one this process reads too
    lat = sorted(t - f["t_ms"] / 1000.0 for t, n, f in room.received if n == "ROBOT_POSE")
    print(
        f"ROBOT_POSE radio latency (robot's stamp -> the room's step): median "
        f"{lat[len(lat) // 2] * 1000:.0f} ms, max {lat[-1] * 1000:.0f} ms, n={len(lat)}"
    )
    assert robot.events("arrived")[-1]["path_id"] == pid
    # --log-level debug: every change of what the base was told, the follower's state with it
    told = [(e["v_mm_s"], e["w_deg_s"], e["follower"]) for e in robot.events("base_command")]
    assert len(told) > 20 and all(a[:2] != b[:2] for a, b in itertools.pairwise(told)), told[:5]
    assert told[0][2] == "following" and told[-1] == (0, 0, "arrived"), (told[:3], told[-3:])
    # in the base's units: the 2.1 m trip's top speed (mm/s) and turn rate (deg/s, max_turn_dps)
    assert 290 <= max(v for v, _, _ in told) <= 500, told
    assert max(abs(w) for _, w, _ in told) <= 60, told  # a straight trip: steering only
    # the status file says it
    room.run_until(lambda: robot.status()["sections"]["robot"]["follower"].startswith("arrived"), 3,
                   "status: arrived")  # fmt: skip
    st = robot.status()
    assert st["devices"]["pioneer"]["connected"] and st["devices"]["xbee_robot"]["connected"]
    assert st["sections"]["radio"]["accepted"] > 10
    assert "(learnt)" in st["sections"]["radio"]["peer"]
    out = nightstand("robot", "status", "--state-dir", str(robot.folder / "state"))
    assert out.returncode == 0, out.stdout + out.stderr
    assert "arrived" in out.stdout and "pioneer" in out.stdout


def test_slow_within_1_m_of_the_person_full_speed_elsewhere(rig, held):
    home, robot, room = rig
    person = (2.4, 1.3)  # where the room says the person stands: 0.8 m from the path
    room.person_at = person
    end = time.monotonic() + 1.0
    room.run_until(lambda: time.monotonic() > end, 2, "the person's position to arrive")
    pid = room.send_path([START, GOAL])
    near, far, told = [], [], []
    last_t = time.monotonic()
    give_up = last_t + 25
    while not room.flags(pid) & M.ROBOT_POSE_FLAG_ARRIVED:
        assert time.monotonic() < give_up, f"no arrival: {robot.events('path')}"
        while time.monotonic() < last_t + 0.1:
            room.step()
        now, t = room.truth(), time.monotonic()
        v = wheel_speed(home)
        d = math.hypot(now[0] - person[0], now[1] - person[1])
        (near if d < 1.0 else far).append(v)
        if d < 1.0:
            told.append(setpoint(home)[0])
        last_t = t
    print(f"true wheel speed near the person (< 1 m): max {max(near):.3f} m/s over "
          f"{len(near)} samples; "
          f"elsewhere max {max(far):.3f} m/s; the base was told at most {max(told):.3f} m/s "
          "there")  # fmt: skip
    assert near
    held("robot gateway: true wheel speed within 1 m of the person", max(near), "<=", 0.31, "m/s")
    held("robot gateway: true wheel speed elsewhere", max(far), ">=", 0.42, "m/s")


@pytest.mark.slow  # make test: tests/test_e2e_faults.py, with both gateways running
def test_radio_cut_stops_the_base_and_the_trip_resumes(rig, held):
    home, robot, room = rig
    pid = drive_until_moving(room, 0.3)
    v0 = setpoint(home)[0]
    cut = time.monotonic()
    room.sending = False
    while setpoint(home)[0] != 0.0 and time.monotonic() - cut < 2.0:
        time.sleep(0.002)
    told = time.monotonic() - cut
    # then standstill by truth
    last = room.truth()
    still = None
    while time.monotonic() - cut < 4.0:
        time.sleep(0.05)
        now = room.truth()
        if math.hypot(now[0] - last[0], now[1] - last[1]) < 0.0005:
            still = time.monotonic() - cut
            break
        last = now
    print(f"radio cut at {v0:.2f} m/s: base told to stop after {told:.3f} s (radio_timeout_s "
          f"0.4 s + one control step), at standstill (truth) after {still} s")  # fmt: skip
    held("robot gateway: radio cut -> base told to stop", told, "<=", 0.6, "s")
    assert still is not None
    held("robot gateway: radio cut -> standstill (truth)", still, "<=", 0.6 + v0 / 0.6 + 0.3, "s")
    assert robot.events("safety_stop")[-1]["reason"] == "radio_silent"
    room.sending = True
    room.run_until(lambda: room.flags(pid) & M.ROBOT_POSE_FLAG_ARRIVED, 25, "arrival after")
    assert math.hypot(room.truth()[0] - GOAL[0], room.truth()[1] - GOAL[1]) < 0.10


def test_a_stale_pose_fix_stops_the_base_and_the_trip_resumes(rig, held):
    """The camera loses the robot mid-drive: heartbeats and PERSON go on, no POSE_FIX comes.
    The base is told to stop once the last fix is older than fix_max_age_s, and the trip goes on
    by itself when fixes come again."""
    home, robot, room = rig
    pid = drive_until_moving(room, 0.3)
    lost = time.monotonic()
    room.fixing = False
    told = room.run_until(lambda: setpoint(home)[0] == 0.0, 3, "the base told to stop") - lost
    print(f"fixes lost mid-drive: the base told to stop after {told:.3f} s (fix_max_age_s 1.0)")
    # the last fix was sent up to a period before the fixes stopped; then a control step
    held("robot gateway: pose fixes lost -> base told to stop", told, "<=", 1.0 + 0.2, "s")
    assert told >= 1.0 - FIX_PERIOD_S - 0.05, "stopped before the fix was stale"
    # the gateway writes the base first and its log line after: wait for the line (bounded)
    room.run_until(lambda: any(e["reason"] == "fix_stale" for e in robot.events("safety_stop")),
                   1.0, "the fix_stale stop in the robot's log")  # fmt: skip
    assert robot.events("safety_stop")[-1]["reason"] == "fix_stale", robot.events("safety_stop")
    assert not room.flags(pid) & M.ROBOT_POSE_FLAG_ARRIVED
    room.fixing = True
    room.run_until(lambda: room.flags(pid) & M.ROBOT_POSE_FLAG_ARRIVED, 25, "arrival after")
    assert math.hypot(room.truth()[0] - GOAL[0], room.truth()[1] - GOAL[1]) < 0.10
    assert home.world.truth()["collisions"] == 0


def test_stop_command_stops_the_base(rig, held):
    home, robot, room = rig
    pid = drive_until_moving(room)
    room.ep.command("STOP", {"reason": M.STOP_REASON_OPERATOR}, time.monotonic())
    t0 = time.monotonic()
    wall0 = time.time()
    room.run_until(lambda: setpoint(home)[0] == 0.0, 1.0, "the base told to stop")
    room.run_until(lambda: room.flags(pid) & M.ROBOT_POSE_FLAG_STOPPED, 2, "STOPPED flag")
    told = time.monotonic() - t0
    stop = robot.events("safety_stop")[-1]
    assert stop["reason"] == "OPERATOR"
    h, m, sec = stop["time"][11:-1].split(":")
    at = int(h) * 3600 + int(m) * 60 + float(sec) - (wall0 % 86400)
    print(f"STOP: the gateway decided {at:.3f} s and the base was told to stop {told:.3f} s "
          "after the room sent the command")  # fmt: skip
    # a STOP is the room's one way to halt the base at once (README: 0.02-0.21 s to decide; told
    # and STOPPED reported, which waits for a ROBOT_POSE every 0.2 s, 0.04-0.42 s), under load
    held("robot gateway: STOP sent -> the gateway decides", at, "<=", 0.5, "s")
    held("robot gateway: STOP sent -> base told to stop, STOPPED reported", told, "<=", 0.6, "s")
    room.run_until(lambda: true_speed(room) < 0.01, 3, "standstill")
    # no GO without a new path: the robot stays
    x0 = room.truth()
    end = time.monotonic() + 1.0
    room.run_until(lambda: time.monotonic() > end, 2, "1 s")
    assert math.hypot(room.truth()[0] - x0[0], room.truth()[1] - x0[1]) < 0.005


@pytest.mark.slow  # make test: tests/test_e2e_faults.py, with both gateways running
def test_sigterm_mid_drive_stops_the_base_at_once(rig, held):
    home, robot, room = rig
    drive_until_moving(room, 0.3)
    t0 = time.monotonic()
    robot.proc.send_signal(signal.SIGTERM)
    while setpoint(home) != (0.0, True) and setpoint(home)[0] != 0.0:
        assert time.monotonic() - t0 < 1.0, "the base was not stopped within 1 s of SIGTERM"
        time.sleep(0.001)
    told = time.monotonic() - t0
    rc = robot.proc.wait(5)
    print(f"SIGTERM mid-drive: base told STOP after {told * 1000:.0f} ms (limit 200 ms); "
          f"exit code {rc}")  # fmt: skip
    stats = robot.events("loop_stats")[-1]
    print(
        f"the gateway's loop: worst stall {stats['max_stall_s'] * 1000:.0f} ms "
        f"({stats['max_stall_name']})"
    )
    held("robot gateway: SIGTERM -> base told STOP", told, "<=", 0.2, "s")
    # the status file's fsync, on a quiet run; the room loop's budget is 50 ms
    held("robot gateway: the loop's worst stall", stats["max_stall_s"] * 1000, "<=", 30, "ms")
    assert rc == 0
    assert robot.events("base_stopped")
    assert robot.status()["stopped"] == "signal SIGTERM"


@pytest.mark.slow  # make test: tests/test_e2e_faults.py, with both gateways running
def test_sigkill_is_stopped_by_the_base_watchdog(rig, held):
    home, robot, room = rig
    drive_until_moving(room, 0.3)
    trips = home.devices["pioneer"].stats()["watchdog_trips"]
    t0 = time.monotonic()
    os.kill(robot.proc.pid, signal.SIGKILL)
    robot.proc.wait(5)
    room.run_until(lambda: home.devices["pioneer"].stats()["watchdog_trips"] > trips, 4,
                   "the P2OS watchdog")  # fmt: skip
    tripped = time.monotonic() - t0
    room.run_until(lambda: true_speed(room) < 0.01, 3, "standstill")
    print(f"SIGKILL mid-drive: the base's watchdog stopped it after {tripped:.2f} s (2 s + "
          f"the keep-alive period)")  # fmt: skip
    held("robot gateway: SIGKILL -> the base's watchdog stops it", tripped, "<=", 2.8, "s")


@pytest.mark.slow  # make test: tests/test_e2e_faults.py, with both gateways running
def test_replayed_and_forged_frames_are_ignored_and_counted(rig):
    home, robot, room = rig
    # record what the room sends, then replay it and a forged copy
    room.radio.written = []
    end = time.monotonic() + 0.6
    room.run_until(lambda: time.monotonic() > end, 2, "recording")
    recorded = [bytes(c) for c in room.radio.written]
    assert recorded
    forger = RadioEndpoint(b"\x55" * 32, 1, {2: b"\x55" * 32}, ROBOT_ADDR64)
    # a session of its own making (it never had one): frames signed with the wrong key
    fs = forger.sessions
    fs._nonce, fs._syn_due, fs.out_sid, fs._epoch = b"\0" * 8, math.inf, b"\0" * 6, 0.0
    before = robot.status()["sections"]["radio"]
    for chunk in recorded:
        room.radio.write(chunk)
    forger.command("STOP", {"reason": M.STOP_REASON_HOST}, time.monotonic())
    forged = forger.poll(time.monotonic())
    assert forged
    room.radio.write(forged)
    end = time.monotonic() + 1.5
    room.run_until(lambda: time.monotonic() > end, 3, "status")
    after = robot.status()["sections"]["radio"]
    assert after["replayed"] > before["replayed"]
    assert after["forged"] > before["forged"]
    assert robot.status()["sections"]["robot"]["safety"].startswith("stopped (no_go)")
    assert not [e for e in robot.events("safety_stop") if e["reason"] == "HOST"]


def test_pioneer_unplugged_reconnects_stopped_until_the_room_says_go(rig):
    home, robot, room = rig
    pid = drive_until_moving(room)
    home._post_fault({"device": "pioneer", "disconnect": 1.0})
    room.run_until(lambda: robot.events("safety_stop")
                   and robot.events("safety_stop")[-1]["reason"] == "reconnect", 3,
                   "the stop before the reconnect")  # fmt: skip
    room.run_until(lambda: room.flags(pid) & M.ROBOT_POSE_FLAG_STOPPED, 6, "STOPPED flag")
    room.run_until(lambda: robot.status()["devices"]["pioneer"]["connected"], 8, "reconnect")
    room.run_until(lambda: true_speed(room) < 0.01, 4, "standstill")
    x0 = room.truth()
    end = time.monotonic() + 1.5
    room.run_until(lambda: time.monotonic() > end, 3, "1.5 s")
    assert math.hypot(room.truth()[0] - x0[0], room.truth()[1] - x0[1]) < 0.005
    # the room says go again: a new path from where the robot is
    pid2 = room.send_path([room.truth()[:2], GOAL])
    room.run_until(lambda: room.flags(pid2) & M.ROBOT_POSE_FLAG_ARRIVED, 25, "arrival")


def test_door_touch_on_the_nightstand_reaches_the_room(rig):
    home, robot, room = rig
    board = home.devices["nightstand"]
    room.run_until(lambda: robot.status()["devices"]["nightstand"]["connected"], 10,
                   "the nightstand board")  # fmt: skip
    board.set_ir_mv(hand_mv(True))  # a hand held at the IR sensor: the door toggles
    room.run_until(lambda: any(n == "NIGHTSTAND_EVENT" for _, n, _ in room.received), 5,
                   "NIGHTSTAND_EVENT")  # fmt: skip
    board.set_ir_mv(hand_mv(False))
    ev = [f for _, n, f in room.received if n == "NIGHTSTAND_EVENT"][0]
    assert ev["event"] == M.ENUMS["NightstandEvent"]["DOOR_OPENED"]
    assert ev["cause"] == M.CAUSE_IR_TOUCH
    assert robot.events("nightstand")
    # the Nunchuck pulled out: the board's fault reaches the room too
    board.set_nunchuck(None)
    fault = M.ENUMS["NightstandEvent"]["BOARD_FAULT"]
    room.run_until(lambda: any(n == "NIGHTSTAND_EVENT" and f["event"] == fault
                               for _, n, f in room.received), 5, "BOARD_FAULT")  # fmt: skip
    ev = [f for _, n, f in room.received if n == "NIGHTSTAND_EVENT" and f["event"] == fault][0]
    assert ev["value"] == M.FAULT_CODE_NUNCHUCK_ABSENT


@pytest.mark.slow
def test_a_restarted_gateway_starts_stopped_and_refuses_the_old_traffic(rig):
    home, robot, room = rig
    drive_until_moving(room, 0.3)
    room.radio.written = []
    end = time.monotonic() + 0.5
    room.run_until(lambda: time.monotonic() > end, 2, "recording")
    recorded = [bytes(c) for c in room.radio.written]
    robot.proc.send_signal(signal.SIGTERM)
    assert robot.proc.wait(5) == 0
    room.run_until(lambda: true_speed(room) < 0.01, 4, "standstill")
    again = Robot(robot.folder)  # the same config, key and state directory
    try:
        room.run_until(lambda: again.events("radio_peer"), 10, "the room heard again")
        room.run_until(lambda: again.status()["sections"]["radio"]["accepted"] > 5, 5, "frames")
        x0 = room.truth()
        before = again.status()["sections"]["radio"]["stale_session"]
        for chunk in recorded:  # the room's traffic from before the restart
            room.radio.write(chunk)
        end = time.monotonic() + 1.5
        room.run_until(lambda: time.monotonic() > end, 3, "1.5 s")
        st = again.status()
        assert st["sections"]["radio"]["stale_session"] > before
        assert st["sections"]["robot"]["safety"].startswith("stopped")
        assert math.hypot(room.truth()[0] - x0[0], room.truth()[1] - x0[1]) < 0.005
        pid = room.send_path([room.truth()[:2], GOAL])
        room.run_until(lambda: room.flags(pid) & M.ROBOT_POSE_FLAG_ARRIVED, 25, "arrival")
    finally:
        again.stop()


def test_log_level_on_the_command_line_overrides_the_configs(tmp_path):
    """`--log-level` sets what stderr and the rotating file carry, over the config's `level`,
    either way."""
    home = Home("paper").start()
    try:
        cfg = init_robot(home, tmp_path) / "robot.toml"
        text = cfg.read_text()
        assert 'level = "info"' in text
        file_log = tmp_path / "robot" / "state" / "logs" / "robot.log"
        levels = {}
        for config_level, flag in (("info", None), ("info", "warning"), ("warning", None),
                                   ("warning", "info")):  # fmt: skip
            cfg.write_text(text.replace('level = "info"', f'level = "{config_level}"'))
            log = tmp_path / f"stderr-{config_level}-{flag}.log"
            file_log.unlink(missing_ok=True)
            with open(log, "w") as err:
                args = ["--log-level", flag] if flag else []
                proc = subprocess.Popen([sys.executable, "-m", "host.cli", "robot", "run",
                                         "--config", str(cfg), *args], cwd=ROOT,
                                        stdout=subprocess.DEVNULL, stderr=err)  # fmt: skip
                try:
                    time.sleep(3.0)  # the base and the board connect, the radio waits for a room
                finally:
                    proc.send_signal(signal.SIGINT)
                    assert proc.wait(10) == 0
            got = {e["level"] for e in logs.read_events(log)}
            assert got == {e["level"] for e in logs.read_events(file_log)}, (config_level, flag)
            levels[config_level, flag] = got
        assert "info" in levels["info", None], levels
        assert "info" not in levels["info", "warning"], levels
        assert "info" not in levels["warning", None], levels
        assert "info" in levels["warning", "info"], levels
    finally:
        home.stop()

"""The robot gateway's sans-I/O core (host/robot/app.py), the same script under CPython and the
real `micropython` executable: a kinematic base driven by the core's own velocity commands, the
room's messages built as the radio hands them over, every time given by the script."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT, run_micropython

SCRIPT = r"""
import json
import math
import sys

from host.radio.endpoint import RadioMessage
from host.radio.paths import path_crc, split_chunks
from host.robot.app import RobotApp, Send
from host.robot.base import Connected, Odometry
from protocol.wire import messages as M
from protocol.wire.frame import Frame

out = []
seq = [0]


def msg(name, fields, command=False):
    seq[0] = (seq[0] + 1) & 0xFF
    mid = M.message_id(name)
    return RadioMessage(name, mid, fields, Frame(seq[0], mid, b"", command), 0, b"\0" * 8, 0)


class Sim:
    def __init__(self, app):
        self.app = app
        self.x, self.y, self.th = 0.0, 0.0, 0.0
        self.v = 0.0
        self.w = 0.0
        self.stopped_at = None

    def step(self, t, dt):
        a = self.app
        if a.take_halt():
            self.v = self.w = 0.0  # STOP: the emulator brakes; here at once
            if self.stopped_at is None:
                self.stopped_at = t
        self.v = a.velocity[0] / 1000.0
        self.w = math.radians(a.velocity[1])
        self.x += self.v * math.cos(self.th) * dt
        self.y += self.v * math.sin(self.th) * dt
        self.th += self.w * dt
        o = Odometry(t, int(self.x * 1000), int(self.y * 1000), self.th, 0, 0.0, 12.0, 0, 0,
                     1, 1)
        a.base_event(o, t)


def main():
    app = RobotApp({"base": {"max_speed_mps": 0.5}})
    sim = Sim(app)
    app.base_connecting(0.0)
    app.base_event(Connected({"name": "sim"}), 0.01)
    t = 0.0
    dt = 0.02
    sent = []
    radio_on = True
    pid = 7
    pts = [(0, 0), (1500, 0)]
    arrived = None
    cut = None
    ms = 0
    while t < 20.0:
        t += dt
        ms = int(t * 1000)
        sim.step(t, dt)
        if radio_on and ms % 100 < 20:
            app.radio_event(msg("POSE_FIX", {"t_ms": ms, "x_mm": int(sim.x * 1000),
                                             "y_mm": int(sim.y * 1000),
                                             "theta_mrad": int(sim.th * 1000),
                                             "confidence": 230}), t)
        if radio_on and ms % 500 < 20:
            app.radio_event(msg("HEARTBEAT", {"t_ms": ms, "mission": 1}), t)
            app.radio_event(msg("PERSON", {"t_ms": ms, "x_mm": 3000, "y_mm": 3000,
                                           "flags": 1}), t)
        if 1.0 <= t < 1.0 + dt:
            chunks = split_chunks(pts)
            for i, c in enumerate(chunks):
                app.radio_event(msg("PATH_CHUNK", {"path_id": pid, "index": i, "points": [
                    {"x_mm": p[0], "y_mm": p[1]} for p in c]}), t)
            app.radio_event(msg("PATH_COMMIT", {"path_id": pid, "n_points": len(pts),
                                                "n_chunks": len(chunks),
                                                "crc32": path_crc(pts), "max_speed_mm_s": 500,
                                                "goal_theta_mrad": 0, "flags": 0}, True), t)
        app.tick(t)
        for op in app.take_radio():
            if isinstance(op, Send):
                sent.append((t, op.name, op.fields))
        if arrived is None and app.follower.state == "arrived":
            arrived = t
            radio_on = False  # then the room falls silent
            cut = t
            sim.stopped_at = None
        if cut is not None and t > cut + 1.5:
            break
    names = [s[1] for s in sent]
    statuses = [s[2]["status"] for s in sent if s[1] == "PATH_STATUS"]
    poses = [s[2] for s in sent if s[1] == "ROBOT_POSE"]
    missions = [s for s in sent if s[1] == "MISSION_STATE"]
    logs = app.take_logs()
    trips = [l.fields for l in logs if l.name == "trip"]
    print(json.dumps({
        "arrived": arrived, "x": sim.x, "y": sim.y, "statuses": statuses,
        "pose_flags": [p["flags"] for p in poses][-3:], "pose_count": len(poses),
        "missions": [(m[0] - cut, m[2]["reason"]) for m in missions if m[0] >= cut],
        "supervisor": app.sup.state_name, "why": app.sup.reason, "trips": trips,
        "names": sorted(set(names))}))


main()
"""


def _check(doc: dict) -> None:
    assert doc["arrived"] is not None and doc["arrived"] < 10.0
    assert abs(doc["x"] - 1.5) < 0.05 and abs(doc["y"]) < 0.05
    assert doc["statuses"] == [0]  # PATH_STATUS ACCEPTED, once
    assert doc["pose_count"] > 20
    # the room fell silent after the arrival: stopped within the 0.4 s radio timeout
    (after, reason), *_ = doc["missions"]
    assert 0.35 <= after <= 0.45 and reason == 3  # StopReason LINK_LOST
    assert doc["why"] == "radio_silent" and doc["supervisor"] == "holding"
    assert doc["trips"] and doc["trips"][0]["end"] == "arrived"
    assert doc["trips"][0]["avg_speed_mps"] > 0.25
    assert {"ROBOT_POSE", "PATH_STATUS", "MISSION_STATE"} <= set(doc["names"])


@pytest.fixture
def script(tmp_path: Path) -> Path:
    p = tmp_path / "check_robot_app.py"
    p.write_text(SCRIPT)
    return p


def test_core_drives_a_path_and_stops_on_radio_silence_cpython(script: Path) -> None:
    proc = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True,
                          text=True, timeout=60, env={"PYTHONPATH": str(ROOT)})  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    _check(json.loads(proc.stdout.strip().splitlines()[-1]))


def test_core_runs_under_micropython(script: Path) -> None:
    proc = run_micropython(script)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _check(json.loads(proc.stdout.strip().splitlines()[-1]))


# -- the rules one by one, on CPython -----------------------------------------------------------
class Rig:
    """RobotApp with a kinematic base and the room's messages, time in the test's hands."""

    def __init__(self) -> None:
        from host.radio.endpoint import RadioMessage
        from host.robot.app import RobotApp, Send
        from host.robot.base import Connected

        self.Connected, self.Send = Connected, Send
        from protocol.wire import messages as M
        from protocol.wire.frame import Frame

        self.M, self.RadioMessage, self.Frame = M, RadioMessage, Frame
        self.app = RobotApp({"base": {"max_speed_mps": 0.5}})
        self.t = 0.0
        self.x = self.y = self.th = 0.0
        self.seq = 0
        self.sent: list[tuple[float, str, dict]] = []
        self.halts: list[float] = []
        self.app.base_connecting(0.0)
        self.app.base_event(Connected({"name": "sim"}), 0.0)

    def msg(self, name: str, fields: dict, command: bool = False):
        self.seq = (self.seq + 1) & 0xFF
        mid = self.M.message_id(name)
        frame = self.Frame(self.seq, mid, b"", command)
        return self.RadioMessage(name, mid, fields, frame, 0, b"\0" * 8, 0)

    def radio(self, name: str, fields: dict, command: bool = False) -> None:
        self.app.radio_event(self.msg(name, fields, command), self.t)
        self._drain()

    def _drain(self) -> None:
        if self.app.take_halt():
            self.halts.append(self.t)
        for op in self.app.take_radio():
            if isinstance(op, self.Send):
                self.sent.append((self.t, op.name, op.fields))

    def path(self, pid: int, pts: list[tuple[int, int]]) -> None:
        from host.radio.paths import path_crc, split_chunks

        chunks = split_chunks(pts)
        for i, c in enumerate(chunks):
            points = [{"x_mm": p[0], "y_mm": p[1]} for p in c]
            self.radio("PATH_CHUNK", {"path_id": pid, "index": i, "points": points})
        self.radio("PATH_COMMIT", {"path_id": pid, "n_points": len(pts), "n_chunks": len(chunks),
                                   "crc32": path_crc(pts), "max_speed_mm_s": 500,
                                   "goal_theta_mrad": 0, "flags": 0}, True)  # fmt: skip

    def run(self, seconds: float, fixes: bool = True, beats: bool = True) -> None:
        import math

        from host.robot.base import Odometry

        end = self.t + seconds
        while self.t < end - 1e-9:
            self.t = round(self.t + 0.02, 6)
            v = self.app.velocity[0] / 1000.0
            w = math.radians(self.app.velocity[1])
            self.x += v * math.cos(self.th) * 0.02
            self.y += v * math.sin(self.th) * 0.02
            self.th += w * 0.02
            odo = Odometry(self.t, int(self.x * 1000), int(self.y * 1000), self.th, 0, 0.0, 12.0,
                           0, 0, 1, 1)  # fmt: skip
            self.app.base_event(odo, self.t)
            ms = int(round(self.t * 1000))
            if fixes and ms % 100 == 0:
                fix = {"t_ms": ms, "x_mm": int(self.x * 1000), "y_mm": int(self.y * 1000),
                       "theta_mrad": int(self.th * 1000), "confidence": 230}  # fmt: skip
                self.radio("POSE_FIX", fix)
            if beats and ms % 200 == 0:
                self.radio("HEARTBEAT", {"t_ms": ms, "mission": 1})
            self.app.tick(self.t)
            self._drain()

    def missions(self) -> list[tuple[float, int]]:
        return [(t, f["reason"]) for t, n, f in self.sent if n == "MISSION_STATE"]

    def last_flags(self) -> int:
        return [f for _, n, f in self.sent if n == "ROBOT_POSE"][-1]["flags"]


def test_a_stale_fix_holds_the_base_and_it_resumes_by_itself() -> None:
    r = Rig()
    r.run(0.5)
    r.path(1, [(0, 0), (3000, 0)])
    r.run(2.0)
    assert r.app.velocity[0] > 200
    t0 = r.t
    r.run(1.5, fixes=False)  # the camera loses the robot; the heartbeats go on
    (t, reason), *_ = [m for m in r.missions() if m[0] > t0]
    assert reason == r.M.STOP_REASON_POSE_LOST and 0.85 <= t - t0 <= 1.05
    assert r.app.velocity == (0, 0) and r.last_flags() == r.M.ROBOT_POSE_FLAG_HOLDING
    r.run(1.0)
    assert r.app.velocity[0] > 0 and r.app.sup.state_name == "driving"


def test_stop_and_reconnect_give_the_path_up_until_a_new_one() -> None:
    r = Rig()
    r.run(0.5)
    r.path(1, [(0, 0), (3000, 0)])
    r.run(1.5)
    r.radio("STOP", {"reason": r.M.STOP_REASON_OBSTACLE}, True)
    assert r.halts[-1] == r.t and r.app.velocity == (0, 0)
    r.run(1.0)
    assert r.app.velocity == (0, 0) and r.last_flags() == r.M.ROBOT_POSE_FLAG_STOPPED
    r.path(2, [(int(r.x * 1000), 0), (3000, 0)])
    r.run(1.0)
    assert r.app.velocity[0] > 0
    r.app.base_connecting(r.t)  # the Pioneer's port came back: stopped, GO dropped
    r._drain()
    assert r.halts[-1] == r.t
    r.app.base_event(r.Connected({"name": "sim"}), r.t)
    r.run(1.0)
    assert r.app.velocity == (0, 0) and r.app.sup.reason == "no_go"
    assert r.last_flags() == r.M.ROBOT_POSE_FLAG_STOPPED and r.app.follower.reason == "reconnect"


def test_board_events_become_nightstand_events_but_not_those_of_a_reset() -> None:
    from host.robot import app as app_module

    r = Rig()
    M = r.M
    E = M.ENUMS["NightstandEvent"]
    app = r.app
    from host.boards.session import READY, Fault, NoHello, StateChanged, Telemetry
    from protocol.wire.frame import Frame

    def telemetry(name, fields, cls=Telemetry):
        msg_id = M.message_id(name)
        return cls(Frame(0, msg_id, M.encode(msg_id, fields)), fields)

    fault = {"code": M.FAULT_CODE_IR_SENSOR, "active": 1, "detail": 0}
    events = [
        telemetry("DOOR_STATE", {"position": M.DOOR_POSITION_CLOSED, "cause": M.CAUSE_RESET,
                                 "pulse_us": 0}),
        telemetry("DOOR_STATE", {"position": M.DOOR_POSITION_OPEN, "cause": M.CAUSE_IR_TOUCH,
                                 "pulse_us": 2000}),
        telemetry("TRAY_STATE", {"selected": 1, "tray": 1, "motion": M.TRAY_MOTION_CW,
                                 "cause": M.CAUSE_NUNCHUCK}),
        telemetry("TRAY_STATE", {"selected": 1, "tray": 1, "motion": M.TRAY_MOTION_STOP,
                                 "cause": M.CAUSE_NUNCHUCK}),
        telemetry("LIFT_STATE", {"motion": M.LIFT_MOTION_UP, "limits": 0,
                                 "cause": M.CAUSE_NUNCHUCK}),
        telemetry("FAULT", fault, Fault),
        telemetry("FAULT", dict(fault, active=0), Fault),
        # the first READY and a handshake's chatter are not the room's business; a restart is
        StateChanged("HANDSHAKE", READY, "HELLO checked"),
        NoHello("no HELLO within 3 s"),
        StateChanged(READY, READY, "the board restarted", restarted=True),
    ]  # fmt: skip
    for i, ev in enumerate(events):
        app.board_event(ev, 1.0 + 0.1 * i)
    r._drain()
    got = [(f["event"], f["value"], f["cause"]) for _, n, f in r.sent if n == "NIGHTSTAND_EVENT"]
    # each event in NIGHTSTAND_COPIES copies back to back (telemetry: one may be lost)
    assert got[:: app_module.NIGHTSTAND_COPIES] == [
        (E["DOOR_OPENED"], M.DOOR_POSITION_OPEN, M.CAUSE_IR_TOUCH),
        (E["TRAY_SELECTED"], 1, M.CAUSE_NUNCHUCK),
        (E["TRAY_TURNING"], 1, M.CAUSE_NUNCHUCK),
        (E["TRAY_STOPPED"], 1, M.CAUSE_NUNCHUCK),
        (E["LIFT_MOVING"], M.LIFT_MOTION_UP, M.CAUSE_NUNCHUCK),
        (E["BOARD_FAULT"], M.FAULT_CODE_IR_SENSOR, M.CAUSE_FAULT),
        (E["BOARD_RESET"], 0, M.CAUSE_RESET),
    ]
    assert got == [e for e in got[:: app_module.NIGHTSTAND_COPIES]
                   for _ in range(app_module.NIGHTSTAND_COPIES)]  # fmt: skip


def _stage(r: Rig, pid: int, pts: list[tuple[int, int]]) -> dict:
    """The room's PATH_CHUNKs for path `pid`, sent ahead; returns its PATH_COMMIT's fields."""
    from host.radio.paths import path_crc, split_chunks

    chunks = split_chunks(pts)
    for i, c in enumerate(chunks):
        points = [{"x_mm": p[0], "y_mm": p[1]} for p in c]
        r.radio("PATH_CHUNK", {"path_id": pid, "index": i, "points": points})
    return {"path_id": pid, "n_points": len(pts), "n_chunks": len(chunks),
            "crc32": path_crc(pts), "max_speed_mm_s": 300, "goal_theta_mrad": 0,
            "flags": 0}  # fmt: skip


def _statuses(r: Rig, pid: int) -> list[int]:
    return [f["status"] for _, n, f in r.sent if n == "PATH_STATUS" and f["path_id"] == pid]


def test_a_staged_path_is_never_driven_until_its_commit_and_then_at_once() -> None:
    r = Rig()
    r.run(0.5)
    commit = _stage(r, 1, [(0, 0), (0, 1500), (0, 3000)])  # to the robot's left: a turn first
    r.run(2.0)
    assert r.app.velocity == (0, 0) and not r.app.follower.has_path and r.app.path_id == 0
    r.radio("PATH_COMMIT", commit, True)
    # told at once, in the commit's own call (no control period waited for): it turns towards
    # the path on the spot
    assert _statuses(r, 1) == [r.M.PATH_STATUS_ACCEPTED]
    assert r.app.velocity[0] == 0 and r.app.velocity[1] > 0, r.app.velocity
    r.run(3.0)
    assert r.app.velocity[0] > 0 and r.y > 0.1  # turned, and on its way along the path


def test_a_stop_or_a_newer_path_supersedes_what_was_staged() -> None:
    r = Rig()
    r.run(0.5)
    commit = _stage(r, 1, [(0, 0), (3000, 0)])
    r.radio("STOP", {"reason": r.M.STOP_REASON_HOST}, True)  # staged before the STOP: forgotten
    r.radio("PATH_COMMIT", commit, True)
    assert _statuses(r, 1) == [r.M.PATH_STATUS_MISSING_CHUNK]
    r.run(1.0)
    assert r.app.velocity == (0, 0) and not r.app.follower.has_path
    assert r.app.paths.stats.discarded == 1
    # staged twice (two bedside points), the newer one committed: the older is refused as stale
    older = _stage(r, 2, [(0, 0), (0, 3000)])
    newer = _stage(r, 3, [(0, 0), (3000, 0)])
    r.radio("PATH_COMMIT", newer, True)
    r.radio("PATH_COMMIT", older, True)
    assert _statuses(r, 3) == [r.M.PATH_STATUS_ACCEPTED]
    assert _statuses(r, 2) == [r.M.PATH_STATUS_STALE] and r.app.path_id == 3

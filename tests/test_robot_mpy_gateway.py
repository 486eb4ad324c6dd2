"""The robot gateway's whole main loop under the real `micropython` (host/robot/mpy_main.py), in
the heap given here, against the emulated home's ptys.

The room is played by the test exactly as for `nightstand robot run` (tests/test_robot_gateway.py:
the same Room, signed with the key `nightstand robot init` wrote, fixes from the emulator's truth),
and every check is against the emulator's truth.  The full mission (the room gateway, the sim and
this gateway as three processes: `make demo ROBOT=micropython`) is the slow test at the end.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_robot_gateway import (
    GOAL,
    START,
    Room,
    drive_until_moving,
    init_robot,
    nightstand,
    setpoint,
)

from host import logs
from host.robot import mpy_build
from host.robot.mpy_start import CONSTANTS
from host.statedir import read_key
from protocol.wire import messages as M
from sim_devices.home import Home
from sim_devices.nightstand_board import hand_mv

ROOT = Path(__file__).resolve().parent.parent
# The heap the gateway runs in (micropython -X heapsize): 256K, an RP2350's, or an ESP32's without
# PSRAM.  On this 64-bit unix port its code (the .mpy tree, its text constants interned: see
# host/robot/mpy_build.py) stays at about 206 KB and a mission peaks at about 238 KB live.
HEAP = "256K"
HEAP_BYTES = 256 * 1024


class MpyRobot:
    """The MicroPython gateway process and its JSON log (stderr)."""

    def __init__(self, folder: Path, heap: str = HEAP) -> None:
        self.folder = folder
        self.log_path = folder / "stderr.log"
        self._log = open(self.log_path, "w")  # noqa: SIM115 (the child's lifetime)
        argv = mpy_build.gateway_command(folder / "robot.toml", heap)
        self.proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=self._log)

    def events(self, name: str | None = None) -> list[dict]:
        return logs.read_events(self.log_path, name)

    def status(self) -> dict:
        return json.loads((self.folder / "state" / "status.json").read_text())

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)  # what stops it safely (no SIGTERM handler)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()
        return self.proc.returncode


@pytest.fixture
def rig(tmp_path):
    home = Home("paper").start()
    robot = room = None
    try:
        key = read_key(init_robot(home, tmp_path) / "radio.key")
        robot = MpyRobot(tmp_path / "robot")
        room = Room(home, key)
        room.run_until(lambda: room.pose is not None, 20, "the first ROBOT_POSE")
        yield home, robot, room
    finally:
        if room is not None:
            room.close()
        if robot is not None:
            robot.stop()
        home.stop()


def test_door_touch_a_path_by_truth_then_sigint_stops_the_base(rig, held):
    home, robot, room = rig
    started = robot.events("started")[0]
    assert started["implementation"] == "micropython"
    assert started["code"] == "mpy", "the gateway imported .py sources, not the .mpy tree"
    # the nightstand board's session runs here too: a hand at the IR sensor reaches the room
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
    pid = room.send_path([START, GOAL])
    room.run_until(lambda: room.flags(pid) & M.ROBOT_POSE_FLAG_ARRIVED, 30, "arrival")
    x, y, _ = room.truth()
    err = math.hypot(x - GOAL[0], y - GOAL[1])
    print(f"MicroPython gateway: arrived {err * 100:.1f} cm from the goal (truth)")
    held("MicroPython gateway: arrival from the goal (truth)", err, "<", 0.04, "m")
    assert home.world.truth()["collisions"] == 0
    trips = [e for e in robot.events("trip") if e["reason"] == "arrived"]
    assert trips and trips[-1]["path_id"] == pid
    held("MicroPython gateway: a 2.1 m trip's average speed", trips[-1]["avg_speed_mps"], ">",
         0.30, "m/s")  # fmt: skip
    # the status file is the CPython gateway's: `nightstand robot status` reads it
    room.run_until(lambda: robot.status()["sections"]["robot"]["follower"].startswith("arrived"), 3,
                   "status: arrived")  # fmt: skip
    st = robot.status()
    assert all(d["connected"] for d in st["devices"].values()), st["devices"]
    assert "(learnt)" in st["sections"]["radio"]["peer"]
    out = nightstand("robot", "status", "--state-dir", str(robot.folder / "state"))
    assert out.returncode == 0, out.stdout + out.stderr
    assert "arrived" in out.stdout
    # a second trip, stopped by SIGINT mid-drive: the base is told STOP at once
    pid2 = room.send_path([room.truth()[:2], START])
    room.run_until(lambda: room.flags(pid2) & M.ROBOT_POSE_FLAG_FOLLOWING, 5, "following")
    room.run_until(lambda: abs(setpoint(home)[0]) >= 0.2, 10, "0.2 m/s")
    t0 = time.monotonic()
    robot.proc.send_signal(signal.SIGINT)
    while setpoint(home)[0] != 0.0:
        assert time.monotonic() - t0 < 1.0, "the base was not stopped within 1 s of SIGINT"
        time.sleep(0.001)
    told = time.monotonic() - t0
    rc = robot.proc.wait(5)
    stopped = robot.events("stopped")[-1]
    print(f"MicroPython gateway ({HEAP} heap): base told STOP {told * 1000:.0f} ms after SIGINT; "
          f"heap peak (live, after a collection) {stopped['heap_peak']} bytes; "
          f"longest pass {stopped['max_pass_ms']} ms over {stopped['passes']} passes, "
          f"{stopped['alloc_per_pass']} bytes allocated a pass")  # fmt: skip
    assert told <= 0.2
    held("MicroPython gateway: the loop's longest pass", stopped["max_pass_ms"], "<=", 200, "ms")
    # a pass handles what came in since the last one: more of it on a loaded machine (14.4 KB
    # once in make test's parallel pass, 10-13 KB in the demo)
    held("MicroPython gateway: allocated per pass", stopped["alloc_per_pass"] / 1024, "<=", 18,
         "KB")  # fmt: skip
    assert rc == 0 and robot.events("base_stopped")
    assert robot.status()["stopped"] == "signal SIGINT"
    assert 0 < stopped["heap_peak"] < HEAP_BYTES


def test_radio_cut_stops_the_base_and_the_trip_resumes(rig, held):
    home, robot, room = rig
    pid = drive_until_moving(room, 0.25)
    room.sending = False
    t0 = time.monotonic()
    while setpoint(home)[0] != 0.0:
        assert time.monotonic() - t0 < 1.5, "still driving 1.5 s into the radio cut"
        time.sleep(0.005)
    told = time.monotonic() - t0
    print(f"radio cut: the MicroPython gateway told the base STOP after {told * 1000:.0f} ms "
          "(radio_timeout_s 0.4 s)")  # fmt: skip
    # the timeout, then one pass of the loop and the serial line: a pass takes up to 0.2 s on
    # a loaded machine (0.52-0.56 s in all with the 0.5 s timeout it had, 0.70 s once in make
    # test's parallel pass)
    held("MicroPython gateway: radio cut -> base told to stop", told, "<", 0.4 + 0.4, "s")
    time.sleep(1.0)
    room.sending = True
    room.run_until(lambda: room.flags(pid) & M.ROBOT_POSE_FLAG_ARRIVED, 30, "arrival after")
    assert any(e["reason"] == "radio_silent" for e in robot.events("safety_stop"))


def test_a_bad_config_is_one_line_and_exit_2(tmp_path):
    folder = tmp_path / "robot"
    r = nightstand("robot", "init", str(folder))
    assert r.returncode == 0, r.stderr
    toml = (folder / "robot.toml").read_text()
    (folder / "robot.toml").write_text(toml.replace("max_speed_mps = 0.5", "max_speed_mps = 3.0"))
    with pytest.raises(Exception, match=r"robot.toml: base.max_speed_mps = 3.0"):
        mpy_build.gateway_command(folder / "robot.toml", HEAP)  # checked on CPython first
    # a robot.json MicroPython reads itself: the same one-line error, from the same reader
    data = {"devices": {"pioneer": "/dev/null", "nightstand": "/dev/null",
                        "xbee_robot": "/dev/null"},
            "radio": {"key_file": "radio.key"}, "base": {"max_speed_mps": 3.0}}  # fmt: skip
    (folder / "robot.json").write_text(json.dumps(data))
    mpy_build.build()
    proc = subprocess.run(
        ["env", f"MICROPYPATH={mpy_build.DEFAULT_OUT}", mpy_build.micropython_exe(), "-X",
         f"heapsize={HEAP}", str(mpy_build.DEFAULT_OUT / mpy_build.LAUNCHER),
         str(folder / "robot.json")],
        cwd=ROOT, capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines()[-1] == (
        f"nightstand robot: {folder / 'robot.json'}: base.max_speed_mps = 3.0: must be at most 1.0"
    ), proc.stderr


def test_the_start_up_makes_every_catalog_constant_the_gateway_names():
    """protocol/wire/messages.py makes an enum constant (M.CAUSE_FAULT) on first use; the start-up
    makes each one that the modules the gateway loads name (mpy_start.CONSTANTS), so that the
    module's dict does not grow mid-run."""
    mpy_build.build()
    code = "import sys; from host.robot import mpy_start as m; m.load_cores(); print(*sys.modules)"
    proc = subprocess.run(
        [mpy_build.micropython_exe(), "-X", f"heapsize={HEAP}", "-c", code],
        cwd=mpy_build.DEFAULT_OUT, env=dict(os.environ, MICROPYPATH=str(mpy_build.DEFAULT_OUT)),
        capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    named = set()
    for mod in proc.stdout.split():
        path = ROOT / (mod.replace(".", "/") + ".py")
        if not path.exists():
            path = ROOT / mod.replace(".", "/") / "__init__.py"
        if path.exists():
            named |= set(re.findall(r"\bM\.([A-Z][A-Z0-9_]+)", path.read_text()))
    made_on_use = {n for n in named if M._CATALOG.constant(n) is not None}
    assert "CAUSE_FAULT" in made_on_use  # (the scan found the robot core's)
    assert made_on_use <= set(CONSTANTS), sorted(made_on_use - set(CONSTANTS))


@pytest.mark.slow  # ~2 min: the sim, the room gateway and this one as three processes
def test_the_full_mission_with_the_robot_gateway_under_micropython(tmp_path, held):
    out = tmp_path / "demo"
    proc = subprocess.run(
        [sys.executable, "-m", "demo.run", "--robot", "micropython", "--robot-heap", HEAP,
         "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=400,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    seq = summary["mission_sequence"]
    # the nightstand came to the bedside and went home
    assert seq[:2] == ["TO_BEDSIDE", "AT_BEDSIDE"] and seq[-1] == "AT_BASE", seq
    assert summary["success"] and summary["collisions"] == 0
    events = logs.read_events(out / "robot.log")
    assert [e for e in events if e["event"] == "started"][0]["implementation"] == "micropython"
    stopped = [e for e in events if e["event"] == "stopped"][-1]
    assert stopped["reason"] == "signal SIGINT" and 0 < stopped["heap_peak"] < HEAP_BYTES
    print(f"full mission under MicroPython ({HEAP} heap): heap peak {stopped['heap_peak']} "
          f"bytes; longest pass {stopped['max_pass_ms']} ms, {stopped['alloc_per_pass']} bytes "
          f"a pass; dispatch to arrival {summary['dispatch_to_arrival_s']:.1f} s")  # fmt: skip
    # (237-238 KB measured: a 256K heap lets it allocate 253 KB, and the rest is the room the
    # loop's garbage needs between two collections)
    held("MicroPython mission: heap peak (live, after a collection)", stopped["heap_peak"] / 1024,
         "<=", 246, "KB")  # fmt: skip
    # A pass is CPU work, and the other jobs on a loaded machine take the CPU mid-pass: 27-52 ms
    # on a quiet one, up to 171 ms under a load of 1.5 per core.
    load = os.getloadavg()[0] / (os.cpu_count() or 1)
    how, bound = ("quiet", 80) if load < 0.5 else ("loaded", 200)
    print(f"load average {load:.2f} per core: a {how} machine")
    held(f"MicroPython mission: the loop's longest pass ({how} machine)", stopped["max_pass_ms"],
         "<=", bound, "ms")  # fmt: skip
    held("MicroPython mission: allocated per pass", stopped["alloc_per_pass"] / 1024, "<=", 18,
         "KB")  # fmt: skip

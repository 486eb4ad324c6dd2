"""The robot side's loop under the real `micropython` (256 KB heap) on the emulated Pioneer's pty.

tests/mpy/check_robot_loop.py runs SerialPort + BaseSession + PoseFusion + PathFollower + the
safety supervisor and speed governor in a MicroPython child, on a robot.json read by the gateway's
own reader; this test plays the room on its stdin
(heartbeats, pose fixes of the emulator's *true* pose, delayed as the camera's are, the path, GO
and STOP) and judges by the emulator's truth: where the base really is and how fast it really goes.
"""

from __future__ import annotations

import json
import math
import os
import queue
import subprocess
import threading
import time

import pytest
from conftest import ROOT, micropython_exe

from host.robot import mpy_build
from sim_devices.pioneer import PioneerEmulator
from sim_devices.robot_base import BaseParams, Pose

HEAP = "256K"
SCRIPT = ROOT / "tests/mpy/check_robot_loop.py"
EXACT = BaseParams(wheel_scale=(0.0, 0.0), track_scale=0.0, odo_slip_sd=0.0, odo_rot_slip_sd=0.0)
START = Pose(1.0, 1.0, 0.0)
PATH = [(1.0, 1.0), (2.2, 1.0), (2.2, 1.5)]


class Child:
    """The MicroPython loop as a process: lines in on stdin, JSON lines out, every wait bounded."""

    def __init__(self, tmp_path, emu, **safety):
        mpy_build.build()
        cfg = {"devices": {"pioneer": emu.path, "nightstand": "/dev/null",
                           "xbee_robot": "/dev/null"},
               "radio": {}, "base": {"max_speed_mps": 0.5}, "safety": safety}  # fmt: skip
        path = tmp_path / "robot.json"
        path.write_text(json.dumps(cfg))
        env = dict(os.environ, MICROPYPATH=str(mpy_build.DEFAULT_OUT))
        self.proc = subprocess.Popen(
            [micropython_exe(), "-X", f"heapsize={HEAP}", str(SCRIPT), str(path)],
            cwd=ROOT, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, bufsize=1,
        )  # fmt: skip
        self.lines: queue.Queue = queue.Queue()
        self.seen: list = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(json.loads(line))
        self.lines.put(None)

    def send(self, line: str) -> None:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def drain(self) -> list:
        got = []
        while True:
            try:
                item = self.lines.get_nowait()
            except queue.Empty:
                break
            if item is None:
                raise AssertionError(f"the MicroPython loop died:\n{self.proc.stderr.read()}")
            got.append(item)
        self.seen.extend(got)
        return got

    def quit(self) -> int:
        self.send("quit")
        rc = self.proc.wait(timeout=10)
        while True:
            item = self.lines.get(timeout=5)
            if item is None:
                break
            self.seen.append(item)
        return rc

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=5)


class Room:
    """The room side played in real time: heartbeats, delayed pose fixes of the truth."""

    def __init__(self, child: Child, emu: PioneerEmulator, fix_delay_s=0.15):
        self.child, self.emu = child, emu
        self.radio = True
        self.camera = True
        self.person = None  # (x, y): sent with every heartbeat, seen just now
        self.fix_delay_s = fix_delay_s
        self._pending: list = []
        self._next_fix = 0.0

    def run(self, seconds, until=None, every=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            now = time.monotonic()
            if self.camera and now >= self._next_fix:
                self._next_fix = now + 0.2
                p = self.emu.true_pose()
                self._pending.append((now + self.fix_delay_s, (p.x, p.y, p.theta)))
            if self.radio:
                while self._pending and self._pending[0][0] <= now:
                    _, (x, y, th) = self._pending.pop(0)
                    self.child.send(f"fix {self.fix_delay_s:.3f} {x:.4f} {y:.4f} {th:.4f}")
                self.child.send("radio")
                if self.person is not None:
                    self.child.send("person 0 {:.3f} {:.3f}".format(*self.person))
            else:
                self._pending.clear()
            got = self.child.drain()
            if every is not None:
                every(now)
            if until is not None and until(got):
                return
            time.sleep(0.05)
        if until is not None:
            raise AssertionError(f"not within {seconds} s; last: {self.child.seen[-3:]}")


@pytest.fixture
def rig(tmp_path):
    made = []

    def make(**safety):
        emu = PioneerEmulator(str(tmp_path / "pioneer"), params=EXACT, pose=START).start()
        child = Child(tmp_path, emu, **safety)
        made.append((emu, child))
        room = Room(child, emu)
        room.run(5.0, lambda got: any(g.get("ev") == "connected" for g in got))
        return emu, child, room

    yield make
    for emu, child in made:
        child.kill()
        emu.stop()


def _path_line(path, goal_th):
    return f"path {goal_th} " + " ".join(f"{x} {y}" for x, y in path)


def test_micropython_loop_drives_the_base_to_the_goal_and_stops_on_quit(rig, held):
    emu, child, room = rig()
    room.person = (5.0, 5.0)  # far away: the configured speed is allowed
    room.run(1.0)
    child.send(_path_line(PATH, "none"))
    child.send("go")
    speeds = []
    room.run(
        30.0,
        lambda got: any(g.get("fol") == "arrived" for g in got),
        every=lambda now: speeds.append(emu.velocity()[0]),
    )
    truth = emu.true_pose()
    err = math.dist((truth.x, truth.y), PATH[-1])
    held("MicroPython loop: arrival from the goal (truth)", err, "<", 0.03, "m")
    assert max(speeds) > 0.35  # away from the person it drove faster than the slow limit
    assert emu.collisions == 0
    assert child.quit() == 0
    assert [c[1] for c in emu.commands()[-2:]] == ["STOP", "CLOSE"]
    end = time.monotonic() + 1.0  # the last centimetres per second of the arrival brake off
    while emu.velocity() != (0.0, 0.0) and time.monotonic() < end:
        time.sleep(0.02)
    assert emu.velocity() == (0.0, 0.0)
    mem = next(item[1] for item in child.seen if isinstance(item, list) and item[0] == "mem")
    assert mem["peak_after_gc"] < 200_000  # inside the 256 KB heap with room to spare


def test_radio_silence_stops_the_base_and_the_trip_resumes(rig):
    emu, child, room = rig()
    room.person = (5.0, 5.0)
    room.run(1.0)
    child.send(_path_line(PATH, "none"))
    child.send("go")
    room.run(10.0, lambda got: emu.velocity()[0] > 0.25)
    room.radio = False
    cut = time.monotonic()
    stopped_at = []
    v_top = [0.0]  # the speed when braking began (it may still rise until the STOP)

    def watch(now):
        v = emu.velocity()[0]
        v_top[0] = max(v_top[0], v)
        if not stopped_at and emu.velocity() == (0.0, 0.0):
            stopped_at.append(now)

    room.run(2.5, every=watch)
    stops = [g for g in child.seen if g.get("ev") == "stop"]
    assert stops and stops[-1]["why"] == "radio_silent"
    # Stated time: radio_timeout_s (0.4 s; 0.5 s the most allowed) to decide, then braking at
    # stop_decel_mps2 (0.6),
    # plus 0.2 s for the loop's tick, the serial line and this test's 50 ms sampling.
    assert stopped_at, "the base never stopped"
    assert stopped_at[0] - cut < 0.5 + v_top[0] / 0.6 + 0.2, (stopped_at[0] - cut, v_top)
    room.radio = True
    room.run(30.0, lambda got: any(g.get("fol") == "arrived" for g in got))
    truth = emu.true_pose()
    assert math.dist((truth.x, truth.y), PATH[-1]) < 0.06
    assert child.quit() == 0


@pytest.mark.slow  # make test: the robot gateway's own test of the same rule
def test_near_the_person_the_base_keeps_to_the_slow_limit(rig):
    emu, child, room = rig()
    room.person = (1.6, 1.0)  # on the way: all of the trip is within ~1 m
    room.run(1.0)
    child.send(_path_line([(1.0, 1.0), (2.2, 1.0)], "none"))
    child.send("go")
    speeds = []
    room.run(
        30.0,
        lambda got: any(g.get("fol") == "arrived" for g in got),
        every=lambda now: speeds.append(emu.velocity()[0]),
    )
    assert max(speeds) <= 0.3 + 0.01
    assert max(speeds) > 0.2  # it did drive
    assert child.quit() == 0


@pytest.mark.slow  # make test: the robot gateway's own test of the same rule
def test_unplugged_base_is_reopened_with_backoff_and_does_not_resume(rig):
    emu, child, room = rig()
    room.person = (5.0, 5.0)
    room.run(1.0)
    child.send(_path_line(PATH, "none"))
    child.send("go")
    room.run(10.0, lambda got: emu.velocity()[0] > 0.2)
    emu.disconnect(1.0)
    room.run(6.0, lambda got: any(g.get("ev") == "connected" for g in got))
    stops = [g["why"] for g in child.seen if g.get("ev") == "stop"]
    assert "reconnect" in stops
    opens = [g for g in child.seen if g.get("ev") == "port_open"]
    assert len(opens) >= 2
    room.run(1.5)
    # The GO was from before the base's reconnect: it is not carried out again.
    assert emu.velocity() == (0.0, 0.0)
    status = [g for g in child.seen if "st" in g][-1]
    assert status["sup"] == "stopped" and status["port"] is True
    assert child.quit() == 0


def test_a_bad_config_is_one_line_and_exit_3(tmp_path):
    mpy_build.build()
    path = tmp_path / "robot.json"
    path.write_text(json.dumps({"devices": {"pioneer": "/dev/null", "nightstand": "/dev/null",
                                            "xbee_robot": "/dev/null"},
                                "radio": {}, "base": {"max_speed_mps": 3.0}}))  # fmt: skip
    env = dict(os.environ, MICROPYPATH=str(mpy_build.DEFAULT_OUT))
    proc = subprocess.run(
        [micropython_exe(), "-X", f"heapsize={HEAP}", str(SCRIPT), str(path)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    assert proc.returncode == 3, proc.stderr
    # the gateway's own reader and message (host/robot/options.py: at most 1.0 m/s)
    assert json.loads(proc.stdout) == {"config_error": f"{path}: base.max_speed_mps = 3.0: "
                                                       "must be at most 1.0"}  # fmt: skip

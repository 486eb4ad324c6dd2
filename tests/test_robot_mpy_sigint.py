"""SIGINT at random instants of the MicroPython robot gateway's loop (host/robot/mpy_gateway.py),
mid-drive, against the emulated home's ptys: the base is told STOP within the bound every time,
with one SIGINT or two (an impatient double Ctrl-C), and the process ends.

What is not asserted, only counted: a clean stop (rc 0, `stopped` logged, status.json says why).
MicroPython's unix port raises KeyboardInterrupt by a longjmp out of the signal handler, out of
whatever C code runs at that instant; before the fix 3 SIGINTs in 16 mid-drive left the heap locked
and the gateway died silently without sending STOP.  Now the STOP + CLOSE go out first from
prebuilt bytes (Gateway._halt), but the rest of the stop runs on whatever the jump left: now and
then a corrupted heap (a stop step fails with a nonsense TypeError) or a crash after the STOP.

Each trial starts the real `micropython` gateway in the heap the other tests use, lets the room
(played by the test, as in tests/test_robot_mpy_gateway.py) drive it to 0.2 m/s, waits a random
0-300 ms so that the signal lands anywhere in a pass (poll, a pty write, the status file's
write, a collection, the log), sends SIGINT and watches the emulated Pioneer's setpoint (the
test's truth).
"""

from __future__ import annotations

import math
import random
import signal
import time

import pytest
from test_robot_gateway import GOAL, START, Room, init_robot, setpoint
from test_robot_mpy_gateway import HEAP, MpyRobot

from host.statedir import read_key
from protocol.wire import messages as M
from sim_devices.home import Home

# The bound the product is held to (docs: SIGINT stops the base at once); generous for a loaded
# 2-core machine, where a pass of the loop has been seen to take 160 ms.
STOP_BOUND_S = 1.0


def _farther(room: Room) -> tuple[float, float]:
    x, y, _ = room.truth()
    return max((START, GOAL), key=lambda p: math.hypot(p[0] - x, p[1] - y))


def _trial(home: Home, key: bytes, folder, rng: random.Random, second_after: float | None):
    """One gateway run stopped by SIGINT mid-drive: (seconds to STOP, rc, robot)."""
    robot = MpyRobot(folder, HEAP)
    room = Room(home, key)
    try:
        room.run_until(lambda: room.pose is not None, 20, "the first ROBOT_POSE")
        pid = room.send_path([room.truth()[:2], _farther(room)])
        room.run_until(lambda: room.flags(pid) & M.ROBOT_POSE_FLAG_FOLLOWING, 5, "following")
        room.run_until(lambda: abs(setpoint(home)[0]) >= 0.2, 10, "0.2 m/s")
        end = time.monotonic() + rng.uniform(0.0, 0.3)
        while time.monotonic() < end:  # keep the room talking: the signal lands mid-pass
            room.step()
        t0 = time.monotonic()
        robot.proc.send_signal(signal.SIGINT)
        second_sent = False
        told = None
        while time.monotonic() - t0 < 3.0:
            el = time.monotonic() - t0
            if told is None and setpoint(home)[0] == 0.0:
                told = el
            if second_after is not None and not second_sent and el >= second_after:
                robot.proc.send_signal(signal.SIGINT)  # the impatient user's second Ctrl-C
                second_sent = True
            if told is not None and (second_after is None or second_sent):
                break
            time.sleep(0.001)
        rc = robot.proc.wait(10)
        return told, rc, robot
    finally:
        room.close()
        robot.stop()


@pytest.fixture
def home_and_key(tmp_path):
    home = Home("paper").start()
    try:
        folder = init_robot(home, tmp_path)
        yield home, read_key(folder / "radio.key"), folder
    finally:
        home.stop()


def _check(told, rc, robot, what) -> bool:
    """The safety property, asserted: STOP within the bound and the process over.  Returns
    whether the stop was also clean (rc 0, `base_stopped` and `stopped` logged, the status
    says why), which MicroPython cannot promise (see the module docstring)."""
    log = robot.log_path.read_text()[-3000:]
    assert told is not None and told <= STOP_BOUND_S, (
        f"{what}: the base was not told STOP within {STOP_BOUND_S} s of SIGINT "
        f"(told={told}, rc={rc}); gateway log:\n{log}"
    )
    assert rc is not None, f"{what}: still running after the stop; gateway log:\n{log}"
    stopped = robot.events("stopped")
    # -SIGINT: the second one came after the script had ended (the port restores the default)
    return (rc == 0 or (rc == -signal.SIGINT and bool(stopped))) and bool(
        robot.events("base_stopped")
        and stopped
        and stopped[-1]["reason"] == "signal SIGINT"
        and robot.status().get("stopped") == "signal SIGINT"
    )


@pytest.mark.slow  # ~5-10 s a trial under load
@pytest.mark.timeout(900)
def test_sigint_at_random_instants_always_stops_the_base(home_and_key):
    home, key, folder = home_and_key
    rng = random.Random(20261222)
    times, clean = [], 0
    for i in range(12):
        told, rc, robot = _trial(home, key, folder, rng, None)
        clean += _check(told, rc, robot, f"trial {i}")
        times.append(told)
    print(f"SIGINT mid-drive, {len(times)} random instants: base told STOP after "
          f"{min(times) * 1000:.0f}..{max(times) * 1000:.0f} ms every time; "
          f"{clean} clean stops")  # fmt: skip


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_a_second_sigint_during_the_stop_still_stops_the_base(home_and_key):
    home, key, folder = home_and_key
    rng = random.Random(7)
    times, clean = [], 0
    for i in range(8):
        # a double Ctrl-C: the second 5-80 ms after the first, while the gateway stops
        told, rc, robot = _trial(home, key, folder, rng, rng.uniform(0.005, 0.08))
        clean += _check(told, rc, robot, f"trial {i} (two SIGINTs)")
        times.append(told)
    print(f"two SIGINTs mid-drive, {len(times)} trials: base told STOP after "
          f"{min(times) * 1000:.0f}..{max(times) * 1000:.0f} ms every time; "
          f"{clean} clean stops")  # fmt: skip

"""`nightstand sim`: the whole emulated home as a process, its device map, control API, shutdown."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
import urllib.request
from pathlib import Path

import cv2
import pytest
import serial

from protocol.wire import p2os, xbee

EXE = str(Path(sys.executable).parent / "nightstand")


def _read_device_map(proc: subprocess.Popen, timeout: float = 20.0) -> str:
    text, deadline = "", time.monotonic() + timeout
    os.set_blocking(proc.stdout.fileno(), False)
    while "[control]" not in text or not text.rstrip().endswith('"'):
        assert time.monotonic() < deadline, f"no device map; got {text!r}"
        assert proc.poll() is None, proc.stderr.read()
        chunk = proc.stdout.read()
        text += chunk.decode() if chunk else ""
        time.sleep(0.05)
    return text


@pytest.fixture
def sim(tmp_path):
    out = tmp_path / "devices.toml"
    runtime = tmp_path / "run"
    proc = subprocess.Popen(
        [EXE, "sim", "--scenario", "paper", "--devices-out", str(out), "--dir", str(runtime)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        printed = _read_device_map(proc)
        yield proc, tomllib.loads(printed), tomllib.loads(out.read_text()), runtime
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


def _boards_answer(devices: dict) -> None:
    from board_client import Board

    from protocol.wire import messages as M

    bed = Board(devices["bedsense"], M.BOARD_KIND_BEDSENSE)
    s = bed.wait_for("LOAD_SAMPLE", timeout=3)
    assert s["status"] == 0 and sum(s["loads"]) > 0  # the person lying in bed, in raw counts
    bed.close()
    ns = Board(devices["nightstand"], M.BOARD_KIND_NIGHTSTAND)
    ns.command("DOOR_CMD", {"action": "OPEN"})
    ns.wait_for("DOOR_STATE", lambda f: f["position"] == M.DOOR_POSITION_OPEN)
    ns.close()


def _post(url: str, body: dict) -> dict:
    req = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST")
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return json.loads(r.read())
    except urllib.error.HTTPError as e:
        return json.loads(e.read())


def test_every_device_answers_at_its_path_and_shutdown_is_clean(sim):
    proc, printed, written, runtime = sim
    assert printed == written
    devices = written["devices"]
    assert set(devices) == {"bedsense", "nightstand", "xbee_room", "xbee_robot", "pioneer",
                            "camera"}  # fmt: skip
    _boards_answer(devices)
    with serial.Serial(devices["pioneer"], 9600, timeout=1) as s:
        s.write(p2os.sync0())
        dec = p2os.P2OSDecoder("server")
        got, deadline = [], time.monotonic() + 3
        while not got and time.monotonic() < deadline:
            got = dec.feed(s.read(16))
        assert got and got[0].raw == p2os.sync0()
    with serial.Serial(devices["xbee_room"], 115200, timeout=1) as s:
        s.write(xbee.encode_frame(xbee.at_command(1, "NP"), escaped=True))
        dec = xbee.XBeeDecoder(escaped=True)
        got, deadline = [], time.monotonic() + 3
        while not got and time.monotonic() < deadline:
            got = dec.feed(s.read(32))
        assert got[0].name == "at_response" and got[0].fields["data"] == b"\x00\x54"  # 84
    cap = cv2.VideoCapture(devices["camera"], cv2.CAP_FFMPEG)
    ok, frame = cap.read()
    cap.release()
    assert ok and frame.shape == (480, 640, 3)
    control = written["control"]["url"]
    with urllib.request.urlopen(control + "/truth", timeout=5) as r:
        truth = json.loads(r.read())
    assert truth["scenario"] == "paper" and truth["robot"]["x"] == pytest.approx(0.5)
    assert truth["collisions"] == 0 and truth["person"]["pose"] == "lying"
    assert _post(control + "/person", {"do": "sit_up"})["result"]["pose"] == "sitting_up"
    bad = _post(control + "/person", {"do": "fly"})
    assert "unknown activity 'fly'" in bad["error"]
    assert (
        _post(control + "/obstacle", {"name": "box", "x": 2.5, "y": 1, "w": 0.4, "h": 0.4})[
            "result"
        ]["box"]["x"]
        == 2.5
    )
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(10) == 0
    assert not runtime.exists() or not any(runtime.iterdir())  # no pty link left behind


def test_bad_arguments_are_clear_errors():
    proc = subprocess.run([EXE, "sim", "--scenario", "nope"], capture_output=True, timeout=30)
    assert proc.returncode == 2 and b"no scenario 'nope'" in proc.stderr
    proc = subprocess.run([EXE, "sim", "--faults", "toaster:drop=1"], capture_output=True,
                          timeout=30)  # fmt: skip
    assert proc.returncode == 2 and b"unknown device 'toaster'" in proc.stderr


def test_the_avr_backend_puts_the_real_firmware_behind_the_same_paths(tmp_path):
    from board_client import Board, avr_elf

    from protocol.wire import messages as M
    from sim_devices.home import Home

    avr_elf("nightstand"), avr_elf("bedsense")
    with Home("paper", backend="avr", runtime_dir=str(tmp_path / "run")) as home:
        devices = home.device_map()["devices"]
        assert devices["nightstand"] == str(tmp_path / "run" / "nightstand")
        _boards_answer(devices)
        assert home.devices["nightstand"].h.running() and home.driver_error is None
        hello = Board(devices["bedsense"], M.BOARD_KIND_BEDSENSE)
        assert hello.hello["fw_major"] == 0
        hello.close()


def test_a_crashed_device_is_reported_not_hidden(tmp_path, monkeypatch):
    """`nightstand sim` exits non-zero when a device dies: Home.failures() is what it polls.
    The board's own loop thread really crashes here (its tick raises), nothing is set by hand."""
    import threading

    from sim_devices.home import Home

    crashed: list[BaseException] = []
    monkeypatch.setattr(threading, "excepthook", lambda a: crashed.append(a.exc_value))
    with Home("paper", runtime_dir=str(tmp_path / "run")) as home:
        assert home.failures() == {}
        board = home.devices["nightstand"].dev

        def broken_tick(now: float) -> None:
            raise RuntimeError("emulator thread died")

        monkeypatch.setattr(board, "tick", broken_tick)
        deadline = time.monotonic() + 5.0
        while not home.failures() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert home.failures() == {"nightstand": "RuntimeError('emulator thread died')"}
        assert [repr(e) for e in crashed] == ["RuntimeError('emulator thread died')"]
        board.error = None  # let the home stop cleanly: the crash has been seen


def test_a_thread_that_does_not_stop_is_an_error_when_the_home_stops(tmp_path, monkeypatch):
    """A join that times out is said (HomeError names the thread), never dropped silently."""
    import threading

    from sim_devices.home import Home, HomeError

    release = threading.Event()
    home = Home("paper", runtime_dir=str(tmp_path / "run")).start()
    stuck = threading.Thread(target=release.wait, name="stuck-driver", daemon=True)
    stuck.start()
    monkeypatch.setattr(home, "_driver", stuck)  # the sensor driver, hung in a read
    try:
        with pytest.raises(HomeError, match="sensor driver: thread 'stuck-driver' still running"):
            home.stop()
    finally:
        release.set()


def test_a_hand_is_held_near_until_a_slow_firmware_has_seen_it(tmp_path):
    """The nightstand's firmware on simavr at a quarter of real time (a busy machine): a hand
    held near the IR sensor for 0.6 s of the night is 0.15 s of the firmware's, under its
    400 ms dwell, and no touch would happen.  Held until the board's own clock has seen the
    0.6 s (sim_devices/paced_actions.py), the door opens, once; and a second touch 0.1 s after
    the first, which the slow board would have merged into it, is a second toggle."""
    from board_client import Board, avr_elf

    from protocol.wire import messages as M
    from sim_devices.board_io import AvrBoard
    from sim_devices.nightstand_board import hand_mv
    from sim_devices.paced_actions import PacedActions
    from sim_devices.world.scenario import NightstandAction

    avr_elf("nightstand")  # the ELF, or a failure saying how to build it
    first = NightstandAction(at=0.5, do="hand_near", duration=0.6)
    second = NightstandAction(at=1.2, do="hand_near", duration=0.6)
    board = AvrBoard("nightstand", str(tmp_path / "nightstand"), speed=0.25)
    client = None
    try:
        client = Board(board.path, M.BOARD_KIND_NIGHTSTAND)
        n = len(client.link.received("DOOR_STATE"))

        def touches() -> list[dict]:
            return [f for f in client.received("DOOR_STATE", n) if f["cause"] == M.CAUSE_IR_TOUCH]

        def play(near, until) -> None:  # noqa: ANN001
            t0 = time.monotonic()
            while not until(time.monotonic() - t0):
                board.set_ir_mv(hand_mv(near(time.monotonic() - t0)))
                client.pump(0.02)
            board.set_ir_mv(hand_mv(False))
            client.pump(0.3)

        # As the scenario says it, in real time: both touches too short for the slow firmware.
        play(lambda t: any(a.at <= t < a.at + a.duration for a in (first, second)),
             lambda t: t > 2.0)  # fmt: skip
        assert touches() == [], board.stats()["pacing"]
        # Held on the board's clock (20 s at most, for a very busy machine).
        person = PacedActions([first, second])
        play(lambda t: "hand_near" in person.at(t, board.board_time),
             lambda t: len(touches()) == 2 or t > 20.0)  # fmt: skip
        want = [M.DOOR_POSITION_OPEN, M.DOOR_POSITION_CLOSED]
        assert [f["position"] for f in touches()] == want, touches()
    finally:
        if client is not None:
            client.close()
        board.stop()

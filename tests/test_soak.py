"""A long soak of the whole emulated home with every fault on (marked slow: `make soak`).

NIGHTSTAND_SOAK_S sets the duration (default 600 s = the issue's 10 minutes).  Clients keep
talking to every device through corruption, loss, delay and disconnects; at the end no emulator
has crashed and the process holds no more file descriptors than it started with (plus slack for
the clients still open).
"""

from __future__ import annotations

import os
import threading
import time

import pytest
import serial

from protocol.wire import messages as M
from protocol.wire import p2os, xbee
from protocol.wire.frame import Frame, encode_frame

FAULTS = "all:corrupt=0.001,drop=0.001,delay=0~3;all:disconnect={every:g}/1.5"


def _faults(duration: float) -> str:
    """Disconnect every 45 s, or often enough that even a short run sees two of them."""
    return FAULTS.format(every=max(3.0, min(45.0, duration / 3)))


def _fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def _client(path: str, baud: int, hello: bytes, stop: threading.Event, counts: dict) -> None:
    """Open, talk, read; on any serial error (an unplugged device) wait and reopen."""
    while not stop.is_set():
        try:
            with serial.Serial(path, baud, timeout=0.05) as s:
                while not stop.is_set():
                    s.write(hello)
                    counts[path] = counts.get(path, 0) + len(s.read(512))
                    time.sleep(0.05)
        except (serial.SerialException, OSError):
            time.sleep(0.2)


SAMPLE_S = 10.0  # make test's bounded sample of the soak: two disconnects of every device


@pytest.mark.slow
@pytest.mark.timeout(int(os.environ.get("NIGHTSTAND_SOAK_S", "600")) + 120)
def test_soak_with_every_fault_on(tmp_path, held):
    _soak(tmp_path, held, float(os.environ.get("NIGHTSTAND_SOAK_S", "600")))


def test_soak_sample_with_every_fault_on(tmp_path, held):
    _soak(tmp_path, held, SAMPLE_S)


def _soak(tmp_path, held, duration: float) -> None:
    from sim_devices.home import Home

    before = _fds()
    home = Home("paper", faults=_faults(duration), runtime_dir=str(tmp_path / "run")).start()
    stop = threading.Event()
    counts: dict[str, int] = {}
    devices = home.device_map()["devices"]
    talk = {
        "bedsense": (115200, encode_frame(Frame(0, M.HELLO_REQ))),
        "nightstand": (
            115200,
            encode_frame(Frame(1, M.PING, M.encode("PING", {"token": 1}), True)),
        ),
        "pioneer": (9600, p2os.sync0() + p2os.pulse()),
        "xbee_room": (115200, xbee.encode_frame(xbee.at_command(1, "NP"))),
        "xbee_robot": (115200, xbee.encode_frame(xbee.at_command(2, "SH"))),
    }
    threads = [threading.Thread(target=_client, args=(devices[n], b, h, stop, counts), daemon=True)
               for n, (b, h) in talk.items()]  # fmt: skip
    try:
        for t in threads:
            t.start()
        t0 = time.monotonic()
        deadline = t0 + duration
        while time.monotonic() < deadline:
            time.sleep(min(5.0, max(0.0, deadline - time.monotonic())))
            assert home.failures() == {}, f"crashed: {home.failures()}"
    finally:
        stop.set()
        for t in threads:
            t.join(timeout=5)
        stats = home.stats()
        ran = time.monotonic() - t0
        home.stop()
    assert all(counts.get(devices[n], 0) > 0 for n in talk), counts  # every device answered
    held("soak: seconds with every fault on, no device crashed", ran, ">=", duration, "s")
    held("soak: pioneer port connects (disconnects seen)", stats["pioneer"]["port"]["connects"],
         ">=", 2)  # fmt: skip
    held("soak: file descriptors gained", _fds() - before, "<=", 2)

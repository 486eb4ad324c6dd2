"""SerialPort (host/robot/mpy_port.py), the MicroPython main loop's serial port, run on CPython
on a pty: reads, raw writes, a hang-up, the reopening backoff, a bad baud, write_now."""

from __future__ import annotations

import os
import pty
import time

import pytest

from host.robot.mpy_port import SerialPort


def test_serial_port_on_cpython_reads_writes_and_reopens_after_hangup(tmp_path):
    master, slave = pty.openpty()
    link = tmp_path / "dev"
    os.symlink(os.ttyname(slave), link)
    port = SerialPort(str(link), 9600, reopen_min_s=0.1, reopen_max_s=0.4)
    assert port.maintain(0.0) and port.connected
    assert port.read(20) == b""  # nothing there: returns within the timeout
    os.write(master, b"\xfa\xfb\x03")
    t0 = time.monotonic()
    got = b""
    while len(got) < 3 and time.monotonic() - t0 < 2:
        got += port.read(50)
    assert got == b"\xfa\xfb\x03"
    assert port.write(b"abc", 200)
    assert os.read(master, 10) == b"abc"  # raw: no echo, no translation
    os.close(master)
    os.close(slave)
    assert port.read(200, now=1.0) == b""
    assert not port.connected and "hung up" in port.last_error
    os.unlink(link)
    # Backoff: 0.1 s, then 0.2, then 0.4 (the most) between failed attempts.
    assert not port.maintain(1.05) and port.failures == 1  # not due yet
    assert not port.maintain(1.11) and port.next_deadline() == pytest.approx(1.31)
    assert not port.maintain(1.32) and port.next_deadline() == pytest.approx(1.72)
    assert not port.maintain(1.73) and port.next_deadline() == pytest.approx(2.13)
    assert "No such file" in port.last_error
    master, slave = pty.openpty()
    os.symlink(os.ttyname(slave), link)
    assert port.maintain(2.13) and port.connected and port.opens == 2
    port.close()
    os.close(master)
    os.close(slave)


def test_serial_port_refuses_an_unknown_baud():
    with pytest.raises(ValueError, match="baud = 12345"):
        SerialPort("/dev/null", 12345)


def test_write_now_writes_at_once_and_says_false_when_down(tmp_path):
    """write_now (the SIGINT path's STOP): the bytes, raw, in one write; False on a closed port."""
    master, slave = pty.openpty()
    try:
        port = SerialPort(os.ttyname(slave), 9600)
        assert port.maintain(0.0)
        assert port.write_now(b"\xfa\xfb\x03\x1d\x00\x1d")
        assert os.read(master, 20) == b"\xfa\xfb\x03\x1d\x00\x1d"
        port.close()
        assert port.write_now(b"x") is False
    finally:
        os.close(master)
        os.close(slave)

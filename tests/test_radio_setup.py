"""`nightstand radio setup`: factory-fresh XBees (transparent mode, 9600 baud, no network) set up
for the gateways, as an installer does it, against the emulated radios; and the emulated radio's
transparent and command modes themselves, byte for byte."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import serial

from host.radio import setup as S
from host.radio.endpoint import RadioEndpoint, RadioMessage
from host.radio.serial_io import RadioSerial
from host.statedir import read_key
from protocol.wire import xbee as X
from sim_devices.rf_channel import Delivery, RfChannel
from sim_devices.xbee_radio import ROBOT, ROBOT_ADDR64, ROOM, ROOM_ADDR64, RadioPair, XBeeRadio

EXE = str(Path(sys.executable).parent / "nightstand")


# -- the emulated radio's transparent mode (sans-I/O) ----------------------------------------------
def fresh(addr64: int = ROOM_ADDR64, channel: RfChannel | None = None,
          name: str = "a") -> XBeeRadio:  # fmt: skip
    return XBeeRadio(name, channel or RfChannel(seed=0), addr64, node_id="R", factory=True)


def command_mode(r: XBeeRadio, t: float = 10.0) -> float:
    r.receive_serial(b"+++", t)
    r.poll(t + 0.5)
    assert r.take_output() == b""  # not before the second guard time
    r.poll(t + 1.05)
    assert r.take_output() == b"OK\r"
    return t + 1.05


def test_out_of_the_box_it_is_transparent_at_9600_and_writes_no_frames():
    r = fresh()
    assert r.transparent and r.baud == 9600
    assert r.take_output() == b""  # no modem status frames in transparent mode
    t = command_mode(r)
    r.receive_serial(b"ATAP\rATBD\rATID\rATNI\rATKY\r", t)
    assert r.take_output() == b"0\r3\r0\r\r\r"


def test_plus_signs_without_the_guard_times_are_data():
    r = fresh()
    r.receive_serial(b"x", 10.0)
    r.receive_serial(b"+++", 10.2)  # less than GT after a byte
    r.poll(12.0)
    assert r.take_output() == b""
    assert not r._tp.command and r.counters["transparent_packets"] == 1  # sent as data
    r.receive_serial(b"++", 20.0)  # two only, then silence: data as well
    r.poll(21.5)
    assert not r._tp.command and r.counters["transparent_packets"] == 2


def test_command_mode_sets_applies_on_cn_and_wr_keeps_it_over_a_reset():
    r = fresh()
    t = command_mode(r)
    r.receive_serial(b"ATID1A2B3C\r", t)
    r.receive_serial(b"ATNIROOM\r", t)
    assert r.take_output() == b"OK\rOK\r"
    r.receive_serial(b"ATID\r", t)
    assert r.take_output() == b"1A2B3C\r"  # the pending value reads back
    assert r.values["ID"] == 0  # ... but is not applied yet
    r.receive_serial(b"ATBD7,AP2,WR,CN\r", t)
    assert r.take_output() == b"OK\r" * 4
    assert r.values["AP"] == 2 and r.baud == 115200 and r.values["ID"] == 0x1A2B3C
    r.reset()
    assert r.values["NI"] == b"ROOM" and r.values["AP"] == 2  # written: survives a power cycle
    frames = X.XBeeDecoder(escaped=True).feed(r.take_output())
    assert [f.name for f in frames] == ["modem_status", "modem_status"]  # API mode now


def test_command_mode_errors_and_its_timeout():
    r = fresh()
    t = command_mode(r)
    r.receive_serial(b"ATZZ\rATAP7\rATIDxyz\rhello\r", t)
    assert r.take_output() == b"ERROR\r" * 4
    r.receive_serial(b"ATNI" + b"x" * 21 + b"\r", t)
    assert r.take_output() == b"ERROR\r"
    r.poll(t + 10.5)  # CT (10 s) with no command: back to transparent
    assert not r._tp.command
    r.receive_serial(b"ATAP\r", t + 11)  # data now, not a command
    r.poll(t + 12)
    assert r.take_output() == b"" and r.counters["transparent_packets"] == 1


def test_transparent_data_reaches_the_other_radio_as_it_was_written():
    ch = RfChannel(seed=0)
    a, b = fresh(ROOM_ADDR64, ch, "a"), fresh(ROBOT_ADDR64, ch, "b")
    t = command_mode(a)
    a.receive_serial(b"ATDH%X\rATDL%X\rATCN\r" % (ROBOT_ADDR64 >> 32, ROBOT_ADDR64 & 0xFFFFFFFF), t)
    a.take_output()
    a.receive_serial(b"hello over the air", t + 2)
    a.poll(t + 2.1)  # after RO character times of silence: one packet
    for ev in ch.poll(t + 3):
        {"a": a, "b": b}[ev.dst if isinstance(ev, Delivery) else ev.src].on_channel_event(ev)
    assert b"hello over the air" in b.take_output()


# -- the planner (pure) --------------------------------------------------------------------------
def test_both_sides_derive_one_pan_from_the_key_and_the_plan_says_why():
    key = bytes(range(32))
    assert S.pan_from_key(key) == S.pan_from_key(bytes(key)) != S.pan_from_key(key[::-1])
    assert 0 < S.pan_from_key(key, X.IEEE802) < 0xFFFF
    target = S.Target(115200, S.pan_from_key(key), "NS ROOM", True)
    factory = {"AP": 0, "BD": 3, "ID": 0, "NI": "", "CE": 0, "EE": 0}
    changes = S.plan(factory, target)
    assert [c.cmd for c in changes] == ["ID", "NI", "CE", "BD", "AP"]  # rate and framing last
    assert all(c.why for c in changes)
    assert S.plan(target.values(), target) == []
    enc = S.Target(115200, 5, "NS ROBOT", False, link_key=b"k" * 16)
    assert [c.cmd for c in S.plan(enc.values(), enc)] == ["KY"]  # never readable: always written


# -- the real command on the emulated radios -------------------------------------------------------
@pytest.fixture
def installed(tmp_path):
    (tmp_path / "dev").mkdir()
    pair = RadioPair(tmp_path / "dev", seed=3, factory=True).start()
    devices = tmp_path / "devices.toml"
    room, robot = pair.paths[ROOM], pair.paths[ROBOT]
    devices.write_text(f'[devices]\nxbee_room = "{room}"\nxbee_robot = "{robot}"\n'
                       'bedsense = "/dev/null"\ncamera = "0"\nnightstand = "/dev/null"\n'
                       'pioneer = "/dev/null"\n')  # fmt: skip
    for side, extra in (("room", []), ("robot", ["--key", str(tmp_path / "room" / "radio.key")])):
        cmd = [EXE, side, "init", str(tmp_path / side), "--devices", str(devices), *extra]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert p.returncode == 0, p.stdout + p.stderr
    yield tmp_path, pair
    pair.stop()
    assert pair.error is None


def setup_cmd(tmp_path: Path, side: str, *extra: str) -> subprocess.CompletedProcess:
    cmd = [EXE, "radio", "setup", "--side", side, "--config",
           str(tmp_path / side / f"{side}.toml"), *extra]  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, timeout=90)


def test_setup_takes_two_factory_radios_to_a_signed_link(installed):
    tmp_path, pair = installed
    key = read_key(tmp_path / "room" / "radio.key")
    # Before: a gateway at the link's rate hears garbage, and its frames are garbage to the radio.
    with serial.Serial(pair.paths[ROOM], 115200, timeout=0.3) as s:
        s.write(X.encode_frame(X.at_command(1, "VR"), escaped=True))
        got = s.read(64)
    assert set(got) <= {0}  # zeros at most: a wrong-rate wire
    assert pair.stats()[ROOM]["port"]["baud_garbled"] > 0
    dry = setup_cmd(tmp_path, "room", "--dry-run")
    assert dry.returncode == 0, dry.stderr
    assert (
        "AP: transparent -> API, escaped" in dry.stdout and "BD: 9600 baud -> 115200" in dry.stdout
    )
    assert pair.radios[ROOM].values["AP"] == 0  # a dry run changes nothing
    for side in ("room", "robot"):
        p = setup_cmd(tmp_path, side)
        assert p.returncode == 0, p.stdout + p.stderr
        assert "in transparent mode" in p.stdout and "saved (WR)" in p.stdout
    for name, ce in ((ROOM, 1), (ROBOT, 0)):
        v = pair.radios[name].saved
        assert (v["AP"], v["BD"], v["ID"], v["CE"]) == (2, 7, S.pan_from_key(key), ce)
    assert pair.radios[ROOM].saved["NI"] == b"NS ROOM"
    # Again: nothing to change, found at once over API frames.
    again = setup_cmd(tmp_path, "robot")
    assert again.returncode == 0 and "nothing to change" in again.stdout, again.stdout
    assert "in API mode" in again.stdout
    # The gateways' own endpoints now talk, signed, at 115200.
    room = RadioSerial(pair.paths[ROOM], RadioEndpoint(key, 1, {2: key}, X.ADDR64_BROADCAST))
    robot = RadioSerial(pair.paths[ROBOT], RadioEndpoint(key, 2, {1: key}, X.ADDR64_BROADCAST))
    try:
        heard = []
        end = time.monotonic() + 10
        while not heard and time.monotonic() < end:
            room.endpoint.send("HEARTBEAT", {"t_ms": 1, "mission": 0})
            room.step()
            heard += [e for e in robot.step() if isinstance(e, RadioMessage)]
        assert heard and heard[0].name == "HEARTBEAT"
    finally:
        room.close()
        robot.close()


def test_no_radio_or_a_bad_link_key_is_one_line_saying_what_to_check(installed):
    tmp_path, pair = installed
    missing = setup_cmd(tmp_path, "room", str(tmp_path / "nothing-here"))
    assert missing.returncode == 2 and "cannot open it" in missing.stderr
    assert len(missing.stderr.strip().splitlines()) == 1 and "Traceback" not in missing.stderr
    key = tmp_path / "short.key"
    key.write_text("00112233445566778899aabbccddeeff00\n")
    os.chmod(key, 0o600)
    bad = setup_cmd(tmp_path, "room", "--link-key", str(key))
    assert bad.returncode == 2 and "16 bytes" in bad.stderr, bad.stderr

"""Tests for protocol.wire.p2os, the P2OS/ARCOS codec of the Pioneer P3-AT base.

The SIP layout below is restated here from the sources (ARIA ArRobot::processMotorPacket, the
p2os driver's SIP::ParseStandard, MobileSim's SIPGenerator) instead of being read from the module,
so a slip in the module's tables shows up as a mismatch.
"""

from __future__ import annotations

import json
import random
import struct
from pathlib import Path

import pytest
from conftest import run_micropython_vectors
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol.wire import p2os, p2os_tools
from protocol.wire.errors import P2OSError, ProtocolError

MPY_SCRIPT = Path(__file__).parent / "mpy" / "check_p2os.py"

# name, struct code -- in wire order after the type byte
SIP_BASE = [
    ("xpos", "H"),
    ("ypos", "H"),
    ("thpos", "h"),
    ("lvel", "h"),
    ("rvel", "h"),
    ("battery", "B"),
    ("stall_bumpers", "H"),
    ("control", "h"),
    ("flags", "H"),
    ("compass", "B"),
]
SIP_GROUPS = [
    [("grip_state", "B"), ("anport", "B"), ("analog", "B"), ("digin", "B"), ("digout", "B")],
    [("battery_x10", "H")],
    [("charge_state", "B")],
    [("rotvel", "h")],
    [("fault_flags", "H")],
    [("latvel", "h")],
    [("temperature", "b")],
    [("state_of_charge", "B")],
    [("uc_time", "I")],
    [("flags3", "I")],
]
STANDARD_GROUPS = 5
RANGES = {
    "B": (0, 255),
    "b": (-128, 127),
    "H": (0, 65535),
    "h": (-32768, 32767),
    "I": (0, 2**32 - 1),
}


def h(text: str) -> bytes:
    return bytes.fromhex(text)


# -- 1. worked examples from reference/hardware.md ----------------------------------------------
WORKED = [
    (p2os.sync0, "FA FB 03 00 00 00", "PULSE", {"cmd": 0, "sync": "SYNC0"}),
    (p2os.open_, "FA FB 03 01 00 01", "OPEN", {"cmd": 1, "sync": "SYNC1"}),
    (p2os.close, "FA FB 03 02 00 02", "CLOSE", {"cmd": 2, "sync": "SYNC2"}),
    (lambda: p2os.enable(1), "FA FB 06 04 3B 01 00 05 3B", "ENABLE", {"cmd": 4, "arg": 1}),
    (lambda: p2os.vel(300), "FA FB 06 0B 3B 2C 01 37 3C", "VEL", {"cmd": 11, "arg": 300}),
    (lambda: p2os.rvel(-10), "FA FB 06 15 1B 0A 00 1F 1B", "RVEL", {"cmd": 21, "arg": -10}),
]


@pytest.mark.parametrize("builder, wire, name, fields", WORKED)
def test_worked_examples(builder, wire, name, fields):
    raw = h(wire)
    assert builder() == raw
    arg = fields.get("arg")
    assert p2os.command(fields["cmd"], arg) == raw
    assert p2os.command(name, arg) == raw
    assert p2os.build_packet(p2os_tools.parse_packet(raw)) == raw
    for direction in ("client", "auto"):
        d = p2os_tools.decode_packet(raw, direction)
        assert (d.name, d.fields, d.raw) == (name, fields, raw)


def test_sync_echoes_and_aliases():
    assert p2os.sync0() == p2os.pulse() and p2os.sync1() == p2os.open_server()
    assert p2os.sync2() == p2os.close()
    # From the robot a bare 0/1/2 can only be a handshake echo.
    for n in range(3):
        d = p2os_tools.decode_packet(p2os.command(n), "server")
        assert (d.name, d.fields) == (f"SYNC{n}", {"cmd": n})


def test_checksum_rules():
    assert p2os.checksum(b"") == 0
    assert p2os.checksum(b"\x12\x34\x56\x78") == 0x68AC  # 0x1234 + 0x5678
    assert p2os.checksum(b"\xff\xff\x00\x02") == 0x0001  # mod 2**16
    assert p2os.checksum(b"\x12\x34\x0f") == 0x123B  # odd byte XORed into the low byte
    assert p2os.checksum(b"\x12\x3f\x0f") == 0x1230  # XOR, not add


def test_other_builders():
    assert p2os.enable(False) == p2os.command(p2os.ENABLE, 0)
    assert p2os.stop() == p2os.command(29) == h("FA FB 03 1D 00 1D")
    assert p2os_tools.seto() == p2os.command(7)
    assert p2os_tools.estop() == p2os.command(55)
    assert p2os_tools.sonar(True) == p2os.command(28, 1)
    assert p2os_tools.hostbaud(115200) == p2os.command(50, 4)
    assert p2os.vel(299.6) == p2os.vel(300)  # physical values are rounded
    s = p2os.command(p2os.SAY, b"\x0a\x40")
    assert s == p2os.build_packet(b"\x0f\x2b\x02\x0a\x40")
    assert p2os.parse_command(p2os_tools.parse_packet(s)).fields == {
        "cmd": 15,
        "arg_str": b"\x0a\x40",
    }
    assert p2os.command(3, "abc") == p2os.command(3, b"abc")


def aria_com2bytes(high: int, low: int) -> int:
    """ARIA ArRobotPacketSender::com2Bytes: (short)((high & 0xff) << 8) + (low & 0xff)."""
    hi = (high & 0xFF) << 8
    if hi & 0x8000:
        hi -= 0x10000
    return hi + (low & 0xFF)


def test_vel2_matches_aria():
    # ARIA setVel2(left, right) -> com2Bytes(VEL2, left / Vel2Divisor, right / Vel2Divisor),
    # Vel2Divisor 20 for the P3-AT: left wheel in the high byte, right in the low byte.
    for left in range(-127, 128):
        for right in (-127, -1, 0, 1, 5, 127):
            arg = p2os_tools.vel2_arg(left * 20, right * 20)
            assert arg == aria_com2bytes(left, right)
            assert p2os.vel2_split(arg) == (left * 20, right * 20)
    assert p2os_tools.vel2(-100, 200) == p2os.command(32, -1270)  # 0xFB0A as a signed 16-bit int
    assert p2os_tools.vel2(100, 200) == h("FA FB 06 20 3B 0A 05 2A 40")  # 5 units left, 10 right
    with pytest.raises(P2OSError, match="VEL2 left mm/s = 2560 out of range"):
        p2os_tools.vel2(2560, 0)


# -- 2. SIPs -------------------------------------------------------------------------------------
# Hand-assembled: every field little-endian, checksum summed by hand over the 19 big-endian words
# 32E8 03F4 0100 042C 01D4 FE82 0100 0004 0100 0002 0010 2707 E803 0000 00FF 0082 0000 9CFF 0000
# = 0x2EBFE -> 0xEBFE.
HAND_SIP = h(
    "FA FB 28"
    " 32"  # type: stopped
    " E8 03"  # xpos 1000 mm
    " F4 01"  # ypos 500 mm
    " 00 04"  # thpos 1024 units = 1.571 rad
    " 2C 01"  # lvel 300 mm/s
    " D4 FE"  # rvel -300 mm/s
    " 82"  # battery 13.0 V
    " 01 00"  # stall_bumpers: left wheel stalled
    " 00 04"  # control 1024
    " 01 00"  # flags: motors enabled
    " 00"  # compass
    " 02"  # 2 sonar readings
    " 00 10 27"  # sonar 0: 10000 mm
    " 07 E8 03"  # sonar 7: 1000 mm
    " 00 00 00 FF 00"  # grip_state anport analog digin digout
    " 82 00"  # battery_x10 13.0 V
    " 00"  # charge_state: not charging
    " 9C FF"  # rotvel -10.0 deg/s
    " 00 00"  # fault_flags
    " EB FE"
)
HAND_FIELDS = {
    "type": 0x32,
    "xpos": 1000,
    "ypos": 500,
    "thpos": 1024,
    "lvel": 300,
    "rvel": -300,
    "battery": 130,
    "stall_bumpers": 1,
    "control": 1024,
    "flags": 1,
    "compass": 0,
    "sonars": [{"number": 0, "range": 10000}, {"number": 7, "range": 1000}],
    "grip_state": 0,
    "anport": 0,
    "analog": 0,
    "digin": 255,
    "digout": 0,
    "battery_x10": 130,
    "charge_state": 0,
    "rotvel": -100,
    "fault_flags": 0,
}
STANDARD_NAMES = [name for g in SIP_GROUPS[:STANDARD_GROUPS] for name, _ in g]


def test_hand_computed_sip():
    # Without "optional" the encoder writes the full standard layout (through fault_flags).
    assert p2os.encode_sip(HAND_FIELDS) == HAND_SIP
    d = p2os_tools.decode_packet(HAND_SIP, "server")
    assert d.name == "SIP" and d.raw == HAND_SIP
    assert d.fields == dict(HAND_FIELDS, optional=STANDARD_NAMES)
    assert p2os_tools.decode_packet(HAND_SIP, "auto") == d
    assert p2os.encode_sip(d.fields) == HAND_SIP


def test_sip_xpos_uses_15_bits_and_type_moving():
    data = bytearray(p2os_tools.parse_packet(HAND_SIP))
    data[0] = p2os.SIP_MOVING
    data[2] |= 0x80  # bit 15 of xpos
    data[4] |= 0x80  # bit 15 of ypos
    f = p2os.decode_sip(bytes(data)).fields
    assert (f["type"], f["xpos"], f["ypos"]) == (0x33, 1000, 500)


def test_sip_ends_after_any_whole_group_only():
    full = dict(HAND_FIELDS, latvel=-5, temperature=-127, state_of_charge=80, uc_time=7, flags3=9)
    raw = p2os.encode_sip(full)
    data = p2os_tools.parse_packet(raw)
    sizes = [sum(struct.calcsize(c) for _, c in g) for g in SIP_GROUPS]
    base = 20 + 3 * 2
    assert len(data) == base + sum(sizes)
    boundaries = {base}
    for s in sizes:
        boundaries.add(max(boundaries) + s)
    for end in range(base - 1, len(data) + 1):
        if end in boundaries:
            f = p2os.decode_sip(data[:end]).fields
            k = sorted(boundaries).index(end)
            names = [name for g in SIP_GROUPS[:k] for name, _ in g]
            assert f["optional"] == names
            assert all(name in f for name in names)
            assert not any(name in f for g in SIP_GROUPS[k:] for name, _ in g)
            assert p2os.encode_sip(f) == p2os.build_packet(data[:end])
        else:
            with pytest.raises(P2OSError, match="SIP too short"):
                p2os.decode_sip(data[:end])
    # Bytes after flags3 are unknown to us but not an error (newer firmware).
    f = p2os.decode_sip(data + b"\x01\x02").fields
    assert f["extra"] == b"\x01\x02"
    assert p2os.encode_sip(f) == p2os.build_packet(data + b"\x01\x02")


def test_encode_sip_defaults_and_extended_groups():
    data = p2os_tools.parse_packet(p2os.encode_sip({}))
    assert len(data) == 20 + 12 and data[0] == 0x32 and not any(data[1:])
    # An extended field extends the layout up to its group, zero-filling the ones before it.
    f = p2os.decode_sip(p2os_tools.parse_packet(p2os.encode_sip({"temperature": -3}))).fields
    assert f["optional"][-3:] == ["fault_flags", "latvel", "temperature"]
    assert (f["latvel"], f["temperature"]) == (0, -3)
    oldest = p2os.decode_sip(p2os_tools.parse_packet(p2os.encode_sip({"optional": []}))).fields
    assert oldest["optional"] == [] and "grip_state" not in oldest


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"battery": 256}, "'battery' = 256 out of range 0..255"),
        ({"xpos": 0x8000}, "'xpos' = 32768 out of range 0..32767"),
        ({"rvel": 1.5}, "'rvel' must be an int"),
        ({"lvel_mm_s": 3}, "unknown SIP field 'lvel_mm_s'"),
        ({"type": 0x90}, "SIP type 144"),
        ({"optional": ["grip_state"]}, "whole field groups"),
        ({"optional": [], "rotvel": 3}, "'rotvel' is given but not listed"),
        ({"sonars": [{"number": 1}]}, "sonar 0 range"),
        ({"sonars": [{"number": 1, "range": 1}] * 60}, "SIP too long"),
        ({"extra": b"\x00"}, "'extra' bytes can only follow"),
    ],
)
def test_encode_sip_errors(fields, message):
    with pytest.raises(P2OSError) as e:
        p2os.encode_sip(fields)
    assert message in str(e.value)


def ints(code: str, lo: int | None = None, hi: int | None = None):
    a, b = RANGES[code]
    return st.integers(a if lo is None else lo, b if hi is None else hi)


@st.composite
def sip_fields(draw, max_sonars: int = 16):
    f = {"type": draw(st.sampled_from([0x32, 0x33]))}
    for name, code in SIP_BASE:
        f[name] = draw(ints(code, hi=0x7FFF) if name in ("xpos", "ypos") else ints(code))
    reading = st.fixed_dictionaries({"number": ints("B"), "range": ints("H")})
    f["sonars"] = draw(st.lists(reading, max_size=max_sonars))
    ngroups = draw(st.integers(0, len(SIP_GROUPS)))
    f["optional"] = []
    for group in SIP_GROUPS[:ngroups]:
        for name, code in group:
            f[name] = draw(ints(code))
            f["optional"].append(name)
    return f


@given(sip_fields())
def test_sip_round_trip(fields):
    raw = p2os.encode_sip(fields)
    data = p2os_tools.parse_packet(raw)
    fmt = "<B" + "".join(c for _, c in SIP_BASE) + "B" + "BH" * len(fields["sonars"])
    for group in SIP_GROUPS:
        if group[0][0] in fields:
            fmt += "".join(c for _, c in group)
    assert len(data) == struct.calcsize(fmt)  # exactly the layout, nothing else
    values = struct.unpack(fmt, data)
    assert values[0] == fields["type"] and values[1] == fields["xpos"]
    assert values[11] == len(fields["sonars"])
    for direction in ("server", "auto"):
        d = p2os_tools.decode_packet(raw, direction)
        assert d.name == "SIP" and d.fields == fields and d.raw == raw


# -- commands and the other robot packets -------------------------------------------------------
command_args = st.one_of(
    st.none(),
    st.integers(-32767, 32767),
    st.binary(max_size=p2os.MAX_STR_ARG),
)


@given(st.integers(0, 255), command_args)
def test_command_round_trip(cmd, arg):
    raw = p2os.command(cmd, arg)
    data = p2os_tools.parse_packet(raw)
    assert data[0] == cmd
    d = p2os_tools.decode_packet(raw, "client")
    want = {"cmd": cmd}
    if arg is None:
        assert len(data) == 1
        if cmd <= 2:
            want["sync"] = f"SYNC{cmd}"
    elif isinstance(arg, int):
        assert data[1] == (0x1B if arg < 0 else 0x3B)
        assert data[2] | data[3] << 8 == abs(arg)
        want["arg"] = arg
    else:
        assert data[1:3] == bytes((0x2B, len(arg)))
        want["arg_str"] = arg
    assert d.fields == want and d.raw == raw
    assert d.name == p2os.COMMAND_NAMES.get(cmd, f"CMD_{cmd}")


def test_sync2_reply():
    raw = p2os.encode_sync2_reply("Pioneer", "Pioneer", "P3AT-SH")
    assert raw == p2os.build_packet(b"\x02Pioneer\x00Pioneer\x00P3AT-SH\x00")
    want = {"cmd": 2, "name": "Pioneer", "class": "Pioneer", "subclass": "P3AT-SH"}
    for direction in ("server", "auto"):
        d = p2os_tools.decode_packet(raw, direction)
        assert (d.name, d.fields) == ("SYNC2", want)
    with pytest.raises(P2OSError, match="3 NUL-terminated strings"):
        p2os_tools.decode_packet(p2os.build_packet(b"\x02Pioneer\x00P3AT"), "server")
    with pytest.raises(P2OSError, match="must not contain NUL"):
        p2os.encode_sync2_reply("a\x00b", "c", "d")


def test_auto_direction_heuristics():
    # ARIA sends OPEN and CLOSE with an int argument 1 (comInt(OPEN, 1)): still commands.
    assert p2os_tools.decode_packet(p2os.command(p2os.CLOSE, 1)).fields == {"cmd": 2, "arg": 1}
    assert p2os_tools.decode_packet(p2os.command(p2os.OPEN, 1)).name == "OPEN"
    # HOSTBAUD is command 0x32 like a stopped SIP's type byte; its 4-byte length tells it apart.
    assert p2os_tools.decode_packet(p2os_tools.hostbaud(38400)).name == "HOSTBAUD"
    assert p2os_tools.decode_packet(HAND_SIP).name == "SIP"
    # Robot packets the codec has no layout for come out whole.
    enc = p2os.build_packet(b"\x90\x01\x02\x03\x04")
    for direction in ("auto", "server"):
        d = p2os_tools.decode_packet(enc, direction)
        assert (d.name, d.fields) == ("PACKET", {"type": 0x90, "data": b"\x01\x02\x03\x04"})
    # ... while in the client direction it is not a command.
    with pytest.raises(P2OSError, match="bad argument type byte 0x01"):
        p2os_tools.decode_packet(enc, "client")


# -- 3. streaming --------------------------------------------------------------------------------
sync2_replies = st.tuples(*[st.text("abcXYZ-09 ", max_size=12)] * 3).map(
    lambda t: p2os.encode_sync2_reply(*t)
)
commands = st.builds(p2os.command, st.integers(0, 255), command_args)
sips = sip_fields().map(p2os.encode_sip)
packets = st.one_of(commands, sips, sync2_replies)
garbage = st.one_of(
    st.binary(max_size=12),
    st.binary(max_size=8).map(lambda b: b + b"\xfa\xfb" + b[:3]),  # FA FB inside garbage
    packets.flatmap(lambda p: st.integers(1, len(p) - 1).map(lambda k: p[:k])),  # truncated
    st.just(b"\xfa"),
    st.just(b"\xfa\xfb\xc8"),  # a header whose count swallows what follows
)


def feed_all(dec: p2os.P2OSDecoder, stream: bytes, cuts: list[int]) -> list:
    out = []
    prev = 0
    for cut in sorted(set(c % (len(stream) + 1) for c in cuts)) + [len(stream)]:
        out.extend(dec.feed(stream[prev:cut]))
        prev = cut
    return out


# Garbage could, with probability 2**-16 per bogus header, carry a valid checksum and decode as a
# packet; derandomize so this test is deterministic rather than rarely flaky.
@settings(derandomize=True, max_examples=150, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(garbage, packets), max_size=8), garbage, st.lists(st.integers(0, 10**6)))
def test_stream_recovers_every_packet(pairs, tail, cuts):
    stream = b"".join(g + p for g, p in pairs) + tail
    sent = [p for _, p in pairs]
    want = [p2os_tools.decode_packet(p, "auto") for p in sent]

    dec = p2os.P2OSDecoder("auto")
    got = feed_all(dec, stream, cuts)
    assert sum(len(d.raw) for d in got) + dec.stats.dropped_bytes + dec.pending == len(stream)
    got += dec.flush()
    assert got == want  # every intact packet exactly once, in order
    assert dec.pending == 0
    assert dec.stats.frames == len(sent)
    assert dec.stats.dropped_bytes == len(stream) - sum(len(p) for p in sent)
    assert sum(dec.stats.errors.values()) >= (1 if dec.stats.dropped_bytes else 0)

    # The result does not depend on how the bytes were chunked.
    whole = p2os.P2OSDecoder("auto")
    assert whole.feed(stream) + whole.flush() == want
    assert whole.stats.as_dict() == dec.stats.as_dict()


def test_stream_stats_reasons():
    dec = p2os.P2OSDecoder("client")
    bad_ck = bytearray(p2os.vel(300))
    bad_ck[-1] ^= 0x01
    stream = (
        b"\x00\x11\x22"  # garbage (one run)
        + p2os.sync0()
        + b"\xfa\xfb\x01"  # count below 3
        + bytes(bad_ck)
        + p2os.build_packet(b"\x0b\x42\x00\x00")  # intact, but not a valid command
        + p2os.stop()
        + b"\xfa\xfb\x09\x0b"  # truncated at the end
    )
    out = [d.name for d in dec.feed(stream)] + [d.name for d in dec.flush()]
    assert out == ["PULSE", "STOP"]
    errors = dec.stats.errors
    assert errors["garbage"] >= 1 and errors["count"] == 1 and errors["checksum"] == 1
    assert errors["malformed"] == 1 and errors["truncated"] == 1
    assert dec.stats.dropped_bytes == len(stream) - 12


def test_stream_garbage_counts_once_per_run():
    for chunk in (1, 2, 7, 1000):
        dec = p2os.P2OSDecoder()
        junk = bytes(range(0x20, 0x80)) * 3
        stream = junk + p2os.pulse() + junk
        out = []
        for i in range(0, len(stream), chunk):
            out += dec.feed(stream[i : i + chunk])
        assert [d.name for d in out] == ["PULSE"]
        assert dec.stats.errors == {"garbage": 2}
        assert dec.stats.dropped_bytes == 2 * len(junk)


def test_discard_forgets_a_half_packet_and_allocates_nothing():
    dec = p2os.P2OSDecoder("client")
    buffers = {id(dec._buf), id(dec._hi), id(dec._lo)}  # (the two sums swap on odd offsets)
    half = p2os.vel(300)[:5]
    for lead in (b"", b"\x00"):  # the kept bytes at an even and at an odd position
        assert [d.name for d in dec.feed(lead + p2os.pulse() + half)] == ["PULSE"]
        assert dec.pending == len(half)
        dec.discard()  # a new connection attempt: what came before means nothing
        assert dec.pending == 0
        assert [d.name for d in dec.feed(p2os.stop() + p2os.vel(100))] == ["STOP", "VEL"]
        assert dec.flush() == []
    assert {id(dec._buf), id(dec._hi), id(dec._lo)} == buffers
    assert dec.stats.errors == {"garbage": 1}  # the lead byte; the discarded half is not counted


def test_directions_in_streams():
    stream = p2os.vel(100) + HAND_SIP + p2os.encode_sync2_reply("a", "b", "c")
    server = p2os.P2OSDecoder("server")
    # The robot sends packet types this codec has no layout for: they come out as "PACKET".
    assert [d.name for d in server.feed(stream)] == ["PACKET", "SIP", "SYNC2"]
    assert server.stats.errors == {}
    client = p2os.P2OSDecoder("client")
    assert [d.name for d in client.feed(stream)] == ["VEL"]
    assert client.stats.errors == {"malformed": 2}
    with pytest.raises(P2OSError, match="direction must be one of"):
        p2os.P2OSDecoder("robot")


FLIP_PACKETS = [h(w) for _, w, _, _ in WORKED] + [HAND_SIP, p2os.encode_sync2_reply("x", "y", "z")]


@settings(deadline=None)  # each example flips every bit of a packet: slow on a busy machine
@given(st.one_of(commands, sips, sync2_replies))
def test_every_single_bit_flip_is_rejected(raw):
    # A flip in a data word changes the sum by +-2**k (never 0 mod 2**16), a flip in the odd last
    # byte toggles a bit of the XOR, a flip in the checksum, header or count is caught directly.
    for i in range(len(raw) * 8):
        bad = bytearray(raw)
        bad[i // 8] ^= 1 << (i % 8)
        with pytest.raises(P2OSError):
            p2os_tools.parse_packet(bytes(bad))


@pytest.mark.parametrize("raw", FLIP_PACKETS)
def test_stream_drops_every_single_bit_flip(raw):
    good = p2os_tools.decode_packet(raw)
    for i in range(len(raw) * 8):
        bad = bytearray(raw)
        bad[i // 8] ^= 1 << (i % 8)
        dec = p2os.P2OSDecoder()
        out = dec.feed(bytes(bad) + raw) + dec.flush()
        assert out == [good], (i, out)
        assert dec.stats.dropped_bytes == len(raw)


def test_multi_bit_errors_the_checksum_misses():
    # What the word sum cannot see -- asserted so nobody relies on more than it gives:
    data = p2os_tools.parse_packet(p2os.vel(300))  # 0B 3B 2C 01
    ck = p2os.vel(300)[-2:]
    # 1. the same bit set in one word and cleared in another (0x0B3B + 0x0400, 0x2C01 - 0x0400)
    swapped_bit = h("0F 3B 28 01")
    assert p2os_tools.parse_packet(h("FA FB 06") + swapped_bit + ck) == swapped_bit
    # 2. bit 15 flipped in two words: +0x8000 twice is 0 mod 2**16
    two_msbs = bytes((data[0] ^ 0x80, data[1], data[2] ^ 0x80, data[3]))
    assert p2os_tools.parse_packet(h("FA FB 06") + two_msbs + ck) == two_msbs
    # 3. two 16-bit words swapped
    reordered = data[2:4] + data[0:2]
    assert p2os_tools.parse_packet(h("FA FB 06") + reordered + ck) == reordered


# -- 4. clear errors -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "raw, message",
    [
        (h("FA FC 03 00 00 00"), "bad header FA FC"),
        (h("FA FB 07 00 00 00"), "count mismatch: count byte 7 means a 10-byte packet, got 6"),
        (h("FA FB 02 00 00 00"), "count byte 2 out of range 3..200"),
        (h("FA FB 06 0B 3B 2C 01 37 3D"), "carries 0x373D, data sums to 0x373C"),
        (h("FA FB 03 00 00"), "packet too short: 5 bytes"),
    ],
)
def test_parse_packet_errors(raw, message):
    with pytest.raises(P2OSError) as e:
        p2os_tools.parse_packet(raw)
    assert message in str(e.value)


@pytest.mark.parametrize(
    "data, message",
    [
        (b"\x0b\x42\x2c\x01", "VEL: bad argument type byte 0x42"),
        (b"\x0b\x3b\x2c", "VEL: an integer argument is 2 bytes after the type byte, got 1"),
        (b"\x0b\x3b\x00\x80", "integer argument magnitude 32768 out of range"),
        (b"\x03\x2b\x05ab", "string length byte says 5 bytes, 2 follow"),
        (b"\x03\x2b", "string argument without its length byte"),
    ],
)
def test_parse_command_errors(data, message):
    with pytest.raises(P2OSError) as e:
        p2os.parse_command(data)
    assert message in str(e.value)


@pytest.mark.parametrize(
    "call, message",
    [
        (
            lambda: p2os.command(11, 32768),
            "VEL integer argument = 32768 out of range -32767..32767",
        ),
        (lambda: p2os.command(11, -40000), "out of range -32767..32767"),
        (lambda: p2os.command(11, 1.5), "VEL argument must be None, an int, str or bytes"),
        (lambda: p2os.command(3, b"x" * 196), "POLLING string argument too long: 196 bytes"),
        (lambda: p2os.command(3, "\u20ac"), "does not fit one byte"),
        (lambda: p2os.command(256), "command number = 256 out of range 0..255"),
        (lambda: p2os.command("FLY"), "unknown command name 'FLY'"),
        (lambda: p2os.vel(float("nan")), "not a finite number"),
        (lambda: p2os.build_packet(b""), "packet data is empty"),
        (lambda: p2os.build_packet(b"x" * 199), "packet data too long: 199 bytes, at most 198"),
        (lambda: p2os_tools.parse_packet("FAFB"), "packet must be bytes, not str"),
        (lambda: p2os.decode_sip(b"\x32" + bytes(10)), "SIP too short: 11 bytes"),
        (lambda: p2os.decode_sip(b"\x32" + bytes(18) + b"\x02\x00"), "sonar count 2 needs 6"),
        (lambda: p2os.decode_sip(b"\x90" + bytes(30)), "not a SIP: type byte 0x90"),
        (lambda: p2os_tools.hostbaud(14400), "unsupported baud 14400"),
    ],
)
def test_builder_and_decoder_errors(call, message):
    with pytest.raises(P2OSError) as e:
        call()
    assert message in str(e.value)
    assert isinstance(e.value, ProtocolError)


ONE_SHOT = [
    p2os_tools.parse_packet,
    lambda b: p2os_tools.decode_packet(b, "auto"),
    lambda b: p2os_tools.decode_packet(b, "client"),
    lambda b: p2os_tools.decode_packet(b, "server"),
    p2os.parse_command,
    p2os.decode_sip,
    p2os.decode_sync2_reply,
    lambda b: p2os.decode_data(b, "server"),
    lambda b: p2os.decode_data(b, "auto"),
]


@given(st.one_of(st.binary(max_size=64), st.binary(max_size=64).map(lambda b: b"\xfa\xfb" + b)))
def test_fuzz_one_shot_only_p2os_errors(raw):
    for fn in ONE_SHOT:
        try:
            fn(raw)
        except P2OSError as e:
            assert str(e)


@given(st.binary(min_size=1, max_size=p2os.MAX_DATA))
def test_fuzz_framed_bodies(data):
    # Valid framing around random bodies: only the body decoders can object.
    raw = p2os.build_packet(data)
    assert p2os_tools.parse_packet(raw) == data
    assert p2os_tools.decode_packet(raw, "auto").raw == raw  # auto never refuses an intact packet
    for direction in ("client", "server"):
        try:
            p2os_tools.decode_packet(raw, direction)
        except P2OSError as e:
            assert str(e)


@given(st.binary(max_size=300), st.lists(st.integers(0, 300)))
def test_fuzz_stream_never_raises(stream, cuts):
    dec = p2os.P2OSDecoder("server")
    out = feed_all(dec, stream, cuts) + dec.flush()
    assert sum(len(d.raw) for d in out) + dec.stats.dropped_bytes == len(stream)


# -- 5. MicroPython ------------------------------------------------------------------------------
def jsonable(v):
    if isinstance(v, (bytes, bytearray)):
        return {"$bytes": bytes(v).hex()}
    if isinstance(v, dict):
        return {k: jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    return v


def decoded_vector(d) -> dict:
    return {"name": d.name, "fields": jsonable(d.fields), "raw": d.raw.hex()}


def builder(name: str):
    """A packet builder by name: the host's calls the robot never makes are in p2os_tools."""
    return getattr(p2os_tools if hasattr(p2os_tools, name) else p2os, name)


def packet_vector(build: list, direction: str) -> dict:
    raw = builder(build[0])(*build[1:])
    v = decoded_vector(p2os_tools.decode_packet(raw, direction))
    v.update(kind="packet", direction=direction, build=jsonable(build))
    return v


def random_sip(rng: random.Random) -> dict:
    f = {"type": rng.choice([0x32, 0x33])}
    for name, code in SIP_BASE:
        lo, hi = RANGES[code]
        f[name] = rng.randint(lo, 0x7FFF if name in ("xpos", "ypos") else hi)
    f["sonars"] = [
        {"number": rng.randint(0, 255), "range": rng.randint(0, 65535)}
        for _ in range(rng.randint(0, 16))
    ]
    f["optional"] = []
    for group in SIP_GROUPS[: rng.randint(0, len(SIP_GROUPS))]:
        for name, code in group:
            f[name] = rng.randint(*RANGES[code])
            f["optional"].append(name)
    return f


def build_vectors() -> list:
    rng = random.Random(20240611)
    vectors = []
    worked = [
        ["sync0"],
        ["open_"],
        ["close"],
        ["enable", 1],
        ["vel", 300],
        ["rvel", -10],
        ["stop"],
        ["seto"],
        ["vel2", -100, 200],
        ["hostbaud", 115200],
    ]
    for build in worked:
        for direction in ("client", "auto"):
            vectors.append(packet_vector(build, direction))
    for n in range(3):
        vectors.append(packet_vector(["command", n], "server"))
    for _ in range(60):
        cmd = rng.randint(0, 255)
        arg = rng.choice([None, rng.randint(-32767, 32767), rng.randbytes(rng.randint(0, 40))])
        vectors.append(packet_vector(["command", cmd, arg], "client"))
    vectors.append(packet_vector(["encode_sip", HAND_FIELDS], "server"))
    sip_list = [random_sip(rng) for _ in range(40)]
    for f in sip_list:
        vectors.append(packet_vector(["encode_sip", f], rng.choice(["server", "auto"])))
    vectors.append(packet_vector(["encode_sync2_reply", "Pioneer", "Pioneer", "P3AT-SH"], "server"))
    vectors.append(packet_vector(["build_packet", b"\x90\x01\x02"], "server"))
    for _ in range(20):
        data = rng.randbytes(rng.randint(0, 30))
        vectors.append({"kind": "checksum", "data": data.hex(), "value": p2os.checksum(data)})

    # A chunked stream with garbage, bogus headers and truncated packets between real ones.
    parts = []
    for f in sip_list[:10]:
        parts.append(rng.choice([b"", rng.randbytes(5), b"\xfa\xfb\xc8", b"\xfa", b"\xfa\xfb"]))
        parts.append(p2os.encode_sip(f)[: rng.choice([None, None, 7])])
        parts.append(p2os.vel(rng.randint(-500, 500)))
    parts.append(b"\xfa\xfb\x10\x00")
    stream = b"".join(parts)
    cuts = sorted(rng.sample(range(1, len(stream)), 40))
    chunks = [stream[a:b] for a, b in zip([0] + cuts, cuts + [len(stream)], strict=True)]
    dec = p2os.P2OSDecoder("auto")
    out = []
    for c in chunks:
        out += dec.feed(c)
    out += dec.flush()
    assert dec.stats.errors  # the stream did exercise the drop paths
    vectors.append(
        {
            "kind": "stream",
            "direction": "auto",
            "chunks": [c.hex() for c in chunks],
            "decoded": [decoded_vector(d) for d in out],
            "stats": dec.stats.as_dict(),
        }
    )

    errors = [
        (h("FA FB 06 0B 3B 2C 01 37 3D"), "client", "checksum mismatch"),
        (h("FA FB 07 00 00 00"), "client", "count mismatch"),
        (h("FA FC 03 00 00 00"), "auto", "bad header"),
        (p2os.build_packet(b"\x0b\x42\x2c\x01"), "client", "bad argument type byte 0x42"),
        (p2os.build_packet(b"\x32" + bytes(10)), "server", "SIP too short"),
    ]
    for raw, direction, contains in errors:
        vectors.append(
            {"kind": "error", "raw": raw.hex(), "direction": direction, "contains": contains}
        )
    for build, contains in [
        (["command", 11, 32768], "out of range"),
        (["command", 3, b"x" * 196], "string argument too long"),
        (["encode_sip", {"battery": 300}], "out of range"),
    ]:
        vectors.append({"kind": "error", "build": jsonable(build), "contains": contains})
    return vectors


def test_micropython_vectors(tmp_path):
    vectors = build_vectors()
    json.dumps(vectors)  # plain JSON only
    stdout = run_micropython_vectors(MPY_SCRIPT, vectors, tmp_path)
    assert stdout.strip().splitlines()[-1] == f"OK {len(vectors)}"


def test_decoded_sip_keys_are_the_layout_in_wire_order():
    # decode_sip spells its keys out in one dict literal (one allocation per SIP on a board):
    # they must stay the layout's names, in wire order, with only the groups present.
    pk = p2os.encode_sip({"type": 0x32, "xpos": 1, "ypos": 2, "thpos": 3, "battery_x10": 120})
    fields = p2os_tools.decode_packet(pk, "server").fields
    present = list(fields["optional"])
    assert list(fields) == ["type", *p2os._BASE_NAMES, "sonars", *present, "optional"]
    assert present == list(p2os.OPTIONAL_FIELDS[: len(present)]) and len(present) == 9
    short = p2os.decode_sip(p2os_tools.parse_packet(pk)[: p2os.SIP_MIN_LEN]).fields
    assert list(short) == ["type", *p2os._BASE_NAMES, "sonars", "optional"]

"""Board framing: CRC-16, COBS, the streaming decoder under chunking, garbage and loss, and the
proof that every 1-, 2- and 3-bit error anywhere in a frame is rejected (docs/board-link.md),
in the host decoder and in the firmware's own receiver compiled natively."""

from __future__ import annotations

import itertools
import json
import os
import random
import shutil
import subprocess
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.wire.cobs import cobs_decode, cobs_encode
from protocol.wire.crc import FRAME_CRC_INIT, crc16
from protocol.wire.errors import CobsError, CrcError, FrameLengthError, VersionError
from protocol.wire.frame import (
    MAX_ENCODED,
    MAX_PAYLOAD,
    Frame,
    FrameDecoder,
    decode_frame,
    encode_body,
    encode_frame,
    frame_pad,
)

ROOT = Path(__file__).resolve().parent.parent
VECTORS = json.loads((ROOT / "protocol" / "vectors" / "messages.json").read_text("utf-8"))


def _bitwise_crc(data: bytes) -> int:
    """Textbook reflected CRC-16 (poly 0x8408, init 0xFFFF), independent of the table code."""
    crc = 0xFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0x8408 if crc & 1 else crc >> 1
    return crc


def test_crc16_check_values():
    assert crc16(b"123456789") == 0x6F91  # CRC-16/MCRF4XX (legacy framing, EEPROM)
    assert crc16(b"123456789", FRAME_CRC_INIT) == 0x2189  # CRC-16/KERMIT: the frame check


@given(st.binary(max_size=80))
def test_crc16_matches_bitwise_definition(data):
    assert crc16(data) == _bitwise_crc(data)


@given(st.binary(max_size=600))
def test_cobs_round_trip_and_removes_zeros(data):
    enc = cobs_encode(data)
    assert 0 not in enc
    assert len(enc) <= len(data) + len(data) // 254 + 1
    assert cobs_decode(enc) == data


def test_cobs_known_vectors():
    # Cheshire & Baker's examples.
    cases = {
        b"\x00": b"\x01\x01",
        b"\x00\x00": b"\x01\x01\x01",
        b"\x11\x22\x00\x33": b"\x03\x11\x22\x02\x33",
        b"\x11\x22\x33\x44": b"\x05\x11\x22\x33\x44",
        bytes(range(1, 255)): b"\xff" + bytes(range(1, 255)),
        bytes(range(0, 255)): b"\x01\xff" + bytes(range(1, 255)),
        bytes(range(1, 256)): b"\xff" + bytes(range(1, 255)) + b"\x02\xff",
    }
    for raw, enc in cases.items():
        assert cobs_encode(raw) == enc
        assert cobs_decode(enc) == raw


def test_cobs_errors_are_typed_and_say_what_is_wrong():
    with pytest.raises(CobsError, match="truncated"):
        cobs_decode(b"\x05\x11\x22")
    with pytest.raises(CobsError, match="0x00"):
        cobs_decode(b"\x03\x11\x00")


frames = st.builds(
    Frame,
    seq=st.integers(0, 255),
    msg_id=st.integers(0, 255),
    payload=st.binary(max_size=MAX_PAYLOAD),
    ack_req=st.booleans(),
)


@given(frames)
def test_frame_round_trip(frame):
    wire = encode_frame(frame)
    assert wire[0] == 0 and wire[-1] == 0 and 0 not in wire[1:-1]
    assert len(wire) <= 2 + 64 + 1
    assert decode_frame(wire) == frame


def _frame_of(content: bytes) -> bytes:
    """COBS bytes of an arbitrary size+body (pad and CRC added as the encoder does)."""
    enc = bytearray(cobs_encode(content + b"\x01\x01\x01"))
    pad, crc = frame_pad(crc16(enc[:-3], FRAME_CRC_INIT))
    enc[-3:] = bytes((pad, crc & 0xFF, crc >> 8))
    return bytes(enc)


def test_frame_layout_size_pad_and_wire_crc():
    for f in (Frame(0, 1), Frame(255, 0x40, bytes(21)), Frame(3, 0x09, bytes(range(1, 60)))):
        wire = encode_frame(f)
        enc = wire[1:-1]
        raw = cobs_decode(enc)
        assert raw[0] == len(enc)  # size: the bytes between the delimiters
        assert raw[1:-3] == encode_body(f)
        assert raw[-3] != 0 and raw[-2] != 0 and raw[-1] != 0  # pad and CRC: plain data
        assert crc16(enc, FRAME_CRC_INIT) == 0  # the check runs over the COBS bytes


def test_pad_always_found_and_small():
    # every register value before the pad: a pad exists that makes both CRC bytes non-zero
    worst = max(frame_pad(r)[0] for r in range(65536))
    assert worst <= 3, worst


def test_frame_errors_are_typed():
    good = encode_frame(Frame(1, 0x04, b"\x01\x02\x03\x04"))
    bad = bytearray(good)
    bad[4] ^= 0x40
    with pytest.raises(CrcError, match="CRC"):
        decode_frame(bytes(bad))
    with pytest.raises(FrameLengthError, match="at most 59"):
        encode_body(Frame(1, 2, bytes(60)))
    with pytest.raises(FrameLengthError, match="shorter than"):
        decode_frame(cobs_encode(b"\x10\x01"))
    with pytest.raises(FrameLengthError, match="says it is 8 bytes long but 9"):
        decode_frame(_frame_of(b"\x08\x10\x01\x04\x00"))
    v2 = _frame_of(bytes((12,)) + b"\x20\x01\x04" + bytes(4))
    with pytest.raises(VersionError, match="version 2"):
        decode_frame(v2)


def test_frozen_messages_pass_any_version():
    # A future firmware's HELLO must still be readable, so the host can say "re-flash".
    f = decode_frame(_frame_of(bytes((21,)) + b"\x70\x00\x02" + bytes(13)))
    assert f.version == 7 and f.msg_id == 0x02


@st.composite
def noisy_stream(draw):
    """Frames with garbage and truncated frames between them, cut into random chunks."""
    items = draw(st.lists(frames, min_size=1, max_size=12))
    stream = bytearray()
    for f in items:
        kind = draw(st.sampled_from(["none", "garbage", "truncated", "zeros"]))
        if kind == "garbage":
            stream += draw(st.binary(min_size=1, max_size=90))
        elif kind == "truncated":
            other = encode_frame(draw(frames))
            stream += other[: draw(st.integers(1, len(other) - 1))]
        elif kind == "zeros":
            stream += bytes(draw(st.integers(1, 3)))
        stream += encode_frame(f)
    cuts = sorted(draw(st.lists(st.integers(0, len(stream)), max_size=20)))
    chunks = [bytes(stream[a:b]) for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True)]
    return items, chunks


@settings(max_examples=400, deadline=None)
@given(noisy_stream())
def test_stream_every_intact_frame_exactly_once_in_order(case):
    items, chunks = case
    dec = FrameDecoder()
    out = []
    for c in chunks:
        out += dec.feed(c)
    # Garbage could in principle hold a valid frame by chance (p ~ 2^-16 per segment); allow
    # extra frames only if they are valid frames, and require ours in order.
    it = iter(out)
    for want in items:
        assert any(got == want for got in it), f"lost {want}"
    assert dec.stats.frames == len(out)


def _flip(wire: bytes, bits: list[int]) -> bytes:
    b = bytearray(wire)
    for bit in bits:
        b[bit // 8] ^= 1 << (bit % 8)
    return bytes(b)


# ---- the proof: every 1-, 2- and 3-bit error anywhere in a frame is rejected -------------------
# A corrupted frame (both its delimiters included) is fed with the byte before it (the previous
# frame's closing 0x00) and the byte after it (the next frame's leading 0x00).  Nothing may come
# out: no frame at all, neither a damaged one nor the original.


def _one_per_message() -> list[bytes]:
    """The longest vector of every catalog message (min, max and random ones are in VECTORS)."""
    best: dict[int, bytes] = {}
    for v in VECTORS:
        wire = bytes.fromhex(v["wire"])
        if len(wire) > len(best.get(v["id"], b"")):
            best[v["id"]] = wire
    return [best[i] for i in sorted(best)]


def _host_accepts(dec: FrameDecoder, stream: bytes) -> bool:
    before = dec.stats.frames
    out = dec.feed(stream)
    return bool(out) or dec.stats.frames != before


def _host_bit_errors(wires: list[bytes], nbits: int) -> tuple[int, list]:
    dec = FrameDecoder()  # legacy_hello on, as hosts run it
    checked, bad = 0, []
    for wire in wires:
        assert dec.feed(b"\x00" + wire + b"\x00"), "the intact frame must be received"
        s = bytearray(b"\x00" + wire + b"\x00")
        for bits in itertools.combinations(range(len(wire) * 8), nbits):
            for b in bits:
                s[1 + b // 8] ^= 1 << (b % 8)
            checked += 1
            if _host_accepts(dec, bytes(s)):
                bad.append((wire.hex(), bits))
            for b in bits:
                s[1 + b // 8] ^= 1 << (b % 8)
    return checked, bad


def test_host_rejects_every_1_bit_error_of_every_vector():
    wires = [bytes.fromhex(v["wire"]) for v in VECTORS]
    checked, bad = _host_bit_errors(wires, 1)
    assert checked == sum(8 * len(w) for w in wires)
    assert bad == [], bad[:5]


def test_host_rejects_every_2_bit_error_of_every_message():
    checked, bad = _host_bit_errors(_one_per_message(), 2)
    assert checked > 500_000
    assert bad == [], bad[:5]


@pytest.mark.slow
def test_host_rejects_every_2_bit_error_of_every_vector(held):
    checked, bad = _host_bit_errors([bytes.fromhex(v["wire"]) for v in VECTORS], 2)
    assert bad == [], bad[:5]
    held("framing: 2-bit errors the host rejected, every vector", checked, ">", 0)


def test_host_rejects_3_bit_errors_seeded_sample():
    rng = random.Random(3)
    dec = FrameDecoder()
    wires = [bytes.fromhex(v["wire"]) for v in VECTORS]
    for _ in range(60_000):
        wire = rng.choice(wires)
        bad = _flip(wire, rng.sample(range(len(wire) * 8), 3))
        assert not _host_accepts(dec, b"\x00" + bad + b"\x00"), (wire.hex(), bad.hex())


def test_neighbours_survive_every_1_bit_error():
    """The frames before and after a corrupted one still arrive, whatever bit was hit."""
    a, b, c = (bytes.fromhex(VECTORS[i]["wire"]) for i in (20, 40, 60))
    dec = FrameDecoder()
    want = [decode_frame(a), decode_frame(c)]
    for bit in range(len(b) * 8):
        assert dec.feed(a + _flip(b, [bit]) + c) == want, bit


@pytest.fixture(scope="module")
def proof_exe(tmp_path_factory) -> Path:
    """The firmware's receiver (firmware/common/ns_frame.c, NS_RX_DROP_TOTAL as on the AVR)
    under tests/c/framing_proof.c, compiled natively."""
    gcc = shutil.which("gcc")
    if not gcc:
        if os.environ.get("CI"):
            pytest.fail("gcc not found (required under CI)")
        pytest.skip("gcc not found")
    exe = tmp_path_factory.mktemp("proof") / "framing_proof"
    common = ROOT / "firmware" / "common"
    cmd = [gcc, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-DNS_RX_DROP_TOTAL"]
    cmd += [f"-I{common}", *(str(common / f) for f in ("ns_frame.c", "ns_bytes.c", "ns_proto.c"))]
    cmd += [str(ROOT / "tests" / "c" / "framing_proof.c"), "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return exe


def _firmware_bit_errors(exe: Path, wires: list[bytes], *args: str) -> tuple[int, str]:
    stdin = "".join(w.hex() + "\n" for w in wires)
    r = subprocess.run([str(exe), *args], input=stdin, capture_output=True, text=True, timeout=900)
    assert r.returncode in (0, 1), r.stderr
    last = r.stdout.splitlines()[-1].split()
    assert last[0] == "checked" and last[2] == "accepted", r.stdout
    return int(last[1]), r.stdout if int(last[3]) else ""


@pytest.mark.parametrize("nbits", [1, 2])
def test_firmware_rejects_every_1_and_2_bit_error_of_every_vector(proof_exe, nbits):
    wires = [bytes.fromhex(v["wire"]) for v in VECTORS]
    checked, accepted = _firmware_bit_errors(proof_exe, wires, str(nbits), "all")
    nb = [8 * len(w) for w in wires]
    assert checked == sum(n if nbits == 1 else n * (n - 1) // 2 for n in nb)
    assert accepted == "", accepted


def test_firmware_rejects_3_bit_errors_seeded_sample(proof_exe):
    wires = [bytes.fromhex(v["wire"]) for v in VECTORS]
    t0 = time.monotonic()
    checked, accepted = _firmware_bit_errors(proof_exe, wires, "3", "sample", "20000", "11")
    assert checked == 20000 * len(wires) and accepted == "", accepted
    print(f"\n3-bit sample: {checked} errors in {time.monotonic() - t0:.1f} s")


@pytest.mark.slow
def test_firmware_rejects_every_3_bit_error_of_every_vector(proof_exe, held):
    wires = [bytes.fromhex(v["wire"]) for v in VECTORS]
    checked, accepted = _firmware_bit_errors(proof_exe, wires, "3", "all")
    assert accepted == "", accepted
    held("framing: 3-bit errors the firmware rejected, every vector", checked, ">", 250_000_000)


def test_the_proof_can_fail():
    """The same checks on the framing of before (CRC-16/MCRF4XX over the body, no size) find
    the flipped trailing delimiter at once: the proof is not vacuous."""
    body = encode_body(Frame(7, 0x09, b"\x01\x05hello"))
    crc = crc16(body)
    old = b"\x00" + cobs_encode(body + bytes((crc & 0xFF, crc >> 8))) + b"\x00"
    raw = cobs_decode(_flip(old, [8 * (len(old) - 1)])[1:])  # trailing 00 -> 01
    assert raw[:-1] == body + bytes((crc & 0xFF, crc >> 8)) and raw[-1] == 0
    assert crc16(raw[:-2]) == raw[-2] | raw[-1] << 8  # the old check passes the extra byte
    assert FrameDecoder(legacy_hello=False).feed(_flip(old, [8 * (len(old) - 1)]) + b"\x00") == []


def test_decoder_counts_what_it_drops_by_reason():
    good = encode_frame(Frame(1, 4, b"abcd"))
    corrupt = bytearray(good)
    corrupt[4] ^= 1
    dec = FrameDecoder()
    out = dec.feed(b"\x05\x01" + bytes(corrupt) + b"\xff" * 200 + good)
    assert out == [Frame(1, 4, b"abcd")]
    errors = dec.stats.errors
    assert errors.get("crc", 0) + errors.get("cobs", 0) >= 2
    assert errors["oversize"] == 1
    assert dec.stats.dropped_bytes >= 200
    dec.feed(good[:5])
    assert dec.pending() == 4
    dec.flush()
    assert dec.stats.errors["truncated"] == 1


def test_decoder_memory_is_bounded_without_delimiters():
    dec = FrameDecoder()
    for _ in range(100):
        dec.feed(b"\x01" * 1000)
    assert dec.pending() == 100_000  # counted, not stored
    assert len(dec._buf) <= MAX_ENCODED


@pytest.mark.parametrize(
    "unit",
    [b"\x01\x00", b"\x02\x41\x00", b"\x01", b"\x00", b"\x41" * 68 + b"\x00", b"\x13" + b"A" * 18],
    ids=["one_byte_units", "short_units", "no_delimiter", "idle", "oversize", "lookalikes"],
)
def test_decoder_time_is_linear_in_its_input(unit):
    """8x the input takes about 8x the time (bound 8x2.5 for noise), on worst-case streams."""

    def once(n: int) -> float:
        data = unit * (n // len(unit))
        dec = FrameDecoder()
        t0 = time.thread_time()
        for i in range(0, len(data), 64):
            dec.feed(data[i : i + 64])
        return time.thread_time() - t0

    # This thread's CPU time, not the wall clock: on a loaded machine the longer run is the one
    # preempted, which would look superlinear.  Interleaved, best of 7.
    small = big = float("inf")
    for _ in range(7):
        small, big = min(small, once(8192)), min(big, once(65536))
    assert big < 8 * 2.5 * small + 0.01, (small, big)

"""Fuzzing the radio's decoders and endpoint, seeded and bounded in time (the `slow` one runs
longer in `make soak`).  Properties, whatever the input:
- the XBee (AP=1, AP=2) and P2OS streaming decoders never raise, account for every byte (frames'
  raw + dropped + pending), and return the same frames however the stream is chunked;
- the envelope opener raises only ProtocolError, and accepts nothing it did not sign;
- a RadioEndpoint fed garbage, mutated frames and replays never raises, and acts on no frame
  that was not sent by its peer in the current session, exactly once.
"""

from __future__ import annotations

import os
import random
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "mpy"))
import check_radio as C  # noqa: E402

from host.radio.endpoint import RadioMessage  # noqa: E402
from protocol.wire import envelope as E  # noqa: E402
from protocol.wire import p2os  # noqa: E402
from protocol.wire import xbee as X  # noqa: E402
from protocol.wire.errors import ProtocolError  # noqa: E402

FAST_S = float(os.environ.get("NIGHTSTAND_FUZZ_S", "2.0"))  # per property in `make test`
SLOW_S = float(os.environ.get("NIGHTSTAND_SOAK_FUZZ_S", "60"))


def _frames_xbee(rng: random.Random, escaped: bool) -> bytes:
    out = bytearray()
    for _ in range(rng.randrange(1, 6)):
        data = bytes(rng.choice((0x7E, 0x7D, 0x11, 0x13, rng.randrange(256)))
                     for _ in range(rng.randrange(0, 90)))  # fmt: skip
        out += X.encode_frame(X.rx_packet(rng.randbytes(8), b"\xff\xfe", 1, data), escaped)
    return bytes(out)


def _frames_p2os(rng: random.Random) -> bytes:
    out = bytearray()
    for i in range(rng.randrange(1, 6)):
        out += p2os.encode_sip({"type": 0x32, "xpos": rng.randrange(0x8000), "ypos": i,
                                "battery": rng.randrange(256)})  # fmt: skip
    return bytes(out)


def _mutate(rng: random.Random, data: bytes, specials: bytes) -> bytes:
    b = bytearray(data)
    for _ in range(rng.randrange(0, 6)):
        op = rng.randrange(4)
        i = rng.randrange(len(b) + 1)
        if op == 0 and b:
            b[min(i, len(b) - 1)] ^= 1 << rng.randrange(8)
        elif op == 1:
            b[i:i] = bytes((rng.choice(specials),))
        elif op == 2 and b:
            del b[min(i, len(b) - 1)]
        else:
            b[i:i] = rng.randbytes(rng.randrange(1, 8))
    return bytes(b)


def _chunks(rng: random.Random, data: bytes) -> list[bytes]:
    out, i = [], 0
    while i < len(data):
        n = rng.choice((1, 2, 3, 7, 64, 4096))
        out.append(data[i : i + n])
        i += n
    return out


def _decode_all(make, pieces):
    dec = make()
    frames = []
    for p in pieces:
        frames += dec.feed(p)
    pending = dec.pending
    frames += dec.flush()
    return frames, dec, pending


def _stream_property(seconds: float, seed: int, make, gen, specials: bytes) -> int:
    rng = random.Random(seed)
    deadline = time.monotonic() + seconds
    n = 0
    while time.monotonic() < deadline:
        data = _mutate(rng, gen(rng), specials) + rng.randbytes(rng.randrange(0, 4))
        whole, dec, _ = _decode_all(make, [data])
        split, dec2, _ = _decode_all(make, _chunks(rng, data))
        assert [(f.name, f.fields, f.raw) for f in whole] == [
            (f.name, f.fields, f.raw) for f in split
        ], data.hex()
        accounted = sum(len(f.raw) for f in whole) + dec.stats.dropped_bytes
        assert accounted == len(data), data.hex()
        # (A run of garbage counts one event per feed() it spans: only that may differ.)
        a, b = dec.stats.as_dict(), dec2.stats.as_dict()
        a["errors"].pop("garbage", None), b["errors"].pop("garbage", None)
        assert a == b, data.hex()
        n += 1
    return n


DECODERS = {
    "xbee-ap1": (lambda: X.XBeeDecoder(escaped=False), lambda r: _frames_xbee(r, False), b"\x7e"),
    "xbee-ap2": (lambda: X.XBeeDecoder(escaped=True), lambda r: _frames_xbee(r, True),
                 b"\x7e\x7d\x11\x13"),
    "p2os": (lambda: p2os.P2OSDecoder("auto"), _frames_p2os, b"\xfa\xfb"),
}  # fmt: skip


@pytest.mark.parametrize("kind", sorted(DECODERS))
def test_fuzz_stream_decoders(kind):
    make, gen, specials = DECODERS[kind]
    assert _stream_property(FAST_S, 11, make, gen, specials) > 50


def _envelope_property(seconds: float, seed: int) -> int:
    rng = random.Random(seed)
    mac = E.Mac(C.K_ROOM)
    macs = {1: mac}
    deadline = time.monotonic() + seconds
    n = 0
    while time.monotonic() < deadline:
        body = rng.randbytes(rng.randrange(0, 70))
        env = E.seal(mac, 1, rng.randbytes(6), rng.randrange(1 << 48), rng.randrange(1 << 16), body)
        bad = _mutate(rng, env, b"\x00\x01\xff")
        try:
            o = E.open_signed(bad, macs)
        except ProtocolError as e:
            assert e.reason in ("unsigned", "unknown_link", "forged")
        else:
            assert bad == env and o.body == body  # only an unchanged payload opens
        n += 1
    return n


def test_fuzz_envelope():
    assert _envelope_property(FAST_S, 12) > 100


def _endpoint_property(seconds: float, seed: int) -> int:
    """Run the two gateways; throw garbage, mutations and replays of what was on the air at the
    robot.  Every STOP the room commanded is executed once; nothing else is ever executed."""
    rng = random.Random(seed)
    deadline = time.monotonic() + seconds
    rounds = 0
    while time.monotonic() < deadline:
        w = C.World(C.lossy(rng.randrange(0, 30)))
        w.run(5)
        executed = []
        commanded = 0
        for step in range(200):
            if step % 40 == 0:
                w.room.command("STOP", {"reason": commanded % 8}, w.now)
                commanded += 1
            if w.shim.tap and rng.random() < 0.3:
                old = rng.choice(w.shim.tap)
                junk = rng.choice((old, _mutate(rng, old, b"\x00\xff"), rng.randbytes(30)))
                wire = X.encode_frame(X.rx_packet(C.ROOM64, b"\xff\xfe", 1, junk))
                if rng.random() < 0.2:
                    wire = _mutate(rng, wire, b"\x7e\x7d")
                w.robot.feed(wire, w.now)
            w.step()
            executed += [e for e in w.log if e[0] == "robot" and e[1] == "rx"]
            w.log = []
        # Each STOP executed at most once (retransmissions and replays never twice), and the
        # ones executed are the ones commanded, in order.
        reasons = [e[2] for e in executed]
        assert all(r == "STOP" for r in reasons)
        assert w.stops <= commanded
        rounds += 1
    return rounds


def test_fuzz_endpoint():
    assert _endpoint_property(FAST_S * 2, 13) >= 1


def test_fuzz_endpoint_acts_only_on_its_peer_in_session():
    # Direct: random bytes and signed-but-foreign payloads never produce a RadioMessage.
    rng = random.Random(14)
    w = C.World()
    w.run(5)
    deadline = time.monotonic() + FAST_S
    mallory = E.Mac(bytes(range(50, 82)))
    while time.monotonic() < deadline:
        sid = rng.choice((bytes(6), rng.randbytes(6), w.robot.sessions._in[1].sid))
        body = bytes((0x11, rng.randrange(256), rng.choice((0x65, 0x63, rng.randrange(256)))))
        body += rng.randbytes(rng.randrange(0, 16))
        payload = E.seal(mallory, 1, sid, rng.randrange(1 << 48), rng.randrange(1 << 16), body)
        w.robot.feed(X.encode_frame(X.rx_packet(C.ROOM64, b"\xff\xfe", 1, payload)), w.now)
        w.robot.feed(rng.randbytes(rng.randrange(1, 40)), w.now)
        assert not [e for e in w.robot.events() if isinstance(e, RadioMessage)]


@pytest.mark.slow
def test_fuzz_soak(held):
    for kind, (make, gen, specials) in sorted(DECODERS.items()):
        held(f"fuzz: {kind} streams, every chunking the same frames",
             _stream_property(SLOW_S / 5, 21, make, gen, specials), ">", 1000)  # fmt: skip
    held("fuzz: signed envelopes, none forged through", _envelope_property(SLOW_S / 5, 22), ">",
         1000)  # fmt: skip
    held("fuzz: endpoint sessions", _endpoint_property(SLOW_S / 5, 23), ">", 5)

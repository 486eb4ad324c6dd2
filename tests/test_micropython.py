"""protocol.wire under the real `micropython` executable, against vectors made on CPython."""

from __future__ import annotations

import hashlib
import hmac
import json
import random
from pathlib import Path

import pytest
from conftest import ROOT, run_micropython, run_micropython_vectors

from protocol.wire import nunchuck
from protocol.wire.frame import Frame, FrameDecoder, encode_body

SCRIPT = Path(__file__).parent / "mpy" / "check_wire.py"


def _streams(rng: random.Random) -> list[dict]:
    shared = json.loads((ROOT / "protocol/vectors/messages.json").read_text())
    out = []
    for _ in range(30):
        data = bytearray()
        for v in rng.sample(shared, 6):
            if rng.random() < 0.4:
                data += bytes(rng.randrange(256) for _ in range(rng.randint(1, 40)))
            data += bytes.fromhex(v["wire"])
        if rng.random() < 0.5:
            data += bytes.fromhex(rng.choice(shared)["wire"])[:-3]  # truncated at the end
        cuts = sorted(rng.sample(range(len(data)), 5))
        chunks = [data[a:b] for a, b in zip([0, *cuts], [*cuts, len(data)], strict=True)]
        dec = FrameDecoder()
        frames = [f for c in chunks for f in dec.feed(c)]
        dec.flush()
        out.append(
            {
                "chunks": [bytes(c).hex() for c in chunks],
                "frames": [[f.seq, f.msg_id, f.payload.hex(), f.ack_req] for f in frames],
                "stats": dec.stats.as_dict(),
            }
        )
    return out


def _envelopes(rng: random.Random) -> list[dict]:
    """Sealed payloads (signature = HMAC-SHA256 by CPython's own hmac module), for MicroPython
    to reproduce byte for byte; key lengths around the 64-byte block included."""
    out = []
    for i in range(40):
        key = rng.randbytes((16, 32, 63, 64, 65, 100)[i % 6])
        body = encode_body(Frame(rng.randrange(256), rng.randrange(256), rng.randbytes(20)))
        link_id, ts, ttl = rng.randrange(256), rng.randrange(2**48), rng.randrange(2**16)
        session = rng.randbytes(6)
        head = bytes([link_id]) + session + ts.to_bytes(6, "little") + ttl.to_bytes(2, "little")
        env = head + body + hmac.new(key, head + body, hashlib.sha256).digest()[:6]
        out.append(
            {"key": key.hex(), "link_id": link_id, "session": session.hex(), "ts": ts,
             "ttl": ttl, "body": body.hex(), "envelope": env.hex()}
        )  # fmt: skip
    return out


def test_protocol_wire_imports_under_micropython():
    proc = run_micropython(ROOT / "tests/mpy/import_check.py")
    assert proc.returncode == 0 and proc.stdout.strip() == "imported", proc.stderr


def test_plain_micropython_import_from_the_repository_root():
    """Exactly what the issue names: no MICROPYPATH, just the repository root as cwd."""
    import subprocess

    from conftest import micropython_exe

    proc = subprocess.run(
        [micropython_exe(), "-c", "import protocol.wire; print(protocol.wire.ProtocolError)"],
        cwd=ROOT, capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    assert proc.returncode == 0 and "ProtocolError" in proc.stdout, proc.stdout + proc.stderr


def test_wire_code_passes_the_shared_vectors_under_micropython(tmp_path):
    rng = random.Random(5)
    shared = json.loads((ROOT / "protocol/vectors/messages.json").read_text())
    raws = [bytes(rng.randrange(256) for _ in range(6)) for _ in range(50)]
    vectors = {
        "messages": shared,
        "streams": _streams(rng),
        "envelopes": _envelopes(rng),
        "nunchuck": [{"raw": r.hex(), "fields": nunchuck.decode_report(r)} for r in raws],
        "link": {"send_times": [0, 25, 75, 175, 375]},
    }
    out = run_micropython_vectors(SCRIPT, vectors, tmp_path)
    n = len(shared) + 30 + 40 + 50 + 1
    assert out.strip().splitlines()[-1] == f"OK {n}"


def test_vectors_are_really_checked(tmp_path):
    """A corrupted vector must make the MicroPython run fail (the check can fail)."""
    shared = json.loads((ROOT / "protocol/vectors/messages.json").read_text())
    shared[3]["payload"] = "00" + shared[3]["payload"]
    vectors = {"messages": shared, "streams": [], "envelopes": [], "nunchuck": [], "link": {}}
    path = tmp_path / "v.json"
    path.write_text(json.dumps(vectors))
    proc = run_micropython(SCRIPT, str(path))
    # MicroPython prints uncaught exceptions on stdout.
    assert proc.returncode != 0 and "AssertionError: encode" in proc.stdout + proc.stderr


LINE_RATE = 115200 // 10  # bytes/s of a 115200-baud 8N1 line


@pytest.mark.realtime  # a rate against the wall clock: run alone (tests/conftest.py)
def test_board_decoder_keeps_up_10x_line_rate_on_worst_case_streams_under_micropython():
    """Throughput of FrameDecoder under the real micropython on hostile streams (one-byte bad
    frames, endless runs without a delimiter, oversize and lookalike frames): at least 10x what
    a 115200-baud line can deliver.  Each figure is the best of 3 runs."""
    proc = run_micropython(ROOT / "tests/mpy/check_frame_speed.py")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.split("\n")
    assert lines[-2] == "OK", proc.stdout
    rates = {name: int(rate) for name, rate, _ in (ln.split() for ln in lines[:-2])}
    print("\n" + "\n".join(f"{k}: {v / 1000:.0f} kB/s = {v / LINE_RATE:.0f}x line rate"
                           for k, v in rates.items()))  # fmt: skip
    assert len(rates) == 8
    slow = {k: v for k, v in rates.items() if v < 10 * LINE_RATE}
    assert not slow, slow

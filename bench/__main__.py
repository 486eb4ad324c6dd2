"""`make bench`: decode throughput of the protocol on CPython and MicroPython.

Each figure is printed next to two baselines measured in the same run: the 115200-baud line rate
(how much faster than the wire the decoder is: the margin a gateway has) and a plain byte loop in
the same interpreter (so a slow or busy machine shows up as a shift of both, not as a regression).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bench import captures, results
from protocol.wire import envelope, p2os, xbee
from protocol.wire import messages as M
from protocol.wire.frame import FrameDecoder, parse_body

ROOT = Path(__file__).resolve().parents[1]
REPS = 5


def best_of(fn: Callable[[], int], reps: int = REPS) -> tuple[float, int]:
    best, result = float("inf"), 0
    for _ in range(reps):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def byte_loop(data: bytes) -> Callable[[], int]:
    def run() -> int:
        s = 0
        for b in data:
            s += b
        return s

    return run


def board_decode(data: bytes) -> Callable[[], int]:
    def run() -> int:
        dec, n = FrameDecoder(), 0
        for i in range(0, len(data), 4096):
            for fr in dec.feed(data[i : i + 4096]):
                M.decode(fr.msg_id, fr.payload)
                n += 1
        return n

    return run


def radio_decode(data: bytes) -> Callable[[], int]:
    def run() -> int:
        dec = xbee.XBeeDecoder(escaped=True)
        macs = {2: envelope.Mac(captures.KEY)}
        n = 0
        for i in range(0, len(data), 4096):
            for d in dec.feed(data[i : i + 4096]):
                f = parse_body(envelope.open_signed(d.fields["data"], macs).body)
                M.decode(f.msg_id, f.payload)
                n += 1
        return n

    return run


def stream_decode(make: Callable[[], Any]) -> Callable[[bytes], Callable[[], int]]:
    def bind(data: bytes) -> Callable[[], int]:
        def run() -> int:
            dec, n = make(), 0
            for i in range(0, len(data), 4096):
                n += len(dec.feed(data[i : i + 4096]))
            return n + len(dec.flush())

        return run

    return bind


WORST_DECODERS = {
    "xbee-ap1": stream_decode(lambda: xbee.XBeeDecoder(escaped=False)),
    "xbee-ap2": stream_decode(lambda: xbee.XBeeDecoder(escaped=True)),
    "xbee-ap2-escapes": stream_decode(lambda: xbee.XBeeDecoder(escaped=True)),
    "p2os": stream_decode(lambda: p2os.P2OSDecoder("auto")),
}


def report_bytes(label: str, nbytes: int, secs: float, loop_secs: float, key: str) -> None:
    """A worst-case stream has no frames: its figure is bytes/s against the line's bytes/s."""
    bps = nbytes / secs
    base = {"line_rate_Bps": captures.LINE_RATE_BPS, "byte_loop_s": loop_secs, "secs": secs}
    results.figure(f"protocol.{key}_kBps", bps / 1000, "kB/s", base, label)
    results.figure(f"protocol.{key}_x_line", bps / captures.LINE_RATE_BPS, "x", base, label)
    print(
        f"{label:<44} {bps / 1000:>10,.0f} kB/s {'':>12} "
        f"{bps / captures.LINE_RATE_BPS:7.1f}x line rate ({captures.LINE_RATE_BPS / 1000:.1f} kB/s)"
        f"  {secs / loop_secs:5.2f}x byte-loop time"
    )


def sip_decode(data: bytes) -> Callable[[], int]:
    def run() -> int:
        dec = p2os.P2OSDecoder("server")
        n = 0
        for i in range(0, len(data), 4096):
            n += len(dec.feed(data[i : i + 4096]))
        return n

    return run


def report(label: str, frames: int, nbytes: int, secs: float, loop_secs: float, key: str) -> None:
    fps = frames / secs
    mbs = nbytes / secs / 1e6
    line_fps = captures.LINE_RATE_BPS / (nbytes / frames)
    base = {"line_rate_fps": line_fps, "byte_loop_s": loop_secs, "secs": secs}
    results.figure(f"protocol.{key}_fps", fps, "frames/s", base, label)
    results.figure(f"protocol.{key}_MBps", mbs, "MB/s", base, label)
    results.figure(f"protocol.{key}_x_line", fps / line_fps, "x", base, label)
    results.figure(f"protocol.{key}_x_loop", secs / loop_secs, "x", base, label)
    print(
        f"{label:<44} {fps:>10,.0f} frames/s {mbs:6.2f} MB/s  "
        f"{fps / line_fps:7.1f}x line rate ({line_fps:,.0f} frames/s)  "
        f"{secs / loop_secs:5.2f}x byte-loop time"
    )


def micropython(
    kind: str, data: bytes, label: str = "MicroPython board LOAD_SAMPLE decode"
) -> None:
    key = "mpy_" + kind.replace("-", "_")
    exe = Path(sys.executable).parent / "micropython"
    with tempfile.NamedTemporaryFile(suffix=".bin", delete=False) as f:
        f.write(data)
    try:
        env = dict(os.environ, MICROPYPATH=f"{ROOT}:.frozen")
        out = subprocess.run(
            [str(exe), str(ROOT / "bench/mpy_decode.py"), kind, f.name, str(REPS)],
            capture_output=True, text=True, timeout=300, env=env, cwd=ROOT, check=True,
        ).stdout.split()  # fmt: skip
    finally:
        os.unlink(f.name)
    frames, nbytes, secs, loop = int(out[0]), int(out[1]), float(out[2]), float(out[3])
    if kind == "board":
        report(label, frames, nbytes, secs, loop, key)
    else:
        report_bytes(label, nbytes, secs, loop, key)


def cli_decode(data: bytes) -> None:
    exe = Path(sys.executable).parent / "nightstand"
    with tempfile.NamedTemporaryFile(suffix=".bin", delete=False) as f:
        f.write(data)
    try:

        def run() -> int:
            out = subprocess.run(
                [str(exe), "proto", "decode", "--link", "board", f.name],
                capture_output=True, check=True, timeout=300,
            ).stdout  # fmt: skip
            return out.count(b"\n") - 1

        secs, frames = best_of(run, 3)
        loop, _ = best_of(byte_loop(data), 3)
    finally:
        os.unlink(f.name)
    report("`nightstand proto decode` (process, JSON out)", frames, len(data), secs, loop,
           "cli_decode")  # fmt: skip


def protocol_bench() -> None:
    n = int(os.environ.get("BENCH_FRAMES", "20000"))
    board = captures.load_samples(n)
    print(f"# {n} frames each; line rate = 115200 baud 8N1 = {captures.LINE_RATE_BPS:,.0f} B/s")
    print(f"# LOAD_SAMPLE frame on the wire: {len(board) // n} bytes")
    results.figure("protocol.load_sample_bytes", len(board) / n, "bytes")
    results.figure("protocol.line_fps", captures.LINE_RATE_BPS / (len(board) / n), "frames/s")
    loop, _ = best_of(byte_loop(board))
    secs, frames = best_of(board_decode(board))
    report("CPython board LOAD_SAMPLE decode", frames, len(board), secs, loop, "board")
    radio = captures.radio_poses(n)
    loop_r, _ = best_of(byte_loop(radio))
    secs, frames = best_of(radio_decode(radio))
    report("CPython XBee AP=2 + verify + ROBOT_POSE", frames, len(radio), secs, loop_r, "radio")
    sip = captures.sips(n)
    loop_s, _ = best_of(byte_loop(sip))
    secs, frames = best_of(sip_decode(sip))
    report("CPython P2OS SIP decode", frames, len(sip), secs, loop_s, "sip")
    micropython("board", board)
    cli_decode(board)
    print("# worst-case streams (resynchronisation: every few bytes a start that fails)")
    for kind, bind in WORST_DECODERS.items():
        data = captures.worst_case(kind)
        loop_w, _ = best_of(byte_loop(data))
        secs, _ = best_of(bind(data))
        report_bytes(f"CPython {kind} worst case", len(data), secs, loop_w,
                     "worst_" + kind.replace("-", "_"))  # fmt: skip
        micropython(kind, data, f"MicroPython {kind} worst case")


def _radio() -> None:
    from bench import radio

    radio.main()


def _pose() -> None:
    from bench import pose

    pose.main()


def _planning() -> None:
    from bench import planning

    planning.main()


def _vision() -> None:
    from bench import vision

    vision.main()


def _mpy_robot() -> None:
    from bench import mpy_robot

    mpy_robot.main()


def _reactor() -> None:
    from bench import reactor

    reactor.main()


def _room_loop() -> None:
    from bench import room_loop

    room_loop.main()


def _mqtt() -> None:
    from bench import mqtt

    mqtt.main()


def _web() -> None:
    from bench import web

    web.main()


def _demo() -> None:
    from bench import demo

    demo.main()


def _record() -> None:
    from bench import record

    record.main()


SECTIONS = {
    "protocol": protocol_bench,
    "radio": _radio,
    "pose": _pose,
    "planning": _planning,
    "vision": _vision,
    "mpy_robot": _mpy_robot,
    "reactor": _reactor,
    "room_loop": _room_loop,
    "mqtt": _mqtt,
    "web": _web,
    "record": _record,
    "demo": _demo,
}


def main(argv: list[str] | None = None) -> int:
    """`python -m bench [SECTION ...]`: every section when none is named."""
    names = (sys.argv[1:] if argv is None else argv) or list(SECTIONS)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        print(f"unknown bench section {unknown[0]!r}; one of {', '.join(SECTIONS)}",
              file=sys.stderr)  # fmt: skip
        return 2
    t0 = time.monotonic()
    for name in names:
        print(f"\n## {name}  (load average {os.getloadavg()[0]:.1f})")
        results.started(name)
        SECTIONS[name]()
        results.finished(name)
        path = results.save()  # after each section: a later one failing keeps the earlier
    print(f"\n# {len(names)} sections in {time.monotonic() - t0:.0f} s")
    n = sum(len(f) for f in results.run_figures().values())
    print(f"\n# {n} figures written to {path.relative_to(ROOT)} (`python -m bench.readme` puts "
          "them in the README)")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())

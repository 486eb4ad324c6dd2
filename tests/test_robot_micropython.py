"""The robot core under the real `micropython`, in a 256 KB heap, gives what CPython gives.

The MicroPython run loads the .mpy build (host/robot/mpy_build.py) as a small board would: the
compiler's peak heap is what does not fit in 256 KB when the .py sources are imported.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import pytest
from conftest import ROOT, micropython_exe

from host.robot import mpy_build
from protocol.wire import p2os

SCRIPT = ROOT / "tests/mpy/check_robot.py"
HEAP = "256K"  # an RP2350, or an ESP32 without PSRAM, leaves about this much to MicroPython


@pytest.fixture(scope="module")
def mpy_tree():
    mpy_build.build()
    return mpy_build.DEFAULT_OUT


def _sections(stdout: str) -> dict:
    out: dict = {}
    for line in stdout.splitlines():
        if line.startswith("["):  # mem_info's text lines are not records
            section, record = json.loads(line)
            out.setdefault(section, []).append(record)
    return out


def _micropython(tree, heap: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MICROPYPATH=str(tree))
    return subprocess.run(
        [micropython_exe(), "-X", f"heapsize={heap}", str(SCRIPT)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


def _cpython() -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run(
        [sys.executable, str(SCRIPT)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    return _sections(proc.stdout)


def _same(a, b, where="") -> None:
    if isinstance(a, float) or isinstance(b, float):
        assert isinstance(a, (int, float)) and isinstance(b, (int, float)), (where, a, b)
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9), (where, a, b)
    elif isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), (where, a, b)
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), (where, a, b)
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    else:
        assert a == b, (where, a, b)


@pytest.fixture(scope="module")
def cpy() -> dict:
    return _cpython()


def test_mpy_build_is_what_this_micropython_loads(mpy_tree):
    """mpy-cross's bytecode version is the interpreter's (else every import fails).

    Bytecode-only .mpy files carry the major version; the sub-version matters for native code.
    """
    proc = subprocess.run(
        [micropython_exe(), "-c", "import sys; print(sys.implementation._mpy & 0xff)"],
        capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    want = int(proc.stdout)
    head = (mpy_tree / "host/robot/base.mpy").read_bytes()[:2]
    assert head == b"M" + bytes((want,)), (head, want)
    assert not (mpy_tree / "host/robot/serial_io.mpy").exists()  # CPython-only: not built


def test_robot_core_under_micropython_in_256k_matches_cpython(mpy_tree, cpy):
    proc = _micropython(mpy_tree, HEAP)
    assert proc.returncode == 0, f"micropython -X heapsize={HEAP} failed:\n{proc.stderr[-2000:]}"
    mpy = _sections(proc.stdout)
    mem = mpy.pop("mem")[0]
    assert mem["heap_used"] < 150_000  # what stays allocated: code, modules, the scenarios
    _same(mpy, cpy)
    # And the scenarios really exercised what they are about (not an empty agreement).
    base = cpy["base"]
    rows = [r for r in base if r[0] != "close"]
    assert any(e[0] == "lost" for r in rows for e in r[3])
    assert any(e[0] == "connected" for r in rows for e in r[3])
    odo = [e[1] for r in rows for e in r[3] if e[0] == "odometry"]
    assert odo[0]["y_mm"] == -8 and odo[7]["y_mm"] == 20  # across the 15-bit wrap
    assert odo[0]["x_mm"] == 5 and odo[7]["x_mm"] == -16
    assert odo[0]["theta"] < 0 < odo[7]["theta"]  # across 4095 -> 0
    # halt(): STOP (1d), then VEL 0 (0b 3b 0000) and RVEL 0 (15 3b 0000) in the same write.
    halted = next(r for r in rows if r[2].startswith(p2os.stop().hex()))
    assert halted[2] == (p2os.stop() + p2os.vel(0) + p2os.rvel(0)).hex()
    assert base[-1] == ["close", "fafb031d001dfafb03020002", "closed"]  # STOP, CLOSE
    fusion = cpy["fusion"]
    assert fusion[-1][1]["rejected"] == {"jump": 1}
    final = fusion[-2]
    assert math.dist(final[2][:2], final[4][:2]) < 0.02
    last = cpy["follower"][-1]
    assert last[1] == "arrived"
    assert math.dist(last[5:7], (1.0, 0.8)) < 0.03


def test_micropython_heap_figures_are_reported(mpy_tree):
    """The .py sources need the compiler's heap: at 256 KB they do not load, the .mpy tree does.

    (The smallest working heaps are bisected by `python -m bench mpy_robot`.)
    """
    env = dict(os.environ, MICROPYPATH=str(ROOT))
    src = subprocess.run(
        [micropython_exe(), "-X", "heapsize=128K", str(SCRIPT)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert src.returncode != 0 and "MemoryError" in src.stdout + src.stderr
    assert _micropython(mpy_tree, "128K").returncode == 0


def test_mpy_str_constants_reads_a_modules_text_constants(tmp_path):
    """The build reads the str constants out of a .mpy (format 6) as mpy-cross wrote them: long
    texts, f-string templates and the items of a constant tuple, not bytes, numbers or names."""
    src = tmp_path / "m.py"
    src.write_text(
        "NAMES = ('alpha_beta_gamma', 'x y z', 3, 2.5, b'raw bytes here')\n"
        "def f(a):\n"
        "    if a > 1.5:\n"
        "        raise ValueError(f'value {a!r} is out of range for this test')\n"
        "    return 'a plain long text constant', b'\\x00\\x01', -12345678901234567890\n"
    )
    out = tmp_path / "m.mpy"
    proc = subprocess.run([mpy_build.mpy_cross_exe(), "-o", str(out), str(src)],
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert mpy_build.mpy_str_constants(out.read_bytes()) == [
        "alpha_beta_gamma", "x y z", "value {!r} is out of range for this test",
        "a plain long text constant",
    ]  # fmt: skip
    with pytest.raises(mpy_build.BuildError):
        mpy_build.mpy_str_constants(b"M\x05\x00\x1f")


def test_the_start_up_shares_the_kept_modules_text_constants(mpy_tree):
    """robot_strings.txt holds the text constants of the modules the gateway keeps (not those of
    the config reader, dropped after start, or of what loads on first use), and interning them
    before the imports keeps the gateway's code in much less heap."""
    lines = (mpy_tree / mpy_build.STRINGS).read_text(encoding="utf-8").splitlines()
    assert len(lines) == len(set(lines)) > 300
    assert "packet data is empty" in lines  # protocol/wire/p2os.py
    assert not any(s.startswith("HOSTBAUD: unsupported baud") for s in lines)  # p2os_tools
    assert not any("must be at most" in s for s in lines)  # the config reader's
    assert all(0 < len(s.encode()) <= 255 for s in lines)
    code = (
        "import gc, sys\n"
        "from host.robot import mpy_start as m\n"
        "if sys.argv[-1] == 'plain':\n"
        "    m.share_strings = lambda: 0\n"
        "gc.collect(); a = gc.mem_alloc(); m.load_cores(); m.forget(); del m\n"
        "gc.collect(); print(gc.mem_alloc() - a)\n"
    )
    kept = {}
    for how in ("shared", "plain"):
        proc = subprocess.run(
            [micropython_exe(), "-X", "heapsize=1024K", "-c", code, how], cwd=mpy_tree,
            env=dict(os.environ, MICROPYPATH=str(mpy_tree)), capture_output=True, text=True,
            timeout=60,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        kept[how] = int(proc.stdout)
    print(f"the gateway's code kept: {kept['shared']} B with its text constants interned first, "
          f"{kept['plain']} B without")  # fmt: skip
    assert kept["plain"] - kept["shared"] > 15_000


def test_supervisor_table_holds_the_safety_rules(cpy):
    rows = [r for r in cpy["supervisor"] if isinstance(r[0], str) and len(r) == 6]
    assert len(rows) == 6 * 8 * 3  # every state x every event x three delays
    for state, kind, late, after, why, _reason in rows:
        if kind == "stop" and state != "shutdown":
            assert why == "stop_command" and after != "driving"
        if kind == "shutdown" or state == "shutdown":
            assert after == "shutdown"
        if kind == "connecting" and state != "shutdown":
            assert why == "reconnect" and after == "connecting"
        if after == "driving":
            # Only a drive that was allowed stays allowed, and only while radio + fix are fresh.
            assert state == "driving" and kind in ("tick", "radio", "fix", "go", "connected")
            assert late == 0.0 or (kind == "radio" and late == 0.6)
        if state == "driving" and after != "driving":
            assert why is not None  # leaving DRIVING always commands a STOP, with its reason
        if state != "driving" and kind in ("tick", "radio", "fix", "go", "connected"):
            assert why is None and after != "driving"  # no fix + radio in these setups
    drive = [r for r in cpy["supervisor"] if isinstance(r[0], float)]
    stops = [(r[0], r[3]) for r in drive if r[3] is not None]
    # The radio cut at 1.5 s (last heard 1.4 s) is a STOP within 0.4 s + one tick; the camera
    # gone at 3.0 s (last fix image 2.45 s... taken 0.15 s before) is a STOP once 1 s old.
    assert stops[0][1] == "radio_silent" and 1.8 <= stops[0][0] <= 1.86
    assert stops[1][1] == "fix_stale" and 3.6 <= stops[1][0] <= 3.71
    assert any(r[2] == "driving" and 2.5 <= r[0] < 3.0 for r in drive)  # resumed after the cut
    tail = cpy["supervisor"][-6:]
    assert tail[0] == ["stop", "nunchuck", "stopped"]
    assert tail[1][:3] == ["go_ok", None, "holding"]  # a GO is kept, the stale fix still holds
    assert [t[1] for t in tail[2:]] == ["bad_time", "time_backwards", "unknown_event", "bad_config"]


def test_governor_limits(cpy):
    gov = cpy["governor"]
    seen = [(r[1], r[2]) for r in gov if r[0] == "seen"]
    for d, v in seen:
        if d <= 1.0 + 1e-9:
            assert v == pytest.approx(0.3)  # within 1 m of the person: 0.3 m/s at most
        if d >= 1.5 - 1e-9:
            assert v == pytest.approx(0.6)  # the configured speed elsewhere
    vs = [v for _, v in seen]
    assert vs == sorted(vs)  # a ramp, never a step down as the robot moves away
    assert max(b - a for a, b in zip(vs, vs[1:], strict=False)) < 0.1  # and smooth
    for kind in ("unknown", "stale"):
        rows = [(r[1], r[2], r[3]) for r in gov if r[0] == kind]
        assert all(v < 0.6 for _, v, _ in rows)  # never full speed without the person's position
        for x, v, reason in rows:
            if x >= 2.0 - 1e-9:  # within 1 m of the bedside region (x from 3 m)
                assert v == pytest.approx(0.3) and reason.endswith("_near_bed")
    # A NaN position is unknown (far from the bed: the blind limit); no robot pose or no bedside
    # region: the slow limit.
    assert [r[1] for r in gov if r[0] in ("nan", "no_robot", "no_bedside")] == pytest.approx(
        [0.45, 0.3, 0.3]
    )
    assert gov[-1][:2] == ["error", "bad_config"]

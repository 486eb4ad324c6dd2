"""`python -m bench mpy_robot`: the robot core's MicroPython heap, measured on the real executable.

- The smallest `-X heapsize` in which tests/mpy/check_robot.py (every robot-core scenario) runs,
  bisected to 4 KB, loading the .mpy build, next to the same with the .py sources (the baseline:
  the compiler's heap on import).
- Heap kept and bytes allocated by importing the core, .mpy vs .py.
- Bytes allocated per SIP by BaseSession (feed + events + poll), next to the P2OS decoder's share.
- The robot gateway's main loop (host/robot/mpy_main.py): the smallest heap its modules load in
  from the .mpy tree, imported largest first with a collection after each (what mpy_start does),
  next to the same modules imported in their natural order and to the .py sources compiled on
  the device (the baselines), what stays allocated (next to the same tree compiled without
  mpy_build's mpy-cross options, and to the tree loaded without its text constants interned
  first, the baselines), what a 256K heap can allocate at all, and each module's share of it
  with the interned-string pool's size after it.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

from bench import results
from host.robot import mpy_build

ROOT = Path(__file__).resolve().parent.parent
EXE = Path(sys.executable).parent / "micropython"


def _run(path: Path, heap_kb: int, script: str, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MICROPYPATH=str(path))
    return subprocess.run(
        [str(EXE), "-X", f"heapsize={heap_kb}K", str(ROOT / script), *args],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


def smallest_heap_kb(path: Path, script: str, lo: int = 16, hi: int = 4096) -> int:
    """Bisect the smallest heap (KB, 4 KB steps) in which script exits 0."""
    if _run(path, hi, script).returncode != 0:
        raise RuntimeError(f"{script} fails even with a {hi} KB heap")
    while hi - lo > 4:
        mid = (lo + hi) // 2 // 4 * 4
        if _run(path, mid, script).returncode == 0:
            hi = mid
        else:
            lo = mid
    return hi


# (then the start-up drops its own code, as mpy_main does)
ORDERED = "from host.robot import mpy_start as m; m.load_cores(); m.forget(); del m"
# The same without the kept modules' text constants interned first (mpy_start.share_strings):
# the baseline, each a string object of its own.
UNSHARED = ("from host.robot import mpy_start as m; m.share_strings = lambda: 0; m.load_cores(); "
            "m.forget(); del m")  # fmt: skip
# What each of mpy_start's CORES adds to the heap kept, in its import order (a module's share
# includes the submodules it is first to import), and the interned-string pool after each
# (qstr_info's n_total_bytes: the pool grows by doubling, and each new block of it lands on
# whichever module's import needs it).
PER_MODULE = (
    "import gc, micropython\n"
    "from host.robot import mpy_start as m; m.share_strings(); gc.collect(); a = gc.mem_alloc()\n"
    "for n in m.CORES:\n"
    "    __import__(n); gc.collect(); b = gc.mem_alloc(); print(n, b - a); a = b\n"
    "    micropython.qstr_info()"
)  # fmt: skip
QSTR = re.compile(r"n_qstr=(\d+), n_str_data_bytes=(\d+), n_total_bytes=(\d+)")
# The tree without mpy-cross's options (host/robot/mpy_build.MPY_CROSS_OPTIONS): the baseline.
PLAIN_OUT = ROOT / "build" / "mpy-plain"
# (the start-up's enum constants made too, as load_cores does: the same work in either order)
NATURAL = (
    "from host.robot import mpy_start\n"
    "mpy_start.share_strings()\n"
    "import host.robot.mpy_gateway\n"
    "from protocol.wire import messages\n"
    "from host.robot.mpy_start import CONSTANTS\n"
    "for n in CONSTANTS:\n"
    "    getattr(messages, n)"
)


def _code(
    heap_kb: int, code: str, cwd: Path = mpy_build.DEFAULT_OUT, tree: Path = mpy_build.DEFAULT_OUT
) -> subprocess.CompletedProcess:
    # `-c` puts the current directory first on the import path: run in the tree, the .mpy
    # bytecode is imported; run in the repository, the .py sources are, compiled on the device
    # (what `-m host.robot.mpy_main` started there did: the baseline below).
    env = dict(os.environ, MICROPYPATH=str(tree))
    return subprocess.run([str(EXE), "-X", f"heapsize={heap_kb}K", "-c", code], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)  # fmt: skip


def smallest_code_heap_kb(
    code: str, cwd: Path = mpy_build.DEFAULT_OUT, lo: int = 64, hi: int = 2048
) -> int:
    """Bisect the smallest heap (KB, 4 KB steps) in which `micropython -c code` exits 0."""
    if _code(hi, code, cwd).returncode != 0:
        raise RuntimeError(f"{code!r} fails even with a {hi} KB heap")
    while hi - lo > 4:
        mid = (lo + hi) // 2 // 4 * 4
        if _code(mid, code, cwd).returncode == 0:
            hi = mid
        else:
            lo = mid
    return hi


def _kept_kb(cwd: Path, tree: Path = mpy_build.DEFAULT_OUT, code: str = ORDERED) -> int:
    proc = _code(2048, code + "; import gc; gc.collect(); print(gc.mem_alloc())", cwd, tree)
    return int(proc.stdout) // 1024


def gateway_heaps() -> None:
    ordered = smallest_code_heap_kb(ORDERED)
    natural = smallest_code_heap_kb(NATURAL)
    sources = smallest_code_heap_kb(ORDERED, ROOT)
    kept, kept_src = _kept_kb(mpy_build.DEFAULT_OUT), _kept_kb(ROOT)
    unshared = _kept_kb(mpy_build.DEFAULT_OUT, code=UNSHARED)
    unshared_heap = smallest_code_heap_kb(UNSHARED)
    print("# the robot gateway's main loop (host/robot/mpy_main.py): its modules' import")
    print(f"smallest heap, .mpy, largest first + collections  {ordered:6d} KB")
    print(f"smallest heap, .mpy, natural order (baseline)     {natural:6d} KB   "
          f"({natural / ordered:.2f}x)")  # fmt: skip
    print(f"smallest heap, .py sources compiled (baseline)    {sources:6d} KB   "
          f"({sources / ordered:.2f}x)")  # fmt: skip
    print(f"kept after the imports, .mpy                      {kept:6d} KB   "
          "(target board heap: 256 KB)")  # fmt: skip
    print(f"kept after the imports, .mpy, text constants not interned first (baseline) "
          f"{unshared:6d} KB, smallest heap {unshared_heap:6d} KB")  # fmt: skip
    print(f"kept after the imports, .py sources (baseline)    {kept_src:6d} KB")
    mpy_build.build(PLAIN_OUT, options=())
    plain = _kept_kb(PLAIN_OUT, PLAIN_OUT)
    opts = " ".join(mpy_build.MPY_CROSS_OPTIONS)
    print(f"kept after the imports, .mpy without {opts} (baseline) {plain:6d} KB")
    gb = {"natural_order_kb": natural, "py_sources_kb": sources, "kept_py_sources_kb": kept_src,
          "kept_plain_mpy_kb": plain, "kept_unshared_kb": unshared,
          "unshared_heap_kb": unshared_heap, "target_board_kb": 256.0}  # fmt: skip
    results.figure(
        "mpy_robot.gateway_heap_kb", ordered, "KB", gb, "smallest heap, .mpy, largest first"
    )
    results.figure("mpy_robot.gateway_heap_natural_kb", natural, "KB", gb)
    results.figure("mpy_robot.gateway_heap_py_kb", sources, "KB", gb)
    results.figure("mpy_robot.gateway_kept_kb", kept, "KB", gb, "kept after the imports, .mpy")
    results.figure("mpy_robot.gateway_kept_py_kb", kept_src, "KB", gb)
    results.figure("mpy_robot.gateway_kept_unshared_kb", unshared, "KB", gb,
                   "kept after the imports, .mpy, text constants not interned first")  # fmt: skip
    results.figure("mpy_robot.gateway_heap_unshared_kb", unshared_heap, "KB", gb,
                   "smallest heap, .mpy, text constants not interned first")  # fmt: skip
    results.figure("mpy_robot.gateway_kept_plain_mpy_kb", plain, "KB", gb,
                   f"kept after the imports, .mpy without {opts}")  # fmt: skip
    # What a 256K heap has to give (its allocation tables come out of it): the gateway's peak
    # live bytes plus the room its garbage needs must fit in this.
    usable = _code(256, "import gc; print(gc.mem_free() + gc.mem_alloc())")
    usable_kb = int(usable.stdout) / 1024
    print(f"allocatable in `-X heapsize=256K`                  {usable_kb:6.0f} KB")
    results.figure("mpy_robot.heap_256k_usable_kb", usable_kb, "KB", gb,
                   "allocatable in a 256K heap")  # fmt: skip
    out = _code(2048, PER_MODULE).stdout.splitlines()
    print(
        "kept per module (.mpy), in mpy_start's import order, with the submodules it imports first,"
        " and the interned-string pool after it (its blocks are in the module's share):"
    )
    for line, pool in zip(out[::2], out[1::2], strict=True):
        name, kept_b = line.split()
        n, data, total = QSTR.search(pool).groups()
        results.figure(f"mpy_robot.kept_{results.slug(name)}_kb", int(kept_b) / 1024, "KB", gb,
                       f"{name}'s share of the heap kept")  # fmt: skip
        print(f"  {name:40s} {int(kept_b) / 1024:6.1f} KB   strings: {int(n):5d}, "
              f"pool {int(total) / 1024:5.1f} KB ({int(data) / 1024:4.1f} KB of text)")  # fmt: skip


def main() -> None:
    mpy_build.build()
    gateway_heaps()
    tree = mpy_build.DEFAULT_OUT
    script = "tests/mpy/check_robot.py"
    mpy_kb = smallest_heap_kb(tree, script)
    src_kb = smallest_heap_kb(ROOT, script)
    print(f"# {script} under `micropython -X heapsize=N`, smallest N that works (4 KB steps)")
    print(f"robot core from .mpy build (build/mpy)       {mpy_kb:6d} KB")
    print(f"robot core from .py sources (baseline)       {src_kb:6d} KB   ({src_kb / mpy_kb:.2f}x)")
    print(
        f"target board heap                               256 KB   ({256 / mpy_kb:.2f}x headroom)"
    )
    cb = {"py_sources_kb": src_kb, "target_board_kb": 256.0}
    results.figure("mpy_robot.core_heap_kb", mpy_kb, "KB", cb, f"{script}, .mpy")
    results.figure("mpy_robot.core_heap_py_kb", src_kb, "KB", cb, f"{script}, .py sources")
    rows = {}
    for name, path in (("mpy", tree), ("py", ROOT)):
        proc = _run(path, 2048, "bench/mpy_robot_probe.py")
        if proc.returncode != 0:
            raise RuntimeError(f"probe failed ({name}): {proc.stdout}{proc.stderr}")
        rows[name] = json.loads(proc.stdout.strip().splitlines()[-1])
    for name in ("mpy", "py"):
        imp = rows[name]["imports"]
        print(
            f"import base+follower+odometry+safety+p2os ({name:>3}): kept {imp['kept']:7,d} B, "
            f"allocated {imp['allocated']:8,d} B"
        )
    r = rows["mpy"]
    ib = {"py_kept_b": rows["py"]["imports"]["kept"], "decoder_per_sip_b": r["per_sip_decoder"]}
    results.figure("mpy_robot.imports_kept_kb", r["imports"]["kept"] / 1024, "KB", ib)
    results.figure("mpy_robot.imports_allocated_kb", r["imports"]["allocated"] / 1024, "KB", ib)
    results.figure("mpy_robot.per_sip_session_kb", r["per_sip_session"] / 1024, "KB", ib,
                   "allocated per SIP by BaseSession")  # fmt: skip
    results.figure("mpy_robot.per_sip_decoder_kb", r["per_sip_decoder"] / 1024, "KB", ib,
                   "allocated per SIP by the P2OS decoder")  # fmt: skip
    print(
        f"allocated per SIP: BaseSession {r['per_sip_session']:7,.0f} B, of which the P2OS "
        f"decoder alone (baseline) {r['per_sip_decoder']:7,.0f} B "
        f"({r['per_sip_session'] / r['per_sip_decoder']:.2f}x)"
    )


if __name__ == "__main__":
    main()

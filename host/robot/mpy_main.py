"""The robot gateway's main loop under MicroPython (the unix port).

    python -m host.robot.json_config robot.toml          # once, on CPython: robot.json beside it
    python -m host.robot.mpy_build                       # once: the .mpy tree in build/mpy
    micropython -X heapsize=256K build/mpy/nightstand_robot.py robot.json

(the tree's launcher script, not `-m host.robot.mpy_main`: `-m` puts the current directory first
on the import path, so started in the repository it would compile the .py sources on the device;
see host/robot/mpy_build.py.)

The same RobotApp (host/robot/app.py), BaseSession, PeerLearningEndpoint and BoardSession as
`nightstand robot run` (host/robot/gateway.py), driven by one select.poll loop instead of the
reactor: the three devices are SerialPorts (host/robot/mpy_port.py: termios, reopened with
backoff), the config is robot.json read by the gateway's own reader (host/gateway/settings.py,
the same keys, ranges and one-line errors as robot.toml), and what the gateway keeps in its state
directory is kept the same way: the radio's state (radio-robot.json), status.json (so that
`nightstand robot status` reads it), JSON log lines on stderr.

Each pass: (re)open the ports that are due, wait in poll() until a port has bytes or the earliest
core deadline (at most PASS_S), feed what arrived, tick the core when due, then carry out what it
asks at once (a stop is written to the base in the pass that decided it), exactly as the
CPython gateway's `_apply`.  The idle pass allocates nothing but the floats of its clock
readings (boxed on a 64-bit unix port); the config reader is dropped from memory after start.

Memory: a 256 KB heap is mostly code.  The start-up (host/robot/mpy_start.py) loads the config
reader first and drops it once read; then it interns the text constants of the modules that
stay (the tree's robot_strings.txt, host/robot/mpy_build.py), so that each loads as that interned
string and not as a string object with a copy of its own (~21 KB less); then the big modules are
imported largest first, with a collection after each: imported in the order their imports happen
to run, the same code needed a larger heap (the loader needs contiguous blocks that the garbage
of earlier imports has cut up).  The start-up's own code is dropped too, before the Gateway is
built.  The loop then collects every GC_EVERY bytes allocated (why: at GC_EVERY below).
`status.json` and the last log line report the heap's peak (live bytes after a collection,
sampled with the status) and the loop's longest pass.

Stopping: SIGINT (KeyboardInterrupt) or an exception stops the base (STOP + CLOSE), sends the
last MISSION_STATE, closes the ports and writes the last status.  On SIGINT the STOP + CLOSE go out
first, from prebuilt bytes, without allocating: the unix port raises KeyboardInterrupt by a
longjmp out of whatever C code runs (Gateway._halt); a second SIGINT during the stop sends them
again and the stop goes on.  MicroPython's unix port has no `signal` module, so SIGTERM cannot be
caught and SIGINT can be neither blocked nor deferred: stop it with SIGINT (systemd:
KillSignal=SIGINT); a SIGTERM or SIGKILL leaves the base to its own 2 s watchdog, as a crash would.
Differences from the CPython gateway (the port has no fcntl, fsync or getpid): the state
directory's lock is a pid file checked against /proc, state files are written by rename without
fsync, device URLs (spy://, socket://) are not supported, only paths.
"""

import gc
import sys

from .mpy_state import GatewayError, Log

# A collection after every GC_EVERY bytes allocated, not only when the heap is full: the loop
# allocates ~11 KB a pass (boxed floats, decoded messages), and garbage left to fill the whole
# heap scatters what stays alive through it, so a 352-byte dict (a SIP's fields) no longer found
# room in a heap with ~20 KB free.  ~0.8 ms a collection; a mission then ran in 296K (without it,
# one failed in 304K; since then the code and the live data shrank: it runs in 256K).
GC_EVERY = 8 * 1024


def main(argv):
    if len(argv) != 1:
        sys.stderr.write("usage: micropython build/mpy/nightstand_robot.py robot.json\n")
        return 2
    log = Log()
    from . import mpy_start  # the config reader and the imports: dropped once done (see Memory)

    try:
        cfg = mpy_start.load_settings(argv[0])
        log = Log(cfg["log_level"])
        gc.collect()
        gateway = mpy_start.load_cores()
    except GatewayError as e:
        return _refused(log, e)
    finally:
        mpy_start.forget()
    # The start-up's code goes before the Gateway is built: built first, its buffers (the P2OS
    # decoder's, the odometry ring) had to fit in what the imports and it left: the start-up
    # needed a 252K heap, where 248K does now.
    del mpy_start
    gc.collect()
    try:
        gw = gateway(cfg, log)
    except GatewayError as e:
        return _refused(log, e)
    del gateway
    gc.collect()
    gc.threshold(GC_EVERY)  # (see GC_EVERY)
    return gw.run()


def _refused(log, e):
    log.event("error", e.reason, 40)
    sys.stderr.write("nightstand robot: %s\n" % e.reason)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

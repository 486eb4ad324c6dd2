"""The robot gateway's main loop under MicroPython (the unix port).

    python -m host.robot.json_config robot.toml          # once, on CPython: robot.json beside it
    python -m host.robot.mpy_build                       # once: the .mpy tree in build/mpy
    micropython -X heapsize=296K build/mpy/nightstand_robot.py robot.json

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

Memory: a 256 KB heap is mostly code.  The config reader is loaded first and dropped once read;
then the big modules are imported largest first, with a collection after each: imported in the
order their imports happen to run, the same code does not fit in a heap half as large again (the
loader needs contiguous blocks that the garbage of earlier imports has cut up).  The loop then
collects every GC_EVERY bytes allocated (why: at GC_EVERY below).  `status.json`
and the last log line report the heap's peak (live bytes after a collection, sampled with the
status) and the loop's longest pass.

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

# Imported largest first, each followed by a collection (see "Memory" above).
CORES = ("protocol.wire.messages", "protocol.wire.xbee", "protocol.wire.p2os", "protocol.wire.link",
         "host.radio.endpoint", "host.radio.path_receiver", "host.robot.app", "host.boards.session",
         "host.robot.mpy_gateway")  # fmt: skip

# A collection after every GC_EVERY bytes allocated, not only when the heap is full: the loop
# allocates ~11 KB a pass (boxed floats, decoded messages), and garbage left to fill the whole
# heap scatters what stays alive through it, so a 352-byte dict (a SIP's fields) no longer found
# room in a heap with ~20 KB free.  ~0.8 ms a collection; a mission then runs in 296K (without it,
# one failed in 304K).
GC_EVERY = 8 * 1024


# -- the config ------------------------------------------------------------------------------------
def load_settings(path):
    """robot.json through the gateway's own reader, as plain values; the reader and the table of
    the robot's options (host/robot/options.py) are then dropped from memory (they are needed
    only at start: RobotApp is given every option)."""
    from host.config import ConfigError
    from host.gateway.settings import load_gateway_config

    try:
        s = load_gateway_config(path, "robot")
    except ConfigError as e:
        raise GatewayError(e.reason) from None
    except ImportError:
        raise GatewayError("%s: MicroPython reads the config as JSON only (no devices_file "
                           "in TOML): write it with `python -m host.robot.json_config`"
                           % path) from None  # fmt: skip
    dev = s.devices
    for name in ("nightstand", "pioneer", "xbee_robot"):
        url = getattr(dev, name)
        if "://" in url:
            raise GatewayError("%s: devices.%s = %s: under MicroPython a device is a path "
                               "(/dev/serial/by-id/...), not a URL"
                               % (path, name, url))  # fmt: skip
    cfg = {
        "file": path,
        "state_dir": s.state_dir,
        "devices": {"nightstand": dev.nightstand, "pioneer": dev.pioneer,
                    "xbee_robot": dev.xbee_robot},
        "radio": s.radio.as_dict(),
        "log_level": s.logging.level,
        "app": {"base": s.base.as_dict(), "safety": s.safety.as_dict(),
                "follower": s.follower.as_dict()},
    }  # fmt: skip
    import host

    for name in ("host.gateway.settings", "host.gateway", "host.config", "host.robot.options"):
        sys.modules.pop(name, None)
    for name in ("gateway", "config"):  # the package keeps its submodules as attributes too
        if name in host.__dict__:
            delattr(host, name)
    robot = sys.modules["host.robot"]
    if "options" in robot.__dict__:
        delattr(robot, "options")
    return cfg


def load_cores():
    """The gateway's modules, in CORES order; returns the Gateway class."""
    for name in CORES:
        __import__(name)
        gc.collect()
    from .mpy_gateway import Gateway

    return Gateway


def main(argv):
    if len(argv) != 1:
        sys.stderr.write("usage: micropython build/mpy/nightstand_robot.py robot.json\n")
        return 2
    log = Log()
    try:
        cfg = load_settings(argv[0])
        log = Log(cfg["log_level"])
        gc.collect()
        gw = load_cores()(cfg, log)
        gc.collect()
        gc.threshold(GC_EVERY)  # (see GC_EVERY)
    except GatewayError as e:
        log.event("error", e.reason, 40)
        sys.stderr.write("nightstand robot: %s\n" % e.reason)
        return 2
    return gw.run()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""What the MicroPython robot gateway keeps outside its cores: the clock, its JSON log lines, and
the state directory (state files, the radio key, the lock).  MicroPython-compatible; small, so
that host/robot/mpy_main.py can load it before the big modules.

The rules are the CPython gateway's (host/logs.py's line format, host/statedir.py's key rules,
host/gateway/status.py's status file); the unix port has no fcntl, fsync or getpid, so the lock
is a pid file checked against /proc and a state file is replaced by rename without fsync.
"""

import json
import os
import sys
import time

MPY = sys.implementation.name == "micropython"
RADIO_STATE_FILE = "radio-robot.json"  # the robot's radio state in its state directory (both loops)

if MPY:
    _T0 = time.ticks_us()

    def clock():
        return time.ticks_diff(time.ticks_us(), _T0) / 1e6

else:
    clock = time.monotonic


class GatewayError(Exception):
    """Something at start that stops the gateway: `reason` is the one line to show."""

    def __init__(self, reason):
        super().__init__(reason)
        self.reason = reason


LEVELS = {"debug": 10, "info": 20, "warning": 30, "error": 40}
_NAMES = {10: "debug", 20: "info", 30: "warning", 40: "error"}


# -- logs: one JSON object per line (host/logs.py's format) ----------------------------------------
class Log:
    def __init__(self, level="info", out=None):
        self.level = LEVELS[level]
        self.out = out or sys.stderr

    def event(self, name, reason=None, level=20, **fields):
        if level < self.level:
            return
        t = time.time()
        g = time.gmtime(int(t))
        rec = {"time": "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ"
               % (g[0], g[1], g[2], g[3], g[4], g[5], int((t % 1) * 1000)),
               "level": _NAMES[level], "logger": "nightstand.robot", "event": name,
               "reason": reason}  # fmt: skip
        for k in fields:
            rec[k if k not in rec else "field_" + k] = fields[k]  # as host/logs.py does
        try:
            line = json.dumps(rec)
        except TypeError:  # a value JSON cannot hold: its text instead
            line = json.dumps({k: rec[k] if isinstance(rec[k], (str, int, float, bool, list,
                               dict, type(None))) else repr(rec[k]) for k in rec})  # fmt: skip
        self.out.write(line + "\n")


# -- the state directory -------------------------------------------------------------------------
def join(a, b):
    return a.rstrip("/") + "/" + b


def exists(path):
    try:
        os.stat(path)
        return True
    except OSError:
        return False


_PID = []


def pid():
    """This process's id (the port has no getpid), read from /proc once: every status write
    asks, and opening a file each time cuts the heap up."""
    if not _PID:
        with open("/proc/self/stat") as f:
            _PID.append(int(f.read().split()[0]))
    return _PID[0]


def write_json(path, obj):
    """A temporary file, then rename over the old one: the file is the old or the new one."""
    tmp = "%s.%d.tmp" % (path, pid())
    with open(tmp, "w") as f:
        json.dump(obj, f)  # streamed: no string of the whole document on the heap
    os.rename(tmp, path)


def read_json(path):
    """The object in a state file, None when there is none; GatewayError when it is not ours."""
    try:
        with open(path) as f:
            text = f.read()
    except OSError:
        return None
    try:
        obj = json.loads(text)
    except ValueError as e:
        raise GatewayError("%s: not valid JSON (%s): move it away (the gateway then starts as "
                           "on its first day)" % (path, e)) from None  # fmt: skip
    if not isinstance(obj, dict):
        raise GatewayError("%s: expected a JSON object: move it away" % path)
    return obj


def read_key(path):
    """The shared radio key (host/statedir.read_key's rules): hex, >= 16 bytes, mode 0600."""
    try:
        mode = os.stat(path)[0]
        with open(path) as f:
            text = f.read().strip()
    except OSError as e:
        raise GatewayError("radio key %s: %s: `nightstand robot init DIR --key FILE` copies the "
                           "room's key" % (path, e)) from None  # fmt: skip
    if mode & 0o077:
        raise GatewayError("radio key %s can be read by other users (mode %04o): anyone who "
                           "reads it can drive the robot; run: chmod 600 %s"
                           % (path, mode & 0o7777, path))  # fmt: skip
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise GatewayError("radio key %s is not hex digits on one line" % path) from None
    if len(key) < 16:
        raise GatewayError("radio key %s has %d bytes, at least 16 are needed" % (path, len(key)))
    return key


def take_lock(state_dir):
    """gateway.lock holds the pid of the gateway using this state directory; a live one stops
    a second gateway (no flock on this port: the pid is checked against /proc)."""
    path = join(state_dir, "gateway.lock")
    try:
        with open(path) as f:
            other = int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        other = None
    if other is not None and other != pid() and exists("/proc/%d" % other):
        raise GatewayError("%s is used by another gateway (pid %d): stop it first, or give this "
                           "one its own state_dir" % (state_dir, other))  # fmt: skip
    with open(path, "w") as f:
        f.write("%d micropython robot gateway\n" % pid())
    return path

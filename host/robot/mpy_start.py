"""The robot gateway's start-up under MicroPython (host/robot/mpy_main.py runs it): robot.json read
by the gateway's own reader, then the big modules imported.  Needed only at start: mpy_main drops
this module from memory once the Gateway is built (MicroPython-compatible).
"""

import gc
import sys

from .mpy_state import GatewayError

# Imported largest first, each followed by a collection (host/robot/mpy_main.py: "Memory").
CORES = ("protocol.wire.messages", "protocol.wire.xbee", "protocol.wire.p2os", "protocol.wire.link",
         "host.radio.endpoint", "host.radio.path_receiver", "host.robot.app", "host.boards.session",
         "host.robot.mpy_gateway")  # fmt: skip


# The tree's file of the kept modules' text constants, interned before they load (share_strings;
# written by host/robot/mpy_build.py at the top of the tree).
STRINGS = "robot_strings.txt"


# The catalog's enum constants the robot side names (M.CAUSE_FAULT, ...): protocol/wire/messages.py
# makes each on first use, as a global of its own, so its dict grows as they come.  Made here, at
# start: its last growth is a 3.6 KB block, which mid-run (the nightstand board's first event)
# found no room in a fragmented heap: a MemoryError in the second pass, in 280K.
# tests/test_robot_mpy_gateway.py checks that every one the gateway's modules name is here.
CONSTANTS = (
    "ACK_STATUS_OK",
    "ACK_STATUS_UNKNOWN_MESSAGE",
    "ACK_STATUS_UNSUPPORTED",
    "BOARD_KIND_NIGHTSTAND",
    "CAUSE_FAULT",
    "CAUSE_RESET",
    "DOOR_POSITION_CLOSED",
    "DOOR_POSITION_OPEN",
    "LIFT_MOTION_STOP",
    "MISSION_STATE_STOPPED",
    "PATH_STATUS_ACCEPTED",
    "PATH_STATUS_BAD_CHECKSUM",
    "PATH_STATUS_MISSING_CHUNK",
    "PATH_STATUS_REFUSED",
    "PATH_STATUS_STALE",
    "PATH_STATUS_TOO_LONG",
    "ROBOT_POSE_FLAG_ARRIVED",
    "ROBOT_POSE_FLAG_FOLLOWING",
    "ROBOT_POSE_FLAG_HOLDING",
    "ROBOT_POSE_FLAG_STOPPED",
    "STOP_REASON_FAULT",
    "STOP_REASON_HOST",
    "STOP_REASON_LINK_LOST",
    "STOP_REASON_POSE_LOST",
    "TRAY_MOTION_STOP",
)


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


def share_strings():
    """Intern the text constants of the modules the gateway keeps, from the tree's STRINGS file
    (host/robot/mpy_build.py), before they are imported: MicroPython's loader then makes each such
    constant the interned string (its text, in the string pool's chunks) instead of a string object
    with a copy of the text (~21 KB of the gateway's heap).  Returns how many lines were read; 0 if
    the tree has no such file (the .py sources: nothing is lost but that memory)."""
    parts = __file__.split("/")  # .../host/robot/mpy_start.mpy: the tree is three levels up
    path = "/".join(parts[:-3] + [STRINGS])
    try:
        with open(path, encoding="utf-8") as f:
            texts = f.read().split("\n")
    except OSError:
        return 0
    # All read first, then all interned: the pool's chunks then grow in place, one after the other,
    # above the texts read (interned as each line came, each chunk stopped at the next line read,
    # and the lines' garbage left the bottom of the heap in small holes).
    for s in texts:
        hasattr(None, s)  # (MicroPython has no sys.intern: a look-up interns the name it is given)
    n = len(texts) - 1  # (the file ends with a line break)
    del texts
    gc.collect()
    return n


def load_cores():
    """The gateway's modules, in CORES order, and the CONSTANTS; returns the Gateway class.  Their
    text constants are interned first (share_strings)."""
    share_strings()
    for name in CORES:
        __import__(name)
        gc.collect()
    from protocol.wire import messages

    for name in CONSTANTS:
        getattr(messages, name)
    gc.collect()
    from .mpy_gateway import Gateway

    return Gateway


def forget():
    """Drop this module from memory (its code is needed only at start)."""
    sys.modules.pop(__name__, None)
    robot = sys.modules["host.robot"]
    if "mpy_start" in robot.__dict__:
        delattr(robot, "mpy_start")

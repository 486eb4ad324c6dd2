"""The robot gateway's start-up under MicroPython (host/robot/mpy_main.py runs it): robot.json read
by the gateway's own reader, then the big modules imported.  Needed only at start: mpy_main drops
this module from memory once the Gateway is built (MicroPython-compatible).
"""

import gc
import sys

from .mpy_state import GatewayError

# Imported largest first, each followed by a collection (see "Memory" above).
CORES = ("protocol.wire.messages", "protocol.wire.xbee", "protocol.wire.p2os", "protocol.wire.link",
         "host.radio.endpoint", "host.radio.path_receiver", "host.robot.app", "host.boards.session",
         "host.robot.mpy_gateway")  # fmt: skip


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


def forget():
    """Drop this module from memory (its code is needed only at start)."""
    sys.modules.pop(__name__, None)
    robot = sys.modules["host.robot"]
    if "mpy_start" in robot.__dict__:
        delattr(robot, "mpy_start")

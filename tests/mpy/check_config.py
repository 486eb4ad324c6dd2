"""The config core and the robot's settings reader on a JSON config; prints one JSON document.

Run by tests/test_config.py under both `micropython` and CPython: the two outputs must agree.
Usage: micropython tests/mpy/check_config.py
"""

import json

from host import config as cfg
from host.gateway.settings import read_robot

GOOD = {
    "state_dir": "state",
    "devices": {
        "nightstand": "/dev/ttyACM0",
        "pioneer": "socket://localhost:8101",
        "xbee_robot": "spy:///dev/ttyUSB0",
    },
    "radio": {"key_file": "radio.key", "baud": 57600, "peer": "0013A20040A1B2C3"},
    "logging": {"level": "debug"},
}
BAD = [
    {
        "devices": {"nightstand": "/dev/a", "pioneer": "/dev/b", "xbee_robot": "/dev/c"},
        "radio": {"baud": 1.5},
    },
    {
        "devices": {"nightstand": "/dev/a", "pioneer": "tcp://x", "xbee_robot": "/dev/c"},
        "radio": {},
    },
    {
        "devices": {"nightstand": "/dev/a", "pioneer": "/dev/b", "xbee_robot": "/dev/c"},
        "radio": {"peer": "xyz"},
    },
    {
        "devices": {
            "nightstand": "/dev/a",
            "pioneer": "/dev/b",
            "xbee_robot": "/dev/c",
            "pioneeer": "/dev/d",
        },
        "radio": {},
    },
    {
        "devices": {"nightstand": "/dev/a", "pioneer": "/dev/b", "xbee_robot": "/dev/c"},
        "radio": {},
        "mision": {"x": 1},
    },
    {"devices": {"nightstnd": "/dev/a"}, "radio": {}},
    # the robot's own sections, read by the one table of its options (host/robot/options.py)
    {
        "devices": {"nightstand": "/dev/a", "pioneer": "/dev/b", "xbee_robot": "/dev/c"},
        "radio": {},
        "follower": {"lookahead_m": 2.0},
    },
    {
        "devices": {"nightstand": "/dev/a", "pioneer": "/dev/b", "xbee_robot": "/dev/c"},
        "radio": {},
        "base": {"baud": 4800},
    },
    {
        "devices": {"nightstand": "/dev/a", "pioneer": "/dev/b", "xbee_robot": "/dev/c"},
        "radio": {},
        "safety": {"bedside": [0, 1, 2]},
    },
    {
        "devices": {"nightstand": "/dev/a", "pioneer": "/dev/b", "xbee_robot": "/dev/c"},
        "radio": {},
        "base": {"max_speed_mps": 0.2},
        "safety": {"near_speed_mps": 0.25},
    },
]


def outcome(data):
    try:
        c = cfg.loads(json.dumps(data), "/etc/nightstand/robot.json", "/etc/nightstand")
        s = read_robot(c)
        c.check_unused()
        return {"ok": s.as_dict()}
    except cfg.ConfigError as e:
        return {"error": e.reason}


def canonical(v):
    # MicroPython's json.dumps has no sort_keys: order the dicts by hand
    if isinstance(v, dict):
        return "{%s}" % ", ".join("%s: %s" % (json.dumps(k), canonical(v[k])) for k in sorted(v))
    if isinstance(v, list):
        return "[%s]" % ", ".join(canonical(x) for x in v)
    return json.dumps(v)


print(canonical({"good": outcome(GOOD), "bad": [outcome(b) for b in BAD]}))

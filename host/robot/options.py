"""The robot gateway's options, once: names, kinds, ranges, defaults (MicroPython-compatible).

    OPTIONS["base"] == (("baud", CHOICE, 9600, (9600, ...), "..."), ("max_speed_mps", ...), ...)
    defaults("follower")   # {"lookahead_m": 0.35, ...}

One row per option: (key, kind, default, a, b).  NUMBER: a float with a = minimum, b = maximum.
CHOICE: an integer, one of the tuple a; b says what it is.  BOX: [x0, y0, x1, y1] in metres or
None; b says what it is for.  host/gateway/settings.py reads these rows from robot.toml, or from
robot.json under MicroPython (host/config.py loads both into one model, with the same getters and
errors), and RobotApp (host/robot/app.py) fills a section it is not given from the same defaults.
Rules between options (near_speed_mps at most max_speed_mps) are the reader's.
"""

NUMBER = "number"
CHOICE = "choice"
BOX = "box"

P2OS_BAUDS = (9600, 19200, 38400, 57600, 115200)  # the Pioneer's serial rates

OPTIONS = {
    "base": (
        ("baud", CHOICE, 9600, P2OS_BAUDS, "the P2OS port's rate; 9600 on a P3-AT"),
        # The P3-AT's own limit is 1.2 m/s; indoors next to a person 1.0 is the most we allow.
        ("max_speed_mps", NUMBER, 0.5, 0.05, 1.0),
        ("max_turn_dps", NUMBER, 60.0, 5.0, 180.0),
        ("stop_decel_mps2", NUMBER, 0.6, 0.05, 2.0),
        # How fast a turn speeds up (SETRA): a P3-AT's own default is 100, its firmware's top 300.
        ("turn_accel_dps2", NUMBER, 200.0, 50.0, 300.0),
    ),
    "safety": (
        ("radio_timeout_s", NUMBER, 0.4, 0.1, 0.5),
        ("fix_max_age_s", NUMBER, 1.0, 0.2, 2.0),
        ("near_person_m", NUMBER, 1.0, 1.0, 3.0),
        ("near_speed_mps", NUMBER, 0.3, 0.05, 0.3),
        ("ramp_m", NUMBER, 0.5, 0.05, 3.0),
        ("person_max_age_s", NUMBER, 1.0, 0.2, 5.0),
        ("bedside", BOX, None, None, "where the person may be when the room does not know"),
    ),
    "follower": (
        ("lookahead_m", NUMBER, 0.35, 0.1, 1.5),
        ("goal_tol_m", NUMBER, 0.03, 0.01, 0.3),
        ("heading_tol_rad", NUMBER, 0.05, 0.01, 0.5),
        ("max_accel_mps2", NUMBER, 0.3, 0.05, 1.0),
        ("decel_mps2", NUMBER, 0.25, 0.05, 1.0),
        ("lateral_accel_mps2", NUMBER, 0.3, 0.05, 1.0),
        ("max_off_path_m", NUMBER, 0.4, 0.1, 1.0),
    ),
}


def defaults(section):
    """{key: default} of one section."""
    out = {}
    for row in OPTIONS[section]:
        out[row[0]] = row[2]
    return out

"""What each gateway reads from its config, section by section, and nothing else.

`read_room(config)` / `read_robot(config)` ask for every option the gateway knows (so that
`config.check_unused()` afterwards turns anything else into an error) and return plain settings
objects.  The gateways' own sections (mission, planning, base, ...) are added here as they are
wired; the templates (host/gateway/templates.py) carry them as comments until then.

Devices are named as `nightstand sim --devices-out` names them, so its `[devices]` table can be
pasted into a config, or pointed at with `devices_file = "devices.toml"`: a device map describes
the whole home, and each gateway takes its own devices from it.

The robot's own sections ([base], [safety], [follower]) are read from the one table of its
options, host/robot/options.py.  MicroPython-compatible (the robot gateway may read its config
under MicroPython).
"""

from host.config import ConfigError
from host.robot.options import CHOICE, NUMBER, OPTIONS

ROOM_DEVICES = ("bedsense", "xbee_room", "camera")
ROBOT_DEVICES = ("nightstand", "pioneer", "xbee_robot")
DEVICE_HELP = {
    "bedsense": "the bed board (load cells)",
    "xbee_room": "the room's XBee radio",
    "camera": "the ceiling camera",
    "nightstand": "the nightstand board (door, trays, Nunchuck, IR)",
    "pioneer": "the Pioneer P3-AT base (P2OS)",
    "xbee_robot": "the robot's XBee radio",
}
# pyserial's serial_for_url schemes that make sense for a device (a path is always fine)
SERIAL_SCHEMES = ("spy", "socket", "rfc2217", "loop", "alt", "hwgrep")
XBEE_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400)
RADIO_PROTOCOLS = ("zigbee", "802.15.4")
LOG_LEVELS = ("debug", "info", "warning", "error")
# What the follower's corner cutting takes of the margin: pure pursuit (0.35 m look-ahead) on the
# random nights' planned paths, lagged like the P3-AT, cut up to 3.4 cm at 0.3 m/s
# (tests/test_tracking_allowance.py); the planned path's clearance is a cell or so above its need.
TRACKING_ALLOWANCE_M = 0.03


class Settings:
    """Plain attributes; `as_dict()` for the logs and `status`."""

    def as_dict(self):
        out = {}
        for k, v in self.__dict__.items():
            if isinstance(v, dict):
                v = {n: e.as_dict() if isinstance(e, Settings) else e for n, e in v.items()}
            out[k] = v.as_dict() if isinstance(v, Settings) else v
        return out


def _read_devices(config, own, other, side):
    sec = config.section("devices")
    dev = Settings()
    for name in own:
        if name == "camera":
            # anything cv2.VideoCapture opens: a device index, /dev/video0, an http(s) stream
            value = sec.get(name)
            if value == "":
                raise sec.error(name, value, "must name the camera (0, /dev/video0, http://...)")
        else:
            value = sec.geturl(name, schemes=SERIAL_SCHEMES)
        setattr(dev, name, value)
    for name in other:
        # not sec.has(): the other side's devices are not options of this config
        if name in sec.options() and config.origin("devices", name) == config.filename:
            raise sec.error(
                name, sec._values[name],
                "%s belongs to the %s gateway's config, not this one (%s)"
                % (DEVICE_HELP[name], "robot" if side == "room" else "room", config.filename),
            )  # fmt: skip
    return dev


def _read_radio(config, side):
    sec = config.section("radio")
    r = Settings()
    r.key_file = sec.getpath("key_file", "radio.key")
    r.peer = sec.get("peer", "auto")
    if r.peer != "auto":
        ok = len(r.peer) == 16
        for c in r.peer.lower():
            ok = ok and c in "0123456789abcdef"
        if not ok:
            raise sec.error(
                "peer", r.peer,
                "must be the other side's XBee address as 16 hex digits (SH then SL, as "
                "`nightstand radio setup` prints it), or \"auto\" to learn it from the first "
                "signed frame",
            )  # fmt: skip
    r.baud = sec.getint("baud", 115200)
    if r.baud not in XBEE_BAUDS:
        raise sec.error("baud", r.baud, "must be one of %s" % ", ".join(str(b) for b in XBEE_BAUDS))
    r.protocol = sec.getchoice("protocol", RADIO_PROTOCOLS, "zigbee")
    return r


def _read_logging(config, side, state_dir):
    sec = config.optional_section("logging")
    lg = Settings()
    lg.level = sec.getchoice("level", LOG_LEVELS, "info")
    lg.file = sec.getpath("file", state_dir.rstrip("/") + "/logs/%s.log" % side)
    lg.max_bytes = sec.getint("max_bytes", 5000000, minval=10000)
    lg.backups = sec.getint("backups", 5, minval=0, maxval=100)
    return lg


def _read_common(config, side, own, other):
    top = config.top
    s = Settings()
    s.side = side
    s.config_file = config.filename
    s.state_dir = top.getpath("state_dir", "state")
    s.devices_file = top.getpath("devices_file", None)  # merged under [devices] at load
    s.devices = _read_devices(config, own, other, side)
    s.radio = _read_radio(config, side)
    s.logging = _read_logging(config, side, s.state_dir)
    return s


def _read_place(config, name, what):
    """A floor place: x, y (m, the camera's floor frame) and theta (degrees, the robot's heading
    there); returned in metres and radians."""
    sec = config.section(name)
    p = Settings()
    p.x = sec.getfloat("x", minval=-100.0, maxval=100.0)
    p.y = sec.getfloat("y", minval=-100.0, maxval=100.0)
    p.theta_deg = sec.getfloat("theta", minval=-360.0, maxval=360.0)
    p.theta = p.theta_deg * 3.141592653589793 / 180.0
    p.what = what
    return p


def _read_room_sections(config, s):
    cam = config.optional_section("camera")
    c = Settings()
    c.floor_width_m = cam.getfloat("floor_width_m", 5.0, above=0.5, maxval=50.0)
    c.floor_depth_m = cam.getfloat("floor_depth_m", 4.0, above=0.5, maxval=50.0)
    c.cell_m = cam.getfloat("cell_m", 0.02, minval=0.005, maxval=0.2)
    c.fix_max_age_s = cam.getfloat("fix_max_age_s", 1.0, above=0.0, maxval=10.0)
    # what has changed and then stood still this long is learnt into the background
    # (host/vision/upkeep.py, whose default this is); at least a second, at most an hour
    c.absorb_s = cam.getfloat("absorb_s", 30.0, minval=1.0, maxval=3600.0)
    s.camera = c
    bed = config.optional_section("bed")
    b = Settings()
    b.model = bed.getpath("model", None)  # None: the model that ships with the package
    b.sample_rate_hz = bed.getfloat("sample_rate_hz", 10.0, above=0.0, maxval=1000.0)
    b.centre_x = bed.getfloat("centre_x", 1.0)
    b.centre_y = bed.getfloat("centre_y", 2.6)
    b.length_m = bed.getfloat("length_m", 2.0, above=0.5, maxval=4.0)
    b.width_m = bed.getfloat("width_m", 1.6, above=0.3, maxval=4.0)
    b.theta_deg = bed.getfloat("theta", 0.0, minval=-360.0, maxval=360.0)
    s.bed = b
    s.service_left = _read_place(config, "service_point.left", "the bedside, the sleeper's left")
    s.service_right = _read_place(config, "service_point.right",
                                  "the bedside, the sleeper's right")  # fmt: skip
    s.base_point = _read_place(config, "base_point", "the robot's home")
    pl = config.optional_section("planning")
    p = Settings()
    p.robot_radius_m = pl.getfloat("robot_radius_m", 0.35, above=0.05, maxval=2.0)
    p.margin_m = pl.getfloat("margin_m", 0.05, minval=0.0, maxval=1.0)
    p.tracking_allowance_m = pl.getfloat("tracking_allowance_m", TRACKING_ALLOWANCE_M,
                                         minval=0.0, maxval=0.3)  # fmt: skip
    p.revalidate_s = pl.getfloat("revalidate_s", 0.5, minval=0.05, maxval=30.0)
    p.max_speed_mps = pl.getfloat("max_speed_mps", 0.3, above=0.0, maxval=1.5)
    p.pose_tolerance_m = pl.getfloat("pose_tolerance_m", 0.05, minval=0.0, maxval=0.15)
    p.escape_speed_mps = pl.getfloat("escape_speed_mps", 0.05, above=0.0, maxval=0.3)
    s.planning = p
    mi = config.optional_section("mission")
    m = Settings()
    m.dispatch_on_onset = mi.getboolean("dispatch_on_onset", True)
    m.onset_confidence = mi.getfloat("onset_confidence", 0.5, minval=0.0, maxval=1.0)
    m.confirm_s = mi.getfloat("confirm_s", 10.0, above=0.0, maxval=600.0)
    m.calm_s = mi.getfloat("calm_s", 5.0, minval=0.0, maxval=600.0)
    m.replan_s = mi.getfloat("replan_s", 2.0, above=0.0, maxval=600.0)
    m.stuck_after = mi.getint("stuck_after", 3, minval=2, maxval=100)
    m.stuck_near_m = mi.getfloat("stuck_near_m", 0.10, above=0.0, maxval=2.0)
    s.mission = m
    return s


def _read_install(config):
    """What the installation commands need (`nightstand room calibrate` / `enrol`): the floor
    markers the camera is calibrated from, as [[camera.markers]] tables."""
    sec = config.optional_section("camera")
    ins = Settings()
    raw, given = sec._raw("markers", [], "a list of floor markers")
    markers = []
    if given and not isinstance(raw, list):
        raise sec.error("markers", raw, "must be [[camera.markers]] tables (id, x, y, size)")
    seen = set()
    for i, m in enumerate(raw):
        where = "markers[%d]" % i
        if not isinstance(m, dict):
            raise sec.error(where, m, "must be a table: id, x, y, size (m), theta_deg")
        extra = [k for k in m if k not in MARKER_KEYS]
        if extra:
            raise sec.error(where + "." + extra[0], m[extra[0]],
                            "unknown marker key; known: %s" % ", ".join(MARKER_KEYS))  # fmt: skip
        for k in ("id", "x", "y", "size"):
            if k not in m:
                raise sec.error(where, m, "lacks %s (every marker has id, x, y, size)" % k)
        for k in MARKER_KEYS:
            v = m.get(k, 0)
            ok = not isinstance(v, bool) and isinstance(v, (int, float)) and v == v
            ok = ok and abs(v) < 1e6 and (k != "id" or isinstance(v, int) and 0 <= v < 1000)
            ok = ok and (k != "size" or 0.02 <= v <= 2.0)
            if not ok:
                raise sec.error(where + "." + k, v, MARKER_HELP[k])
        if m["id"] in seen:
            raise sec.error(where + ".id", m["id"], "is listed twice: each marker id once")
        seen.add(m["id"])
        markers.append({"id": m["id"], "x": float(m["x"]), "y": float(m["y"]),
                        "size": float(m["size"]),
                        "theta_deg": float(m.get("theta_deg", 0.0))})  # fmt: skip
    ins.markers = markers
    return ins


MARKER_KEYS = ("id", "x", "y", "size", "theta_deg")
MARKER_HELP = {
    "id": "must be the marker's ArUco id (an integer 0..999)",
    "x": "must be the marker centre's x in metres (a number)",
    "y": "must be the marker centre's y in metres (a number)",
    "size": "must be the marker's side in metres, black border included (0.02 to 2)",
    "theta_deg": "must be the direction its top edge faces, in degrees (0 = +x)",
}


def read_room(config):
    s = _read_common(config, "room", ROOM_DEVICES, ROBOT_DEVICES)
    s.install = _read_install(config)
    from host.room import extras  # the room side only: never imported under MicroPython

    s.extras = extras.read(config)
    return _read_room_sections(config, s)


def _read_options(config, section):
    """One of the robot's sections, as host/robot/options.py defines its options."""
    sec = config.optional_section(section)
    out = Settings()
    for key, kind, default, a, b in OPTIONS[section]:
        if kind == NUMBER:
            value = sec.getfloat(key, default, minval=a, maxval=b)
        elif kind == CHOICE:
            value = sec.getint(key, default)
            if value not in a:
                raise sec.error(key, value, "must be one of %s (%s)"
                                % (", ".join(str(v) for v in a), b))  # fmt: skip
        else:  # BOX
            value, given = sec._raw(key, default, "[x0, y0, x1, y1] in metres")
            if given:
                ok = isinstance(value, list) and len(value) == 4
                for v in value if ok else ():
                    ok = ok and not isinstance(v, bool) and isinstance(v, (int, float)) and v == v
                if not ok:
                    raise sec.error(key, value, "must be four numbers [x0, y0, x1, y1] (m): %s" % b)
                value = [float(v) for v in value]
        setattr(out, key, value)
    return out


def read_robot(config):
    s = _read_common(config, "robot", ROBOT_DEVICES, ROOM_DEVICES)
    s.base = _read_options(config, "base")
    s.safety = _read_options(config, "safety")
    s.follower = _read_options(config, "follower")
    if s.safety.near_speed_mps > s.base.max_speed_mps:
        raise config.section("safety").error(
            "near_speed_mps", s.safety.near_speed_mps,
            "must be at most [base] max_speed_mps (%s)" % s.base.max_speed_mps)  # fmt: skip
    return s


READERS = {"room": read_room, "robot": read_robot}


def load_gateway_config(path, side):
    """Load a gateway's config (with its devices_file), read it, check nothing is left over.

    Returns its Settings; raises ConfigError (one line: file, key, value, what is allowed)."""
    from host import config as cfg

    if side not in READERS:
        raise ConfigError("unknown gateway %r: room or robot" % (side,))
    config = cfg.load(path)
    devices_path = config.top.getpath("devices_file", None)
    if devices_path is not None:
        # a device map (what `nightstand sim --devices-out` writes): only its [devices] table
        config.merge_under(cfg.load_data(devices_path), devices_path, sections=("devices",))
        _check_device_map(config, devices_path)
    settings = READERS[side](config)
    config.check_unused()
    return settings


def _check_device_map(config, devices_path):
    sec = config.section("devices")
    known = ROOM_DEVICES + ROBOT_DEVICES
    for name in sec.options():
        if config.origin("devices", name) == devices_path and name not in known:
            raise sec.error(name, sec._values[name],
                            "is not a device of the home; known devices: %s"
                            % ", ".join(known))  # fmt: skip
        if config.origin("devices", name) == devices_path:
            sec.asked.add(name)  # the other gateway's devices in a shared map: not ours to read

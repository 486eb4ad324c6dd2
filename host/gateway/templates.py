"""The commented configs `nightstand room init` / `nightstand robot init` write.

Every option in them is one that host/gateway/settings.py reads (a test loads each template
through the validator); the sections the gateways will add are here as comments.
"""

from __future__ import annotations

import json

ROOM_TOML = """\
# The room gateway: `nightstand room run --config room.toml`
# Relative paths are taken from this file's folder.  Check it with `nightstand room check`.

# Where the gateway keeps what must survive a restart (radio freshness, the last path id,
# calibrations, the learnt background) and its logs.  Only one room gateway may use it.
state_dir = "state"

# The devices can be listed below, or taken from a device map such as the one
# `nightstand sim --devices-out devices.toml` writes (its robot-side devices are left to the
# robot gateway).  A device named below wins over the map.
# devices_file = "devices.toml"

[devices]
# Serial devices by path or pyserial URL: /dev/serial/by-id/... (stable across replugs),
# spy:///dev/ttyACM0 (logs every byte), socket://host:port (ser2net), rfc2217://host:port.
bedsense = "/dev/serial/by-id/usb-Arduino_Uno_BEDSENSE-if00"   # the bed board (load cells)
xbee_room = "/dev/serial/by-id/usb-FTDI_XBee_ROOM-if00-port0"  # the room's XBee radio
# The ceiling camera: anything OpenCV opens (0, /dev/video0, http://camera/stream.mjpg).
camera = "/dev/video0"

[radio]
# The key shared with the robot (hex, mode 0600); `init` wrote it, and the robot has a copy.
key_file = "radio.key"
# The robot's XBee address (16 hex digits, SH then SL), or "auto": learnt from the first
# frame the robot signs with the shared key.
peer = "auto"
baud = 115200          # the XBee's serial rate (set by `nightstand radio setup`)
protocol = "zigbee"    # zigbee (XBee ZB) or 802.15.4 (Series 1)

[logging]
level = "info"         # debug, info, warning or error (--log-level overrides it)
# file = "state/logs/room.log"   # default: logs/room.log in the state directory
max_bytes = 5000000    # rotate at this size ...
backups = 5            # ... keeping this many old files

# Floor coordinates are metres in the camera's floor frame (the frame the floor markers were
# measured in by `nightstand room calibrate camera`); angles are degrees.
[camera]
floor_width_m = 5.0    # the floor the camera watches: x from 0 to this ...
floor_depth_m = 4.0    # ... and y from 0 to this
cell_m = 0.02          # the obstacle map's cell
fix_max_age_s = 1.0    # a camera sighting older than this is no start for a plan
# What has changed and then stood still this long (a chair moved for good) is learnt into the
# background, kept in the state directory across restarts; `calibrate camera` forgets it.
absorb_s = 30.0

[bed]
# The calibration (`nightstand room calibrate bed`) and the person's lying baseline
# (`nightstand room enrol`) are read from the state directory.
# model = "my-model.json"   # default: the pose model that ships with the package
sample_rate_hz = 10.0  # the bed board's LOAD_SAMPLE rate
centre_x = 1.0         # the bed's footprint on the floor: its centre ...
centre_y = 2.6
length_m = 2.0         # ... head to foot (the head end towards -x before turning by theta)
width_m = 1.6
theta = 0.0

# Where the robot waits beside the bed, one point per side (left/right as the person lies on
# their back), facing the bed; the side the person sits up on decides which.
[service_point.left]
x = 2.45
y = 3.0
theta = 180.0

[service_point.right]
x = 1.3
y = 1.35
theta = 90.0

[base_point]           # the robot's home
x = 0.5
y = 0.5
theta = 0.0

[planning]
robot_radius_m = 0.35  # half the robot's width, bumpers included
margin_m = 0.05        # kept clear beyond the radius
tracking_allowance_m = 0.03  # paths keep this more for the corners the robot cuts (0..0.3 m)
revalidate_s = 0.5     # how often a new obstacle map re-checks the path ahead while driving
max_speed_mps = 0.3    # sent with every path (the robot slows further near the person)
pose_tolerance_m = 0.05  # the camera's fix may put the robot this far into an obstacle: it
                         # creeps out of it first; deeper, it does not move by itself
escape_speed_mps = 0.05  # ... at this speed

[mission]
dispatch_on_onset = true   # set off as a sit-up begins, not only once it is done
onset_confidence = 0.5     # ... when the bed is at least this sure
confirm_s = 10.0           # an onset with no sit-up this long after: the robot is called back
calm_s = 5.0               # back in bed and still this long before a held trip goes on
replan_s = 2.0             # a blocked trip tries a new plan this often
stuck_after = 3            # this many failed plans in a row from one place: held, with an alert,
stuck_near_m = 0.10        # ... until the camera sees it moved this far, or the way clear

# The care home's alerts (logged, shown to the live view, published over MQTT); [mqtt] needs
# this section.  Night hours are local time and may wrap past midnight.
# [alerts]
# night_start = "22:00"
# night_end = "07:00"
# out_of_bed_min = 20.0     # out of bed at night longer than this (1..600 min)
# no_movement_min = 120.0   # in bed with no movement this long (5..1440 min) ...
# movement_kg = 2.0         # ... where moving is a cell's load changing by this (0.2..50 kg)
# stuck_s = 60.0            # a trip with no progress this long: stuck (5..3600 s) ...
# progress_m = 0.10         # ... progress being the camera seeing the robot this much further

# The care home's MQTT broker: Home Assistant discovery, state, alerts and (if allowed) commands.
# [mqtt]
# host = "broker.care.home"
# room = "room-12"              # this room's id in topics and entity ids (a-z, 0-9, _, -)
# name = "Room 12"              # what Home Assistant shows
# port = 8883                   # default 1883, or 8883 with tls
# username = "room-12"          # this gateway's broker user ...
# password_file = "mqtt.pass"   # ... and its password on one line (mode 0600, like radio.key)
# tls = true
# ca_file = "ca.crt"            # the broker's CA (default: the system's)
# cert_file = "room-12.crt"     # a client certificate, if the broker asks for one ...
# key_file = "room-12.key"      # ... and its key
# base_topic = "nightstand"     # state on nightstand/room-12/state, ...
# discovery_prefix = "homeassistant"
# keepalive_s = 30
# reconnect_max_s = 30          # reconnect with a doubling wait up to this
# Call the nightstand / send it home from Home Assistant's buttons: off unless set, and only
# with username and password_file; the broker's ACL must let only the care home's users write
# to nightstand/room-12/command/#.  A command older than this is never carried out:
# commands = false
# command_max_age_s = 3.0

# The live view: a web page of the camera with the map, path and robot, the mission and why,
# the bed's night and the links (see the README).  Uncomment to serve it.
# [web]
# bind = "127.0.0.1"       # this machine only; any other address needs the token below
# port = 8080              # 0: any free port (the log line web_listening names it)
# token = "..."            # 16+ characters: then every request needs it (?token= or a Bearer
#                          # header); make one with
#                          # python3 -c 'import secrets; print(secrets.token_urlsafe())'
# allow_commands = false   # true: the page can call the nightstand / send it home (needs token)
# fps = 2.0                # pictures a second, at most (0.2 .. 5)
# jpeg_quality = 70
# max_width = 800          # px: a wider camera image is scaled down
# timeline_hours = 8.0     # how far back the bed's pose timeline goes
# max_clients = 8          # open pages at once

# Recording the night for `nightstand room replay` and Foxglove/Lichtblick (what the gateway saw
# and decided, and why).  `nightstand room run --record FILE.mcap` records with these settings.
# [record]
# path = "state/recordings/room-%Y%m%d-%H%M%S.mcap"  # strftime fields; never overwritten
# frame_interval_s = 1.0   # one camera frame (JPEG) kept every this often; 0: every frame
# jpeg_quality = 75        # 10..100
# frame_scale = 0.5        # the frames at this share of their size (0.5: 320x240)

# The room live in Foxglove or Lichtblick (Open connection -> ws://127.0.0.1:8765).  Read-only,
# and without authentication: any other host needs allow_remote = true (or use ssh -L 8765:...).
# [foxglove]
# host = "127.0.0.1"
# port = 8765
# frame_interval_s = 0.2   # camera frames sent at most this often
# jpeg_quality = 70
# frame_scale = 1.0
"""

ROBOT_TOML = """\
# The robot gateway: `nightstand robot run --config robot.toml`
# Relative paths are taken from this file's folder.  Check it with `nightstand robot check`.

# Where the gateway keeps what must survive a restart (radio freshness, the last path) and its
# logs.  Only one robot gateway may use it.
state_dir = "state"

# The devices can be listed below, or taken from a device map such as the one
# `nightstand sim --devices-out devices.toml` writes (its room-side devices are left to the
# room gateway).  A device named below wins over the map.
# devices_file = "devices.toml"

[devices]
# Serial devices by path or pyserial URL: /dev/serial/by-id/... (stable across replugs),
# spy:///dev/ttyUSB0 (logs every byte), socket://localhost:8101 (MobileSim), rfc2217://...
nightstand = "/dev/serial/by-id/usb-Arduino_Nano_NIGHTSTAND-if00"  # door, trays, Nunchuck, IR
pioneer = "/dev/serial/by-id/usb-Prolific_PL2303-if00-port0"       # the P3-AT base (P2OS)
xbee_robot = "/dev/serial/by-id/usb-FTDI_XBee_ROBOT-if00-port0"    # the robot's XBee radio

[radio]
# The key shared with the room (hex, mode 0600): a copy of the room's radio.key.
key_file = "radio.key"
# The room's XBee address (16 hex digits, SH then SL), or "auto": learnt from the first
# frame the room signs with the shared key.
peer = "auto"
baud = 115200          # the XBee's serial rate (set by `nightstand radio setup`)
protocol = "zigbee"    # zigbee (XBee ZB) or 802.15.4 (Series 1)

[logging]
level = "info"         # debug, info, warning or error (--log-level overrides it)
# file = "state/logs/robot.log"  # default: logs/robot.log in the state directory
max_bytes = 5000000
backups = 5

[base]
baud = 9600            # the P2OS port's rate (9600 on a P3-AT; 9600..115200)
max_speed_mps = 0.5    # top speed away from the person (0.05..1.0 m/s)
max_turn_dps = 60      # top turn rate (5..180 deg/s)
stop_decel_mps2 = 0.6  # how hard the base brakes on a safety stop (0.05..2.0 m/s^2)
turn_accel_dps2 = 200  # how fast a turn speeds up (50..300 deg/s^2; a P3-AT's own is 100)

[safety]
# The base is stopped when no valid frame came from the room for this long (0.1..0.5 s; the
# room sends one at least every 0.2 s, and every camera frame while it sees the robot) ...
radio_timeout_s = 0.4
# ... or when the newest camera fix of the robot is older than this while driving (0.2..2.0 s).
fix_max_age_s = 1.0
near_person_m = 1.0    # within this of the person (1.0..3.0 m) ...
near_speed_mps = 0.3   # ... the speed is at most this (0.05..0.3 m/s)
ramp_m = 0.5           # beyond it the limit rises to max_speed_mps over this distance
person_max_age_s = 1.0 # an older position of the person counts as unknown
# Where the person may be when the room does not know (x0, y0, x1, y1 in m, room frame):
# the robot then keeps the slow speed near it.  Without it: slow everywhere.
# bedside = [0.0, 2.0, 1.6, 4.0]

[follower]
lookahead_m = 0.35         # pure pursuit look-ahead (0.1..1.5 m)
goal_tol_m = 0.03          # arrived within this of the goal (0.01..0.3 m)
heading_tol_rad = 0.05     # ... and this of the goal heading
max_accel_mps2 = 0.3       # speeding up (0.05..1.0 m/s^2)
decel_mps2 = 0.25          # slowing down for the goal (0.05..1.0 m/s^2)
lateral_accel_mps2 = 0.3   # slower on curves (0.05..1.0 m/s^2)
max_off_path_m = 0.4       # farther than this from the path: stop, tell the room (0.1..1.0 m)
"""

# What `nightstand room calibrate camera` needs: the floor markers, as surveyed (kept apart from
# the gateway's own sections so that each can change without touching the other).
CAMERA_MARKERS_TOML = """
# The floor markers `nightstand room calibrate camera` calibrates the camera from: at least two
# (four near the corners is best) ArUco 4x4 markers flat on the floor, in view, off the paths.
# Measure each centre from the room's origin corner (x along one wall, y along the other, in
# metres), its side (black border included) and which way its top edge faces (0 = +x), e.g.:
# [[camera.markers]]
# id = 0
# x = 0.20
# y = 0.20
# size = 0.20
# theta_deg = 0
"""


def markers_toml(markers: list[dict]) -> str:
    """[[camera.markers]] tables for surveyed markers (id, x, y, size, theta_deg)."""
    out = []
    for m in markers:
        out.append("[[camera.markers]]")
        out += [f"{k} = {m[k]!r}" for k in ("id", "x", "y", "size") if k in m]
        out.append(f"theta_deg = {float(m.get('theta_deg', 0.0))!r}")
        out.append("")
    return "\n".join(out)


TEMPLATES = {
    "room": ("room.toml", ROOM_TOML + CAMERA_MARKERS_TOML),
    "robot": ("robot.toml", ROBOT_TOML),
}


def render(side: str, devices_file: str | None = None) -> str:
    """The template; with devices_file, its devices come from that map (`nightstand sim
    --devices-out`) and the example device lines are commented out."""
    text = TEMPLATES[side][1]
    if devices_file is None:
        return text
    text = text.replace(
        '# devices_file = "devices.toml"', f"devices_file = {json.dumps(devices_file)}"
    )
    head, rest = text.split("[devices]\n", 1)
    body, tail = rest.split("\n[radio]", 1)
    body = "\n".join(
        line if not line or line.startswith("#") else "# " + line for line in body.split("\n")
    )
    return head + "[devices]\n" + body + "\n[radio]" + tail

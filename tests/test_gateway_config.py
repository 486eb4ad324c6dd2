"""`nightstand room|robot init` and `check`: the templates load through the validator, one key
is shared by both sides, and a wrong config is one clear line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from host.config import ConfigError
from host.gateway.settings import load_gateway_config
from host.gateway.templates import TEMPLATES
from host.statedir import read_key

EXE = str(Path(sys.executable).parent / "nightstand")


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=60)


def test_init_writes_both_sides_with_one_private_key_and_the_templates_check(tmp_path):
    room, robot = tmp_path / "room", tmp_path / "robot"
    p = run("room", "init", str(room))
    assert p.returncode == 0, p.stderr
    assert "nightstand robot init DIR --key radio.key" in p.stdout
    p = run("robot", "init", str(robot), "--key", str(room / "radio.key"))
    assert p.returncode == 0, p.stderr
    key = read_key(room / "radio.key")
    assert len(key) == 32 and read_key(robot / "radio.key") == key
    for side, folder in (("room", room), ("robot", robot)):
        assert os.stat(folder / "radio.key").st_mode & 0o777 == 0o600
        name, text = TEMPLATES[side]
        assert (folder / name).read_text() == text
        p = run(side, "check", "--config", str(folder / name))
        assert p.returncode == 0, p.stderr
        assert "OK" in p.stdout and "(32 bytes)" in p.stdout
    s = load_gateway_config(str(room / "room.toml"), "room")
    assert s.devices.bedsense.startswith("/dev/serial/by-id/") and s.devices.camera == "/dev/video0"
    assert s.state_dir == f"{room}/state" and s.logging.file == f"{room}/state/logs/room.log"
    assert s.radio.key_file == f"{room}/radio.key" and s.radio.peer == "auto"
    r = load_gateway_config(str(robot / "robot.toml"), "robot")
    assert set(vars(r.devices)) == {"nightstand", "pioneer", "xbee_robot"}


def test_init_keeps_an_existing_config_and_refuses_a_readable_key(tmp_path):
    assert run("room", "init", str(tmp_path)).returncode == 0
    p = run("room", "init", str(tmp_path))
    assert p.returncode == 2 and "exists; --force to overwrite it" in p.stderr
    os.chmod(tmp_path / "radio.key", 0o644)
    p = run("robot", "init", str(tmp_path / "robot"), "--key", str(tmp_path / "radio.key"))
    assert p.returncode == 2 and f"chmod 600 {tmp_path}/radio.key" in p.stderr
    p = run("room", "check", "--config", str(tmp_path / "room.toml"))
    assert p.returncode == 2 and "chmod 600" in p.stderr and "Traceback" not in p.stderr


def _config(tmp_path: Path, side: str, edit: str = "", extra: str = "") -> str:
    name, text = TEMPLATES[side]
    if edit:
        old, new = edit.split(" => ")
        new = new.replace("\\n", "\n")
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text + extra)
    return str(path)


@pytest.mark.parametrize(
    "side, edit, extra, message",
    [
        ("room", "bedsense = => bedsens =", "",
         "room.toml: option bedsense is missing in [devices]: it must be a device path or URL; "
         'is bedsens = "/dev/serial/by-id/usb-Arduino_Uno_BEDSENSE-if00" a misspelling of it?'),
        ("room", "camera = => camera = 0 #", "", 'devices.camera = 0: must be a string'),
        ("room", "", '\n[planing]\nradius = 0.3\n',
         "unknown section [planing] (options radius); allowed sections: [alerts], [base_point], "
         "[bed], [camera], [devices], [foxglove], [logging], [mission], [mqtt], [planning], "
         "[radio], [record], [service_point.left], [service_point.right], [web]"),
        ("room", 'level = "info" => level = "loud"', "",
         'logging.level = "loud": must be one of debug, error, info, warning'),
        ("room", "baud = 115200 => baud = 1200", "",
         "radio.baud = 1200: must be one of 9600, 19200, 38400, 57600, 115200, 230400"),
        ("room", 'peer = "auto" => peer = "0013A200"', "",
         'radio.peer = "0013A200": must be the other side\'s XBee address as 16 hex digits'),
        ("robot", 'xbee_robot = => pioneer2 = "/dev/x"\\nxbee_robot =', "",
         'devices.pioneer2 = "/dev/x": unknown option in [devices]'),
        ("robot", '[devices] => [devices]\\nbedsense = "/dev/ttyACM9"', "",
         'devices.bedsense = "/dev/ttyACM9": the bed board (load cells) belongs to the room '
         "gateway's config"),
        ("robot", 'pioneer = "/dev/serial/by-id/usb-Prolific_PL2303-if00-port0" => '
         'pioneer = "tcp://localhost:8101"', "",
         'devices.pioneer = "tcp://localhost:8101": scheme tcp:// is not one of spy://, '
         "socket://, rfc2217://"),
        ("robot", 'nightstand = => # nightstand =', "",
         "option nightstand is missing in [devices]"),
        ("robot", "max_bytes = 5000000 => max_bytes = 10", "",
         "logging.max_bytes = 10: must be at least 10000"),
    ],
)  # fmt: skip
def test_a_wrong_config_is_one_line_naming_key_value_and_what_is_allowed(
    tmp_path, side, edit, extra, message
):
    path = _config(tmp_path, side, edit, extra)
    with pytest.raises(ConfigError) as e:
        load_gateway_config(path, side)
    assert message in e.value.reason and "\n" not in e.value.reason
    p = run(side, "check", "--config", path)
    assert p.returncode == 2 and message in p.stderr and "Traceback" not in p.stderr


def test_a_shared_device_map_gives_each_gateway_its_own_devices(tmp_path):
    # the same shape `nightstand sim --devices-out` writes (a test with the real sim holds that)
    (tmp_path / "devices.toml").write_text(
        '[devices]\nxbee_room = "/run/a"\nxbee_robot = "/run/b"\nbedsense = "/run/c"\n'
        'nightstand = "/run/d"\npioneer = "/run/e"\ncamera = "http://127.0.0.1:1/s.mjpg"\n\n'
        '[control]\nurl = "http://127.0.0.1:2"\n'
    )
    devices = 'devices_file = "devices.toml"\n[radio]\nkey_file = "radio.key"\n'
    places = "".join(
        f"[{p}]\nx = 1.0\ny = 1.0\ntheta = 0.0\n"
        for p in ("service_point.left", "service_point.right", "base_point")
    )
    (tmp_path / "room.toml").write_text(devices + '[devices]\ncamera = "0"\n' + places)  # own wins
    (tmp_path / "robot.toml").write_text(devices)
    room = load_gateway_config(str(tmp_path / "room.toml"), "room")
    assert vars(room.devices) == {"bedsense": "/run/c", "xbee_room": "/run/a", "camera": "0"}
    robot = load_gateway_config(str(tmp_path / "robot.toml"), "robot")
    assert vars(robot.devices) == {"nightstand": "/run/d", "pioneer": "/run/e",
                                   "xbee_robot": "/run/b"}  # fmt: skip
    (tmp_path / "devices.toml").write_text('[devices]\ntoaster = "/run/t"\n')
    with pytest.raises(ConfigError) as e:
        load_gateway_config(str(tmp_path / "robot.toml"), "robot")
    assert e.value.reason.startswith(f"{tmp_path}/devices.toml: devices.toaster")
    assert "is not a device of the home" in e.value.reason

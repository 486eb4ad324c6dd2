"""The config reader: typed, range-checked getters; unknown keys and sections named with their
value and what is allowed; TOML and JSON read into one model."""

from __future__ import annotations

import json

import pytest

from host import config as cfg
from host.config import ConfigError

TEXT = """
state_dir = "state"
[radio]
key_file = "keys/radio.key"
baud = 115200
retries = 3
gain = 0.5
enabled = true
mode = "api2"
[service_point.left]
x = 1.0
"""


def test_typed_getters_and_defaults():
    c = cfg.loads(TEXT, "/etc/nightstand/room.toml", "/etc/nightstand")
    r = c.section("radio")
    assert r.getint("baud", minval=9600) == 115200
    assert r.getfloat("gain", above=0, below=1) == 0.5
    assert r.getfloat("retries") == 3.0  # an integer is a number too
    assert r.getboolean("enabled") is True
    assert r.getchoice("mode", {"api1": 1, "api2": 2}) == 2
    assert r.getpath("key_file") == "/etc/nightstand/keys/radio.key"
    assert r.getint("missing", 7) == 7 and r.getchoice("proto", ["zb", "s1"], "zb") == "zb"
    assert c.top.getpath("state_dir") == "/etc/nightstand/state"
    assert [s.name for s in c.sections_with_prefix("service_point")] == ["service_point.left"]
    c.section("service_point.left").getfloat("x")
    c.check_unused()  # everything was read


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda r: r.getint("gain"), "radio.gain = 0.5: must be an integer"),
        (lambda r: r.getint("baud", maxval=57600), "radio.baud = 115200: must be at most 57600"),
        (lambda r: r.getint("retries", minval=5), "radio.retries = 3: must be at least 5"),
        (lambda r: r.getfloat("gain", above=0.5), "radio.gain = 0.5: must be above 0.5"),
        (lambda r: r.getfloat("gain", below=0.5), "radio.gain = 0.5: must be below 0.5"),
        (lambda r: r.getfloat("mode"), 'radio.mode = "api2": must be a number'),
        (lambda r: r.getboolean("mode"), 'radio.mode = "api2": must be true or false'),
        (lambda r: r.getchoice("mode", ["api1"]), 'radio.mode = "api2": must be one of api1'),
        (lambda r: r.get("baud"), "radio.baud = 115200: must be a string"),
        (
            lambda r: r.getint("absent"),
            "option absent is missing in [radio]: it must be an integer",
        ),
    ],
)
def test_bad_values_name_the_file_key_value_and_what_is_allowed(call, message):
    r = cfg.loads(TEXT, "room.toml").section("radio")
    with pytest.raises(ConfigError) as e:
        call(r)
    assert e.value.reason.startswith("room.toml: ")
    assert message in e.value.reason


def test_an_unknown_option_is_named_with_its_value_and_the_allowed_ones():
    c = cfg.loads('[radio]\nkey_file = "k"\nkee_file = "typo"\n', "room.toml")
    c.section("radio").getpath("key_file")
    c.section("radio").getint("baud", 115200)  # asked, absent: still allowed
    with pytest.raises(ConfigError) as e:
        c.check_unused()
    assert e.value.reason == (
        'room.toml: radio.kee_file = "typo": unknown option in [radio]; '
        "allowed there: baud, key_file"
    )


def test_an_unknown_section_is_named_with_its_options_and_the_allowed_sections():
    c = cfg.loads("[radio]\nbaud = 9600\n[radoi]\nbaud = 9600\n", "room.toml")
    c.section("radio").getint("baud")
    c.has_section("logging")
    with pytest.raises(ConfigError) as e:
        c.check_unused()
    assert e.value.reason == (
        "room.toml: unknown section [radoi] (options baud); allowed sections: [logging], [radio]"
    )


def test_a_missing_section_and_bad_files_are_one_clear_line(tmp_path):
    with pytest.raises(ConfigError, match=r"section \[devices\] is missing"):
        cfg.loads("x = 1\n", "room.toml").section("devices")
    bad = tmp_path / "room.toml"
    bad.write_text("[radio\n")
    with pytest.raises(ConfigError, match=r"room.toml is not valid TOML: .*line 1"):
        cfg.load(str(bad))
    with pytest.raises(ConfigError, match="cannot read config file .*nope.toml"):
        cfg.load(str(tmp_path / "nope.toml"))
    with pytest.raises(ConfigError, match="must end in .toml or .json"):
        cfg.load(str(tmp_path / "room.ini"))
    with pytest.raises(ConfigError, match=r"radio.gain = nan: must be a finite number"):
        cfg.loads("[radio]\ngain = nan\n", "room.toml")
    with pytest.raises(ConfigError, match=r"radio.gain = inf: must be a finite number"):
        cfg.loads('{"radio": {"gain": Infinity}}', "robot.json")


def test_json_reads_into_the_same_model_with_the_same_errors(tmp_path):
    p = tmp_path / "robot.json"
    p.write_text(json.dumps({"state_dir": "s", "radio": {"baud": 115200, "key_file": "k"}}))
    c = cfg.load(str(p))
    assert c.section("radio").getint("baud") == 115200
    assert c.section("radio").getpath("key_file") == f"{tmp_path}/k"
    with pytest.raises(ConfigError) as e:
        c.check_unused()
    assert (
        "unknown option in the top level" in e.value.reason and 'state_dir = "s"' in e.value.reason
    )
    p.write_text("{")
    with pytest.raises(ConfigError, match="robot.json is not valid JSON"):
        cfg.load(str(p))


def test_urls_and_booleans_from_strings():
    c = cfg.loads(
        '[d]\na = "spy:///dev/ttyUSB0"\nb = "socket://localhost:8101"\nc = "/dev/ttyACM0"\n'
        'e = "spy://"\nf = "yes"\ng = ""\nh = "tcp://x"\n',
        "robot.toml",
    )
    d = c.section("d")
    assert d.geturl("a", schemes=("spy", "socket")) == "spy:///dev/ttyUSB0"
    assert d.geturl("b", schemes=("spy", "socket")) == "socket://localhost:8101"
    assert d.geturl("c", schemes=("spy",)) == "/dev/ttyACM0"
    with pytest.raises(ConfigError, match=r'd.e = "spy://": names no device after spy://'):
        d.geturl("e")
    with pytest.raises(ConfigError) as e:
        d.geturl("h", schemes=("spy", "socket"))
    assert e.value.reason == (
        'robot.toml: d.h = "tcp://x": scheme tcp:// is not one of spy://, socket:// '
        "(or a device path such as /dev/ttyUSB0)"
    )
    assert d.getboolean("f") is True
    with pytest.raises(ConfigError, match=r'd.g = "": must not be empty'):
        d.geturl("g")


def test_the_robot_config_reads_the_same_under_micropython():
    """The robot gateway may run under MicroPython: same JSON, same settings, same errors."""
    import subprocess
    import sys

    from conftest import ROOT, run_micropython

    script = ROOT / "tests" / "mpy" / "check_config.py"
    mpy = run_micropython(script)
    assert mpy.returncode == 0, f"micropython failed:\n{mpy.stdout}\n{mpy.stderr}"
    cpy = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True,
                         text=True, timeout=60, check=True)  # fmt: skip
    got, want = json.loads(mpy.stdout), json.loads(cpy.stdout)
    assert got == want
    assert got["good"]["ok"]["devices"]["pioneer"] == "socket://localhost:8101"
    errors = [b["error"] for b in got["bad"]]
    assert "radio.baud = 1.5: must be an integer" in errors[0]
    assert "scheme tcp:// is not one of" in errors[1]
    assert "16 hex digits" in errors[2]
    assert 'devices.pioneeer = "/dev/d": unknown option in [devices]' in errors[3]
    assert "unknown section [mision]" in errors[4]
    assert 'is nightstnd = "/dev/a" a misspelling of it?' in errors[5]
    assert "follower.lookahead_m = 2.0: must be at most 1.5" in errors[6]
    assert "base.baud = 4800: must be one of 9600, 19200, 38400, 57600, 115200" in errors[7]
    assert "safety.bedside = [0, 1, 2]: must be four numbers" in errors[8]
    assert "near_speed_mps = 0.25: must be at most [base] max_speed_mps (0.2)" in errors[9]
    assert got["good"]["ok"]["follower"]["lookahead_m"] == 0.35

"""The robot gateway's own config sections: [base] [safety] [follower], validated on load."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from host.config import ConfigError
from host.gateway.settings import load_gateway_config
from host.gateway.templates import ROBOT_TOML
from host.robot.app import RobotApp
from host.robot.gateway import app_config

EXE = str(Path(sys.executable).parent / "nightstand")


def write(tmp_path: Path, extra: str) -> Path:
    p = tmp_path / "robot.toml"
    text = ROBOT_TOML.split("[base]\n")[0]  # the template without its [base] [safety] [follower]
    p.write_text(text + "\n" + extra)
    return p


def test_the_template_sections_are_read_and_reach_the_core(tmp_path):
    p = tmp_path / "robot.toml"
    p.write_text(ROBOT_TOML)
    s = load_gateway_config(str(p), "robot")
    assert s.base.max_speed_mps == 0.5 and s.base.baud == 9600
    assert s.safety.radio_timeout_s == 0.4 and s.safety.near_speed_mps == 0.3
    assert s.safety.bedside is None and s.follower.lookahead_m == 0.35
    app = RobotApp(app_config(s))
    assert app.gov.max_speed == 0.5 and app.sup.radio_timeout_s == 0.4
    assert app.follower.max_fix_age_s == s.safety.fix_max_age_s


def test_the_template_and_the_core_take_their_defaults_from_the_one_table():
    """host/robot/options.py: the template shows each option at its default, and RobotApp
    given no config runs on those defaults too."""
    import tomllib

    from host.robot.options import OPTIONS, defaults

    shown = tomllib.loads(ROBOT_TOML)
    for section, rows in OPTIONS.items():
        for key, _kind, default, _a, _b in rows:
            assert shown[section].get(key) == default, (section, key)  # bedside: commented out
    got = []
    for app in (RobotApp(), RobotApp({name: defaults(name) for name in OPTIONS})):
        fo = app.follower
        got.append((app.max_speed, app.sup.radio_timeout_s, app.gov.near_m, app.gov.bedside,
                    fo.lookahead_m, fo.max_off_path_m, fo.brake))  # fmt: skip
    assert got[0] == got[1] == (0.5, 0.4, 1.0, None, 0.35, 0.4, 0.6)


def test_sections_may_be_left_out(tmp_path):
    s = load_gateway_config(str(write(tmp_path, "")), "robot")
    assert s.base.max_speed_mps == 0.5 and s.follower.goal_tol_m == 0.03


@pytest.mark.parametrize(
    "extra, words",
    [
        ("[base]\nmax_speed_mps = 3.0\n", ["base.max_speed_mps = 3.0", "at most 1.0"]),
        ("[base]\nbaud = 4800\n", ["base.baud = 4800", "9600, 19200"]),
        ("[safety]\nradio_timeout_s = 2\n", ["safety.radio_timeout_s = 2", "at most 0.5"]),
        ("[safety]\nnear_speed_mps = 0.5\n", ["safety.near_speed_mps = 0.5", "at most 0.3"]),
        ("[base]\nmax_speed_mps = 0.2\n[safety]\nnear_speed_mps = 0.25\n",
         ["safety.near_speed_mps = 0.25", "[base] max_speed_mps (0.2)"]),
        ("[safety]\nbedside = [1, 2]\n", ["safety.bedside = [1, 2]", "four numbers"]),
        ("[follower]\nlookahead = 0.3\n", ["follower.lookahead", "unknown"]),
        ("[follower]\ngoal_tol_m = \"small\"\n", ["follower.goal_tol_m", "must be a number"]),
    ],
)  # fmt: skip
def test_a_bad_value_is_one_line_naming_key_value_and_what_is_allowed(tmp_path, extra, words):
    with pytest.raises(ConfigError) as e:
        load_gateway_config(str(write(tmp_path, extra)), "robot")
    text = e.value.reason
    assert "robot.toml" in text and "\n" not in text
    for w in words:
        assert w in text, text


def test_run_with_a_bad_config_says_so_in_one_line(tmp_path):
    p = write(tmp_path, "[base]\nmax_speed_mps = 3.0\n")
    r = subprocess.run([EXE, "robot", "run", "--config", str(p)], capture_output=True,
                       text=True, timeout=30)  # fmt: skip
    assert r.returncode == 2
    assert r.stderr.startswith("nightstand robot run: ") and len(r.stderr.splitlines()) == 1
    assert "max_speed_mps = 3.0" in r.stderr


def test_a_corrupt_radio_state_file_is_one_line_at_start(tmp_path):
    r = subprocess.run([EXE, "robot", "init", str(tmp_path / "robot")], capture_output=True,
                       text=True, timeout=30)  # fmt: skip
    assert r.returncode == 0, r.stderr
    state = tmp_path / "robot" / "state"
    state.mkdir()
    (state / "radio-robot.json").write_text("{not json")
    r = subprocess.run([EXE, "robot", "run", "--config", str(tmp_path / "robot" / "robot.toml")],
                       capture_output=True, text=True, timeout=30)  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = [line for line in r.stderr.splitlines() if not line.startswith("{")]
    assert len(lines) == 1 and "radio-robot.json: not valid JSON" in lines[0], r.stderr
    assert "Traceback" not in r.stderr

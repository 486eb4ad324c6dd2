"""The README's systemd units are ones a person can install: each parses as a unit file, runs a
`nightstand` gateway command that exists with a config, stops it with SIGTERM (the gateways'
safe stop) within a bounded time, and restarts it."""

from __future__ import annotations

import configparser
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXE = str(Path(sys.executable).parent / "nightstand")


def units() -> dict[str, configparser.ConfigParser]:
    text = (ROOT / "README.md").read_text()
    out = {}
    for block in re.findall(r"```ini\n(.*?)```", text, re.S):
        cp = configparser.ConfigParser(strict=True, interpolation=None)
        cp.optionxform = str  # systemd keys are case-sensitive
        cp.read_string(block)
        out[cp["Unit"]["Description"]] = cp
    return out


def test_one_unit_per_gateway_that_runs_it_and_stops_it_safely():
    found = units()
    sides = set()
    for desc, cp in found.items():
        svc = cp["Service"]
        argv = svc["ExecStart"].split()
        assert argv[0].endswith("/bin/nightstand") and argv[2] == "run", desc
        assert argv[3] == "--config" and argv[4].endswith(f"/{argv[1]}.toml"), desc
        sides.add(argv[1])
        assert svc["KillSignal"] == "SIGTERM" and svc["Restart"] == "always"
        assert 0 < float(svc["TimeoutStopSec"]) <= 10  # a stuck stop is killed, not waited on
        assert "dialout" in svc["SupplementaryGroups"].split()  # the serial ports
        assert cp["Install"]["WantedBy"] == "multi-user.target"
        p = subprocess.run([EXE, argv[1], "run", "--help"], capture_output=True, text=True,
                           timeout=60)  # fmt: skip
        assert p.returncode == 0 and "--config" in p.stdout, p.stderr
    assert sides == {"room", "robot"}
    assert "video" in found["Nightstand room gateway"]["Service"]["SupplementaryGroups"]

"""robot.toml as robot.json, for the robot gateway under MicroPython (CPython build step).

    python -m host.robot.json_config robot.toml [robot.json]

MicroPython has no TOML reader; the gateway's config model reads JSON with the same sections,
keys, ranges and errors (host/config.py, host/gateway/settings.py).  This writes the same config
as JSON beside the TOML file (so that relative paths such as key_file and state_dir mean the
same), after checking it exactly as `nightstand robot run` would.  A `devices_file` (a device
map in TOML) is merged in: the robot's own devices from it, as [devices] entries.
"""

from __future__ import annotations

import json
import sys
import tomllib
from pathlib import Path

from host.config import ConfigError
from host.gateway.settings import ROBOT_DEVICES, load_gateway_config


def export(toml_path: str | Path, json_path: str | Path | None = None) -> Path:
    """Check robot.toml, then write it as JSON; returns the JSON file's path."""
    src = Path(toml_path)
    load_gateway_config(str(src), "robot")  # one-line ConfigError for anything wrong
    data = tomllib.loads(src.read_text())
    devices_file = data.pop("devices_file", None)
    devices = dict(data.get("devices", {}))
    if devices_file is not None:
        path = Path(devices_file)
        if not path.is_absolute():
            path = src.parent / path
        table = tomllib.loads(path.read_text()).get("devices", {})
        for name in ROBOT_DEVICES:
            if name in table and name not in devices:  # the config's own entry wins
                devices[name] = table[name]
    data["devices"] = devices
    out = Path(json_path) if json_path is not None else src.with_suffix(".json")
    if out.resolve().parent != src.resolve().parent:
        raise ConfigError(f"{out}: write robot.json beside {src.name}, so that its relative "
                          "paths (key_file, state_dir) mean the same")  # fmt: skip
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    tmp.replace(out)
    load_gateway_config(str(out), "robot")  # what MicroPython will read must load
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) not in (1, 2):
        print("usage: python -m host.robot.json_config robot.toml [robot.json]", file=sys.stderr)
        return 2
    try:
        out = export(*args)
    except ConfigError as e:
        print(f"robot config: {e}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

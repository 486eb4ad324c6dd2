"""The room gateway's optional modules, each loaded by its config section (as Klipper loads its
extras): `[web]` the live view, `[mqtt]` the care-home bridge, `[record]` the MCAP recorder,
`[foxglove]` the live Foxglove server, `[alerts]` the care home's alerts (told to every tap as
decisions).

A module named here has:
- `read_settings(section) -> Settings`: every option it knows, range-checked (whatever it does
  not ask for is an unknown-option error, like any other section's);
- `make_tap(settings, gateway) -> RoomTap` (host/room/taps.py): built when the gateway starts.
A section that is absent loads nothing: its module is not even imported.
"""

from __future__ import annotations

import importlib
from typing import Any

from host.room.taps import RoomTap

EXTRAS = {
    "web": "host.room.web",
    "mqtt": "host.room.mqtt",
    "record": "host.room.record",
    "foxglove": "host.room.foxglove",
    "alerts": "host.room.alert_tap",
}


def _module(name: str) -> Any:
    return importlib.import_module(EXTRAS[name])


def read(config: Any) -> dict[str, Any]:
    """The settings of every extra whose section is in the config, by section name."""
    out = {}
    for name in EXTRAS:
        if config.has_section(name):
            out[name] = _module(name).read_settings(config.section(name))
    return out


def build(extras: dict[str, Any], gateway: Any) -> list[RoomTap]:
    """One tap per configured extra, in EXTRAS order."""
    return [_module(name).make_tap(extras[name], gateway) for name in EXTRAS if name in extras]

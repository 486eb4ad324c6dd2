"""Every figure `make bench` measures, kept for the README.

A section reports each figure it prints through `figure(key, value, unit, baselines)`: the key is
`section.name`, the baselines are the same-run measurements it is to be read against (a ratio
means little without them on a shared, noisy machine).  After each section `save()` merges the
run's figures into `bench/results.json` section by section (a run of one section replaces only
that section's figures) and stamps each section with when and where it ran, how long it took
and the machine's load average before and after (`started` / `finished`, called by
`python -m bench` around each section): on a shared machine the figures are read against it.

The README states a figure by writing its number followed by the figure's tag,
`165 000 frames/s<!--bench:protocol.board_decode_fps-->`: `python -m bench.readme` rewrites every
tagged number from the file, and `tests/test_readme_figures.py` fails when a tag names a figure
the file does not have or a number differs from it by more than its written precision.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results.json"

_run: dict[str, dict[str, Any]] = {}  # section -> key -> figure, this run
_started: dict[str, tuple[float, tuple[float, float, float]]] = {}  # section -> (t0, load)
_stamps: dict[str, dict[str, Any]] = {}  # section -> its run's stamp, once it has finished


def started(section: str) -> None:
    """A section begins: its time and the machine's load then go into its stamp (a shared
    machine's figures are read against the load they were measured under)."""
    _started[section] = (time.monotonic(), os.getloadavg())


def figure(key: str, value: float, unit: str, baselines: dict[str, float] | None = None,
           label: str = "") -> float:  # fmt: skip
    """Keep one figure of this run (key "section.name"); returns the value, for printing."""
    section, _, name = key.partition(".")
    if not section or not name:
        raise ValueError(f"figure key {key!r}: expected 'section.name'")
    if not isinstance(value, (int, float)) or value != value:
        raise ValueError(f"figure {key}: {value!r} is not a number")
    _run.setdefault(section, {})[name] = {
        "value": float(value),
        "unit": unit,
        "label": label,
        "baselines": {k: float(v) for k, v in (baselines or {}).items()},
    }
    return value


def slug(text: str) -> str:
    """A key part from a label: "16room 1024x1024" -> "16room_1024x1024"."""
    out = "".join(c if c.isalnum() else "_" for c in text.lower())
    return "_".join(p for p in out.split("_") if p)


def run_figures() -> dict[str, dict[str, Any]]:
    return {s: dict(f) for s, f in _run.items()}


def load(path: Path = RESULTS) -> dict[str, Any]:
    if not path.exists():
        return {"format": 1, "sections": {}}
    with open(path) as f:
        return json.load(f)


def finished(section: str) -> None:
    """A section ends: its stamp (when, where, how long, the load before and after) is fixed."""
    t0, load = _started.pop(section, (None, None))
    run = {"at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "machine": f"{platform.machine()}, {os.cpu_count()} cores",
           "python": platform.python_version(),
           "load_avg_end": [round(x, 2) for x in os.getloadavg()]}  # fmt: skip
    if t0 is not None:
        run["load_avg_start"] = [round(x, 2) for x in load]
        run["secs"] = round(time.monotonic() - t0, 1)
    _stamps[section] = run


def save(path: Path = RESULTS) -> Path:
    """Merge this run's sections into the file (atomically: a reader sees old or new, whole)."""
    doc = load(path)
    for section, figures in _run.items():
        if section not in _stamps:
            finished(section)
        doc["sections"][section] = {"run": _stamps[section], "figures": figures}
    tmp = path.with_suffix(".json.tmp")
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=1, sort_keys=True)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def lookup(doc: dict[str, Any], key: str) -> dict[str, Any] | None:
    section, _, name = key.partition(".")
    return doc.get("sections", {}).get(section, {}).get("figures", {}).get(name)

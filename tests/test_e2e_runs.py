"""The mission end to end, many times (slow: `make soak`): the paper's sequence 5 times, and 50
seeded random nights (sim_devices/world/randomize.py: the furniture where a draw puts it, the
base elsewhere, another person, a chair pushed into the way at a random point of the trip), each
run as `make demo` runs it (demo/run.py: `nightstand sim`, the installation commands, `nightstand
room run`, `nightstand robot run`), and held against the emulator's ground truth in its
summary.json.  NIGHTSTAND_E2E_RUNS sets how many random nights (default 50)."""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

import pytest

from sim_devices.world import randomize

ROOT = Path(__file__).resolve().parents[1]
RUN_TIMEOUT_S = 240
RANDOM_RUNS = int(os.environ.get("NIGHTSTAND_E2E_RUNS", "50"))
MARGIN_M = 0.05  # the room config's [planning] margin_m: never closer than this to anything


def run(scenario: str, out: Path) -> dict:
    p = subprocess.run([sys.executable, "-m", "demo.run", "--scenario", scenario, "--out",
                        str(out)], cwd=ROOT, capture_output=True, text=True,
                       timeout=RUN_TIMEOUT_S)  # fmt: skip
    summary = out / "summary.json"
    if not summary.exists():
        return {"success": False, "why": f"exit {p.returncode}: {p.stdout[-2000:]}{p.stderr}"}
    return json.loads(summary.read_text())


def test_every_random_night_is_solvable_and_the_same_for_its_seed():
    """The draws themselves (cheap, in make test): seeded, varied, and checked solvable."""
    a, b = randomize.scenario_dict(11), randomize.scenario_dict(11)
    assert a == b
    bases = {(randomize.scenario_dict(s)["room"]["base"]["x"]) for s in range(5)}
    assert len(bases) == 5  # the base moves from draw to draw
    with pytest.raises(randomize.RandomScenarioError, match="random:N"):
        randomize.seed_of("random:x")


@pytest.mark.slow
@pytest.mark.timeout(5 * RUN_TIMEOUT_S + 60)
def test_the_paper_sequence_five_times(tmp_path, held):
    runs = [run("demo", tmp_path / f"run{i}") for i in range(5)]
    for i, r in enumerate(runs):
        assert r["success"], (i, r.get("why"), r.get("events", [])[-10:])
    held("paper runs: collisions", sum(r["collisions"] for r in runs), "==", 0)
    held("paper runs: closest to anything (m)", min(r["min_clearance_m"] for r in runs), ">=",
         MARGIN_M, "m")  # fmt: skip
    key = "onset_to_moving_s" if "onset_to_moving_s" in runs[0] else "sat_up_onset_to_dispatch_s"
    held(f"paper runs: {key} median", statistics.median(r[key] for r in runs), "<=", 1.5, "s")


@pytest.mark.slow
@pytest.mark.timeout(RANDOM_RUNS * RUN_TIMEOUT_S + 60)
def test_random_nights(tmp_path, held):
    runs = {seed: run(f"random:{seed}", tmp_path / f"seed{seed}") for seed in range(RANDOM_RUNS)}
    failed = {s: r.get("why") or r.get("events", [])[-5:] for s, r in runs.items()
              if not r["success"]}  # fmt: skip
    for s, why in failed.items():
        print(f"random:{s} failed: {why}")
    held("random nights: succeeded", len(runs) - len(failed), ">=", len(runs) - len(runs) // 50)
    done = [r for r in runs.values() if "collisions" in r]
    held("random nights: collisions", sum(r["collisions"] for r in done), "==", 0)
    held("random nights: closest to anything (m)", min(r["min_clearance_m"] for r in done), ">=",
         MARGIN_M, "m")  # fmt: skip

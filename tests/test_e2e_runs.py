"""The mission end to end, many times (slow: `make soak`): the paper's sequence 5 times, and 50
seeded random nights (sim_devices/world/randomize.py: the furniture where a draw puts it, the
base elsewhere, another person, a chair pushed into the way at a random point of the trip), each
run as `make demo` runs it (demo/run.py: `nightstand sim`, the installation commands, `nightstand
room run`, `nightstand robot run`), and held against the emulator's ground truth in its
summary.json.  NIGHTSTAND_E2E_RUNS sets how many random nights (default 50), NIGHTSTAND_E2E_FIRST
the first seed (default 0: a soak in chunks on a shared machine, e.g. FIRST=20 RUNS=10).
`make test` runs one of the random nights (SAMPLE_NIGHT)."""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
import tomllib
import urllib.request
from pathlib import Path

import pytest

from sim_devices.world import randomize
from sim_devices.world.room import Room

ROOT = Path(__file__).resolve().parents[1]
RUN_TIMEOUT_S = 240
RANDOM_RUNS = int(os.environ.get("NIGHTSTAND_E2E_RUNS", "50"))
FIRST_SEED = int(os.environ.get("NIGHTSTAND_E2E_FIRST", "0"))
MARGIN_M = 0.05  # the room config's [planning] margin_m: never closer than this to anything


def run(scenario: str, out: Path) -> dict:
    p = subprocess.run([sys.executable, "-m", "demo.run", "--scenario", scenario, "--out",
                        str(out)], cwd=ROOT, capture_output=True, text=True,
                       timeout=RUN_TIMEOUT_S)  # fmt: skip
    summary = out / "summary.json"
    if not summary.exists():
        return {"success": False, "why": f"exit {p.returncode}: {p.stdout[-2000:]}{p.stderr}"}
    return json.loads(summary.read_text())


def report(name: str, r: dict) -> None:
    """One line per run (make soak's table): the result and where the body came closest."""
    keys = ("success", "collisions", "min_clearance_m", "closest", "trip_avg_speed_mps",
            "sat_up_onset_to_dispatch_s", "arrival_error_m")  # fmt: skip
    print(f"{name}: " + ", ".join(f"{k} {r.get(k)}" for k in keys) + f", radio {r.get('radio')}")


def test_every_random_night_is_solvable_and_the_same_for_its_seed():
    """The draws themselves (cheap, in make test): seeded, varied, and checked solvable."""
    a, b = randomize.scenario_dict(11), randomize.scenario_dict(11)
    assert a == b
    draws = [randomize.scenario_dict(s) for s in (*range(5), 13)]
    assert len({d["room"]["base"]["x"] for d in draws}) == 6  # the base moves from draw to draw
    for d in draws:  # both service points keep the gateway's whole clearance (random:13's did not)
        room = Room.from_dict(d["room"])
        for x, y in randomize._bedside_points(room):
            assert room.clearance(x, y, randomize.GOAL_CLEARANCE_M) > 0, (d["name"], x, y)
    with pytest.raises(randomize.RandomScenarioError, match="random:N"):
        randomize.seed_of("random:x")


def test_every_random_night_has_a_radio_latency_tail_of_its_own(tmp_path):
    """The draw's [radio] table (latency body, spike tail, loss) reaches the emulated channel
    of a real `nightstand sim --scenario random:N`, as its /stats report it."""
    radios = [randomize.radio_for(s) for s in range(10)]
    assert len({r["spike_p"] for r in radios}) == 10  # drawn per night
    assert any(r["loss"] == 0 for r in radios) and any(r["loss"] > 0 for r in radios)
    for r in radios:
        assert 0 < r["spike_p"] <= 0.03 and 50 <= r["spike_ms"][0] <= r["spike_ms"][1] <= 300
    assert randomize.scenario_dict(4)["radio"] == radios[4]  # what the night carries
    out = tmp_path / "devices.toml"
    proc = subprocess.Popen([str(Path(sys.executable).parent / "nightstand"), "sim", "--scenario",
                             "random:4", "--devices-out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while not out.exists():
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "nightstand sim wrote no device map in 30 s"
            time.sleep(0.1)
        url = tomllib.loads(out.read_text())["control"]["url"]
        with urllib.request.urlopen(url + "/stats", timeout=5) as r:
            channel = json.loads(r.read())["radios"]["channel"]
    finally:
        proc.terminate()
        proc.wait(10)
    want = radios[4]
    assert channel["loss"] == pytest.approx(want["loss"])
    lat = channel["latency"]
    assert lat["mean_s"] * 1e3 == pytest.approx(want["latency_mean_ms"])
    assert lat["tail_p"] == pytest.approx(want["spike_p"])
    assert [v * 1e3 for v in lat["tail_s"]] == pytest.approx(want["spike_ms"])


def test_a_bad_radio_table_is_a_clear_error():
    from sim_devices.world.scenario import ScenarioError, from_dict

    with pytest.raises(ScenarioError, match=r"\[radio\] has no jitter; known: latency_mean_ms"):
        from_dict({"radio": {"jitter": 3}})
    with pytest.raises(ScenarioError, match=r"loss = 1.5: a probability"):
        from_dict({"radio": {"loss": 1.5}})
    with pytest.raises(ScenarioError, match="too small for its spikes"):
        from_dict({"radio": {"latency_mean_ms": 1, "spike_p": 0.5}})
    assert from_dict({}).radio is None  # no table: the channel's own defaults


SAMPLE_NIGHT = 5  # make test's one random night (a chair pushed in on the way, two replans)


@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_one_random_night(tmp_path, held):
    """The random nights' bounded sample in the default run (the 50 are make soak's): one
    seeded room, held as each of the 50 is."""
    r = run(f"random:{SAMPLE_NIGHT}", tmp_path / "night")
    report(f"random:{SAMPLE_NIGHT}", r)
    assert r["success"], (r.get("why"), r.get("events", [])[-10:])
    held(f"random:{SAMPLE_NIGHT}: collisions", r["collisions"], "==", 0)
    held(f"random:{SAMPLE_NIGHT}: closest to anything (m)", r["min_clearance_m"], ">=", MARGIN_M,
         "m")  # fmt: skip
    assert r["replans"] >= 1, "the chair pushed in on the way was not replanned round"


@pytest.mark.slow
@pytest.mark.timeout(5 * RUN_TIMEOUT_S + 60)
def test_the_paper_sequence_five_times(tmp_path, held):
    runs = [run("demo", tmp_path / f"run{i}") for i in range(5)]
    for i, r in enumerate(runs):
        report(f"paper run {i}", r)
    for i, r in enumerate(runs):
        assert r["success"], (i, r.get("why"), r.get("events", [])[-10:])
    held("paper runs: collisions", sum(r["collisions"] for r in runs), "==", 0)
    held("paper runs: closest to anything (m)", min(r["min_clearance_m"] for r in runs), ">=",
         MARGIN_M, "m")  # fmt: skip
    onset = [r["sat_up_onset_to_dispatch_s"] for r in runs]
    print(f"sit-up onset -> base moving: median {statistics.median(onset):.2f} s, "
          f"{min(onset):.2f}-{max(onset):.2f} s")  # fmt: skip
    held("paper runs: sit-up onset -> base moving, median", statistics.median(onset), "<=", 1.5,
         "s")  # fmt: skip
    # what follows the bed's onset event: a ready, staged path committed, the base told at once
    after = [r["dispatch_steps_s"]["moving"] - r["dispatch_steps_s"]["onset_event"] for r in runs]
    held("paper runs: onset event -> base moving, median", statistics.median(after), "<=", 0.5,
         "s")  # fmt: skip


@pytest.mark.slow
@pytest.mark.timeout(RANDOM_RUNS * RUN_TIMEOUT_S + 60)
def test_random_nights(tmp_path, held):
    seeds = range(FIRST_SEED, FIRST_SEED + RANDOM_RUNS)
    runs = {seed: run(f"random:{seed}", tmp_path / f"seed{seed}") for seed in seeds}
    failed = {s: r.get("why") or r.get("events", [])[-5:] for s, r in runs.items()
              if not r["success"]}  # fmt: skip
    for s, why in failed.items():
        print(f"random:{s} failed: {why}")
    for s, r in runs.items():  # where each night came closest, and what its radio did
        report(f"random:{s}", r)
    held("random nights: succeeded", len(runs) - len(failed), ">=", len(runs) - len(runs) // 50)
    done = [r for r in runs.values() if "collisions" in r]
    held("random nights: collisions", sum(r["collisions"] for r in done), "==", 0)
    held("random nights: closest to anything (m)", min(r["min_clearance_m"] for r in done), ">=",
         MARGIN_M, "m")  # fmt: skip

"""`python -m bench demo`: the demo's figures, from `make demo` itself (demo/run.py as a process).

The paper's run (`--scenario demo`) and the chair run (`--scenario chair`) each write
summary.json from the emulated home's truth; this section keeps its figures, each beside the
same run's baselines: the sit-up onset -> base moving latency beside the part of it that is the
bed's own onset report and the plan's time; the trip's speeds beside the speed the room sends
with every path and the robot's limit near the person; the chair's replan beside the frame
period that bounds how soon it can be seen.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from bench import results

ROOT = Path(__file__).resolve().parents[1]
RUNS = {"paper": "demo", "chair": "chair"}  # figure prefix -> scenario
PAPER_RUNS = 3  # the sit-up latency over a few runs: one run's is one sample of a noisy figure
TIMEOUT_S = 900  # the demo says about 90 s; a loaded 2-core machine takes several times that


def run_demo(scenario: str, out: Path) -> dict:
    """`python -m demo.run --scenario S --out OUT` (what `make demo` runs); its summary."""
    proc = subprocess.run(
        [sys.executable, "-m", "demo.run", "--scenario", scenario, "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT_S,
    )  # fmt: skip
    summary = out / "summary.json"
    if not summary.exists():
        tail = "\n".join((proc.stdout + proc.stderr).splitlines()[-20:])
        raise RuntimeError(f"bench demo: `demo.run --scenario {scenario}` wrote no summary "
                           f"(exit {proc.returncode}):\n{tail}")  # fmt: skip
    got = json.loads(summary.read_text())
    if not got.get("success"):
        raise RuntimeError(f"bench demo: the {scenario} run did not succeed (see {out}/demo.txt): "
                           f"sequence {got.get('mission_sequence')}")  # fmt: skip
    return got


def timings(s: dict) -> dict[str, float]:
    """From the summary's events: the bed's onset report and the first plan, after the onset;
    the first replan after an obstacle was pushed in."""
    nan = float("nan")
    onset = s.get("sat_up_onset_t")
    onset = nan if onset is None else onset
    bed = [e for e in s["events"] if e.get("source") == "room" and e.get("event") == "bed"
           and e.get("name") == "sitting_up_started"]  # fmt: skip
    plans = [e for e in s["events"] if e.get("event") == "plan"]
    obstacle = [e["t"] for e in s["events"] if e.get("event") == "obstacle"]
    replans = [e for e in s["events"] if e.get("event") == "replan"]
    steps = s.get("dispatch_steps_s") or {}
    ev, moving, accepted = (steps.get(k) for k in ("onset_event", "moving", "path_accepted"))
    out = {
        "bed_onset_report_s": bed[0]["t"] - onset if bed else nan,
        # from the bed's sitting_up_started to the base moving, and to the robot accepting the
        # path (all of it on the gateways' side of the onset event)
        "event_to_moving_s": moving - ev if ev is not None and moving is not None else nan,
        "event_to_accepted_s": accepted - ev if ev is not None and accepted is not None else nan,
        "plan_s": nan if not plans or plans[0].get("took_s") is None else plans[0]["took_s"],
    }
    if obstacle:
        after = [e["t"] for e in replans if e["t"] >= obstacle[0]]
        out["replan_after_obstacle_s"] = after[0] - obstacle[0] if after else nan
    return out


def report(prefix: str, s: dict) -> None:
    t = timings(s)
    base = {"near_person_limit_mps": s["near_person_limit_mps"],
            **{k: v for k, v in t.items() if v == v}}  # fmt: skip
    figs = {
        "onset_to_dispatch_s": (s["sat_up_onset_to_dispatch_s"], "s"),
        "onset_to_driving_s": (s["sat_up_onset_to_driving_s"], "s"),
        "dispatch_to_arrival_s": (s["dispatch_to_arrival_s"], "s"),
        "trip_length_m": (s["trip_length_m"], "m"),
        "trip_avg_speed_mps": (s["trip_avg_speed_mps"], "m/s"),
        "top_speed_mps": (s["top_speed_mps"], "m/s"),
        "top_speed_near_person_mps": (s["top_speed_near_person_mps"], "m/s"),
        "arrival_error_cm": (s["arrival_error_m"] * 100, "cm"),
        "return_error_cm": (s["return_error_m"] * 100, "cm"),
        "min_clearance_cm": (s["min_clearance_m"] * 100, "cm"),
        "collisions": (s["collisions"], ""),
        "plans": (s["plans"], ""),
        "replans": (s["replans"], ""),
        **{k: (v, "s") for k, v in t.items()},
    }
    for k, (v, unit) in figs.items():
        if v == v:  # NaN: not measured in this run (no obstacle, no replan)
            results.figure(f"demo.{prefix}_{k}", v, unit, base, f"make demo SCENARIO={prefix}")
    print(f"demo {prefix}: sit-up onset -> base moving {s['sat_up_onset_to_dispatch_s']:.2f} s "
          f"(the bed's onset report {t['bed_onset_report_s']:.2f} s of it, the plan "
          f"{t['plan_s']:.2f} s), -> driving {s['sat_up_onset_to_driving_s']:.2f} s; trip "
          f"{s['trip_length_m']:.2f} m at {s['trip_avg_speed_mps']:.2f} m/s, top "
          f"{s['top_speed_mps']:.2f} m/s, {s['top_speed_near_person_mps']:.2f} m/s near the "
          f"person (limit {s['near_person_limit_mps']:.2f}); closest "
          f"{s['min_clearance_m'] * 100:.1f} cm, arrival {s['arrival_error_m'] * 100:.1f} cm"
          + (f"; replanned {t['replan_after_obstacle_s']:.2f} s after the obstacle came"
             if "replan_after_obstacle_s" in t else ""))  # fmt: skip


def spread(summaries: list[dict]) -> None:
    """The paper run's sit-up latencies over PAPER_RUNS runs: median, lowest and highest."""
    for key in ("onset_to_dispatch_s", "event_to_moving_s"):
        vals = []
        for s in summaries:
            v = s["sat_up_onset_to_dispatch_s"] if key == "onset_to_dispatch_s" else (
                timings(s)["event_to_moving_s"])  # fmt: skip
            if v == v:
                vals.append(v)
        if not vals:
            continue
        vals.sort()
        label = f"{len(vals)} runs of make demo"
        results.figure(f"demo.paper_{key}_median", vals[len(vals) // 2], "s", label=label)
        results.figure(f"demo.paper_{key}_min", vals[0], "s", label=label)
        results.figure(f"demo.paper_{key}_max", vals[-1], "s", label=label)
        print(f"demo paper, {label}: {key} median {vals[len(vals) // 2]:.2f} s, "
              f"{vals[0]:.2f}-{vals[-1]:.2f} s")  # fmt: skip


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        papers = [run_demo("demo", Path(tmp) / f"paper{i}") for i in range(PAPER_RUNS)]
        report("paper", papers[0])
        spread(papers)
        report("chair", run_demo("chair", Path(tmp) / "chair"))

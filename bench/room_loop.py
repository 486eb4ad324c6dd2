"""The room gateway's loop while it plans: its worst stall, and the robot's heartbeats and fixes.

`nightstand room run` runs as a process on the emulated home (the test suite's state files and
robot side, bench/room_rig.py).  The person sits up, then a box is pushed onto
the path three times, so the gateway plans and replans while it keeps the heartbeats (0.2 s) and
the pose fixes (every frame) going.  Figures:
- the gateway's own worst stall (host/reactor stats, from its status file) and which callback;
- what the same plans would have held the loop if run on it (their time on the worker: the
  blocking baseline of this run), and the loop floor of this machine now (bench/reactor's idle
  loop, same run);
- the worst gap between HEARTBEATs and between POSE_FIXes as the robot received them, over a
  radio without its latency tail (the channel's spikes are not the gateway's stalls).
The budget for the stall is 50 ms.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench import results
from host.room.app import HEARTBEAT_PERIOD_S

BUDGET_MS = 50.0
REVALIDATING_S = 10.0  # driving (as the room sees it) with the path re-checked all along
# The radio without its latency tail (spikes of up to 250 ms on 1 % of attempts by default): the
# gaps the robot sees are then the gateway's own (and the ~8 ms body), not the channel's.
QUIET = (
    'name = "quiet"\nseed = 3\nduration_s = 900\n[[person.timeline]]\nat = 0\ndo = "lie"\n'
    "[radio]\nspike_p = 0.0\n"
)


def _gaps(times: list[float]) -> float:
    return float(np.max(np.diff(times))) if len(times) > 1 else float("nan")


def main() -> None:
    from bench.reactor import run as reactor_run
    from bench.room_rig import Gateway, RobotRadio, make_config, points_m
    from sim_devices.home import Home
    from sim_devices.world.geometry import Rect

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "quiet.toml").write_text(QUIET)
        with Home(str(d / "quiet.toml")) as home:
            cfg = make_config(home, d / "room")
            robot = RobotRadio(home, d / "room" / "radio.key")
            gw = Gateway(cfg)
            try:
                robot.run_until(
                    lambda: any(e.get("name") == "lying" for e in gw.events("bed")), 40, "lying"
                )
                t_plan = time.monotonic()
                home.world.do_now("sit_up")
                robot.run_until(lambda: robot.paths_since(t_plan), 20, "a path")
                (_, first), *_ = robot.paths_since(t_plan)
                pts = points_m(first)
                along = np.cumsum(np.r_[0, np.hypot(*np.diff(pts, axis=0).T)])
                bx = np.interp(along[-1] * 0.45, along, pts[:, 0])
                by = np.interp(along[-1] * 0.45, along, pts[:, 1])
                t_box = time.monotonic()
                home.world.place_obstacle("box", Rect(float(bx), float(by), 0.35, 0.35))
                robot.run_until(lambda: robot.paths_since(t_box), 15, "a replan")
                # the path ahead is re-validated (a plan on the worker) every revalidate_s
                robot.run_until(lambda: time.monotonic() > t_box + REVALIDATING_S, 30, "time")
                t_end = time.monotonic()
                robot.run_until(lambda: time.monotonic() > t_end + 2.5, 5, "the status file")
                status = json.loads((d / "room" / "state" / "status.json").read_text())
            except AssertionError:
                for e in gw.events():  # what the gateway did, to see why
                    if e.get("event") in ("mission", "plan", "replan", "stop", "pose_lost",
                                          "loop_error", "plan_error", "path_failed"):  # fmt: skip
                        print(json.dumps(e), file=sys.stderr)
                raise
            finally:
                gw.stop()
                robot.close()
            plans = gw.events("plan") + gw.events("replan")
    loop = status["sections"]["loop"]
    took = [p["took_s"] * 1000 for p in plans if p.get("took_s") is not None]
    took.append(loop["plan_max_ms"])
    beats = [t for t, k, _ in robot.log if k == "HEARTBEAT" and t >= t_plan]
    fixes = [t for t, k, _ in robot.log if k == "POSE_FIX" and t >= t_plan]
    frames = [
        t for t, k, _ in robot.log if k in ("HEARTBEAT", "POSE_FIX", "PERSON") and t >= t_plan
    ]
    idle_stall = reactor_run("idle")[0] * 1000
    stall = loop["max_stall_ms"]
    base = {"idle_stall_ms": idle_stall, "budget_ms": BUDGET_MS, "plan_max_ms": max(took)}
    results.figure("room_loop.max_stall_ms", stall, "ms", base, "room gateway worst loop stall")
    results.figure("room_loop.plan_max_ms", max(took), "ms", base, "the plans on the worker")
    results.figure("room_loop.idle_stall_ms", idle_stall, "ms", base, "idle loop floor")
    results.figure("room_loop.plan_jobs", loop["plan_jobs"], "", base)
    results.figure("room_loop.heartbeat_gap_ms", _gaps(beats) * 1000, "ms", base)
    results.figure("room_loop.frame_gap_ms", _gaps(frames) * 1000, "ms", base)
    results.figure("room_loop.perception_max_ms", loop["perception_max_ms"], "ms", base)
    results.figure("room_loop.pose_fix_gap_ms", _gaps(fixes) * 1000, "ms", base)
    results.figure("room_loop.planning_s", t_end - t_plan, "s", base, "the window measured")
    print(f"the room gateway on the emulated home: {loop['plan_jobs']} plan jobs (1 plan, "
          f"{len(took) - 2} replans, the rest re-validations of the path ahead) in "
          f"{t_end - t_plan:.1f} s; budget {BUDGET_MS:.0f} ms")  # fmt: skip
    print(f"  gateway loop worst stall   {stall:7.1f} ms  (in {loop['max_stall_in']}; "
          f"{stall / BUDGET_MS:.2f}x the budget)")  # fmt: skip
    print(f"  the plans on the worker    {max(took):7.1f} ms max over {loop['plan_jobs']} jobs "
          f"(what the loop would stall planning inline: {max(took) / max(stall, 1e-3):.1f}x "
          "the stall measured)")  # fmt: skip
    print(f"  idle loop floor, this run  {idle_stall:7.2f} ms  (bench/reactor, no work at all)")
    print(f"  at the robot: HEARTBEAT worst gap {_gaps(beats) * 1000:.0f} ms (period "
          f"{HEARTBEAT_PERIOD_S * 1000:.0f}), "
          f"POSE_FIX worst gap {_gaps(fixes) * 1000:.0f} ms ({len(fixes)} fixes, "
          f"{len(fixes) / max(fixes[-1] - fixes[0], 1e-3):.1f}/s), any room frame worst gap "
          f"{_gaps(frames) * 1000:.0f} ms (the robot stops past its radio_timeout_s)")  # fmt: skip
    print(f"  in the gateway: perception {loop['perception_max_ms']:.0f} ms max a frame (worker), "
          f"frame arrival -> fix sent {loop['frame_to_fix_max_ms']:.0f} ms max")  # fmt: skip


if __name__ == "__main__":
    main()

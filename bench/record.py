"""What recording costs the room gateway: its CPU with and without `--record`, same run.

`nightstand room run` on the emulated home (bench/room_rig.py) with its camera at 10 frames/s,
the person lying in bed, the robot's side on the radio.  The gateway is started six times,
alternately without and with `--record FILE.mcap` (the [record] defaults: one JPEG a second,
the core's boundary at every call), and its process CPU time (user + system, /proc) is taken over
the same window of each run, after a warm-up.  The budget: recording adds at most 10 % of the
gateway's CPU.  Also shown: the recorder thread's own CPU time (it logs it when it closes) against
its gateway's, the frames perceived per second (the load the machine is under), the file's
growth, and the camera frames the recorder dropped.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

BUDGET = 0.10
CAMERA_FPS = 10.0
WARMUP_S = 5.0  # after its first frame
WINDOW_S = 15.0
PAIRS = 3
QUIET = 'name = "quiet"\nseed = 3\nduration_s = 900\n[[person.timeline]]\nat = 0\ndo = "lie"\n'
TICK = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    """The process's user + system CPU time so far (s)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK  # utime, stime


def _one(cfg: Path, robot, record: Path | None) -> dict:  # noqa: ANN001
    import json

    from bench.room_rig import Gateway

    status = cfg.parent / "state" / "status.json"
    status.unlink(missing_ok=True)  # the last run's
    gw = Gateway(cfg, ("--record", str(record)) if record is not None else ())
    try:

        def frames() -> int:
            try:
                return json.loads(status.read_text())["sections"]["loop"]["frames"]
            except (OSError, ValueError, KeyError):
                return 0

        robot.run_until(lambda: frames() > 0, 60, "the gateway perceiving")
        t0 = time.monotonic()
        robot.run_until(lambda: time.monotonic() > t0 + WARMUP_S, WARMUP_S + 5, "warm-up")
        c0, frames0 = cpu_s(gw.proc.pid), json.loads(status.read_text())["sections"]["loop"]
        t1 = time.monotonic()
        robot.run_until(lambda: time.monotonic() > t1 + WINDOW_S, WINDOW_S + 5, "the window")
        c1, frames1 = cpu_s(gw.proc.pid), json.loads(status.read_text())["sections"]["loop"]
        t2 = time.monotonic()
    finally:
        gw.stop(15)
    closed = gw.events("recording_closed")
    return {
        "life_cpu": c1,  # the process's CPU from its start to the window's end
        "thread_cpu": closed[0]["thread_cpu_s"] if closed else 0.0,
        "cpu": (c1 - c0) / (t2 - t1),
        "fps": (frames1["frames"] - frames0["frames"]) / (t2 - t1),
        "bytes_per_s": record.stat().st_size / (t2 - t0) if record is not None else 0.0,
        "dropped": closed[0]["frames_dropped"] if closed else 0,
    }


def main() -> None:
    from bench.room_rig import RobotRadio, make_config
    from sim_devices.home import Home

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "quiet.toml").write_text(QUIET)
        with Home(str(d / "quiet.toml"), camera_fps=CAMERA_FPS) as home:
            cfg = make_config(home, d / "room")
            robot = RobotRadio(home, d / "room" / "radio.key")
            runs: dict[bool, list[dict]] = {False: [], True: []}
            try:
                for i, rec in enumerate((False, True) * PAIRS):
                    runs[rec].append(_one(cfg, robot, d / f"night-{i}.mcap" if rec else None))
            finally:
                robot.close()

    def mean(key: str, rec: bool) -> float:
        return sum(r[key] for r in runs[rec]) / len(runs[rec])

    base, with_rec = mean("cpu", False), mean("cpu", True)
    extra = (with_rec - base) / base
    # the recorder thread's own CPU against its process's: the same cost, seen from inside
    # (on a loaded machine the runs' totals scatter more than the recorder costs)
    own = sum(r["thread_cpu"] for r in runs[True]) / sum(r["life_cpu"] for r in runs[True])
    verdict = "within" if extra <= BUDGET else "OVER"
    print(f"the room gateway on the emulated home, camera at {CAMERA_FPS:g} frames/s, "
          f"{WINDOW_S:g} s windows {WARMUP_S:g} s after its first frame, {PAIRS} runs each, "
          "alternating")  # fmt: skip
    print(f"  without --record (baseline)  {base * 100:6.1f} % of a core  "
          f"({mean('fps', False):.1f} frames/s perceived)")  # fmt: skip
    print(f"  with --record                {with_rec * 100:6.1f} % of a core  "
          f"({mean('fps', True):.1f} frames/s perceived)")  # fmt: skip
    print(f"  recording costs              {extra * 100:+6.1f} % of the gateway's CPU "
          f"({verdict} the {BUDGET * 100:.0f} % budget); the recorder's thread itself "
          f"{own * 100:.1f} % of its gateway's CPU; the file grows "
          f"{mean('bytes_per_s', True) / 1e3:.0f} kB/s, "
          f"{sum(r['dropped'] for r in runs[True])} camera frames dropped")  # fmt: skip
    from bench import results

    rb = {"without_pct_of_core": base * 100, "budget_pct": BUDGET * 100}
    results.figure("record.without_pct_of_core", base * 100, "%", rb, "without --record")
    results.figure("record.with_pct_of_core", with_rec * 100, "%", rb, "with --record")
    results.figure("record.extra_pct", extra * 100, "%", rb, "recording's share of its CPU")
    results.figure("record.thread_pct", own * 100, "%", rb, "the recorder thread's own share")
    results.figure("record.file_kBps", mean("bytes_per_s", True) / 1e3, "kB/s", rb)
    results.figure("record.frames_dropped", sum(r["dropped"] for r in runs[True]), "", rb)
    results.figure("record.fps_without", mean("fps", False), "frames/s", rb)
    results.figure("record.fps_with", mean("fps", True), "frames/s", rb)
    spread = [r["cpu"] * 100 for rec in (False, True) for r in runs[rec]]
    print("  each run (% of a core): " + ", ".join(f"{c:.1f}" for c in spread)
          + " (without, then with)")  # fmt: skip
    results.figure("record.run_spread_pct", max(spread) - min(spread), "%", rb,
                   "highest run minus lowest, % of a core")  # fmt: skip


if __name__ == "__main__":
    main()

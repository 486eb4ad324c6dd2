"""What recording costs the room gateway: its CPU with and without `--record`, same run.

`nightstand room run` on the emulated home (bench/room_rig.py) with its camera at 10 frames/s,
the person lying in bed, the robot's side on the radio.  The gateway is started six times,
alternately without and with `--record FILE.mcap` (the [record] defaults: one JPEG a second,
the core's boundary at every call), and its process CPU time (user + system, /proc) is taken over
the same window of each run, after a warm-up.  The budget: recording adds at most 10 % of the
gateway's CPU, per second and per frame perceived (a loaded machine perceives fewer).  Also
shown: the frames perceived per second (the load it is under), the file's growth, and the camera
frames the recorder dropped.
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
    # per perceived frame too: on a loaded machine the gateway keeps up with fewer frames, and
    # a run that perceived fewer would look cheaper for it
    base_f = base / mean("fps", False)
    rec_f = with_rec / mean("fps", True)
    extra, extra_f = (with_rec - base) / base, (rec_f - base_f) / base_f
    verdict = "within" if max(extra, extra_f) <= BUDGET else "OVER"
    print(f"the room gateway on the emulated home, camera at {CAMERA_FPS:g} frames/s, "
          f"{WINDOW_S:g} s windows {WARMUP_S:g} s after its first frame, {PAIRS} runs each, "
          "alternating")  # fmt: skip
    print(
        f"  without --record (baseline)  {base * 100:6.1f} % of a core  "
        f"({mean('fps', False):.1f} frames/s perceived, {base_f * 1000:.1f} ms CPU a frame)"
    )
    print(
        f"  with --record                {with_rec * 100:6.1f} % of a core  "
        f"({mean('fps', True):.1f} frames/s perceived, {rec_f * 1000:.1f} ms CPU a frame)"
    )
    print(f"  recording costs              {extra * 100:+6.1f} % of the gateway's CPU, "
          f"{extra_f * 100:+.1f} % a frame ({verdict} the {BUDGET * 100:.0f} % budget); the file "
          f"grows {mean('bytes_per_s', True) / 1e3:.0f} kB/s, "
          f"{sum(r['dropped'] for r in runs[True])} camera frames dropped")  # fmt: skip
    spread = [r["cpu"] * 100 for rec in (False, True) for r in runs[rec]]
    print("  each run (% of a core): " + ", ".join(f"{c:.1f}" for c in spread)
          + " (without, then with)")  # fmt: skip


if __name__ == "__main__":
    main()

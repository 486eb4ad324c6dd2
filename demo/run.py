"""`make demo`: the emulated home and the two gateways as three processes, installed as a person
would install them, then the night.

    python -m demo.run [--scenario demo|chair|FILE.toml] [--backend python|avr] [--out out/demo]

1. `nightstand sim --scenario S --devices-out out/demo/devices.toml` (the scenario is held at
   t = 0: installation comes before the night);
2. `nightstand room init` / `nightstand robot init --devices` into out/demo/room, out/demo/robot,
   with what an installer measures with a tape (the floor markers, the service points, the base)
   written into room.toml;
3. the installer's steps, played on the emulated home through its control API: the robot out of
   the room -> `nightstand room calibrate camera` -> the robot back; the empty bed ->
   `calibrate bed --step tare`, a known weight on it -> `--step weight`, the weight off; the
   person lies down -> `nightstand room enrol`;
4. `nightstand room run` and `nightstand robot run`, each a process of its own; POST /start;
5. progress as it goes (the mission's state and why from the room gateway's JSON log, the
   robot's true position, what is awaited), the truth polled for the summary and the track;
6. out/demo/summary.json, both gateways' logs, the room gateway's recording (room.mcap) and
   out/demo/room.png (its roadmap read back from that recording); every child ended on exit,
   Ctrl-C and SIGTERM included.

This is the demo's harness, not the product: it may read the emulated home's truth and play the
installer's hands through its control API, but it never feeds a gateway anything: the gateways
see only their devices and their configs.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import tomllib
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
KNOWN_KG = 20.0  # the installer's bag of sand
ENROL_S = 10.0
ORDER = ["TO_BEDSIDE", "AT_BEDSIDE", "TO_BASE", "AT_BASE"]  # the paper's sequence
AWAITED = {
    "AT_BASE": "the person to sit up",
    "TO_BEDSIDE": "the robot to reach the bedside",
    "AT_BEDSIDE": "the person to close the door (done with the nightstand)",
    "TO_BASE": "the robot to reach its base",
}
GRACE_S = 20.0  # after the scenario's end: the last trip may still be finishing
POLL_S = 0.1  # the truth's polling period ...
POLL_FAST_S = 0.02  # ... and between the sit-up's onset and the base moving
MOVED_M = 0.02  # the base has started moving once it is this far from where it stood ...
TURNED_RAD = math.radians(3.0)  # ... or has turned this much on the spot (towards its path)
NEAR_PERSON_M = 1.0  # the robot gateway's speed rule: at most NEAR_SPEED_MPS this near the person
NEAR_SPEED_MPS = 0.3
SPEED_WINDOW_S = 1.0  # speeds from the true track over this long (the truth is polled at ~10 Hz)
ROBOT_RADIUS_M = 0.35  # the P3-AT with its bumpers (for the installer's choice of points)
ARRIVED_M = 0.15  # a trip's end within this of its goal counts as arrived (the truth)
MPY_HEAP = "256K"  # the MicroPython robot gateway's heap (an RP2350's; README)
LOG_EVENTS = ("mission", "bed", "plan", "replan", "path", "safety_stop", "nightstand", "arrived",
              "state", "error")  # fmt: skip
RECORDING = "room.mcap"  # the room gateway's `--record` file, in the demo's folder
# room.png: the room gateway's roadmap at the dispatch (light green), and the one it replanned
# on during a trip if that is another (light violet), BGR
ROADMAP_COLOURS = ((120, 200, 110), (230, 160, 210))


class DemoError(RuntimeError):
    pass


# -- children -------------------------------------------------------------------------------------
def _die_with_parent(sig: int = signal.SIGTERM) -> None:
    """In the child: `sig` when the launcher dies, even by SIGKILL (Linux prctl)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, sig)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class Children:
    """Every process the launcher starts; `end()` stops them all, last started first."""

    def __init__(self, say) -> None:  # noqa: ANN001
        self.procs: list[tuple[str, subprocess.Popen]] = []
        self.stop_signals: dict[int, int] = {}
        self.say = say

    def start(
        self, name: str, argv: list[str], log: Path, cwd: Path | None = None,
        stop_signal: int = signal.SIGTERM,
    ) -> subprocess.Popen:  # fmt: skip
        """stop_signal: what stops it safely (SIGINT under MicroPython: no SIGTERM handler)."""
        out = open(log, "wb")  # noqa: SIM115 (kept open for the child's lifetime)
        proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, cwd=cwd,
                                stdin=subprocess.DEVNULL, start_new_session=True,
                                preexec_fn=lambda: _die_with_parent(stop_signal))  # fmt: skip
        out.close()
        self.procs.append((name, proc))
        self.stop_signals[proc.pid] = stop_signal
        shown = " ".join([Path(argv[0]).name, *argv[1:]])
        self.say(f"started {name} (pid {proc.pid}): {shown}")
        return proc

    def check(self) -> None:
        for name, p in self.procs:
            if p.poll() is not None:
                raise DemoError(f"{name} exited with status {p.returncode}: see its log")

    def end(self, timeout_s: float = 6.0) -> None:
        for name, p in reversed(self.procs):
            if p.poll() is None:
                # the gateways stop the base on SIGTERM (under MicroPython: SIGINT)
                p.send_signal(self.stop_signals.get(p.pid, signal.SIGTERM))
                try:
                    p.wait(timeout_s)
                except subprocess.TimeoutExpired:
                    self.say(f"{name} (pid {p.pid}) ignored SIGTERM for {timeout_s:g} s: killed")
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait(5)
        self.procs.clear()


def run_cmd(argv: list[str], say, cwd: Path | None = None, timeout_s: float = 90) -> str:  # noqa: ANN001
    """A one-shot command (init, calibrate, enrol): its output shown, its failure fatal."""
    say("$ " + " ".join(["nightstand", *argv[1:]] if Path(argv[0]).name == "nightstand" else argv))
    p = subprocess.run(argv, capture_output=True, text=True, cwd=cwd, timeout=timeout_s,
                       stdin=subprocess.DEVNULL)  # fmt: skip
    for line in (p.stdout + p.stderr).strip().splitlines():
        say("    " + line)
    if p.returncode != 0:
        raise DemoError(f"{' '.join(argv[:3])} failed (status {p.returncode})")
    return p.stdout


# -- the emulated home's control API ---------------------------------------------------------------
class Control:
    def __init__(self, url: str) -> None:
        self.url = url

    def get(self, path: str) -> Any:
        with urllib.request.urlopen(self.url + path, timeout=5) as r:
            return json.loads(r.read())

    def post(self, path: str, body: dict) -> Any:
        req = urllib.request.Request(self.url + path, json.dumps(body).encode(),
                                     {"Content-Type": "application/json"})  # fmt: skip
        try:
            with urllib.request.urlopen(req, timeout=5) as r:
                return json.loads(r.read())["result"]
        except urllib.error.HTTPError as e:
            raise DemoError(f"POST {path} {body}: {json.loads(e.read())['error']}") from None


# -- what the installer measures with a tape ------------------------------------------------------
def survey(scenario: Any) -> tuple[str, dict[str, dict[str, float]]]:
    """The floor markers as [[camera.markers]], and the figures the room config names: the
    floor's size, the bed's footprint, the robot's base and a service point each side of the bed
    (the far one mirrored across the bed, or past its foot end when a wall is in the way)."""
    from host.gateway.templates import markers_toml
    from sim_devices.camera.render import default_floor_markers

    room = scenario.room
    markers = markers_toml([m.__dict__ for m in default_floor_markers(room)])
    bed = room.bed.rect
    side = room.bedside
    # The bedside is on the sleeper's right (the room's -y side of this bed); the left one is
    # its mirror image across the bed's long axis.
    nx, ny = -math.sin(bed.theta), math.cos(bed.theta)  # the bed's local +y: the sleeper's left
    d = (side.x - bed.cx) * nx + (side.y - bed.cy) * ny
    left = (side.x - 2 * d * nx, side.y - 2 * d * ny, -side.theta)
    if room.clearance(left[0], left[1], ROBOT_RADIUS_M) < 0.1:
        # No room there (the bed against a wall): beyond the foot end, on the left half, facing
        # the bed.
        c, s_ = math.cos(bed.theta), math.sin(bed.theta)
        fx, fy = bed.w / 2 + 0.45, bed.h / 4  # local: +x is the foot end, +y the sleeper's left
        left = (bed.cx + c * fx - s_ * fy, bed.cy + s_ * fx + c * fy, bed.theta + math.pi)

    def place(x: float, y: float, theta: float) -> dict[str, float]:
        return {"x": x, "y": y, "theta": math.degrees(theta), "theta_deg": math.degrees(theta)}

    points = {
        "base_point": place(room.base.x, room.base.y, room.base.theta),
        "service_point.right": place(side.x, side.y, side.theta),
        "service_point.left": place(*left),
        "bed": {"centre_x": bed.cx, "centre_y": bed.cy, "length_m": max(bed.w, bed.h),
                "width_m": min(bed.w, bed.h), "theta": math.degrees(bed.theta)},
        "camera": {"floor_width_m": room.width, "floor_depth_m": room.height},
    }  # fmt: skip
    return markers, points


def write_survey(config: Path, markers: str, points: dict[str, dict[str, float]]) -> list[str]:
    """Put the surveyed figures into the room config: the markers appended, and each surveyed
    option set where the template carries it (in its section).  Returns what was set."""
    lines = config.read_text().splitlines()
    section, done = "", []
    for i, line in enumerate(lines):
        m = re.match(r"\s*\[([A-Za-z0-9_.]+)\]\s*(#.*)?$", line)
        if m:
            section = m.group(1)
            continue
        m = re.match(r"(\s*)([A-Za-z_]+)(\s*=\s*)([^#]*)(#.*)?$", line)
        if m and m.group(2) in points.get(section, {}):
            value = points[section][m.group(2)]
            lines[i] = f"{m.group(1)}{m.group(2)}{m.group(3)}{value:.3f}" + (
                f"  {m.group(5)}" if m.group(5) else ""
            )
            done.append(f"{section}.{m.group(2)}")
    config.write_text("\n".join(lines) + "\n\n" + markers)
    return done


# -- the gateways' JSON logs ----------------------------------------------------------------------
class LogTail:
    """New JSON lines of a log file (a gateway's rotating log, or its stderr)."""

    def __init__(self, path: Path, source: str) -> None:
        self.path, self.source, self._pos, self._rest = path, source, 0, b""

    def read(self) -> list[dict]:
        try:
            with open(self.path, "rb") as f:
                f.seek(self._pos)
                data = f.read()
                self._pos = f.tell()
        except FileNotFoundError:
            return []
        data = self._rest + data
        *lines, self._rest = data.split(b"\n")
        out = []
        for line in lines:
            try:
                rec = json.loads(line)
            except ValueError:
                continue  # a plain line (argparse, a traceback): kept in the log file only
            if isinstance(rec, dict):
                rec["source"] = self.source
                out.append(rec)
        return out


def log_time(rec: dict) -> float | None:
    """A log record's wall-clock time (seconds since the epoch)."""
    try:
        t = time.strptime(rec["time"][:19], "%Y-%m-%dT%H:%M:%S")
        return time.mktime(t) - time.timezone + float("0." + rec["time"][20:23])
    except (KeyError, ValueError, TypeError):
        return None


# -- the night ------------------------------------------------------------------------------------
class Night:
    """Polls the truth, reads the logs, says what happens, and keeps what the summary needs."""

    def __init__(self, ctl: Control, scenario: Any, logs: list[LogTail], say) -> None:  # noqa: ANN001
        self.ctl, self.scenario, self.logs, self.say = ctl, scenario, logs, say
        self.track: list[tuple[float, float, float]] = []
        self.person_d: list[float] = []  # the robot's distance from the person, per track point
        self.events: list[dict] = []
        self.missions: list[dict] = []  # the room's mission events, in order
        self.plans: list[dict] = []
        self.truth: dict = {}
        self.onset: float | None = None  # scenario t when the person began to sit up
        self.dispatch: float | None = None  # scenario t when the base began to move after it
        self.driving: float | None = None  # ... and when it had left its place (not only turned)
        self.commanded: float | None = None  # ... and when the base was first told to move
        self.arrivals: dict[str, tuple[float, float]] = {}  # state -> (t, error m)
        self.wall0 = 0.0  # wall clock at scenario t = 0
        self._state = "AT_BASE"
        self._why = "waiting"
        self._last_print = -1e9
        self._activity = None
        self._obstacles: set[str] = set()
        self._pose_at_onset: tuple[float, float, float] | None = None
        self._goal: tuple[str, tuple[float, float]] | None = None  # the last plan's target
        self.obstacle_sizes: dict[str, dict] = {}
        self.pacing: dict[str, dict] = {}  # the simavr boards' pace at the end (BACKEND=avr)
        self.radio: dict[str, Any] = {}  # the RF channel's setting and what it did to the frames

    def t_of(self, rec: dict) -> float | None:
        w = log_time(rec)
        return None if w is None else w - self.wall0

    def step(self) -> None:
        tr = self.ctl.get("/truth")
        self.truth = tr
        t = tr["t"]
        robot = tr["robot"]
        person = tr["person"]
        if robot is not None:
            self.track.append((t, robot["x"], robot["y"]))
            self.person_d.append(self._from_person(person, robot["x"], robot["y"]))
        if person["activity"] != self._activity:
            self._activity = person["activity"]
            self._event(t, "truth", "person", activity=person["activity"], pose=person["pose"])
            if person["activity"] == "sit_up" and self.onset is None:
                self.onset = person["since"]
                self._pose_at_onset = (robot["x"], robot["y"], robot["theta"]) if robot else None
        for name in set(tr["obstacles"]) - self._obstacles:
            o = tr["obstacles"][name]
            self.obstacle_sizes[name] = o
            self._event(t, "truth", "obstacle", name=name, x=o["x"], y=o["y"])
            self.say(f"{t:6.1f}  truth: {name} pushed in at ({o['x']:.2f}, {o['y']:.2f})")
        self._obstacles = set(tr["obstacles"])
        base = tr.get("base") or {}
        if (
            self.onset is not None
            and self.commanded is None
            and (base.get("v_set") or base.get("w_set"))
        ):
            self.commanded = t
        if self._pose_at_onset is not None and robot is not None and self.driving is None:
            x0, y0, th0 = self._pose_at_onset
            moved = math.dist((x0, y0), (robot["x"], robot["y"])) > MOVED_M
            turned = abs(math.remainder(robot["theta"] - th0, 2 * math.pi)) > TURNED_RAD
            if self.dispatch is None and (moved or turned):
                self.dispatch = t
                how = "driving" if moved else "turning"
                self.say(f"{t:6.1f}  truth: the base is moving ({how}), {t - self.onset:.2f} s "
                         "after the sit-up began")  # fmt: skip
            if moved:
                self.driving = t
        for log in self.logs:
            for rec in log.read():
                self._record(rec, t)
        if t - self._last_print >= 2.0 and robot is not None:
            self._last_print = t
            self.say(f"{t:6.1f}  mission {self._state} ({self._why}); robot at "
                     f"({robot['x']:.2f}, {robot['y']:.2f}) true; person {person['pose']}; "
                     f"awaiting {AWAITED.get(self._state, '...')}")  # fmt: skip

    def _from_person(self, person: dict, x: float, y: float) -> float:
        """From the person: in bed, from the bed's footprint (wherever on it they are)."""
        if person.get("x") is not None and not person.get("in_bed"):
            return math.dist((person["x"], person["y"]), (x, y))
        if person.get("pose") is None:
            return math.inf
        return self.scenario.room.bed.rect.distance(x, y)

    def speeds(self, t0: float, t1: float) -> dict[str, float]:
        """The true track between t0 and t1: its length, average speed, top speed and top speed
        within NEAR_PERSON_M of the person (each over SPEED_WINDOW_S)."""
        both = zip(self.track, self.person_d, strict=True)
        pts = [(p, d) for p, d in both if t0 <= p[0] <= t1]
        nan = float("nan")
        if len(pts) < 2 or t1 <= t0:
            return {"trip_length_m": nan, "trip_avg_speed_mps": nan, "top_speed_mps": nan,
                    "top_speed_near_person_mps": nan}  # fmt: skip
        run = [0.0]  # the distance along the track to each point
        for ((_, xa, ya), _), ((_, xb, yb), _) in zip(pts[:-1], pts[1:], strict=True):
            run.append(run[-1] + math.hypot(xb - xa, yb - ya))
        length, top, near, j = run[-1], 0.0, 0.0, 0
        for i, ((t, _, _), d) in enumerate(pts):
            while pts[j][0][0] < t - SPEED_WINDOW_S:
                j += 1
            tj, dj = pts[j][0][0], pts[j][1]
            if i > j and t - tj >= 0.6 * SPEED_WINDOW_S:
                v = (run[i] - run[j]) / (t - tj)
                top = max(top, v)
                if max(d, dj) <= NEAR_PERSON_M:
                    near = max(near, v)
        return {"trip_length_m": length, "trip_avg_speed_mps": length / (t1 - t0),
                "top_speed_mps": top, "top_speed_near_person_mps": near}  # fmt: skip

    def _event(self, t: float, source: str, event: str, **fields: Any) -> None:
        self.events.append({"t": round(t, 3), "source": source, "event": event, **fields})

    def _record(self, rec: dict, t_now: float) -> None:
        ev = rec.get("event")
        if ev not in LOG_EVENTS:
            return
        t = self.t_of(rec)
        t = t_now if t is None else t
        keep = {
            k: v for k, v in rec.items() if k not in ("time", "level", "logger", "event", "source")
        }
        self._event(t, rec["source"], ev, **keep)
        if ev == "mission" and rec["source"] == "room":
            self.missions.append({"t": t, **keep})
            self._state, self._why = str(rec.get("new")), str(rec.get("reason", ""))
            self.say(f"{t:6.1f}  room: mission {rec.get('old')} -> {rec.get('new')} "
                     f"({rec.get('reason', '')})")  # fmt: skip
            if self._state in ("AT_BEDSIDE", "AT_BASE") and self._state not in self.arrivals:
                # Against the goal the room planned for (the service point on the side the
                # person sat up on), or the scenario's own point when the log has none.
                room = self.scenario.room
                name, goal = self._goal or ("", None)
                if goal is None or (self._state == "AT_BASE") != (name == "base"):
                    p = room.bedside if self._state == "AT_BEDSIDE" else room.base
                    name, goal = ("bedside" if self._state == "AT_BEDSIDE" else "base"), (p.x, p.y)
                robot = self.truth.get("robot")
                if robot is not None:
                    err = math.hypot(robot["x"] - goal[0], robot["y"] - goal[1])
                    self.arrivals[self._state] = (t, err)
                    self.say(f"{t:6.1f}  truth: {err * 100:.1f} cm from the {name} "
                             f"({goal[0]:.2f}, {goal[1]:.2f})")  # fmt: skip
        elif ev in ("plan", "replan"):
            self.plans.append(rec)
            goal = rec.get("goal")
            if ev == "plan" and isinstance(goal, list) and len(goal) == 2:
                self._goal = (str(rec.get("target", "")), (float(goal[0]), float(goal[1])))
            shown = {k: v for k, v in keep.items() if k != "points"}  # drawn in room.png
            self.say(f"{t:6.1f}  room: {ev} {json.dumps(shown)}")
        elif ev in ("safety_stop", "nightstand", "arrived", "bed", "error"):
            self.say(f"{t:6.1f}  {rec['source']}: {ev} {json.dumps(keep)}")

    @property
    def awaiting_dispatch(self) -> bool:
        return self.onset is not None and self.dispatch is None

    def dispatch_steps(self) -> dict[str, float | None]:
        """From the onset (the truth) to each step on the way to the base moving: the bed's
        onset event, the path planned (or a ready one sent), the robot's accepting it (the
        gateways' logs), the base told to move and moving (the truth)."""
        if self.onset is None:
            return {}
        t0 = self.onset

        def first(source: str, event: str, **match: Any) -> float | None:
            for e in self.events:
                if (
                    (e["source"], e["event"]) == (source, event)
                    and e["t"] >= t0 - 0.05
                    and all(e.get(k) == v for k, v in match.items())
                ):
                    return round(e["t"] - t0, 3)
            return None

        def since(t: float | None) -> float | None:
            return None if t is None else round(t - t0, 3)

        return {"onset_event": first("room", "bed", name="sitting_up_started"),
                "path_sent": first("room", "plan"),
                "path_accepted": first("robot", "path", state="accepted"),
                "commanded": since(self.commanded), "moving": since(self.dispatch)}  # fmt: skip

    def sequence(self) -> list[str]:
        return [str(m.get("new")) for m in self.missions]

    def done(self) -> bool:
        seq = self.sequence()
        return _in_order(seq, ORDER) and seq[-1] == "AT_BASE"


def _in_order(seq: list[str], want: list[str]) -> bool:
    it = iter(seq)
    return all(any(s == w for s in it) for w in want)


def summarise(night: Night) -> dict[str, Any]:
    tr = night.truth
    seq = night.sequence()
    bedside = night.arrivals.get("AT_BEDSIDE")
    home = night.arrivals.get("AT_BASE")
    errors = [a[1] for a in (bedside, home) if a is not None]
    ok = (_in_order(seq, ORDER) and tr.get("collisions", 1) == 0 and len(errors) == 2
          and max(errors) < ARRIVED_M)  # fmt: skip
    nan = float("nan")
    return {
        "success": bool(ok),
        "scenario": tr.get("scenario"),
        "mission_sequence": seq,
        "sat_up_onset_t": night.onset if night.onset is not None else nan,  # scenario t
        "sat_up_onset_to_dispatch_s": (
            night.dispatch - night.onset if night.dispatch is not None else nan
        ),  # fmt: skip
        "dispatch_steps_s": night.dispatch_steps(),
        "dispatch_to_arrival_s": (
            bedside[0] - night.dispatch
            if bedside is not None and night.dispatch is not None
            else nan
        ),  # fmt: skip
        "sat_up_onset_to_driving_s": (
            night.driving - night.onset if night.driving is not None else nan
        ),  # fmt: skip
        # the trip to the bedside, on the true track: from the first turn to the arrival
        **night.speeds(night.dispatch or nan, bedside[0] if bedside is not None else nan),
        "near_person_limit_mps": NEAR_SPEED_MPS,
        "collisions": int(tr.get("collisions", -1)),
        "min_clearance_m": tr.get("min_clearance") if tr.get("min_clearance") is not None else nan,
        "near_misses": tr.get("near_misses"),
        "closest": tr.get("closest"),  # where and when (scenario s) min_clearance_m was
        "arrival_error_m": bedside[1] if bedside is not None else nan,
        "return_error_m": home[1] if home is not None else nan,
        "plans": len([p for p in night.plans if p.get("event") == "plan"]),
        "replans": len([p for p in night.plans if p.get("event") == "replan"]),
        "board_pacing": night.pacing,
        "radio": night.radio,
        "events": night.events,
    }


def radio_summary(stats: dict[str, Any]) -> dict[str, Any]:
    """The channel's setting (the scenario's [radio] table) and each radio's frames: sent, lost
    attempts, retries, failed unicasts."""
    out: dict[str, Any] = dict(stats.get("channel", {}))
    for name, d in stats.items():
        if name != "channel" and isinstance(d, dict):
            out[name] = {k: d.get(k) for k in ("sent", "lost", "retries", "failed")}
    return out


def _json_safe(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_json_safe(x) for x in v]
    return v


def recorded_roadmaps(recording: Path) -> tuple[list[tuple[float, dict, Any]], float | None, str]:
    """The roadmaps the room gateway planned on, as its recording has them: ([(wall-clock s, the
    /plan it came with, (N, 2, 2) segments in floor metres)], when the path sent on the dispatch
    was planned (the first /plan found at or after the mission's first TO_BEDSIDE), how the file
    ended ("" if whole).  The recorder puts the roadmap into /scene, as a line list in the floor
    frame, right after the /plan of each new path (host/room/views.py).  Raises ReplayError (not
    a room recording) or OSError."""
    import numpy as np

    from host.room.replay import read

    rec = read(str(recording))
    roadmaps, dispatch, sent, plan = [], None, None, {}
    for topic, ns, msg in rec.decoded("/scene", "/mission", "/plan"):
        t = ns / 1e9
        if topic == "/mission" and msg.get("state") == "TO_BEDSIDE" and dispatch is None:
            dispatch = t
        elif topic == "/plan":
            plan = msg
            if dispatch is not None and sent is None and msg.get("found"):
                sent = t
        elif topic == "/scene":
            for e in msg.get("entities", []):
                if e.get("id") != "roadmap" or e.get("frame_id") != "room":
                    continue
                for line in e.get("lines", []):
                    if line.get("type") == 2:  # LINE_LIST: each two points a segment
                        pts = np.array([(q["x"], q["y"]) for q in line["points"]], float)
                        roadmaps.append((t, plan, pts[: len(pts) // 2 * 2].reshape(-1, 2, 2)))
    return roadmaps, sent if sent is not None else dispatch, rec.problem


def _roadmaps_to_draw(night: Night, recording: Path) -> tuple[list[tuple[str, float, Any]], dict]:
    """[(which, scenario t, segments)]: the roadmap the dispatched path was planned on, and the
    one the last replan on the way was (a path that replaced the one being driven: the chair
    run's, round the chair), if another; and what the summary says of them.  A recording that is
    missing or unreadable is said, never fatal: the mission does not depend on it."""
    import numpy as np

    said: dict[str, Any] = {"from": recording.name, "segments": 0}
    try:
        roadmaps, dispatch, problem = recorded_roadmaps(recording)
    except Exception as e:  # noqa: BLE001 (ReplayError, OSError, a damaged message)
        said["error"] = f"{type(e).__name__}: {e}"
        return [], said
    if problem:
        said["recording"] = problem
    if not roadmaps:
        said["error"] = "no roadmap in the recording"
        return [], said
    before = [r for r in roadmaps if dispatch is not None and r[0] <= dispatch]
    first = before[-1] if before else roadmaps[0]
    drawn = [("dispatch" if dispatch is not None else "first", first[0] - night.wall0, first[2])]
    said.update(when=drawn[0][0], t=round(drawn[0][1], 2), segments=len(first[2]),
                recorded=len(roadmaps))  # fmt: skip
    replans = [r for r in roadmaps if r[0] > first[0] and r[1].get("kind") == "update"]
    if replans and not np.array_equal(replans[-1][2], first[2]):
        t, plan, segs = replans[-1]
        drawn.append(("replan", t - night.wall0, segs))
        said["replan"] = {"t": round(t - night.wall0, 2), "segments": len(segs),
                          "reason": plan.get("reason")}  # fmt: skip
    return drawn, said


def draw(night: Night, path: Path, recording: Path | None = None, scale: int = 120) -> dict:
    """The room from above: walls, furniture, obstacles, base and bedside, the room gateway's
    roadmap (from its recording: at the dispatch, and the last if it changed), every planned path
    the room's log carries points for, and the robot's true track.  Returns what it drew of the
    roadmap (for the summary)."""
    import cv2
    import numpy as np

    room = night.scenario.room
    w, h = round(room.width * scale), round(room.height * scale)
    img = np.full((h, w, 3), 255, np.uint8)

    def px(x: float, y: float) -> tuple[int, int]:
        return round(x * scale), round(h - y * scale)  # y up

    for f in room.furniture:
        pts = np.array([px(x, y) for x, y in f.rect.corners()], np.int32)
        cv2.fillPoly(img, [pts], (200, 200, 200) if f.kind != "bed" else (225, 205, 180))
        cv2.putText(img, f.name, px(f.rect.cx - 0.2, f.rect.cy), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (60, 60, 60), 1)  # fmt: skip
    seen = {e["name"]: e for e in night.events if e["event"] == "obstacle"}
    for name, o in {**seen, **night.truth.get("obstacles", {})}.items():
        o = night.obstacle_sizes.get(name, o)
        x0, y0 = px(o["x"] - o["w"] / 2, o["y"] + o["h"] / 2)
        x1, y1 = px(o["x"] + o["w"] / 2, o["y"] - o["h"] / 2)
        cv2.rectangle(img, (x0, y0), (x1, y1), (80, 80, 220), 2)
        when = f" (in at {seen[name]['t']:.0f} s)" if name in seen else ""
        cv2.putText(img, name + when, (x0, y0 - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (80, 80, 220), 1)  # fmt: skip
    roadmaps, said = ([], {"segments": 0, "error": "no recording"}) if recording is None else (
        _roadmaps_to_draw(night, recording))  # fmt: skip
    # the replan's under the dispatch's, wider: where the two are the same both show
    for i in reversed(range(len(roadmaps))):
        for (xa, ya), (xb, yb) in roadmaps[i][2]:
            cv2.line(img, px(xa, ya), px(xb, yb), ROADMAP_COLOURS[i], 2 + 3 * i)
    for rec in night.plans:
        goal = rec.get("goal")
        if isinstance(goal, list) and len(goal) == 2:
            cv2.drawMarker(img, px(float(goal[0]), float(goal[1])), (0, 120, 255),
                           cv2.MARKER_CROSS, 14, 2)  # fmt: skip
    for p, colour in ((room.base, (0, 140, 0)), (room.bedside, (200, 120, 0))):
        cv2.circle(img, px(p.x, p.y), round(0.35 * scale), colour, 1)
    for i, rec in enumerate(night.plans):
        pts = rec.get("points")
        if isinstance(pts, list) and len(pts) >= 2:
            colour = (0, 170, 255) if rec.get("event") == "plan" else (255, 0, 200)
            poly = np.array([px(float(a), float(b)) for a, b in pts], np.int32)
            cv2.polylines(img, [poly], False, colour, 2)
            cv2.putText(img, f"{rec.get('event')} {i + 1}", tuple(poly[-1]),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.35, colour, 1)  # fmt: skip
    if len(night.track) >= 2:
        poly = np.array([px(x, y) for _, x, y in night.track], np.int32)
        cv2.polylines(img, [poly], False, (0, 0, 0), 1)
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), (0, 0, 0), 2)
    cv2.putText(img, "black: the robot's true track; circles: base (green), bedside (blue); "
                "crosses: the planned goals; orange/magenta: plans/replans where logged",
                (8, h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)  # fmt: skip
    if roadmaps:
        names = {"dispatch": "at the dispatch", "first": "(its first)", "replan": "replanned on"}
        for i, (which, t, segs) in enumerate(roadmaps):
            cv2.putText(img, f"the room gateway's roadmap {names[which]} (t = {t:.1f} s, "
                        f"{len(segs)} segments; from {said['from']})", (8, h - 24 - 16 * i),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.4, ROADMAP_COLOURS[i], 1)  # fmt: skip
    else:
        cv2.putText(img, f"no roadmap drawn: {said.get('error')}", (8, h - 24),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 200), 1)  # fmt: skip
    if not cv2.imwrite(str(path), img):
        raise DemoError(f"could not write {path}")
    return said


# -- the whole demo -------------------------------------------------------------------------------
def wait_for(what: str, ready, timeout_s: float, children: Children, poll_s: float = 0.1):  # noqa: ANN001
    deadline = time.monotonic() + timeout_s
    while True:
        got = ready()
        if got:
            return got
        children.check()
        if time.monotonic() > deadline:
            raise DemoError(f"{what} did not come within {timeout_s:g} s")
        time.sleep(poll_s)


def install(ctl: Control, scenario: Any, out: Path, devices: Path, say,  # noqa: ANN001
            max_speed: float | None = None) -> tuple[Path, Path]:  # fmt: skip
    """The installer's steps on the emulated home (held at t = 0): both configs from the device
    map, the survey into room.toml, the camera and the bed calibrated, the person enrolled.
    Returns (room.toml, robot.toml).  The end-to-end tests install the same way (tests/e2e.py).
    `max_speed`: the room's [planning] max_speed_mps (None: the template's)."""
    nightstand = str(BIN / "nightstand")
    say("== configs for this home")
    room_dir, robot_dir = out / "room", out / "robot"
    run_cmd([nightstand, "room", "init", str(room_dir), "--devices", str(devices)], say)
    run_cmd([nightstand, "robot", "init", str(robot_dir), "--devices", str(devices), "--key",
             str(room_dir / "radio.key")], say)  # fmt: skip
    markers, points = survey(scenario)
    if max_speed is not None:
        points["planning"] = {"max_speed_mps": max_speed}
    room_cfg, robot_cfg = room_dir / "room.toml", robot_dir / "robot.toml"
    done = write_survey(room_cfg, markers, points)
    say(f"the installer's survey into room.toml: the floor markers"
        f"{', ' + ', '.join(done) if done else ''}")  # fmt: skip
    cfg = ["--config", str(room_cfg)]

    say("== installation")
    say("the robot out of the room, nobody in it: the camera sees the empty room")
    ctl.post("/robot", {"present": False})
    ctl.post("/person", {"present": False})
    run_cmd([nightstand, "room", "calibrate", "camera", *cfg], say)
    ctl.post("/robot", {"present": True})
    say("the robot back on its base; the bed empty")
    run_cmd([nightstand, "room", "calibrate", "bed", *cfg, "--step", "tare"], say)
    bed = scenario.room.bed.rect
    say(f"{KNOWN_KG:g} kg on the middle of the bed")
    ctl.post("/bed", {"load_kg": KNOWN_KG, "at": [bed.cx, bed.cy]})
    run_cmd([nightstand, "room", "calibrate", "bed", *cfg, "--known-kg", f"{KNOWN_KG:g}",
             "--step", "weight"], say)  # fmt: skip
    ctl.post("/bed", {"load_kg": 0})
    say("the weight off; the person lies down in bed")
    ctl.post("/person", {"present": True})
    run_cmd([nightstand, "room", "enrol", *cfg, "--seconds", f"{ENROL_S:g}"], say)
    return room_cfg, robot_cfg


def has_run_commands() -> bool:
    """Whether `nightstand room run` and `nightstand robot run` exist in this build."""
    for side in ("room", "robot"):
        p = subprocess.run([str(BIN / "nightstand"), side, "run", "--help"], capture_output=True,
                           timeout=30, stdin=subprocess.DEVNULL)  # fmt: skip
        if p.returncode != 0:
            return False
    return True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="make demo", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="demo", help="demo, chair, or a .toml file")
    ap.add_argument("--backend", choices=("python", "avr"), default="python",
                    help="the boards as Python emulators or their firmware on simavr")  # fmt: skip
    ap.add_argument("--out", default="out/demo", help="where everything goes")
    ap.add_argument(
        "--robot",
        choices=("cpython", "micropython"),
        default="cpython",
        help="run the robot gateway on CPython or under the micropython unix port",
    )
    ap.add_argument(
        "--robot-heap",
        default=MPY_HEAP,
        help="the MicroPython heap (-X heapsize) for --robot micropython",
    )
    ap.add_argument(
        "--max-speed",
        type=float,
        default=None,
        metavar="MPS",
        help="the room's [planning] max_speed_mps (default: the template's)",
    )
    ap.add_argument("--install-only", action="store_true",
                    help="the home and the installation only: no gateways, no night")  # fmt: skip
    a = ap.parse_args(argv)
    out = Path(a.out).resolve()
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    started = time.monotonic()
    transcript = open(out / "demo.txt", "w")  # noqa: SIM115

    def say(line: str) -> None:
        print(line, flush=True)
        transcript.write(line + "\n")
        transcript.flush()

    def stop_on_signal(signum: int, _frame: object) -> None:
        raise KeyboardInterrupt(signal.Signals(signum).name)

    signal.signal(signal.SIGTERM, stop_on_signal)
    children = Children(say)
    nightstand = str(BIN / "nightstand")
    night = None
    try:
        from sim_devices.world import scenario as scenarios

        scenario = scenarios.load(a.scenario)
        if not scenario.hold:
            raise DemoError(f"scenario {a.scenario}: needs hold = true (installation first)")
        if not a.install_only and not has_run_commands():
            raise DemoError("this build has no `nightstand room run` / `nightstand robot run` "
                            "yet: the gateways are needed for the demo")  # fmt: skip
        say(f"== the emulated home: scenario {scenario.name}, {a.backend} boards")
        devices = out / "devices.toml"
        sim = [nightstand, "sim", "--scenario", a.scenario, "--backend", a.backend,
               "--devices-out", str(devices)]  # fmt: skip
        children.start("nightstand sim", sim, out / "sim.log")
        wait_for("the device map", devices.exists, 60, children)
        ctl = Control(tomllib.loads(devices.read_text())["control"]["url"])
        say(f"emulated home up: control API {ctl.url}")

        room_cfg, robot_cfg = install(ctl, scenario, out, devices, say, a.max_speed)
        room_dir, robot_dir = room_cfg.parent, robot_cfg.parent
        cfg = ["--config", str(room_cfg)]

        if a.install_only:
            say("installed: " + ", ".join(sorted(p.name for p in (room_dir / "state").iterdir())))
            raise StopIteration
        say("== the gateways")
        # the night recorded as a user records it (room.mcap: Foxglove, `room replay`): what
        # room.png draws of the gateway's own planning (its roadmap) is read back from it
        children.start("nightstand room run", [nightstand, "room", "run", *cfg, "--record",
                       str(out / RECORDING)], out / "room.log")  # fmt: skip
        if a.robot == "micropython":
            from host.robot import mpy_build

            argv = mpy_build.gateway_command(robot_cfg, a.robot_heap)
            children.start("the robot gateway under MicroPython", argv, out / "robot.log",
                           stop_signal=signal.SIGINT)  # fmt: skip
        else:
            children.start("nightstand robot run", [nightstand, "robot", "run", "--config",
                           str(robot_cfg)], out / "robot.log")  # fmt: skip
        from host.gateway import status

        def both_healthy() -> bool:
            try:
                return all(status.healthy(status.read(str(d / "state")))
                           for d in (room_dir, robot_dir))  # fmt: skip
            except Exception:  # not written yet
                return False

        wait_for("both gateways with every device connected", both_healthy, 60, children)
        say("both gateways up, every device connected")
        logs = [LogTail(out / "room.log", "room"), LogTail(out / "robot.log", "robot")]
        night = Night(ctl, scenario, logs, say)
        for log in logs:
            log.read()  # what came before the night is in the files, not in the story
        ctl.post("/start", {})
        night.wall0 = time.time()
        say(f"== the night ({scenario.duration_s:g} s of scenario)")
        end = scenario.duration_s + GRACE_S
        while True:
            night.step()
            children.check()
            if night.done() or night.truth["t"] > end:
                break
            # finer while the base is awaited after the onset: the figure is read off the polls
            time.sleep(POLL_FAST_S if night.awaiting_dispatch else POLL_S)
        night.step()
        # the firmware's pace against real time (simavr falls behind on a busy machine)
        try:
            stats = ctl.get("/stats")
            night.pacing = {k: v["pacing"] for k, v in stats.items() if isinstance(v, dict)
                            and "pacing" in v}  # fmt: skip
            night.radio = radio_summary(stats.get("radios", {}))
        except (OSError, ValueError) as e:  # HTTPError is an OSError: the figures are extras
            say(f"make demo: the emulated home's /stats did not answer ({e})")
        rc = 0
    except StopIteration:
        rc = 0
    except DemoError as e:
        say(f"make demo: {e}")
        rc = 2
    except KeyboardInterrupt as e:
        say(f"make demo: interrupted ({e or 'Ctrl-C'}); ending every process")
        rc = 130
    finally:
        children.end()
    if night is not None and night.truth:
        summary = summarise(night)
        try:
            summary["roadmap"] = draw(night, out / "room.png", out / RECORDING)
        except Exception as e:  # the picture failing must not lose the run's figures
            summary["roadmap"] = {"error": f"room.png not drawn: {e!r}"}
            say(f"make demo: room.png not drawn ({e!r}); summary.json is written all the same")
            rc = rc or 2
        (out / "summary.json").write_text(json.dumps(_json_safe(summary), indent=1) + "\n")
        say("== summary (out/demo/summary.json)")
        for k, v in summary.items():
            if k != "events":
                say(f"  {k}: {v:.2f}" if isinstance(v, float) else f"  {k}: {v}")
        if rc == 0:
            rc = 0 if summary["success"] else 1
        say("the paper's sequence ran end to end" if summary["success"]
            else "the sequence did NOT complete")  # fmt: skip
    say(f"done in {time.monotonic() - started:.0f} s; everything is in {out}")
    transcript.close()
    return rc


if __name__ == "__main__":
    sys.exit(main())

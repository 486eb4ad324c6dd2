"""End-to-end rig: `nightstand sim`, `nightstand room run` and `nightstand robot run` as the three
processes a user runs, installed as `make demo` installs them (demo.run.install), and the
emulated home's ground truth (`GET /truth`) to hold them against.

    inst = install_once(folder)             # a sim, the installer's steps, the sim ended
    night = Night(inst, tmp_path).start()   # a fresh sim of the same home, both gateways
    night.ctl.post("/person", {"do": "sit_up"})
    night.wait_mission("TO_BEDSIDE", 15)
    ...
    night.end()

The installation is done once and kept: each night starts a new emulated home of the same room
(same scenario, same seed: the same camera view, the same load cells), so its calibration and
enrolment hold, as they hold for a real home across a power cut.  The scenario is the test's own:
the person lies in bed and does only what the test asks through the control API (the sit-up, the
hand at the door), so every step waits for an event rather than a scripted clock.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import signal
import subprocess
import threading
import time
import tomllib
from pathlib import Path
from typing import Any

from demo import run as demo
from host import logs
from host.gateway import status

SCENARIO = """\
# The end-to-end fault tests' night: the person lies in bed; everything else comes from the test.
# The default room, but for the dresser, moved 0.8 m along the wall.
name = "e2e"
seed = 3
duration_s = 3600
hold = true

[person]
weight_kg = 68
height_m = 1.64

[[person.timeline]]
at = 0
do = "lie"

[room]
width = 5.0
height = 4.0
base = { x = 0.5, y = 0.5, theta_deg = 0 }
bedside = { x = 1.3, y = 1.35, theta_deg = 90 }
furniture = [
  { name = "bed", kind = "bed", x = 1.0, y = 2.6, w = 2.0, h = 1.6, height_m = 0.55 },
  { name = "wardrobe", kind = "wardrobe", x = 4.7, y = 3.3, w = 0.6, h = 1.2, height_m = 2.0 },
  { name = "table", kind = "table", x = 3.8, y = 0.7, w = 1.0, h = 0.7, height_m = 0.75 },
  { name = "chair", kind = "chair", x = 3.8, y = 1.45, w = 0.5, h = 0.5, height_m = 0.9 },
  { name = "dresser", kind = "other", x = 3.4, y = 3.75, w = 1.0, h = 0.5, height_m = 1.0 },
]
"""
TRACK_S = 0.05
STARTUP_S = 60.0  # a gateway up with every device connected (imports, handshakes, first frame)


class Installed:
    """What the installation left: the two gateways' folders (configs, key, calibration)."""

    def __init__(self, folder: Path, scenario: Path) -> None:
        self.folder, self.scenario = folder, scenario


def install_once(folder: Path) -> Installed:
    """The emulated home installed with the real commands (demo.run.install), then the sim
    ended: the configs and the state directories stay."""
    folder.mkdir(parents=True, exist_ok=True)
    scenario = folder / "e2e.toml"
    scenario.write_text(SCENARIO)
    said: list[str] = []
    children = demo.Children(said.append)
    devices = folder / "devices.toml"
    try:
        argv = [str(demo.BIN / "nightstand"), "sim", "--scenario", str(scenario),
                "--devices-out", str(devices)]  # fmt: skip
        children.start("nightstand sim", argv, folder / "sim.log")
        demo.wait_for("the device map", devices.exists, 60, children)
        ctl = demo.Control(tomllib.loads(devices.read_text())["control"]["url"])
        from sim_devices.world import scenario as scenarios

        room_cfg, _ = demo.install(ctl, scenarios.load(str(scenario)), folder, devices, said.append)
    except Exception as e:
        raise AssertionError(f"installation failed: {e}\n" + "\n".join(said)) from None
    finally:
        children.end()
    return Installed(folder, scenario)


class Night:
    """One night on a fresh emulated home: the sim, both gateways, the truth, the logs."""

    def __init__(self, inst: Installed, folder: Path, sim_faults: str = "") -> None:
        self.folder = folder
        self.said: list[str] = []
        self.children = demo.Children(self.said.append)
        self.devices = folder / "devices.toml"
        for side in ("room", "robot"):
            shutil.copytree(inst.folder / side, folder / side)
            cfg = folder / side / f"{side}.toml"
            line = f"devices_file = {json.dumps(str(self.devices))}"
            cfg.write_text(re.sub(r'(?m)^devices_file = ".*"$', line, cfg.read_text()))
        self.scenario = inst.scenario
        self.sim_faults = sim_faults
        self.procs: dict[str, subprocess.Popen] = {}
        self.runs = {"room": 0, "robot": 0}
        self.down: set[str] = set()  # gateways the test stopped on purpose
        self.ctl: demo.Control | None = None
        # the truth: (wall-clock time, x, y, theta, wheel speed)
        self.track: list[tuple[float, float, float, float, float]] = []
        self._tracking = threading.Event()
        self._tracker: threading.Thread | None = None

    # -- processes --------------------------------------------------------------------------------
    def start(self) -> Night:
        argv = [str(demo.BIN / "nightstand"), "sim", "--scenario", str(self.scenario),
                "--devices-out", str(self.devices)]  # fmt: skip
        if self.sim_faults:
            argv += ["--faults", self.sim_faults]
        self.children.start("nightstand sim", argv, self.folder / "sim.log")
        demo.wait_for("the device map", self.devices.exists, 60, self.children)
        self.ctl = demo.Control(tomllib.loads(self.devices.read_text())["control"]["url"])
        self.start_gateway("room")
        self.start_gateway("robot")
        self.wait_healthy("room")
        self.wait_healthy("robot")
        self.post("/start", {})
        self._tracker = threading.Thread(target=self._track, name="e2e-track", daemon=True)
        self._tracker.start()
        return self

    def _track(self) -> None:
        """The base's true track, every TRACK_S, for the checks made afterwards."""
        while not self._tracking.wait(TRACK_S):
            try:
                tr = self.truth()
            except OSError:  # the sim is going away
                continue
            r = tr["robot"]
            self.track.append((time.time(), r["x"], r["y"], r["theta"], tr["base"]["speed"]))

    def track_between(self, t0: float, t1: float) -> list[tuple[float, ...]]:
        """The true track between two wall-clock times (log records carry wall time)."""
        return [p for p in list(self.track) if t0 <= p[0] <= t1]

    def config(self, side: str) -> Path:
        return self.folder / side / f"{side}.toml"

    def state_dir(self, side: str) -> Path:
        return self.folder / side / "state"

    def log(self, side: str, run: int | None = None) -> Path:
        return self.folder / f"{side}-{self.runs[side] if run is None else run}.log"

    def start_gateway(self, side: str) -> subprocess.Popen:
        self.runs[side] += 1
        argv = [str(demo.BIN / "nightstand"), side, "run", "--config", str(self.config(side))]
        proc = self.children.start(f"nightstand {side} run", argv, self.log(side))
        self.procs[side] = proc
        self.down.discard(side)
        return proc

    def healthy(self, side: str) -> bool:
        try:
            doc = status.read(str(self.state_dir(side)))
        except Exception:  # not written yet
            return False
        return doc.get("pid") == self.procs[side].pid and status.healthy(doc)

    def wait_healthy(self, side: str, timeout_s: float = STARTUP_S) -> float:
        return self.wait(lambda: self.healthy(side), timeout_s, f"the {side} gateway healthy")

    def signal(self, side: str, sig: signal.Signals) -> None:
        """Stop a gateway on purpose (SIGTERM, SIGKILL): its exit is no failure."""
        self.down.add(side)
        self.procs[side].send_signal(sig)

    def wait_exit(self, side: str, timeout_s: float = 10.0) -> int:
        return self.procs[side].wait(timeout_s)

    def end(self) -> None:
        self._tracking.set()
        if self._tracker is not None:
            self._tracker.join(5)
        self.children.end()

    # -- the emulated home ------------------------------------------------------------------------
    def post(self, route: str, body: dict) -> Any:
        assert self.ctl is not None
        return self.ctl.post(route, body)

    def truth(self) -> dict:
        assert self.ctl is not None
        return self.ctl.get("/truth")

    def captured(self) -> list[dict]:
        assert self.ctl is not None
        return self.ctl.get("/radio/captured")

    def speed(self, tr: dict | None = None) -> float:
        """The base's true wheel speed (the faster wheel), m/s."""
        return (tr or self.truth())["base"]["speed"]

    def moving(self) -> bool:
        return self.speed() > 0.05

    # -- what the gateways say --------------------------------------------------------------------
    def events(self, side: str, name: str | None = None, run: int | None = None) -> list[dict]:
        """The JSON log records of one run of a gateway (default: the current one)."""
        path = self.log(side, run)
        return logs.read_events(path, name) if path.exists() else []

    def all_events(self, side: str, name: str | None = None) -> list[dict]:
        return [e for r in range(1, self.runs[side] + 1) for e in self.events(side, name, r)]

    def missions(self) -> list[str]:
        """The room's mission states, in order, over all its runs."""
        return [str(e.get("new")) for e in self.all_events("room", "mission")]

    def mission(self) -> str:
        seq = self.missions()
        return seq[-1] if seq else "AT_BASE"

    def status(self, side: str) -> dict:
        """`nightstand room|robot status --json`: what a person reads (the counters)."""
        p = subprocess.run([str(demo.BIN / "nightstand"), side, "status", "--json", "--config",
                            str(self.config(side))], capture_output=True, text=True, timeout=30,
                           stdin=subprocess.DEVNULL)  # fmt: skip
        assert p.stdout.strip(), f"nightstand {side} status: {p.stderr}"
        return json.loads(p.stdout)

    def radio_counters(self, side: str) -> dict:
        return status.read(str(self.state_dir(side)))["sections"]["radio"]

    # -- waiting ----------------------------------------------------------------------------------
    def check_alive(self) -> None:
        for name, p in self.procs.items():
            if name not in self.down and p.poll() is not None:
                raise AssertionError(f"the {name} gateway exited ({p.returncode}):\n"
                                     + self.tail(name))  # fmt: skip

    def tail(self, side: str, n: int = 30) -> str:
        path = self.log(side)
        return (
            "\n".join(path.read_text(errors="replace").splitlines()[-n:]) if path.exists() else ""
        )

    def wait(self, cond, timeout_s: float, what: str, poll_s: float = 0.05) -> float:  # noqa: ANN001
        """Until cond() is true; the monotonic time it was seen.  Fails naming `what`."""
        end = time.monotonic() + timeout_s
        while True:
            if cond():
                return time.monotonic()
            self.check_alive()
            if time.monotonic() > end:
                raise AssertionError(f"{what}: not within {timeout_s:g} s; mission "
                                     f"{self.missions()}\nroom:\n{self.tail('room')}\nrobot:\n"
                                     f"{self.tail('robot')}")  # fmt: skip
            time.sleep(poll_s)

    def wait_mission(self, state: str, timeout_s: float) -> float:
        n = len(self.missions())
        return self.wait(lambda: self.mission() == state or state in self.missions()[n:],
                         timeout_s, f"mission {state}")  # fmt: skip

    def first_truth(self, cond, timeout_s: float, what: str) -> tuple[float, dict]:  # noqa: ANN001
        """The first truth (polled as fast as the control API answers) for which cond holds, and
        when it was read (monotonic)."""
        end = time.monotonic() + timeout_s
        while True:
            tr = self.truth()
            t = time.monotonic()
            if cond(tr):
                return t, tr
            if t > end:
                raise AssertionError(f"{what}: not within {timeout_s:g} s; base {tr['base']}")

    def sit_up(self, settle_s: float = 3.0) -> float:
        """Once the room's bed tracker has the person lying (and a few seconds of it to compare
        with), the person sits up; returns when."""
        self.wait(lambda: any(e.get("name") == "lying" for e in self.all_events("room", "bed")),
                  30, "the bed tracker: lying")  # fmt: skip
        time.sleep(settle_s)
        self.post("/person", {"do": "sit_up"})
        return time.monotonic()

    def drive_until(self, speed: float, timeout_s: float) -> float:
        """Wait until the base's true speed reaches `speed` (mid-drive); the time."""
        return self.wait(lambda: self.speed() >= speed, timeout_s, f"the base at {speed} m/s",
                         poll_s=0.02)  # fmt: skip

    def stop_times(self, t0: float, timeout_s: float) -> tuple[float, float]:
        """After a fault at t0: (s until the base was told to stop, s until it stood still), both
        from the truth: the setpoint it carries out, then its true wheel speed."""
        t_told, _ = self.first_truth(lambda tr: tr["base"]["v_set"] == 0.0
                                     and tr["base"]["w_set"] == 0.0, timeout_s,
                                     "the base told to stop")  # fmt: skip
        t_still, _ = self.first_truth(lambda tr: tr["base"]["speed"] < 0.005, timeout_s + 3,
                                      "the base at standstill")  # fmt: skip
        return t_told - t0, t_still - t0

    def replay(self, frames: list[dict], sender: str, to_robot: bool, forge: bool = False) -> int:
        """Put captured frames of `sender` back on the air to the other radio; with forge, each
        with its signature's last byte flipped.  Returns how many the radio heard."""
        heard = 0
        for f in frames:
            if f["from"] != sender:
                continue
            data = bytes.fromhex(f["data"])
            if forge:
                data = data[:-1] + bytes([data[-1] ^ 0x5A])
            to = "xbee_robot" if to_robot else "xbee_room"
            heard += bool(self.post("/radio/inject", {"to": to, "data": data.hex()})["heard"])
        return heard


def at(rec: dict) -> float:
    """A log record's wall-clock time."""
    t = demo.log_time(rec)
    assert t is not None, rec
    return t


def data_frames(frames: list[dict]) -> list[dict]:
    """The captured frames that carry data (a live session), not the handshake's."""
    return [f for f in frames if bytes.fromhex(f["data"])[1:7] != bytes(6)]


def dist(a: tuple[float, float], b: tuple[float, float]) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])

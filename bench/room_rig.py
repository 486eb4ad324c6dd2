"""The room gateway on the emulated home, for its tests and its benchmark: the state directory
written through the installation's own functions, `nightstand room run` as a process, and the
robot's side of the radio played by a real endpoint on the robot XBee's pty.

The test plays the installer with the emulator's help: the empty-room frames are rendered with
no robot and nobody in the room (what `calibrate camera` grabs once the installer has cleared it),
and the bed's two-point capture is the emulated installer's (what `calibrate bed` reads). What
gets saved, and how the gateway reads it, is host/room/install.py's: nothing is patched in the
gateway, which runs exactly as a user starts it. The person is not enrolled, so the gateway
takes the first still lying period. `tests/test_install.py` plays the commands themselves.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from host import logs
from host.pose.calibration import Calibration
from host.radio.endpoint import PeerRestarted, RadioEndpoint, RadioMessage
from host.radio.paths import PathReady, PathReceiver
from host.radio.serial_io import RadioSerial
from host.radio.telemetry import stamp_ms
from host.room import install
from host.statedir import read_key
from host.vision.calibration import FloorMarkerSpec
from protocol.wire import messages as M

ROOT = Path(__file__).resolve().parent.parent
EXE = str(Path(sys.executable).parent / "nightstand")


# -- the state directory ---------------------------------------------------------------------------
def write_state(home: Any, state_dir: Path, calibrated_room: Any = None) -> None:
    """camera.json (+ reference-N.png) and bed.json, saved as the installation saves them.
    `calibrated_room`: the room as it was when the camera was calibrated, if the home's has
    changed since (furniture moved for good); the home's own otherwise."""
    from sim_devices.camera.render import Renderer, Scene, default_floor_markers

    state_dir.mkdir(parents=True, exist_ok=True)
    room = home.scenario.room if calibrated_room is None else calibrated_room
    markers = [FloorMarkerSpec(m.id, m.x, m.y, m.size) for m in default_floor_markers(room)]
    camera = Renderer(room, seed=home.scenario.seed)  # the camera the home streams from
    empty = [camera.render(Scene(t=0.0, robot=None, person=None)) for _ in range(4)]
    install.save_camera(str(state_dir), empty, markers, say=lambda *_: None)
    ins = home.bed.installer_capture(10.0)
    calib = Calibration.two_point(ins.empty, ins.loaded, ins.known_kg)
    install.save_bed(str(state_dir), calib, ins.known_kg)


def make_config(home: Any, folder: Path, extra: str = "", calibrated_room: Any = None) -> Path:
    """`nightstand room init --devices` and the state files; returns room.toml."""
    from host.gateway.cli import room_main

    folder.mkdir(parents=True, exist_ok=True)
    devices = folder / "devices.toml"
    devices.write_text(home.device_map_toml())
    assert room_main(["init", str(folder), "--devices", str(devices)]) == 0
    cfg = folder / "room.toml"
    write_state(home, folder / "state", calibrated_room)
    cfg.write_text(cfg.read_text() + extra)
    return cfg


# -- the gateway process ---------------------------------------------------------------------------
class Gateway:
    """`nightstand room run` as a subprocess, as a user starts it; its JSON log lines."""

    def __init__(self, cfg: Path, args: tuple[str, ...] = ()) -> None:
        self.cfg = cfg
        self.log_path = cfg.parent / f"room-{time.time_ns()}.stderr"
        self._err = open(self.log_path, "w")
        self.proc = subprocess.Popen([EXE, "room", "run", "--config", str(cfg), *args], cwd=ROOT,
                                     stdout=subprocess.DEVNULL, stderr=self._err)  # fmt: skip

    def events(self, name: str | None = None) -> list[dict]:
        return logs.read_events(self.log_path, name)

    def stop(self, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            return self.proc.wait(timeout)
        finally:
            self._err.close()

    def kill(self) -> None:
        self.proc.kill()
        self.proc.wait(10)
        self._err.close()


# -- the robot's side of the radio -----------------------------------------------------------------
class RobotRadio:
    """A real RadioEndpoint on the robot XBee's pty, signed with the room's key: it reports the
    robot's pose (from the emulator: the test plays the robot), collects paths and STOPs."""

    def __init__(self, home: Any, key_file: Path) -> None:
        from sim_devices.xbee_radio import ROOM_ADDR64

        key = read_key(key_file)
        self.home = home
        self.ep = RadioEndpoint(key, 2, {1: key}, ROOM_ADDR64, peer="room gateway")
        self.radio = RadioSerial(home.device_map()["devices"]["xbee_robot"], self.ep)
        self.paths = PathReceiver(self.ep)
        self.log: list[tuple[float, str, Any]] = []  # (monotonic, kind, detail)
        self.path_id = 0
        self.flags = 0
        self._next = 0.0

    def step(self) -> None:
        now = time.monotonic()
        for ev in self.radio.step():
            if self.paths.handle(ev, now):
                continue
            if isinstance(ev, PeerRestarted):
                self.log.append((now, "session", None))
            elif isinstance(ev, RadioMessage):
                if ev.name == "STOP":
                    self.log.append((now, "STOP", M.enum_name("StopReason", ev.fields["reason"])))
                elif ev.name in ("HEARTBEAT", "POSE_FIX", "PERSON"):
                    self.log.append((now, ev.name, ev.fields))
                if ev.command:
                    self.ep.ack(ev)
        for ev in self.paths.events():
            if isinstance(ev, PathReady):
                self.path_id = ev.path_id
                self.log.append((now, "PATH", ev))
        if now >= self._next:
            self._next = now + 0.2
            x, y, th = self.home.world.robot_pose()
            self.ep.send("ROBOT_POSE", {
                "t_ms": stamp_ms(now), "x_mm": round(x * 1000), "y_mm": round(y * 1000),
                "theta_mrad": round(math.remainder(th, 2 * math.pi) * 1000), "v_mm_s": 0,
                "w_mrad_s": 0, "path_id": self.path_id, "waypoint": 0,
                "flags": self.flags})  # fmt: skip

    def run_until(self, cond, timeout: float, what: str) -> float:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.step()
            if cond():
                return time.monotonic()
            time.sleep(0.005)
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def kinds(self, since: float = 0.0) -> list[str]:
        return [k for t, k, _ in self.log if t >= since]

    def paths_since(self, since: float) -> list[tuple[float, PathReady]]:
        return [(t, d) for t, k, d in self.log if k == "PATH" and t >= since]

    def close(self) -> None:
        self.radio.close()


def points_m(ev: PathReady) -> np.ndarray:
    return np.asarray(ev.points_mm, float) / 1000.0

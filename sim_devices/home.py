"""The whole emulated home: one World, every device on a pty (the camera on HTTP), a control API.

`Home(scenario).start()` brings everything up in a private runtime directory; `device_map()` is
what the gateways' configs take; `stop()` takes everything down again, leaving no pty, thread,
socket or file behind.  Used by `nightstand sim`, the demo and the end-to-end tests.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import threading
from collections.abc import Callable
from typing import Any

from .bed.bed import Bed
from .bed.live import LiveBed
from .board_io import BoardIO, open_board
from .camera.mjpeg import MjpegCamera
from .camera.render import Renderer, Scene
from .faults import LinkFaults
from .faults import parse as parse_faults
from .nightstand_board import hand_mv, tilt_report
from .paced_actions import PacedActions
from .pioneer import PioneerEmulator
from .rf_channel import LatencyModel
from .threads import join_or_raise
from .world import scenario as scenarios
from .world.geometry import Rect
from .world.scenario import NIGHTSTAND_ACTIONS, NightstandAction
from .world.world import World
from .xbee_radio import ROBOT, ROOM, RadioPair

DRIVE_PERIOD_S = 0.02  # how often the world's person acts on the boards' sensors
SERIAL_DEVICES = ["bedsense", "nightstand", "xbee_room", "xbee_robot", "pioneer"]


class HomeError(RuntimeError):
    """The home could not be brought up (the message says which device and why)."""


# "ready": the radios as `nightstand radio setup` leaves them; "factory": out of the box
# (transparent mode, 9600 baud, no network), for `nightstand radio setup` to set up.
RADIO_STATES = ("ready", "factory")


class Home:
    def __init__(
        self,
        scenario: str = "paper",
        faults: str = "",
        backend: str = "python",
        runtime_dir: str | None = None,
        camera_fps: float = 12.0,
        radios: str = "ready",
    ) -> None:
        if backend not in ("python", "avr"):
            raise HomeError(f"backend must be python or avr, not {backend!r}")
        if radios not in RADIO_STATES:
            raise HomeError(f"radios must be {' or '.join(RADIO_STATES)}, not {radios!r}")
        self.radios = radios
        self.scenario = scenarios.load(scenario)
        self.faults: dict[str, LinkFaults] = parse_faults(faults, SERIAL_DEVICES)
        self.backend = backend
        self._own_dir = runtime_dir is None
        self.dir = runtime_dir or tempfile.mkdtemp(prefix="nightstand-sim-")
        os.makedirs(self.dir, exist_ok=True)
        self.world = World(self.scenario)
        self.camera_fps = camera_fps
        self.devices: dict[str, Any] = {}
        self._stoppers: list[Callable[[], None]] = []
        self.control = None
        bed = self.scenario.room.bed.rect
        person = self.scenario.person
        # The room's bed: its long side is the bed model's length, its short side the width.
        self.bed = LiveBed(person.weight_kg, person.height_m,
                           Bed(width_m=min(bed.w, bed.h), length_m=max(bed.w, bed.h)),
                           seed=self.scenario.seed)  # fmt: skip
        self._bed_epoch = self.world.start_time  # the bed's own clock (runs while held)
        self.driver_error: str | None = None
        self._actions: list[NightstandAction] = []  # done now through the control API
        self._actions_lock = threading.Lock()
        self._drive_stop = threading.Event()
        self._driver = threading.Thread(target=self._drive, name="home-driver", daemon=True)

    def path(self, name: str) -> str:
        return os.path.join(self.dir, name)

    # -- bring-up ---------------------------------------------------------------------------------
    def start(self) -> Home:
        try:
            self._start_devices()
        except BaseException:
            self.stop()
            raise
        return self

    def _start_devices(self) -> None:
        seed = self.scenario.seed
        room = self.scenario.room
        pioneer = PioneerEmulator(
            self.path("pioneer"), faults=self.faults["pioneer"], seed=seed,
            pose=_pose(room.base), collides=self.world.collides,
        ).start()  # fmt: skip
        self._add("pioneer", pioneer, pioneer.stop)
        self.world.attach_robot(pioneer)
        channel = self.scenario.radio  # the scenario's [radio] table, or the channel's defaults
        radios = RadioPair(
            {ROOM: self.path("xbee_room"), ROBOT: self.path("xbee_robot")}, seed=seed,
            latency=channel.latency if channel else None, loss=channel.loss if channel else 0.0,
            faults_room=self.faults["xbee_room"], faults_robot=self.faults["xbee_robot"],
            factory=self.radios == "factory",
        ).start()  # fmt: skip
        self._add("radios", radios, radios.stop)
        bedsense = open_board(
            self.backend, "bedsense", self.path("bedsense"), faults=self.faults["bedsense"],
            seed=seed, source=self._bed_counts,
        )  # fmt: skip
        self._add("bedsense", bedsense, bedsense.stop)
        nightstand = open_board(
            self.backend, "nightstand", self.path("nightstand"),
            faults=self.faults["nightstand"], seed=seed + 1,
        )  # fmt: skip
        self._add("nightstand", nightstand, nightstand.stop)
        self._driver.start()
        self._stoppers.append(self._stop_driver)
        renderer = Renderer(room, seed=seed)
        camera = MjpegCamera(renderer, self.scene, fps=self.camera_fps).start()
        self._add("camera", camera, camera.stop)
        from .control import ControlServer

        self.control = ControlServer(
            get={"/truth": self.truth, "/devices": self.device_map, "/stats": self.stats,
                 "/radio/captured": self._get_captured},
            post={"/person": self._post_person, "/obstacle": self._post_obstacle,
                  "/fault": self._post_fault, "/night": self._post_night,
                  "/start": self._post_start, "/robot": self._post_robot, "/bed": self._post_bed,
                  "/radio": self._post_radio, "/radio/inject": self._post_inject,
                  "/nightstand": self._post_nightstand},
        ).start()  # fmt: skip
        self._stoppers.append(self.control.stop)

    def _stop_driver(self) -> None:
        self._drive_stop.set()
        join_or_raise(self._driver, 3, "sensor driver")

    def _drive(self) -> None:
        """The person acts on the sensors: Nunchuck tilts and presses, a hand at the IR sensor;
        the bed (simavr backend) gets its loads; the camera sees the nightstand's light."""
        nightstand: BoardIO = self.devices["nightstand"]
        bedsense: BoardIO = self.devices["bedsense"]
        last: tuple | None = None
        person = PacedActions(self.scenario.nightstand)  # held on the board's own clock
        while not self._drive_stop.wait(DRIVE_PERIOD_S):
            t = self.world.now()
            with self._actions_lock:  # what the control API asked for, paced like the rest
                for a in self._actions:
                    person.add(a)
                self._actions = []
            try:
                actions = person.at(t, nightstand.board_time)
            except Exception as e:  # a harness that went away: say so in the stats, go on
                self.driver_error = repr(e)
                continue
            tilt = (
                "left"
                if "tilt_left" in actions
                else "right"
                if "tilt_right" in actions
                else "level"
            )
            state = (tilt, "press_c" in actions, "press_z" in actions, "hand_near" in actions)
            try:
                if state != last:
                    nightstand.set_nunchuck(tilt_report(tilt, c=state[1], z=state[2]))
                    nightstand.set_ir_mv(hand_mv(state[3]))
                    last = state
                if self.backend == "avr":
                    bedsense.set_loads(self._bed_counts(self.world.instant()))
                self.world.light = nightstand.light()
            except Exception as e:  # a harness that went away: say so in the stats, go on
                self.driver_error = repr(e)

    def _bed_counts(self, instant: float) -> list[int]:
        """What the load cells read at `instant`: the person as the world has them (scenario
        time, 0 while held), on the bed's own clock (its breathing, noise and drift go on while
        the world is held), plus the installer's known weight if one lies on the bed."""
        w = self.world
        load = w.bed_load
        extra = None
        if load is not None:
            extra = self.bed.known_weight_kg(load[0], *self._on_bed(load[1], load[2]))
        return self.bed.counts(w.person(w.at(instant)), instant - self._bed_epoch, extra)

    def _on_bed(self, x: float, y: float) -> tuple[float, float]:
        """Room (x, y) -> (across towards the sleeper's right, along towards the head) from the
        bed's centre: the head end is the bed's local -x, the sleeper's left its local +y."""
        r = self.scenario.room.bed.rect
        c, s = math.cos(r.theta), math.sin(r.theta)
        lx, ly = c * (x - r.cx) + s * (y - r.cy), -s * (x - r.cx) + c * (y - r.cy)
        return -ly, -lx

    def failures(self) -> dict[str, str]:
        """Every device (or the sensor driver) that has stopped working, and why."""
        out = {}
        for name, dev in self.devices.items():
            err = getattr(dev, "failure", None) or getattr(dev, "error", None)
            if err is not None:
                out[name] = repr(err)
        if self.driver_error:
            out["driver"] = self.driver_error
        return out

    def _add(self, name: str, device: Any, stop: Callable[[], None]) -> None:
        self.devices[name] = device
        self._stoppers.append(stop)

    def scene(self) -> Scene:
        w = self.world
        return Scene(t=w.now(), robot=w.robot_in_room(), person=w.person(), obstacles=w.obstacles(),
                     light=w.light, night=w.night)  # fmt: skip

    # -- what the gateways and tests see ----------------------------------------------------------
    def truth(self) -> dict[str, Any]:
        """The world's truth, and the base's own: its true wheel speeds, what it was last told
        (the setpoint it carries out) and its watchdog."""
        out = self.world.truth()
        pioneer = self.devices.get("pioneer")
        if pioneer is not None:
            out["base"] = pioneer.truth()
        return out

    def device_map(self) -> dict[str, Any]:
        d = self.devices
        devices: dict[str, str] = {}
        if "radios" in d:
            devices["xbee_room"] = d["radios"].paths[ROOM]
            devices["xbee_robot"] = d["radios"].paths[ROBOT]
        for name in ("bedsense", "nightstand", "pioneer"):
            if name in d:
                devices[name] = d[name].path
        if "camera" in d:
            devices["camera"] = d["camera"].url
        out: dict[str, Any] = {"devices": devices}
        if self.control is not None:
            out["control"] = {"url": self.control.url}
        return out

    def device_map_toml(self) -> str:
        """The device map as TOML (the `[devices]` table the gateways' configs take)."""
        lines = []
        for table, values in self.device_map().items():
            lines.append(f"[{table}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in values.items()]
            lines.append("")
        return "\n".join(lines)

    def stats(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for name, dev in self.devices.items():
            if hasattr(dev, "stats"):
                out[name] = dev.stats()
        if "camera" in self.devices:
            cam = self.devices["camera"]
            out["camera"] = {"frames": cam.frames_rendered, "render_ms_max": cam.render_ms_max}
        return _jsonable(out)

    # -- control API ------------------------------------------------------------------------------
    def _post_person(self, body: dict[str, Any]) -> dict[str, Any]:
        if "present" in body:  # the installer's step: the person out of the room, or back in bed
            if set(body) != {"present"}:
                raise ValueError('"present" goes alone: {"present": false} or {"present": true}')
            self.world.set_present("person", _flag(body, "present"))
            return self.world.truth()["person"]
        params = {k: v for k, v in body.items() if k != "do"}
        self.world.do_now(body["do"], **params)
        return self.world.truth()["person"]

    def _post_obstacle(self, body: dict[str, Any]) -> dict[str, Any]:
        rect = None
        if not body.get("remove"):
            rect = Rect(float(body["x"]), float(body["y"]), float(body["w"]), float(body["h"]),
                        math.radians(float(body.get("theta_deg", 0.0))))  # fmt: skip
        self.world.place_obstacle(str(body["name"]), rect)
        return self.world.truth()["obstacles"]

    def _post_fault(self, body: dict[str, Any]) -> str:
        """{"device": D, "disconnect": S}: unplugged for S seconds; {"device": D|"all",
        "corrupt": P, "drop": P}: from now on, each byte either way has one bit flipped (dropped)
        with probability P (0 ends it)."""
        allowed = {"device", "disconnect", "corrupt", "drop"}
        unknown = sorted(set(body) - allowed)
        if unknown or "device" not in body or len(body) < 2:
            raise ValueError(
                f'POST /fault takes {{"device": D, "disconnect": S}} or '
                f'{{"device": D, "corrupt": P, "drop": P}}; got {sorted(body)}'
            )
        name = body["device"]
        if not isinstance(name, str):
            raise ValueError(f'device {name!r}: a device name or "all"')
        if "disconnect" in body:
            if set(body) != {"device", "disconnect"}:
                raise ValueError('disconnect goes alone: {"device": D, "disconnect": S}')
            for_s = _number(body, "disconnect", 0.0, 3600.0, "seconds in (0, 3600]")
            if for_s == 0:
                raise ValueError(f"disconnect {body['disconnect']!r}: seconds in (0, 3600]")
            if name in ("xbee_room", "xbee_robot"):
                self.devices["radios"].disconnect(name, for_s)
            elif name in self.devices and hasattr(self.devices[name], "disconnect"):
                self.devices[name].disconnect(for_s)
            else:
                raise ValueError(f"no device {name!r} to disconnect; have {sorted(self.devices)}")
            return f"{name} disconnected for {for_s} s"
        targets = SERIAL_DEVICES if name == "all" else [name]
        if name != "all" and name not in self.faults:
            raise ValueError(f"no serial link {name!r}; have all, {', '.join(SERIAL_DEVICES)}")
        values = {k: _number(body, k, 0.0, 1.0, "a probability per byte, 0..1")
                  for k in ("corrupt", "drop") if k in body}  # fmt: skip
        for t in targets:  # the ports share these objects: the change applies at once
            link = self.faults[t]
            for d in (link.rx, link.tx):
                for k, v in values.items():
                    setattr(d, k, v)
        return f"{name}: " + ", ".join(f"{k}={v:g}" for k, v in values.items())

    def _post_start(self, body: dict[str, Any]) -> dict[str, Any]:
        if body:
            raise ValueError("POST /start takes no fields")
        self.world.start()
        return {"t": self.world.now()}

    def _post_robot(self, body: dict[str, Any]) -> dict[str, Any]:
        if set(body) != {"present"}:
            raise ValueError('POST /robot takes {"present": false} (out of the room) or true')
        self.world.set_present("robot", _flag(body, "present"))
        return {"present": self.world.robot_present, "pose": self.world.robot_pose()}

    def _post_bed(self, body: dict[str, Any]) -> dict[str, Any] | None:
        unknown = set(body) - {"load_kg", "at"}
        if unknown or "load_kg" not in body:
            raise ValueError('POST /bed takes {"load_kg": KG, "at": [x, y]} or {"load_kg": 0}')
        kg = body["load_kg"]
        if isinstance(kg, bool) or not isinstance(kg, (int, float)):
            raise ValueError(f"load_kg {kg!r}: a number of kilograms")
        if kg == 0:
            self.world.set_bed_load(0.0)
        else:
            at = body.get("at")
            if not (
                isinstance(at, list)
                and len(at) == 2
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in at)
            ):
                raise ValueError(f"at {at!r}: where the weight lies, [x, y] in room metres")
            self.world.set_bed_load(float(kg), float(at[0]), float(at[1]))
        return self.world.truth()["bed_load"]

    def _post_radio(self, body: dict[str, Any]) -> dict[str, Any]:
        """The air between the radios: {"loss": P} per attempt, {"fade": P} per frame (lost
        whatever the radio's retries), {"latency_ms": MEAN} (the
        channel's latency model with that overall mean), {"cut_s": S} nothing gets through for S
        seconds, {"jam_s": S} the channel jammed, {"capture": true|false} a sniffer (GET
        /radio/captured).  Any of them together; each checked before any is applied."""
        allowed = ("loss", "fade", "latency_ms", "cut_s", "jam_s", "capture")
        unknown = sorted(set(body) - set(allowed))
        if unknown or not body:
            raise ValueError(f"POST /radio takes some of {', '.join(allowed)}; got {sorted(body)}")
        radios = self.devices["radios"]
        todo = []
        if "loss" in body:
            p = _number(body, "loss", 0.0, 1.0, "a probability per attempt, 0..1")
            todo.append(lambda: radios.set_loss(p))
        if "fade" in body:
            f = _number(body, "fade", 0.0, 1.0, "a probability per frame, 0..1")
            todo.append(lambda: radios.set_fade(f))
        if "latency_ms" in body:
            what = "milliseconds, above 0 up to 1000"
            ms = _number(body, "latency_ms", 0.0, 1000.0, what)
            if ms == 0:
                raise ValueError(f"latency_ms {body['latency_ms']!r}: {what}")
            model = LatencyModel(mean_s=ms / 1000.0)
            todo.append(lambda: radios.set_latency(model))
        for key, fn in (("cut_s", radios.cut), ("jam_s", radios.jam)):
            if key in body:
                secs = _number(body, key, 0.0, 3600.0, "seconds, 0..3600 (0 ends it)")
                todo.append(lambda fn=fn, secs=secs: fn(secs))
        if "capture" in body:
            on = _flag(body, "capture")
            todo.append(lambda: radios.capture(on))
        for do in todo:
            do()
        return radios.stats()["channel"]

    def _get_captured(self) -> list[dict[str, Any]]:
        """Every frame on the air since POST /radio {"capture": true}: when (monotonic s), the
        radio that sent it, the RF payload in hex."""
        return [{"t": t, "from": src, "data": data.hex()}
                for t, src, data in self.devices["radios"].captured()]  # fmt: skip

    def _post_inject(self, body: dict[str, Any]) -> dict[str, Any]:
        """{"to": "xbee_robot"|"xbee_room", "data": HEX}: an RF frame heard by that radio now,
        from the other one's address (a replay or a forgery sent from close by)."""
        if set(body) != {"to", "data"}:
            raise ValueError('POST /radio/inject takes {"to": "xbee_robot", "data": "HEX"}')
        to, data = body["to"], body["data"]
        if to not in ("xbee_room", "xbee_robot"):
            raise ValueError(f"to {to!r}: xbee_room or xbee_robot")
        if not isinstance(data, str):
            raise ValueError(f"data {data!r}: the RF payload as a hex string")
        try:
            raw = bytes.fromhex(data)
        except ValueError:
            raise ValueError(f"data {data[:40]!r}: not hex") from None
        if not 0 < len(raw) <= 255:
            raise ValueError(f"data: {len(raw)} bytes; an RF payload is 1..255 bytes")
        return {"heard": self.devices["radios"].inject(to, raw)}

    def _post_nightstand(self, body: dict[str, Any]) -> str:
        """{"do": ACTION, "duration": S}: the person does ACTION at the nightstand now, for S
        seconds (a hand held at the IR sensor, a tilt of the Nunchuck), as [[nightstand]] in a
        scenario does at its time."""
        if set(body) - {"do", "duration"} or "do" not in body:
            raise ValueError('POST /nightstand takes {"do": ACTION, "duration": S}')
        do = body["do"]
        if do not in NIGHTSTAND_ACTIONS:
            raise ValueError(f"do {do!r}: one of {', '.join(NIGHTSTAND_ACTIONS)}")
        duration = _number(body, "duration", 0.05, 60.0, "seconds, 0.05..60") if (
            "duration" in body) else 1.5  # fmt: skip
        t = self.world.now()
        with self._actions_lock:  # the driver hands it to the paced actions on its next pass
            self._actions.append(NightstandAction(t, do, duration))
        return f"{do} for {duration:g} s from t = {t:.2f}"

    def _post_night(self, body: dict[str, Any]) -> bool:
        self.world.night = bool(body["on"])
        return self.world.night

    # -- take-down --------------------------------------------------------------------------------
    def stop(self) -> None:
        errors = []
        while self._stoppers:
            stop = self._stoppers.pop()
            try:
                stop()
            except Exception as e:  # keep taking the rest down
                errors.append(e)
        self.devices.clear()
        if self._own_dir:
            shutil.rmtree(self.dir, ignore_errors=True)
        if errors:
            raise HomeError(f"errors while stopping: {errors}")

    def __enter__(self) -> Home:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _flag(body: dict[str, Any], key: str) -> bool:
    v = body[key]
    if not isinstance(v, bool):
        raise ValueError(f"{key} {v!r}: true or false")
    return v


def _number(body: dict[str, Any], key: str, lo: float, hi: float, what: str) -> float:
    v = body[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{key} {v!r}: {what}")
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ValueError(f"{key} {v!r}: {what}")
    return float(v)


def _pose(p: Any) -> Any:
    from .robot_base import Pose

    return Pose(p.x, p.y, p.theta)


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, float) and math.isinf(v):
        return None
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    return str(v)

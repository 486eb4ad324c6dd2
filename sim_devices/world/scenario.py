"""Scenarios as data: a TOML file with the room, the person's timeline, what they do with the
nightstand, and obstacles that appear or move.  Seeded, so a run can be repeated exactly.

    name = "paper"
    seed = 1
    hold = false                  # true: time stands still until POST /start (installation)
    duration_s = 240
    [person]
    weight_kg = 68
    height_m = 1.64
    [[person.timeline]]
    at = 0
    do = "lie"
    [[nightstand]]                # what the person does with the nightstand
    at = 95
    do = "tilt_left"              # tilt_left | tilt_right | level | press_c | press_z | hand_near
    duration = 2.0
    [[obstacles]]                 # a chair pushed into the way at t = 60 s
    at = 60
    name = "pushed_chair"
    x = 2.0
    y = 1.0
    w = 0.5
    h = 0.5
    after_robot_m = 0.4           # optional: once the robot has also driven 0.4 m
    [room]                        # optional: the default room otherwise (see room.py)
    [radio]                       # optional: the RF channel between the XBees (rf_channel.py)
    latency_mean_ms = 8           # one attempt's mean latency, spikes included
    latency_sigma = 0.5           # the lognormal body's shape
    spike_p = 0.01                # the latency tail: this share of attempts ...
    spike_ms = [50, 250]          # ... takes this much longer (uniform)
    loss = 0.0                    # each attempt lost with this probability (the radio retries)

Built-in scenarios live in sim_devices/scenarios/; `load("paper")` finds them by name, and
`load("random:N")` draws a seeded random night (randomize.py).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..rf_channel import LatencyModel
from .geometry import Rect
from .person import Person, TimelineError
from .room import Room, RoomError, default_room

BUILTIN = Path(__file__).resolve().parent.parent / "scenarios"
NIGHTSTAND_ACTIONS = ("tilt_left", "tilt_right", "level", "press_c", "press_z", "hand_near")


class ScenarioError(ValueError):
    """A scenario that cannot be loaded; says which file and what is wrong."""


@dataclass(frozen=True)
class NightstandAction:
    at: float
    do: str
    duration: float


@dataclass(frozen=True)
class ObstacleEvent:
    at: float
    name: str
    rect: Rect | None  # None removes it
    # Not before the robot has driven this far since the night began: "a chair pushed into its
    # way", at the same point of its trip however fast the gateways dispatch it.
    after_robot_m: float = 0.0


@dataclass(frozen=True)
class RadioChannel:
    """The scenario's [radio] table: what the emulated RF channel does to every attempt."""

    latency: LatencyModel
    loss: float = 0.0


RADIO_KEYS = ("latency_mean_ms", "latency_sigma", "spike_p", "spike_ms", "loss")


@dataclass
class Scenario:
    name: str
    seed: int
    duration_s: float
    room: Room
    person: Person
    nightstand: list[NightstandAction] = field(default_factory=list)
    obstacles: list[ObstacleEvent] = field(default_factory=list)
    hold: bool = False  # the clock stands at 0 until POST /start (installation first)
    radio: RadioChannel | None = None  # None: the channel's own defaults

    def obstacles_at(self, t: float, travelled_m: float = math.inf) -> dict[str, Rect]:
        """Dynamic obstacles present at time t, by name (with the robot `travelled_m` so far)."""
        out: dict[str, Rect] = {}
        for ev in self.obstacles:
            if ev.at > t:
                break
            if ev.after_robot_m > travelled_m:
                continue
            if ev.rect is None:
                out.pop(ev.name, None)
            else:
                out[ev.name] = ev.rect
        return out

    def nightstand_actions_at(self, t: float) -> list[NightstandAction]:
        """Actions in progress at time t (a tilt held for its duration, a hand held near)."""
        return [a for a in self.nightstand if a.at <= t < a.at + max(a.duration, 0.05)]


def available() -> list[str]:
    return sorted(p.stem for p in BUILTIN.glob("*.toml"))


def load(name_or_path: str) -> Scenario:
    """A built-in scenario by name, a .toml file, or `random:N` (sim_devices/world/randomize.py:
    the demo's night in a room furnished at random, seeded, checked solvable)."""
    from . import randomize

    if randomize.is_random(name_or_path):
        try:
            return from_dict(randomize.scenario_dict(randomize.seed_of(name_or_path)),
                             default_name=name_or_path)  # fmt: skip
        except (randomize.RandomScenarioError, RoomError, TimelineError) as e:
            raise ScenarioError(str(e)) from None
    path = Path(name_or_path)
    if not path.suffix:
        path = BUILTIN / f"{name_or_path}.toml"
    if not path.exists():
        raise ScenarioError(
            f"no scenario {name_or_path!r}: give a .toml path or one of {', '.join(available())}"
        )
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML: {e}") from None
    try:
        return from_dict(data, default_name=path.stem)
    except (RoomError, TimelineError, ScenarioError) as e:
        raise ScenarioError(f"{path}: {e}") from None
    except KeyError as e:
        raise ScenarioError(f"{path}: missing key {e}") from None
    except (TypeError, ValueError) as e:  # a string where a number goes, a table for a list ...
        raise ScenarioError(f"{path}: {e}") from None


def _refuse_non_finite(v: Any, where: str) -> None:
    """TOML has nan and inf; no quantity in a scenario may be either."""
    if isinstance(v, float) and not math.isfinite(v):
        raise ScenarioError(f"{where} = {v}: must be a finite number")
    if isinstance(v, dict):
        for k, x in v.items():
            _refuse_non_finite(x, f"{where}.{k}" if where else str(k))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            _refuse_non_finite(x, f"{where}[{i}]")


def _time(v: Any, where: str) -> float:
    t = float(v)
    if not (math.isfinite(t) and t >= 0):
        raise ScenarioError(f"{where}: {v!r} must be a finite number of seconds >= 0")
    return t


def from_dict(d: dict[str, Any], default_name: str = "scenario") -> Scenario:
    _refuse_non_finite(d, "")
    for key in ("person", "room", "radio"):
        if key in d and not isinstance(d[key], dict):
            raise ScenarioError(f"{key} must be a table ([{key}]), not {type(d[key]).__name__}")
    for key in ("nightstand", "obstacles"):
        if key in d and not (isinstance(d[key], list) and all(isinstance(x, dict) for x in d[key])):
            raise ScenarioError(f"{key} must be a list of tables ([[{key}]])")
    room = Room.from_dict(d["room"]) if "room" in d else default_room()
    person_d = dict(d.get("person", {}))
    # Out of bed the person stands beside the bed, a little past where the robot parks.
    person_d.setdefault("bedside_xy", (room.bedside.x + 0.5, room.bedside.y))
    person = Person.from_dict(person_d)
    actions = []
    for i, a in enumerate(d.get("nightstand", [])):
        if a.get("do") not in NIGHTSTAND_ACTIONS:
            raise ScenarioError(
                f"nightstand action {i + 1}: do must be one of {NIGHTSTAND_ACTIONS}"
            )
        where = f"nightstand action {i + 1}"
        at, duration = _time(a["at"], f"{where} at"), a.get("duration", 0.3)
        actions.append(NightstandAction(at, a["do"], _time(duration, f"{where} duration")))
    events = []
    for i, o in enumerate(d.get("obstacles", [])):
        try:
            rect = None
            if not o.get("remove", False):
                rect = Rect(float(o["x"]), float(o["y"]), float(o["w"]), float(o["h"]),
                            math.radians(float(o.get("theta_deg", 0))))  # fmt: skip
            after = _time(o.get("after_robot_m", 0.0), f"obstacle {i + 1} after_robot_m")
            events.append(ObstacleEvent(_time(o["at"], f"obstacle {i + 1} at"), str(o["name"]),
                                        rect, after))  # fmt: skip
        except KeyError as e:
            raise ScenarioError(f"obstacle {i + 1} lacks {e}") from None
        except (TypeError, ValueError) as e:
            if isinstance(e, ScenarioError):
                raise
            raise ScenarioError(f"obstacle {i + 1}: {e}") from None
    hold = d.get("hold", False)
    if not isinstance(hold, bool):
        raise ScenarioError(f"hold = {hold!r}: must be true or false")
    duration_s = _time(d.get("duration_s", 300.0), "duration_s")
    if duration_s <= 0:
        raise ScenarioError(f"duration_s = {duration_s}: must be > 0")
    return Scenario(
        name=str(d.get("name", default_name)),
        seed=int(d.get("seed", 0)),
        duration_s=duration_s,
        room=room,
        person=person,
        nightstand=sorted(actions, key=lambda a: a.at),
        obstacles=sorted(events, key=lambda e: e.at),
        hold=hold,
        radio=_radio(d["radio"]) if "radio" in d else None,
    )


def _radio(d: dict[str, Any]) -> RadioChannel:
    unknown = sorted(set(d) - set(RADIO_KEYS))
    if unknown:
        raise ScenarioError(f"[radio] has no {', '.join(unknown)}; known: {', '.join(RADIO_KEYS)}")
    defaults = LatencyModel()
    try:
        spike = d.get("spike_ms", [v * 1e3 for v in defaults.tail_s])
        if not (isinstance(spike, list) and len(spike) == 2):
            raise ValueError(f"spike_ms = {spike!r} must be [MIN, MAX] milliseconds")
        loss = float(d.get("loss", 0.0))
        if not 0.0 <= loss < 1.0:
            raise ValueError(f"loss = {loss}: a probability in [0, 1)")
        model = LatencyModel(
            mean_s=float(d.get("latency_mean_ms", defaults.mean_s * 1e3)) / 1e3,
            sigma=float(d.get("latency_sigma", defaults.sigma)),
            tail_p=float(d.get("spike_p", defaults.tail_p)),
            tail_s=(float(spike[0]) / 1e3, float(spike[1]) / 1e3),
        )
    except (TypeError, ValueError) as e:
        raise ScenarioError(f"[radio]: {e}") from None
    return RadioChannel(model, loss)

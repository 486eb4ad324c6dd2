"""The running world: scenario time, the robot's true pose, the person, obstacles, ground truth.

Emulators hold a reference to one World and ask it what they need (the Pioneer asks whether a
step collides; the camera asks for a Scene; the boards ask what the person is doing).  The world
runs in real time from `start_time`, so latency figures measured against it mean something.
Thread-safe: emulators run on their own threads.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any, Protocol

from .geometry import Rect
from .person import ACTIVITIES, PersonState, Step
from .scenario import Scenario

ROBOT_RADIUS = 0.35  # m: the P3-AT with the nightstand, as a disc (reference/hardware.md)
PERSON_RADIUS = 0.25  # m, a standing or walking person as an obstacle
# The person out of the room (installation): not in bed, nowhere on the floor.
AWAY = PersonState("out_of_bed", "out_of_bed", 1.0, "away", 0.0, "back", None, None)


class RobotPoseSource(Protocol):
    """What the world needs of the base emulator (sim_devices.pioneer.PioneerEmulator)."""

    def true_pose(self) -> Any: ...  # an object with x, y, theta

    @property
    def collisions(self) -> int: ...


class World:
    def __init__(self, scenario: Scenario, clock: Callable[[], float] = time.monotonic) -> None:
        self.scenario = scenario
        self._clock = clock
        self.start_time = clock()
        self._lock = threading.RLock()
        self._robot: RobotPoseSource | None = None
        self._extra_obstacles: dict[str, Rect | None] = {}  # added/removed at run time
        self.min_clearance = math.inf
        self.near_misses = 0  # steps with clearance under 5 cm: not a collision, but close
        self.closest: dict[str, float] | None = None  # where and when min_clearance was
        self.travelled_m = 0.0  # how far the robot has driven since the night began
        self._last_xy: tuple[float, float] | None = None
        self.light = 0.0
        self.night = False
        # Installation before the night (a scenario with hold = true): the clock stands at 0
        # until start(); the installer takes the robot out and back, empties the bed, puts a
        # known weight on it, and has the person lie down.
        self.held = scenario.hold
        self.robot_present = True
        self.person_present = True
        self.bed_load: tuple[float, float, float] | None = None  # kg, room x, y

    # -- time -------------------------------------------------------------------------------------
    def now(self) -> float:
        """Scenario seconds since start (0 while held)."""
        with self._lock:
            return 0.0 if self.held else self._clock() - self.start_time

    def instant(self) -> float:
        """A reading of the world's clock (what `at` takes)."""
        return self._clock()

    def at(self, instant: float) -> float:
        """Scenario seconds at `instant` (a reading of the world's clock): 0 while held."""
        with self._lock:
            return 0.0 if self.held else instant - self.start_time

    def start(self) -> float:
        """Let the night begin (the control API's POST /start): the clock runs from 0 now.
        Starting twice is refused: the scripted timeline would jump."""
        with self._lock:
            if not self.held:
                raise ValueError("the world is already running (start only a held scenario)")
            if self.bed_load is not None:
                raise ValueError("the known weight is still on the bed: POST /bed "
                                 '{"load_kg": 0} first')  # fmt: skip
            self.start_time = self._clock()
            self.held = False
            self.robot_present = self.person_present = True
            return self.start_time

    def set_present(self, what: str, present: bool) -> None:
        """The robot or the person out of the room (installation only: the night is scripted)."""
        with self._lock:
            if not self.held:
                raise ValueError(f"the {what} can be taken out only before POST /start "
                                 "(a scenario with hold = true)")  # fmt: skip
            setattr(self, f"{what}_present", bool(present))

    def set_bed_load(self, kg: float, x: float = 0.0, y: float = 0.0) -> None:
        """A known weight on the bed at room (x, y), or none (kg = 0); on an empty bed only."""
        if not (math.isfinite(kg) and 0 <= kg <= 300):
            raise ValueError(f"load_kg {kg!r}: kilograms in [0, 300]")
        with self._lock:
            if kg == 0:
                self.bed_load = None
                return
            if not self.held or self.person_present:
                raise ValueError("a known weight goes on an empty bed: hold the scenario and "
                                 'POST /person {"present": false} first')  # fmt: skip
            bed = self.scenario.room.bed.rect
            if not bed.contains(x, y):
                raise ValueError(f"at [{x}, {y}] is not on the bed (centre [{bed.cx}, {bed.cy}], "
                                 f"{bed.w} x {bed.h} m)")  # fmt: skip
            self.bed_load = (float(kg), float(x), float(y))

    # -- robot ------------------------------------------------------------------------------------
    def attach_robot(self, robot: RobotPoseSource) -> None:
        self._robot = robot

    def robot_pose(self) -> tuple[float, float, float] | None:
        """The base's true pose (kept while it is out of the room: see robot_in_room)."""
        if self._robot is None:
            return None
        p = self._robot.true_pose()
        return (p.x, p.y, p.theta)

    def clearance(self, x: float, y: float, t: float | None = None) -> float:
        """Free distance around a robot disc at (x, y): walls, furniture, obstacles, person."""
        t = self.now() if t is None else t
        extra = list(self.obstacles(t).values())
        person = self.person(t)
        if person.x is not None and not person.in_bed:
            r = 2 * PERSON_RADIUS
            extra.append(Rect(person.x, person.y, r, r))
        return self.scenario.room.clearance(x, y, ROBOT_RADIUS, extra)

    def collides(self, pose: Any) -> bool:
        """The Pioneer's collision hook: would the robot overlap anything at `pose`?"""
        c = self.clearance(pose.x, pose.y)
        with self._lock:
            if c >= 0:  # a step taken: the odometer runs once the night has begun
                if self._last_xy is not None and not self.held:
                    self.travelled_m += math.hypot(pose.x - self._last_xy[0],
                                                   pose.y - self._last_xy[1])  # fmt: skip
                self._last_xy = (pose.x, pose.y)
            if c >= 0:
                if c < self.min_clearance:
                    self.closest = {"t": self.now(), "x": pose.x, "y": pose.y}
                self.min_clearance = min(self.min_clearance, c)
                if c < 0.05:
                    self.near_misses += 1
        return c < 0

    def robot_in_room(self) -> tuple[float, float, float] | None:
        """The robot's pose as the camera sees it: None while the installer has it out."""
        return self.robot_pose() if self.robot_present else None

    # -- person and obstacles ---------------------------------------------------------------------
    def person(self, t: float | None = None) -> PersonState:
        if not self.person_present:
            return AWAY
        return self.scenario.person.state(self.now() if t is None else t)

    def do_now(self, activity: str, **params: Any) -> None:
        """Make the person start `activity` now (the control API's "person" command).

        The rest of the scripted timeline is dropped: a test that takes over the person decides
        what happens next."""
        with self._lock:
            person = self.scenario.person
            duration = float(params.get("duration", ACTIVITIES.get(activity, ("", 0.0))[1]))
            to = tuple((float(x), float(y)) for x, y in params.get("to", ()))
            step = Step(self.now(), activity, duration, to, params.get("side", ""))
            steps = [s for s in person.steps if s.at <= step.at] + [step]
            # Validation happens in Person.__post_init__: an impossible step raises TimelineError.
            self.scenario.person = replace(person, steps=steps)

    def obstacles(self, t: float | None = None) -> dict[str, Rect]:
        out = self.scenario.obstacles_at(self.now() if t is None else t, self.travelled_m)
        with self._lock:
            for name, rect in self._extra_obstacles.items():
                if rect is None:
                    out.pop(name, None)
                else:
                    out[name] = rect
        return out

    def place_obstacle(self, name: str, rect: Rect | None) -> None:
        """Add, move (same name) or remove (None) an obstacle now."""
        with self._lock:
            self._extra_obstacles[name] = rect

    # -- ground truth -----------------------------------------------------------------------------
    def truth(self) -> dict[str, Any]:
        """What the control API reports: the answers the tests hold the gateways against."""
        t = self.now()
        person = self.person(t)
        pose = self.robot_pose()
        return {
            "t": t,
            "held": self.held,
            "robot_present": self.robot_present,
            "person_present": self.person_present,
            "bed_load": None
            if self.bed_load is None
            else dict(zip(("kg", "x", "y"), self.bed_load, strict=True)),
            "scenario": self.scenario.name,
            "robot": None if pose is None else {"x": pose[0], "y": pose[1], "theta": pose[2]},
            "collisions": 0 if self._robot is None else self._robot.collisions,
            "min_clearance": None if math.isinf(self.min_clearance) else self.min_clearance,
            "near_misses": self.near_misses,
            "closest": self.closest,
            "travelled_m": self.travelled_m,
            "person": {
                "pose": person.pose,
                "previous_pose": person.previous_pose,
                "progress": person.progress,
                "activity": person.activity,
                "since": person.since,
                "in_bed": person.in_bed,
                "x": person.x,
                "y": person.y,
            },  # fmt: skip
            "obstacles": {
                n: {"x": r.cx, "y": r.cy, "w": r.w, "h": r.h} for n, r in self.obstacles(t).items()
            },
            "light": self.light,
            "night": self.night,
        }

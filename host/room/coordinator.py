"""The mission: when to bring the nightstand to the bedside and when to take it back (sans-I/O).

The paper's sequence: the person lies in bed -> sits up -> the nightstand drives to the bedside ->
the person uses the trays -> touches the IR sensor to close the door -> the nightstand goes back
to its base.  This object decides; it moves nothing.  In the style of h11: typed events go in
(`send(event)`), and each call returns the `Action`s the gateway must carry out: plan and send a
path to a named place (and, for the bedside, the side of the bed), or stop the base.  There is
one state variable, `state`, whose values are the radio catalog's `MissionState` names; an input
that makes no sense raises `CoordinatorError` with a `reason`.

Dispatch on the onset: `SittingUpStarted` (the person is still moving) may send the
nightstand on its way at once, which saves the seconds a sit-up takes.  Until `SatUp` confirms
it, that trip is tentative: if the person lies back down instead (`LayDown`,
`SittingUpCancelled`, `Lying`), or nothing confirms it within `confirm_s`, the nightstand is
called back: stop, then to the base.  The onset goes with the side the bed first guessed; if a
clearer lean then says the other side (`SittingUpSide`), the trip is sent there instead.

Safety first, since the robot drives beside a frail person:
- a person getting out of bed (`bed_exit_imminent`, `out_of_bed`) while the base moves stops it
  (PERSON_NEAR); it goes on only once they are back in bed and have been still for `calm_s`;
- a lost pose, a lost link or a blocked way stops it; it goes on by itself when the robot says it
  can (`pose_ok`, `link_ok`) or when a new plan succeeds, and never on a stale command;
- a fault (board or base) is FAULT: nothing moves again until `Reset`, i.e. a person has looked;
- a robot that cannot be planned for from where it is (`no_path` `stuck_after` times in a row
  within `stuck_near_m` of one place) is held as STUCK: STOPPED with a reason that starts with
  STUCK_REASON and says what to do, no more retries (the caregiver's alert, not a loop of
  STOPPED -> TO_BASE -> STOPPED).  It goes on by itself on `unstuck`: the room saw the robot
  moved, or a plan from there succeed on a new map.
Every state change carries its reason, for the MISSION_STATE message and the caregiver's log.

The older calls (`on_bed(name, t)`, `on_door`, `on_robot`, `tick`, `reset`) remain as thin
wrappers that build the events.
"""

from __future__ import annotations

from dataclasses import dataclass, field

AT_BASE = "AT_BASE"
TO_BEDSIDE = "TO_BEDSIDE"
AT_BEDSIDE = "AT_BEDSIDE"
TO_BASE = "TO_BASE"
STOPPED = "STOPPED"
FAULT = "FAULT"
STATES = (AT_BASE, TO_BEDSIDE, AT_BEDSIDE, TO_BASE, STOPPED, FAULT)

BEDSIDE = "bedside"
BASE = "base"
SIDES = ("left", "right")  # of the bed, as the person lies on their back

MOVING = (TO_BEDSIDE, TO_BASE)


class CoordinatorError(ValueError):
    """An input the coordinator cannot take; `reason` says which and why."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


# -- events in ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class InBed:
    t: float


@dataclass(frozen=True)
class Lying:
    t: float


@dataclass(frozen=True)
class SittingUpStarted:
    """A sit-up has begun (the person still moves): `side` of the bed they sit up towards."""

    t: float
    confidence: float = 1.0
    side: str | None = None


@dataclass(frozen=True)
class SittingUpSide:
    """The starting sit-up's side, clear now, is `side`: not the one it was started with."""

    t: float
    side: str


@dataclass(frozen=True)
class SittingUpCancelled:
    """What began like a sit-up was not one: the person lies on."""

    t: float


@dataclass(frozen=True)
class SatUp:
    t: float
    side: str | None = None


@dataclass(frozen=True)
class LayDown:
    t: float


@dataclass(frozen=True)
class BedExitImminent:
    t: float


@dataclass(frozen=True)
class OutOfBed:
    t: float


@dataclass(frozen=True)
class Restless:
    t: float


@dataclass(frozen=True)
class DoorChanged:
    """The nightstand's door; `by_person`: the IR touch or a hand, not a command."""

    t: float
    closed: bool
    by_person: bool


ROBOT_REPORTS = ("arrived", "no_path", "pose_lost", "pose_ok", "link_lost", "link_ok", "fault",
                 "unstuck")  # fmt: skip
STUCK = "STUCK"  # the hold of a robot no plan leaves from
PERSON_NEAR = "PERSON_NEAR"  # the hold while the person is out of bed near the robot's way
POSE_LOST = "POSE_LOST"  # ... while the camera has no fix of the robot
LINK_LOST = "LINK_LOST"  # ... while the radio link is down
# A robot report that raises a hold, and one that clears it.
HOLD_RAISED_BY = {"pose_lost": POSE_LOST, "link_lost": LINK_LOST}
HOLD_CLEARED_BY = {"pose_ok": POSE_LOST, "link_ok": LINK_LOST}
STUCK_REASON = "robot stuck"  # how the state's reason begins while held STUCK (alerts.py)


@dataclass(frozen=True)
class RobotReport:
    """What the robot side reports: one of ROBOT_REPORTS; for "no_path", `where` the robot was
    (metres, None when not known: taken as the same place) and `reason` why (the planner's)."""

    t: float
    what: str
    where: tuple[float, float] | None = None
    reason: str = ""


@dataclass(frozen=True)
class Tick:
    t: float


REQUESTS = ("call", "home")  # call the nightstand to the bedside; send it home


@dataclass(frozen=True)
class Requested:
    """A person asked from outside the bed (the live view, the care home's MQTT): `what` is one
    of REQUESTS, `who` says who asked (for the log and the reason)."""

    t: float
    what: str
    who: str


@dataclass(frozen=True)
class Reset:
    """A person has dealt with a fault."""

    t: float


Event = (
    InBed
    | Lying
    | SittingUpStarted
    | SittingUpSide
    | SittingUpCancelled
    | SatUp
    | LayDown
    | BedExitImminent
    | OutOfBed
    | Restless
    | DoorChanged
    | RobotReport
    | Tick
    | Requested
    | Reset
)

BED_EVENTS: dict[str, type] = {
    "in_bed": InBed,
    "lying": Lying,
    "sitting_up_started": SittingUpStarted,
    "sitting_up_side": SittingUpSide,
    "sitting_up_cancelled": SittingUpCancelled,
    "sat_up": SatUp,
    "lay_down": LayDown,
    "bed_exit_imminent": BedExitImminent,
    "out_of_bed": OutOfBed,
    "restless": Restless,
}


def bed_event(name: str, t: float, confidence: float = 1.0, side: str | None = None) -> Event:
    """The typed event for a bed event by name (host.pose.events.EVENT_NAMES)."""
    cls = BED_EVENTS.get(name)
    if cls is None:
        raise CoordinatorError(f"unknown bed event {name!r} (known: {', '.join(BED_EVENTS)})")
    if cls is SittingUpStarted:
        return SittingUpStarted(t, confidence, side)
    if cls is SatUp:
        return SatUp(t, side)
    if cls is SittingUpSide:
        return SittingUpSide(t, _side(side))
    return cls(t)


# -- actions out ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Action:
    kind: str  # "go" (plan and send a path to `target`) or "stop"
    target: str = ""  # "bedside" / "base" for "go"
    reason: str = ""  # a StopReason name for "stop", why for "go"
    side: str = ""  # for the bedside: "left" / "right" of the bed, "" when not known


@dataclass
class Transition:
    t: float
    old: str
    new: str
    reason: str


@dataclass
class Coordinator:
    calm_s: float = 5.0  # back in bed and still this long before a stopped trip goes on
    replan_s: float = 2.0  # a blocked trip tries a new plan this often
    dispatch_on_onset: bool = True  # go on sitting_up_started, not only on sat_up
    onset_confidence: float = 0.5  # ... when it is at least this sure
    confirm_s: float = 10.0  # a tentative trip with no sat_up this long after: called back
    stuck_after: int = 3  # this many no_path in a row from one place: held STUCK
    stuck_near_m: float = 0.10  # ... "one place": within this of where the first was
    state: str = AT_BASE
    reason: str = ""
    target: str = ""  # where a stopped trip was going
    side: str = ""  # the bedside the person sits up towards (from the bed's CoP)
    history: list[Transition] = field(default_factory=list)
    _person_in_bed: bool = True
    _person_since: float = 0.0
    _holds: set[str] = field(default_factory=set)  # why a trip is held: PERSON_NEAR, POSE_LOST...
    _next_try: float = 0.0
    _tentative_since: float | None = None  # a bedside trip on an onset, not yet confirmed
    _no_paths: int = 0  # no_path reports in a row from around `stuck_at`
    stuck_at: tuple[float, float] | None = None
    _stuck_reason: str = ""

    @property
    def stuck(self) -> bool:
        """Held because no plan leaves from where the robot is (see the module doc)."""
        return STUCK in self._holds

    @property
    def tentative(self) -> bool:
        """The bedside trip was started on a sit-up's onset and not yet confirmed."""
        return self._tentative_since is not None

    # -- the one entry point --------------------------------------------------------------------

    def send(self, event: Event) -> list[Action]:
        """Take one event; return what the gateway must do now."""
        if isinstance(event, RobotReport):
            if event.what == "no_path":
                return self._no_path(event)
            return self._robot(event.what, event.t)
        if isinstance(event, DoorChanged):
            if event.closed and event.by_person and self.state == AT_BEDSIDE:
                return self._go(BASE, event.t, "the person closed the door")
            return []
        if isinstance(event, Tick):
            return self._tick(event.t)
        if isinstance(event, Requested):
            return self._requested(event)
        if isinstance(event, Reset):
            self._holds.clear()
            self._no_paths, self.stuck_at = 0, None
            self.target = ""
            self._tentative_since = None
            self._set(STOPPED, event.t, "reset")
            return []
        if isinstance(event, (BedExitImminent, OutOfBed)):
            self._person_in_bed = False
            self._person_since = event.t
            return self._hold(PERSON_NEAR, event.t)
        if isinstance(
            event,
            (InBed, Lying, SittingUpStarted, SittingUpSide, SatUp, LayDown, SittingUpCancelled),
        ):
            if not self._person_in_bed:
                self._person_in_bed = True
                self._person_since = event.t
        if isinstance(event, SittingUpStarted):
            return self._onset(event)
        if isinstance(event, SittingUpSide):
            return self._onset_side(event)
        if isinstance(event, SatUp):
            return self._sat_up(event)
        if isinstance(event, (LayDown, SittingUpCancelled, Lying)) and self.tentative:
            return self._recall(event.t, "the person lay back down")
        if isinstance(event, (InBed, Lying, LayDown, SittingUpCancelled, Restless)):
            return self._tick(event.t)
        raise CoordinatorError(f"not a coordinator event: {event!r}")

    # -- the older calls --------------------------------------------------------------------------

    def on_bed(
        self, name: str, t: float, confidence: float = 1.0, side: str | None = None
    ) -> list[Action]:
        """A bed event by name (host.pose.events.EVENT_NAMES)."""
        return self.send(bed_event(name, t, confidence, side))

    def on_door(self, closed: bool, by_person: bool, t: float) -> list[Action]:
        return self.send(DoorChanged(t, closed, by_person))

    def on_robot(self, what: str, t: float) -> list[Action]:
        return self.send(RobotReport(t, what))

    def tick(self, t: float) -> list[Action]:
        return self.send(Tick(t))

    def reset(self, t: float) -> list[Action]:
        return self.send(Reset(t))

    # -- internals --------------------------------------------------------------------------------

    def wants_bedside(self) -> bool:
        """Whether a sit-up now would send the nightstand to the person (the room keeps paths
        to the bedside ready while it would)."""
        return self._wants_bedside()

    def _wants_bedside(self) -> bool:
        """Whether a sit-up now should send the nightstand to the person."""
        return self.state in (AT_BASE, TO_BASE) or (self.state == STOPPED and not self.target)

    def _onset(self, e: SittingUpStarted) -> list[Action]:
        if not self.dispatch_on_onset or e.confidence < self.onset_confidence:
            return self._tick(e.t)
        if self._wants_bedside():
            self._tentative_since = e.t
            self.side = _side(e.side)
            return self._go(BEDSIDE, e.t, "the person is sitting up")
        return self._tick(e.t)

    def _onset_side(self, e: SittingUpSide) -> list[Action]:
        """The tentative trip went towards the side the onset guessed; the lean now says the
        other: the trip goes there instead (a stopped one will when it goes on)."""
        if not self.tentative or e.side == self.side:
            return self._tick(e.t)
        self.side = e.side
        if self.state == TO_BEDSIDE:
            return [Action("go", BEDSIDE, "the person leans towards the other side", e.side)]
        return self._tick(e.t)

    def _sat_up(self, e: SatUp) -> list[Action]:
        side = _side(e.side)
        if self.tentative and self.state != FAULT:
            self._tentative_since = None
            if side and side != self.side and self.state == TO_BEDSIDE:
                self.side = side  # they sat up towards the other side: plan to that one
                return [Action("go", BEDSIDE, "the person sat up on the other side", side)]
            self.side = side or self.side
            return self._tick(e.t)
        if self._wants_bedside():
            self.side = side
            return self._go(BEDSIDE, e.t, "the person sat up")
        if self.state == STOPPED and self.target == BASE:
            self.target = BEDSIDE  # they want it again: the trip resumes towards them
            self.side = side or self.side
        return self._tick(e.t)

    def _recall(self, t: float, why: str) -> list[Action]:
        """The tentative trip was not wanted: stop if moving, then back to the base."""
        self._tentative_since = None
        if self.state == FAULT:
            return []
        if self.state == STOPPED:
            self.target = BASE  # held: when the hold clears it goes home, not to the bed
            return []
        stop = [Action("stop", reason="HOST")] if self.state in MOVING else []
        return stop + self._go(BASE, t, why)

    def refusal(self, what: str) -> str:
        """Why a request would change nothing now ("" when it would be carried out)."""
        if what not in REQUESTS:
            return f"unknown request {what!r} (known: {', '.join(REQUESTS)})"
        if self.state == FAULT:
            return "the robot is in FAULT: a person must look at it and reset it first"
        going = BEDSIDE if what == "call" else BASE
        there = (TO_BEDSIDE, AT_BEDSIDE) if what == "call" else (TO_BASE, AT_BASE)
        if self.state in there or (self.state == STOPPED and self.target == going):
            return f"already {self.state} ({self.reason or 'no reason given'})"
        return ""

    def _requested(self, e: Requested) -> list[Action]:
        """A request goes through the same holds as a bed event: a person out of bed, a lost
        pose or a blocked way still stop the base, whoever asked."""
        if e.what not in REQUESTS:
            raise CoordinatorError(self.refusal(e.what))
        if self.refusal(e.what):
            return []
        self._tentative_since = None  # asked for: no longer a guess from an onset
        why = f"{e.who} asked for it"
        target = BEDSIDE if e.what == "call" else BASE
        if self.state == STOPPED:
            self.target = target  # held: it goes there when the hold clears
            self.reason = why if not self._holds else self.reason
            return self._tick(e.t)
        stop = [Action("stop", reason="HOST")] if self.state in MOVING else []
        return stop + self._go(target, e.t, why)

    def _robot(self, what: str, t: float) -> list[Action]:
        if what not in ROBOT_REPORTS:
            raise CoordinatorError(
                f"unknown robot report {what!r} (known: {', '.join(ROBOT_REPORTS)})"
            )
        if what == "fault":
            self._set(FAULT, t, "FAULT")
            return [Action("stop", reason="FAULT")]
        if self.state == FAULT:
            return []
        if what == "arrived" and self.state in MOVING:
            self._set(AT_BEDSIDE if self.state == TO_BEDSIDE else AT_BASE, t, "arrived")
            self.target = ""
            self._no_paths, self.stuck_at = 0, None
            return []
        if what in HOLD_RAISED_BY:
            return self._hold(HOLD_RAISED_BY[what], t)
        if what in HOLD_CLEARED_BY:
            self._holds.discard(HOLD_CLEARED_BY[what])
            return self._tick(t)
        if what == "unstuck":
            if not self.stuck:
                return []
            self._holds.discard(STUCK)  # the count stays: one more failure there is STUCK again
            return self._tick(t)
        return []  # "arrived" while not moving: nothing to do

    def _no_path(self, e: RobotReport) -> list[Action]:
        """A plan failed: held and tried again in `replan_s`, unless it keeps failing from the
        same place: then held STUCK, with the reason a person needs."""
        if self.state == FAULT:
            return []
        self._next_try = e.t + self.replan_s
        here, near = e.where, self.stuck_at
        same = here is None or near is None or _dist(here, near) <= self.stuck_near_m
        self._no_paths = self._no_paths + 1 if same and self._no_paths else 1
        if not same or near is None:
            self.stuck_at = here
        if self._no_paths < self.stuck_after:
            return self._hold("OBSTACLE", e.t)
        at = f" at ({here[0]:.2f}, {here[1]:.2f})" if here else ""
        self._stuck_reason = (
            f"{STUCK_REASON}{at}: {self._no_paths} plans in a row found no way "
            f"({e.reason or 'no path'}); move it by hand or clear the way"
        )
        self._holds.add(STUCK)  # no timer clears it, unlike OBSTACLE's
        stop = []
        if self.state in MOVING:
            self.target = BEDSIDE if self.state == TO_BEDSIDE else BASE
            stop = [Action("stop", reason="OBSTACLE")]  # the base's StopReason
        if self.state in MOVING or self.state == STOPPED:
            self._set(STOPPED, e.t, self._stuck_reason)
        return stop

    def _tick(self, t: float) -> list[Action]:
        """Time passes: a tentative trip not confirmed in time is called back; a held trip goes
        on when every reason to hold it has gone."""
        if self.tentative and t - self._tentative_since >= self.confirm_s:
            return self._recall(t, "no sit-up followed its onset")
        if self.state != STOPPED or not self.target:
            return []
        if PERSON_NEAR in self._holds and self._person_in_bed:
            if t - self._person_since >= self.calm_s:
                self._holds.discard(PERSON_NEAR)
        if "OBSTACLE" in self._holds and t >= self._next_try:
            self._holds.discard("OBSTACLE")  # try a new plan; "no_path" puts it back
        if self._holds:
            return []
        return self._go(self.target, t, "resumed")

    def _go(self, target: str, t: float, why: str) -> list[Action]:
        if self.state == FAULT:
            return []
        if self._holds or not self._person_in_bed:
            self.target = target
            if not self._person_in_bed:
                self._holds.add(PERSON_NEAR)
            if self.state != STOPPED:
                why = self._stuck_reason if self.stuck else next(iter(sorted(self._holds)))
                self._set(STOPPED, t, why)
            return []
        self.target = target
        self._set(TO_BEDSIDE if target == BEDSIDE else TO_BASE, t, why)
        return [
            Action("go", target=target, reason=why, side=self.side if target == BEDSIDE else "")
        ]

    def _hold(self, reason: str, t: float) -> list[Action]:
        self._holds.add(reason)
        if self.state in MOVING:
            self.target = BEDSIDE if self.state == TO_BEDSIDE else BASE
            self._set(STOPPED, t, reason)
            return [Action("stop", reason=reason)]
        if self.state == STOPPED and not self.stuck:
            self.reason = reason
        return []

    def _set(self, new: str, t: float, reason: str) -> None:
        if new != self.state or reason != self.reason:
            self.history.append(Transition(t, self.state, new, reason))
        self.state, self.reason = new, reason


def _dist(a: tuple[float, float], b: tuple[float, float]) -> float:
    return ((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5


def _side(side: str | None) -> str:
    if side is None or side == "":
        return ""
    if side not in SIDES:
        raise CoordinatorError(f"unknown side {side!r} (left or right)")
    return side

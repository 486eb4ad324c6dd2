"""The room gateway's core (sans-I/O): what goes to the robot, and what is planned, and why.

Inputs, each with the time `now` (the room's monotonic clock):
- `start(now)`: the first thing a (re)started gateway does is STOP the base; a mission that was
  under way before the restart is planned again from where the camera sees the robot;
- `bed_event(ev, now)`: a host.pose BedEvent (with the side of the bed for a sit-up);
- `camera(t, robot, blocked, person, now)`: one frame's perception: the robot's pose (or None),
  the obstacle grid, the person's sighting;
- `robot_pose(fields, now)`, `nightstand(fields, now)`: the robot's radio messages;
  `robot_restarted(now)`: the robot gateway came back from a new boot (its path is gone);
- `plan_done(result, now)`, `path_sent(path_id, now)`, `path_staged(slot, path_id)`: what the
  worker planned, and the id a path went out (or was staged) under;
- `tick(now)`: time passes (heartbeats, PERSON, the coordinator's clocks).

Outputs (`drain()`): `Send` (telemetry), `Command` (STOP), `SendPath`, `StagePath`, `PlanGoal` /
`PlanUpdate` (work for a worker thread: a plan never runs on the loop) and `Log` events.  One plan
job is out at a time; a map that arrives meanwhile waits for the next revalidation, and a result
for a trip that has since changed (`seq`) is dropped.  Nothing here reads a clock or touches a port.

Ready paths (`keep_ready`, the gateway's way): while a sit-up would send the robot to the
bedside, a path from where it stands to each bedside point is kept on a keeper of its own (the
worker's slots), re-validated on new maps every `revalidate_s`, and its chunks staged on the
robot.  A bedside "go" then sends that path's commit alone, planning nothing, if the robot is
still at its start and it was checked on a recent map; the trip's own keeper then takes it on
the map of the moment.  A trip, a STOP or a restart of the robot drops them.

A plan that begins inside the robot's radius (the camera's fix a few cm into a wall, within the
planner's pose tolerance) is driven in two legs: its escape leg alone at `escape_speed`, and
once the robot reports it there, the rest planned afresh from the camera's fix.  A robot the
coordinator holds STUCK is watched: the camera seeing it moved, or a plan from where it is that
succeeds on a changed map (a probe, at most every replan_s), tells the coordinator `unstuck`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from host.pose.events import BedEvent
from host.radio.telemetry import FLAG_ARRIVED, FLAG_STOPPED, stamp_ms
from host.room.coordinator import (
    AT_BASE,
    AT_BEDSIDE,
    BASE,
    BEDSIDE,
    MOVING,
    STOPPED,
    Coordinator,
    CoordinatorError,
    DoorChanged,
    Requested,
    RobotReport,
    Tick,
    bed_event,
)
from host.room.service_point import Place, ServicePoints
from protocol.wire import messages as M

# The robot stops after its radio_timeout_s (0.4 s) without a frame.  While the camera sees it
# the fixes come every frame; the heartbeats keep five frames a second besides, so that one
# latency spike of the radio (up to 300 ms on the emulated nights) never reads as silence.
HEARTBEAT_PERIOD_S = 0.2
PERSON_PERIOD_S = 0.5
TICK_SLACK_S = 0.1  # after a long stall, the next beat is at least this far off (no burst)
ROBOT_SILENT_S = 2.0  # no ROBOT_POSE this long while a trip is under way: the link is lost
PERSON_KNOWN = 0x01
PERSON_IN_BED = 0x02
TRIP_SLOT = "trip"  # the planner's keeper for the trip (planned, or set off on a ready path); a
# bedside point's own keeper (named for the point) holds its ready path while the person lies
READY_START_M = 0.05  # a ready path is taken only while the robot is this near its start ...
READY_MAX_AGE_S = 1.5  # ... and it was checked on a map at most this old
MAX_ESCAPES = 3  # escape legs in a row (each from a stale fix, say) before it counts as no path
# The slow leg goes on along the path to at least this length: the robot's follower (lookahead
# 0.35 m) ends a path of a few cm badly when it starts facing across it (it circles the end from
# some headings: tests/test_room_stuck.py drives it), and ends a longer one cleanly.
ESCAPE_LEG_M = 0.5
IN_BED_EVENTS = ("in_bed", "lying", "sitting_up_started", "sitting_up_side", "sitting_up_cancelled",
                 "sat_up", "lay_down", "restless", "bed_exit_imminent")  # fmt: skip


# -- outputs --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Send:
    name: str
    fields: dict


@dataclass(frozen=True)
class Command:
    name: str
    fields: dict


@dataclass(frozen=True)
class SendPath:
    seq: int
    points: np.ndarray = field(compare=False)
    goal_theta: float | None  # None: no turn at the end (an escape leg)
    max_speed: float
    staged: int | None = None  # the path id it was staged under: only its commit need go out
    ready: PlanResult | None = field(default=None, compare=False)  # a ready path: its plan


@dataclass(frozen=True)
class StagePath:
    """A ready path's chunks, sent to the robot ahead (never driven until committed); the
    gateway answers with path_staged(slot, path_id)."""

    slot: str
    points: np.ndarray = field(compare=False)
    goal_theta: float
    max_speed: float


@dataclass(frozen=True)
class PlanGoal:
    seq: int
    start: tuple[float, float]
    goal: tuple[float, float]
    blocked: np.ndarray = field(compare=False)
    slot: str = TRIP_SLOT
    # a ready path the trip set off on: the keeper is built on this map and keeps it, unplanned
    keep: PlanResult | None = field(default=None, compare=False)


@dataclass(frozen=True)
class PlanUpdate:
    seq: int
    position: tuple[float, float]
    blocked: np.ndarray = field(compare=False)
    slot: str = TRIP_SLOT


@dataclass(frozen=True)
class Log:
    event: str
    reason: str
    fields: dict
    level: int = logging.INFO


@dataclass(frozen=True)
class PlanResult:
    """What a worker made of a PlanGoal / PlanUpdate (see host/room/gateway.py)."""

    seq: int
    kind: str  # "goal", "update" or "adopt" (a PlanGoal that keeps a ready path)
    found: bool
    changed: bool
    reason: str  # PathKeeper's: "new goal", "kept", "blocked", "shorter", "no path"
    points: np.ndarray = field(compare=False)
    length: float = 0.0
    clearance: float = 0.0
    message: str = ""
    took_s: float = 0.0
    slot: str = TRIP_SLOT
    escape: int = 0  # points [0, escape) are a slow way out of the robot's radius (metric.py)


@dataclass(frozen=True)
class BedShape:
    """The bed's footprint: where the person is when the bed says they are in it."""

    cx: float
    cy: float
    length: float
    width: float
    theta: float

    def side_centre(self, side: str) -> tuple[float, float]:
        """The centre of the half the person lies on (left: the bed's local +y)."""
        off = {"left": self.width / 4, "right": -self.width / 4}.get(side, 0.0)
        c, s = math.cos(self.theta), math.sin(self.theta)
        return self.cx - s * off, self.cy + c * off

    def nearest(self, x: float, y: float) -> tuple[float, float]:
        """The point of the bed's footprint nearest (x, y): where a person in it may be closest."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        dx, dy = x - self.cx, y - self.cy
        lx = max(-self.length / 2, min(self.length / 2, c * dx + s * dy))
        ly = max(-self.width / 2, min(self.width / 2, -s * dx + c * dy))
        return self.cx + c * lx - s * ly, self.cy + s * lx + c * ly


class BedClock:
    """The bed board's sample clock (t_us, u32) as seconds that only go forward.

    t_us wraps every 71.6 min, and starts again at 0 when the board restarts (a replug may reset
    an Arduino): either way the tracker's time must keep going, or its windows and timers break.
    A sample that would go back is placed one sample period after the last one."""

    def __init__(self, fs: float) -> None:
        self.period = 1.0 / fs
        self.offset = 0.0
        self.last = -math.inf

    def seconds(self, t_us: int) -> float:
        t = t_us / 1e6 + self.offset
        if t <= self.last:
            self.offset += self.last - t + self.period
            t = t_us / 1e6 + self.offset
        self.last = t
        return t


@dataclass
class Ready:
    """A path from where the robot stands to a bedside point, kept while the person lies."""

    start: tuple[float, float]
    result: PlanResult
    checked_at: float  # when the map it was last checked on came
    staged: int | None = None  # the path id its chunks went to the robot under


class Trip:
    def __init__(self, seq: int, target: str, place: Place, why: str) -> None:
        self.seq = seq
        self.adopting: PlanResult | None = None  # a ready path its keeper has yet to take
        self.target = target
        self.place = place
        self.why = why
        self.path_id: int | None = None
        self.path_length = 0.0
        self.reported: set[str] = set()  # robot reports already passed on for this path
        self.last_check = -math.inf
        self.started = -math.inf
        self.escaping = False  # the path out is the slow escape leg alone


class RoomCore:
    def __init__(self, points: ServicePoints, coordinator: Coordinator, bed: BedShape,
                 fix_max_age_s: float = 1.0, revalidate_s: float = 0.5,
                 max_speed: float = 0.3, restored: dict | None = None,
                 keep_ready: bool = False, escape_speed: float = 0.05) -> None:  # fmt: skip
        self.points = points
        # While a sit-up would send the robot to the bedside: a path to each bedside point,
        # re-validated on new maps and staged on the robot, so that a dispatch is one commit.
        self.keep_ready = keep_ready
        self._ready: dict[str, Ready] = {}
        self._ready_job: tuple[int, str, float, tuple[float, float]] | None = None
        self.co = coordinator
        self.bed = bed
        self.fix_max_age_s = fix_max_age_s
        self.revalidate_s = revalidate_s
        self.max_speed = max_speed
        self._out: list[Any] = []
        self._seen_history = len(coordinator.history)
        self._restored = restored
        self.trip: Trip | None = None
        self._seq = 0
        self._plan_busy = False
        self._pending_go: tuple[str, str, str] | None = None  # target, side, why
        self.fix: tuple[float, float, float, float, float] | None = None  # t, x, y, theta, conf
        self.blocked: np.ndarray | None = None
        self._pose_lost_sent = False
        self.robot: dict | None = None  # the last ROBOT_POSE
        self._robot_at = -math.inf
        self._link_lost_sent = False
        self.in_bed = False
        self.bed_up = True
        self.bed_side = ""
        self.bed_pose: str | None = None
        self.last_bed: dict | None = None
        self.person_xy: tuple[float, float, float] | None = None  # t, x, y (the camera)
        self._next_beat = -math.inf
        self._next_person = -math.inf
        self.plans = 0
        self.replans = 0
        self.persisted: dict | None = None
        self._plan_info: tuple[PlanResult, str] | None = None
        self.escape_speed = escape_speed
        self._escapes = 0  # escape legs in a row with no plain plan: bounded (MAX_ESCAPES)
        self._probe: int | None = None  # the seq of a plan that only asks "free yet?"
        self._probe_at = -math.inf
        self._probed_map: np.ndarray | None = None  # the map the last stuck probe failed on

    # -- outputs ----------------------------------------------------------------------------------
    def drain(self) -> list[Any]:
        self._log_transitions()
        out, self._out = self._out, []
        return out

    def _log(self, event: str, reason: str, level: int = logging.INFO, **fields: Any) -> None:
        self._out.append(Log(event, reason, fields, level))

    def _log_transitions(self) -> None:
        hist = self.co.history
        for tr in hist[self._seen_history :]:
            self._log("mission", tr.reason, old=tr.old, new=tr.new, target=self.co.target,
                      side=self.co.side)  # fmt: skip
        if len(hist) != self._seen_history:
            self.persisted = self.mission_state()
        self._seen_history = len(hist)

    def mission_state(self) -> dict:
        """What a restart needs to carry on safely (state_dir/mission.json)."""
        target = self.co.target
        if self.co.state in MOVING:
            target = BEDSIDE if self.co.state == "TO_BEDSIDE" else BASE
        return {"state": self.co.state, "target": target, "side": self.co.side,
                "reason": self.co.reason}  # fmt: skip

    # -- inputs -----------------------------------------------------------------------------------
    def start(self, now: float) -> None:
        """Safe state first: STOP, whatever the robot was doing before we (re)started."""
        self._out.append(Command("STOP", {"reason": M.ENUMS["StopReason"]["HOST"]}))
        self._log("safe_start", "the room gateway started: the base is told to stop first")
        r = self._restored
        if r and r.get("target") in (BEDSIDE, BASE) and r.get("state") not in (AT_BASE,):
            if r.get("state") == AT_BEDSIDE:
                self.co.state, self.co.reason = AT_BEDSIDE, "restarted at the bedside"
            else:  # a trip was under way: planned again, from where the camera sees the robot
                self.co.state, self.co.reason = STOPPED, "restarted"
                self.co.target, self.co.side = r["target"], r.get("side", "")
            self._log("mission_restored", "the gateway restarted during a mission",
                      state=self.co.state, target=self.co.target, side=self.co.side)  # fmt: skip
        self.tick(now)

    def next_deadline(self) -> float:
        """When tick() has a heartbeat or a PERSON due."""
        return min(self._next_beat, self._next_person)

    def tick(self, now: float) -> None:
        if now >= self._next_beat:
            # on the period's grid, not "now + period": a late tick does not push the next one
            self._next_beat = max(self._next_beat + HEARTBEAT_PERIOD_S, now + TICK_SLACK_S)
            mission = M.ENUMS["MissionState"][self.co.state]
            self._out.append(Send("HEARTBEAT", {"t_ms": stamp_ms(now), "mission": mission}))
        if now >= self._next_person:
            self._next_person = max(self._next_person + PERSON_PERIOD_S, now + TICK_SLACK_S)
            self._out.append(Send("PERSON", self._person(now)))
        self._check_link(now)
        self._act(self.co.send(Tick(now)), now)

    def bed_event(self, ev: BedEvent, now: float) -> None:
        self.bed_pose = ev.pose
        if ev.name in IN_BED_EVENTS:
            self.in_bed = True
        elif ev.name == "out_of_bed":
            self.in_bed = False
        if ev.side:
            self.bed_side = ev.side
        self.last_bed = {"name": ev.name, "confidence": round(ev.confidence, 3), "side": ev.side,
                         "pose": ev.pose, "at": now}  # fmt: skip
        self._log("bed", f"the bed board's loads: {ev.pose or 'no pose yet'}", name=ev.name,
                  confidence=round(ev.confidence, 3), side=ev.side)  # fmt: skip
        try:
            typed = bed_event(ev.name, now, ev.confidence, ev.side)
        except CoordinatorError as e:
            self._log("bed_event_ignored", e.reason, logging.WARNING, name=ev.name)
            return
        self._act(self.co.send(typed), now)

    def camera(self, t: float, robot: tuple[float, float, float, float] | None,
               blocked: np.ndarray | None, person: tuple[float, float] | None,
               now: float) -> None:  # fmt: skip
        """One frame: robot (x, y, theta, confidence) or None; t: its capture time."""
        if person is not None:
            self.person_xy = (t, person[0], person[1])
        if blocked is not None:
            self.blocked = blocked
        if robot is not None:
            x, y, th, conf = robot
            self.fix = (t, x, y, th, conf)
            self._out.append(Send("POSE_FIX", {
                "t_ms": stamp_ms(t), "x_mm": round(x * 1000), "y_mm": round(y * 1000),
                "theta_mrad": round(math.remainder(th, 2 * math.pi) * 1000),
                "confidence": max(0, min(255, round(conf * 255)))}))  # fmt: skip
            if self._pose_lost_sent:
                self._pose_lost_sent = False
                self._log("pose_ok", "the camera sees the robot again", x=x, y=y)
                self._act(self.co.send(RobotReport(now, "pose_ok")), now)
        self._revalidate(now)
        self._keep_ready(now)
        self._watch_stuck(now)

    def robot_pose(self, f: dict, now: float) -> None:
        self.robot = dict(f)
        self._robot_at = now
        if self._link_lost_sent:
            self._link_lost_sent = False
            self._log("link_ok", "ROBOT_POSE heard again")
            self._act(self.co.send(RobotReport(now, "link_ok")), now)
        trip = self.trip
        if trip is None or trip.path_id is None or f.get("path_id") != trip.path_id:
            return
        if self.co.state not in MOVING:
            return
        flags = f.get("flags", 0)
        if flags & FLAG_ARRIVED and trip.escaping and "arrived" not in trip.reported:
            trip.reported.add("arrived")
            self._log("escaped", "the robot is out of the obstacle's way: the rest is planned "
                      "from the camera's fix", path_id=trip.path_id, x_mm=f.get("x_mm"),
                      y_mm=f.get("y_mm"))  # fmt: skip
            self._pending_go = (trip.target, self.co.side, trip.why.split("; ")[0])
            self._next_go(now)
        elif flags & FLAG_ARRIVED and "arrived" not in trip.reported:
            trip.reported.add("arrived")
            self._log("arrived", f"the robot reports it reached {trip.place.name}",
                      path_id=trip.path_id, x_mm=f.get("x_mm"), y_mm=f.get("y_mm"))  # fmt: skip
            self._act(self.co.send(RobotReport(now, "arrived")), now)
            if self.co.state not in MOVING:
                self.trip = None
        elif flags & FLAG_STOPPED and "stopped" not in trip.reported:
            trip.reported.add("stopped")
            self._log("robot_stopped", "the robot stopped off its path: planned again soon",
                      logging.WARNING, path_id=trip.path_id)  # fmt: skip
            self._act(self.co.send(self._no_path_report(now, "it stopped off its path")), now)

    def robot_restarted(self, now: float) -> None:
        """The robot gateway restarted (a handshake from a new boot): it starts stopped and
        without a path, and its ROBOT_POSE carries no path id of ours, so a trip under way would
        wait for it forever.  Held as a lost link: stopped, and planned again from the camera's
        fix as soon as the robot is heard (link_ok)."""
        self._drop_ready()  # its staged chunks are gone with it
        if self.trip is None or self.co.state not in MOVING or self._link_lost_sent:
            return
        self._link_lost_sent = True
        self._log("link_lost", "the robot gateway restarted: its path is gone", logging.WARNING)
        self._act(self.co.send(RobotReport(now, "link_lost")), now)

    def nightstand(self, f: dict, now: float) -> None:
        ev = M.enum_name("NightstandEvent", f.get("event")) or str(f.get("event"))
        cause = M.enum_name("Cause", f.get("cause")) or str(f.get("cause"))
        self._log("nightstand_event", f"the robot relays {ev} ({cause})", what=ev, cause=cause,
                  value=f.get("value"))  # fmt: skip
        if ev in ("DOOR_OPENED", "DOOR_CLOSED") and cause != "RESET":
            by_person = cause in ("IR_TOUCH", "NUNCHUCK")
            self._act(self.co.send(DoorChanged(now, ev == "DOOR_CLOSED", by_person)), now)
        elif ev == "BOARD_FAULT":
            self._act(self.co.send(RobotReport(now, "fault")), now)

    def request(self, what: str, who: str, now: float) -> str:
        """A person's request from a tap (call the nightstand, send it home); returns what
        became of it, one line, for the one who asked."""
        refused = self.co.refusal(what)
        if refused:
            self._log("request_refused", refused, logging.WARNING, what=what, who=who)
            return "refused: " + refused
        self._log("request", f"{who} asked for it", what=what, who=who)
        self._act(self.co.send(Requested(now, what, who)), now)
        return f"accepted: {self.co.state} ({self.co.reason})"

    def plan_done(self, r: PlanResult, now: float) -> None:
        self._plan_busy = False
        if self._ready_job is not None and r.seq == self._ready_job[0]:
            self._ready_done(r, now)
            self._next_go(now)
            self._adopt(now)
            return
        trip = self.trip
        if self._probe is not None and r.seq == self._probe:
            self._probed(r, now)
        elif trip is None or r.seq != trip.seq or self.co.state not in MOVING:
            self._log("plan_dropped", "the trip it was for has changed", logging.DEBUG, seq=r.seq)
        elif r.kind == "adopt":
            trip.adopting = None  # its keeper holds the path the robot follows: re-validated
        elif r.kind == "goal":
            if r.found and r.escape >= 2:
                self._escape_or_fail(trip, r, now)
            elif r.found:
                self._escapes = 0
                self._out.append(SendPath(trip.seq, r.points, trip.place.theta, self.max_speed))
                trip.path_length = r.length
                self._plan_info = (r, "plan")
            else:
                self._log("plan", r.message or "no path", logging.WARNING, path_id=None,
                          length_m=None, clearance_m=None, target=trip.place.name,
                          took_s=round(r.took_s, 4))  # fmt: skip
                self._act(self.co.send(self._no_path_report(now, r.message)), now)
        elif r.changed:  # an update: the path ahead is blocked (or a much shorter one opened)
            if r.found and r.escape >= 2:  # pushed into its radius (a chair against it)
                self._escape_or_fail(trip, r, now)
            elif r.found:
                self._escapes = 0
                self._out.append(SendPath(trip.seq, r.points, trip.place.theta, self.max_speed))
                self._plan_info = (r, "replan")
            else:
                self._log("replan", f"the path ahead is blocked and {r.message or 'no way round'}",
                          logging.WARNING, path_id=trip.path_id, found=False,
                          took_s=round(r.took_s, 4))  # fmt: skip
                self._act(self.co.send(self._no_path_report(now, r.message)), now)
        self._next_go(now)

    def plan_error(self, reason: str, now: float) -> None:
        """A plan job raised (a planner bug): no path, so the trip is held and tried again."""
        self._plan_busy = False
        if self._ready_job is not None:  # a ready path's job: it is planned afresh next time
            self._ready.pop(self._ready_job[1], None)
            self._ready_job = None
            self._log("plan", f"the planner failed: {reason}", logging.ERROR, path_id=None)
            self._next_go(now)
            return
        self._log("plan", f"the planner failed: {reason}", logging.ERROR, path_id=None)
        if self.trip is not None and self.co.state in MOVING:
            self._act(self.co.send(self._no_path_report(now, "the planner failed")), now)

    def bed_link(self, up: bool, reason: str) -> None:
        """The bed board's session left READY (unplugged, silent, restarted): say so."""
        self.bed_up = up
        if not up:
            self._log("bed_board_down", reason, logging.WARNING)

    def is_ready_job(self, seq: int) -> bool:
        """Whether plan job `seq` is for a ready path (not a trip's: nothing to show yet)."""
        return self._ready_job is not None and self._ready_job[0] == seq

    def path_staged(self, slot: str, path_id: int) -> None:
        """The StagePath just emitted went to the robot's chunk store as `path_id`."""
        ready = self._ready.get(slot)
        if ready is not None:
            ready.staged = path_id
            self._log("ready_path", "staged on the robot: a dispatch is its commit",
                      logging.DEBUG, slot=slot, path_id=path_id)  # fmt: skip

    def path_sent(self, path_id: int, now: float) -> None:
        """The SendPath just emitted went out as `path_id`."""
        trip = self.trip
        if trip is None:
            return
        old, trip.path_id = trip.path_id, path_id
        trip.reported = set()
        if self._plan_info is None:
            return
        (r, what), self._plan_info = self._plan_info, None
        self.plans += 1
        points = np.round(np.asarray(r.points, dtype=float), 2).tolist()  # what the robot got
        if what == "plan":
            self._log("plan", trip.why, path_id=path_id, length_m=round(r.length, 3),
                      clearance_m=round(r.clearance, 3), target=trip.place.name,
                      goal=[round(trip.place.x, 3), round(trip.place.y, 3)],
                      took_s=round(r.took_s, 4), points=points)  # fmt: skip
        else:
            self.replans += 1
            self._log("replan", r.reason, path_id=path_id, old_path_id=old,
                      length_m=round(r.length, 3), clearance_m=round(r.clearance, 3),
                      took_s=round(r.took_s, 4), points=points)  # fmt: skip

    # -- internals --------------------------------------------------------------------------------
    def _fresh_fix(self, now: float) -> tuple[float, float] | None:
        if self.fix is None or now - self.fix[0] > self.fix_max_age_s:
            return None
        return self.fix[1], self.fix[2]

    def _act(self, actions: list, now: float) -> None:
        for a in actions:
            if a.kind == "stop":
                self._out.append(Command("STOP", {"reason": M.ENUMS["StopReason"][a.reason]}))
                self._log("stop", a.reason, path_id=self.trip.path_id if self.trip else None)
                self.trip = None
                self._drop_ready()  # the robot forgets what was staged on a STOP
            elif a.kind == "go":
                self._pending_go = (a.target, a.side, a.reason)
                self._next_go(now)

    def _next_go(self, now: float) -> None:
        """Start the plan for the latest "go", once the worker is free and the robot is seen; or
        send the ready path to the bedside point, which needs no plan."""
        if self._pending_go is None:
            return
        target, side, why = self._pending_go
        if self.co.state not in MOVING:
            self._pending_go = None
            return
        if self._go_ready(target, side, why, now) or self._plan_busy:
            return
        here = self._fresh_fix(now)
        if here is None or self.blocked is None:
            self._pending_go = None
            self._pose_lost_sent = True
            self._log("pose_lost", "no fresh camera fix of the robot to plan from",
                      logging.WARNING, target=target)  # fmt: skip
            self._act(self.co.send(RobotReport(now, "pose_lost")), now)
            return
        self._pending_go = None
        choice = self.points.choose(target, side, here)
        self._seq += 1
        self.trip = Trip(self._seq, target, choice.place, f"{why}; {choice.reason}")
        self.trip.last_check = self.trip.started = now
        self._plan_busy = True
        self._drop_ready()
        self._out.append(PlanGoal(self._seq, here, (choice.place.x, choice.place.y),
                                  self.blocked))  # fmt: skip

    # -- ready paths to the bedside ---------------------------------------------------------------
    def _drop_ready(self) -> None:
        """Forget the ready paths (a trip, a STOP, a restart of the robot): planned afresh, and
        staged again, the next time a sit-up would send the robot."""
        self._ready.clear()

    def _go_ready(self, target: str, side: str, why: str, now: float) -> bool:
        """Send the ready path for this "go", if there is one that still holds: the robot has
        not moved from its start and it was checked on a recent map (and no job on its keeper is
        out).  Then the trip's keeper takes that path (_adopt): it is what the maps re-validate
        from then on."""
        here = self._fresh_fix(now)
        if target != BEDSIDE or here is None:
            return False
        choice = self.points.choose(target, side, here)
        name = choice.place.name
        ready = self._ready.get(name)
        if ready is None or not ready.result.found or now - ready.checked_at > READY_MAX_AGE_S:
            return False
        if math.dist(ready.start, here) > READY_START_M:
            return False
        if self._plan_busy and self._ready_job is not None and self._ready_job[1] == name:
            return False  # its keeper is being worked on: wait for that job
        self._pending_go = None
        self._seq += 1
        r = ready.result
        self.trip = Trip(self._seq, target, choice.place, f"{why}; {choice.reason}")
        self.trip.last_check = self.trip.started = now
        self.trip.path_length = r.length
        self._drop_ready()
        plan = PlanResult(self._seq, "goal", True, True, "ready", r.points, r.length,
                          r.clearance, "", 0.0, name)  # fmt: skip
        self._out.append(SendPath(self.trip.seq, r.points, choice.place.theta, self.max_speed,
                                  staged=ready.staged, ready=plan))  # fmt: skip
        age = round(now - ready.checked_at, 3)
        self._plan_info = (plan, "plan")
        self.trip.why += f"; its ready path (checked {age:g} s ago)"
        # The trip's own keeper is built on the map of now and takes that path (as a plan on
        # the way would have left it): after the commit, on the worker, planning nothing.
        self.trip.adopting = plan
        self._adopt(now)
        return True

    def _adopt(self, now: float) -> None:
        """The trip's keeper built on the newest map, keeping the ready path the trip set off on
        (a job like a plan's, once the worker is free)."""
        trip = self.trip
        if trip is None or trip.adopting is None or self._plan_busy or self.blocked is None:
            return
        here = self._fresh_fix(now) or trip.adopting.points[0]
        self._plan_busy = True
        self._out.append(PlanGoal(trip.seq, (float(here[0]), float(here[1])),
                                  (trip.place.x, trip.place.y), self.blocked,
                                  keep=trip.adopting))  # fmt: skip

    def _keep_ready(self, now: float) -> None:
        """While a sit-up would send the robot to the bedside: one job at a time keeps a path
        to each bedside point from where the robot stands, checked on the newest map."""
        if not self.keep_ready or self._plan_busy or self._pending_go is not None:
            return
        if self.trip is not None or self.co.state in MOVING or not self.co.wants_bedside():
            return
        here = self._fresh_fix(now)
        if here is None or self.blocked is None:
            return
        due = []
        for place in (self.points.left, self.points.right):
            ready = self._ready.get(place.name)
            if ready is None or math.dist(ready.start, here) > READY_START_M:
                due.append((-math.inf, place, None))
            elif now - ready.checked_at >= self.revalidate_s:
                due.append((ready.checked_at, place, ready))
        if not due:
            return
        _, place, ready = min(due, key=lambda d: d[0])
        self._seq += 1
        self._ready_job = (self._seq, place.name, now, here)
        self._plan_busy = True
        if ready is None or not ready.result.found:
            self._out.append(PlanGoal(self._seq, here, (place.x, place.y), self.blocked,
                                      slot=place.name))  # fmt: skip
        else:
            self._out.append(PlanUpdate(self._seq, here, self.blocked, slot=place.name))

    def _ready_done(self, r: PlanResult, now: float) -> None:
        seq, name, issued, here = self._ready_job
        self._ready_job = None
        dispatching = self._pending_go is not None  # a "go" came while it was out: it may use it
        if self.trip is not None or not (dispatching or self.co.wants_bedside()):
            self._ready.pop(name, None)  # its keeper may now differ from the entry: afresh
            return
        if r.found and r.escape >= 2:
            # It starts with a slow way out of the robot's radius, which goes out alone at the
            # crawl: such a trip is planned when it is asked for, never sent ready at full speed.
            self._ready.pop(name, None)
            self._log("ready_path", "starts inside the robot's radius: planned when asked",
                      logging.DEBUG, slot=name)  # fmt: skip
            return
        old = self._ready.get(name)
        if old is not None and r.kind == "update" and not r.changed:
            old.checked_at = issued
            old.result = r
            return
        self._ready[name] = Ready(here, r, issued)
        if not r.found:
            self._log("ready_path", r.message or "no path", logging.DEBUG, slot=name)
            return
        self._log("ready_path", "planned" if old is None else r.reason, slot=name,
                  length_m=round(r.length, 3), took_s=round(r.took_s, 4))  # fmt: skip
        if dispatching:
            return  # sent in a moment, whole
        # Staged again, every one: the robot keeps the newest few, so none is pushed out.
        for place in (self.points.left, self.points.right):
            ready = self._ready.get(place.name)
            if ready is not None and ready.result.found:
                ready.staged = None
                self._out.append(StagePath(place.name, ready.result.points, place.theta,
                                           self.max_speed))  # fmt: skip

    def _revalidate(self, now: float) -> None:
        trip = self.trip
        if trip is not None and trip.adopting is not None:
            self._adopt(now)  # its keeper first takes the ready path
            return
        if trip is None or trip.path_id is None or self._plan_busy or self.blocked is None:
            return
        if trip.escaping:
            return  # a few cm at a crawl, planned from the map of now: the rest is planned anew
        if self.co.state not in MOVING or now - trip.last_check < self.revalidate_s:
            return
        here = self._fresh_fix(now)
        if here is None:
            return
        trip.last_check = now
        self._plan_busy = True
        self._out.append(PlanUpdate(trip.seq, here, self.blocked))

    def _no_path_report(self, now: float, why: str) -> RobotReport:
        """A failed plan, with where the camera last saw the robot (the coordinator counts the
        failures from one place: see its STUCK)."""
        where = (self.fix[1], self.fix[2]) if self.fix is not None else None
        return RobotReport(now, "no_path", where, why)

    def _escape_or_fail(self, trip: Trip, r: PlanResult, now: float) -> None:
        """Send the escape leg alone, slowly and with no turn at its end; the rest is planned
        when the robot reports it there (robot_pose).  MAX_ESCAPES in a row: a failed plan."""
        if self._escapes >= MAX_ESCAPES:
            self._log("plan", f"{MAX_ESCAPES} escape legs in a row and the camera still sees "
                      "the robot in the obstacle's way", logging.WARNING, path_id=None,
                      target=trip.place.name)  # fmt: skip
            why = "it does not get out of the obstacle's way"
            self._act(self.co.send(self._no_path_report(now, why)), now)
            return
        self._escapes += 1
        leg = escape_leg(np.asarray(r.points, dtype=float), r.escape, ESCAPE_LEG_M)
        speed = min(self.escape_speed, self.max_speed)
        if len(leg) == len(r.points) and np.array_equal(leg, r.points):
            # the whole trip is hardly longer than the leg: all of it at the crawl
            self._out.append(SendPath(trip.seq, leg, trip.place.theta, speed))
        else:
            trip.escaping = True
            self._out.append(SendPath(trip.seq, leg, None, speed))
        self._log("escape", "the camera puts the robot inside its own radius of an obstacle "
                  "(within its pose tolerance): out of it slowly first, straight away from it",
                  logging.WARNING, start=[round(float(v), 3) for v in leg[0]],
                  end=[round(float(v), 3) for v in leg[-1]], speed_mps=speed,
                  length_m=round(float(np.hypot(*np.diff(leg, axis=0).T).sum()), 3),
                  target=trip.place.name)  # fmt: skip

    def _watch_stuck(self, now: float) -> None:
        """While the coordinator holds the robot STUCK: moved (by hand) -> unstuck; a changed map
        -> a probe plan from where it is, whose success is unstuck (plan_done -> _probed)."""
        co = self.co
        if not co.stuck or self.fix is None:
            self._probed_map = None
            return
        if self._probed_map is None:
            self._probed_map = self.blocked  # the map its last plan failed on, about
            self._probe_at = now
        x, y = self.fix[1], self.fix[2]
        if co.stuck_at is not None and math.dist((x, y), co.stuck_at) > co.stuck_near_m:
            self._unstuck(now, f"the camera sees the robot moved to ({x:.2f}, {y:.2f})")
            return
        if self._plan_busy or self.blocked is None or now - self._probe_at < co.replan_s:
            return
        if self._probed_map is not None and np.array_equal(self._probed_map, self.blocked):
            return  # the map it failed on: nothing to try
        here = self._fresh_fix(now)
        if here is None or not co.target:
            return
        choice = self.points.choose(co.target, co.side, here)
        self._seq += 1
        self._probe, self._probe_at, self._plan_busy = self._seq, now, True
        self._probed_map = self.blocked
        self._out.append(PlanGoal(self._seq, here, (choice.place.x, choice.place.y),
                                  self.blocked))  # fmt: skip

    def _probed(self, r: PlanResult, now: float) -> None:
        self._probe = None
        if not self.co.stuck:
            return
        if r.found:
            self._unstuck(now, "a plan from where the robot is succeeds on the camera's new map")
        else:
            self._log("stuck_probe", r.message or "no path", logging.DEBUG)

    def _unstuck(self, now: float, why: str) -> None:
        self._probed_map, self._escapes = None, 0  # moved or freed: escapes count afresh
        self._log("unstuck", why)
        self._act(self.co.send(RobotReport(now, "unstuck", reason=why)), now)

    def _check_link(self, now: float) -> None:
        if self.trip is None or self.co.state not in MOVING or self._link_lost_sent:
            return
        since = max(self._robot_at, self.trip.started)
        if self.trip.path_id is not None and now - since > ROBOT_SILENT_S:
            self._link_lost_sent = True
            self._log("link_lost", f"no ROBOT_POSE for {ROBOT_SILENT_S:g} s", logging.WARNING)
            self._act(self.co.send(RobotReport(now, "link_lost")), now)

    def _person(self, now: float) -> dict:
        flags, x, y = 0, 0.0, 0.0
        if self.in_bed:
            # Sitting up, they may be on the very edge: the robot's slow zone is measured from
            # the bed's nearest point to it, not from the middle of their half (1.45 m from a
            # bedside point: the robot would have come at full speed up to the bed).
            here = self._fresh_fix(now)
            x, y = self.bed.nearest(*here) if here else self.bed.side_centre(self.bed_side)
            flags = PERSON_KNOWN | PERSON_IN_BED
        elif self.person_xy is not None and now - self.person_xy[0] <= self.fix_max_age_s:
            x, y = self.person_xy[1], self.person_xy[2]
            flags = PERSON_KNOWN
        return {"t_ms": stamp_ms(now), "x_mm": round(x * 1000), "y_mm": round(y * 1000),
                "flags": flags}  # fmt: skip

    # -- what `status` shows ----------------------------------------------------------------------
    def status(self, now: float) -> dict[str, dict]:
        mission = {"state": self.co.state, "why": self.co.reason or "-",
                   "target": self.co.target or "-", "side": self.co.side or "-",
                   "path_id": self.trip.path_id if self.trip else None,
                   "plans": self.plans, "replans": self.replans}  # fmt: skip
        bed = {"pose": self.bed_pose or "unknown", "in_bed": self.in_bed,
               "side": self.bed_side or "-"}  # fmt: skip
        if self.last_bed is not None:
            bed["last_event"] = self.last_bed["name"]
            bed["last_event_ago_s"] = round(now - self.last_bed["at"], 1)
        if self.fix is not None:
            t, x, y, th, conf = self.fix
            camera = {"last_fix": f"({x:.2f}, {y:.2f}) m, {math.degrees(th):.0f} deg",
                      "confidence": round(conf, 2), "fix_age_s": round(now - t, 2)}  # fmt: skip
        else:
            camera = {"last_fix": "the robot has not been seen"}
        return {"mission": mission, "bed": bed, "camera": camera}


def escape_leg(points: np.ndarray, escape: int, min_len: float) -> np.ndarray:
    """The path's first `escape` points, and on along it to `min_len` from its start (a point cut
    into the segment where that falls); the whole path when it is no longer than that."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    run = np.concatenate([[0.0], np.cumsum(seg)])
    if run[-1] <= min_len + 1e-9 or escape >= len(points):
        return points
    k = int(np.searchsorted(run, min_len))  # run[k - 1] < min_len <= run[k]
    if k < escape:
        return points[:escape]
    cut = points[k - 1] + (points[k] - points[k - 1]) * (min_len - run[k - 1]) / seg[k - 1]
    return np.concatenate([points[:k], cut[None, :]])

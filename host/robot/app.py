"""The robot gateway's logic, sans-I/O (MicroPython-compatible): the one core both main loops run.

    app = RobotApp(cfg)                       # {"base": {..}, "safety": {..}, "follower": {..}}
    app.base_connecting(now)                  # before every (re)open / handshake of the base
    app.base_event(ev, now)                   # BaseSession events: Connected, Odometry, Lost, ...
    app.radio_event(ev, now)                  # RadioEndpoint events (RadioMessage, Dropped, ...)
    app.board_event(ev, now)                  # BoardSession events of the nightstand board
    app.tick(now)                             # at least at app.next_deadline()
    app.shutdown(now, why)                    # SIGINT, SIGTERM, an exception: stopped for good
then the adapter carries out what the core asks, after every call:
    app.halt_now                              # True: P2OS STOP at once (then cleared by take())
    app.velocity                              # (mm/s, deg/s) setpoint for the base
    for op in app.take_radio(): ...           # Send(name, fields) / Ack(message, status)
    for ev in app.take_logs(): ...            # LogEvent(name, reason, fields, warning)

The core owns PoseFusion, PathFollower, SafetySupervisor, SpeedGovernor, PathReceiver and
PeerClock (the radio contract: HEARTBEAT, POSE_FIX, PERSON, paths and STOP in; ROBOT_POSE,
PATH_STATUS, NIGHTSTAND_EVENT and MISSION_STATE out).  Its one state variable is the safety
supervisor's `state` (init, connecting, stopped, holding, driving, shutdown): the follower's
commands reach the base only while it is DRIVING; every way out of DRIVING stops the base at once
(`halt_now`) and says why.  An accepted path is the room's GO; a STOP or a base (re)connect
drops it, so a trip resumes only when the room sends a path again.  Nothing here reads a clock or
touches a port.  The follower's FollowerChanged events are what the room hears of the trip (a
ROBOT_POSE at once, the log's "path" and "arrived" lines, the trip's figures).
"""

import math

from host.boards.events import Fault, StateChanged, Telemetry
from host.radio.endpoint import Dropped, ForgeryAlarm, PeerRestarted, RadioMessage
from host.radio.path_receiver import PathReady, PathReceiver, PathRejected, status_name
from host.radio.telemetry import (
    FLAG_HOLDING,
    FLAG_STOPPED,
    PeerClock,
    follower_flags,
    stamp_ms,
)
from protocol.wire import messages as M
from protocol.wire.stats import Counters

from . import follower as F
from . import safety as S
from .base import Connected, Lost, MotorsDisabled, Odometry
from .follower import PathFollower
from .odometry import PoseFusion

ROBOT_POSE_PERIOD_S = 0.2  # the contract: ROBOT_POSE every 0.2 s
CONTROL_PERIOD_S = 0.05  # the follower runs at least this often while a path is live
SLOW_AHEAD_S = 0.5  # the speed limit is also taken where the robot will be this much later
PERSON_KNOWN = 0x01  # PERSON flags bit 0: the position is known
_NOTHING = ()
# NIGHTSTAND_EVENT is telemetry (sent once, never ACKed): a frame lost to a noisy serial line or
# to radio loss would lose the person's "done" (the door closed) and leave the nightstand at the
# bedside.  Each event goes out this many times back to back; the room takes one of them
# (host/room/gateway.py, NIGHTSTAND_REPEAT_S).
NIGHTSTAND_COPIES = 3

# The supervisor's stop reasons as the catalog's StopReason (for MISSION_STATE).
_STOP_REASONS = {
    "radio_silent": M.STOP_REASON_LINK_LOST,
    "no_fix": M.STOP_REASON_POSE_LOST,
    "fix_stale": M.STOP_REASON_POSE_LOST,
    "reconnect": M.STOP_REASON_FAULT,
    "stop_command": M.STOP_REASON_HOST,
}


def app_config(settings):
    """The core's plain config from the gateway's settings (host/gateway/settings.read_robot)."""
    return {"base": settings.base.as_dict(), "safety": settings.safety.as_dict(),
            "follower": settings.follower.as_dict()}  # fmt: skip


# -- what the core asks the adapter to do ---------------------------------------------------------
class Send:
    """A message for the room: the adapter calls endpoint.send(name, fields)."""

    def __init__(self, name, fields):
        self.name = name
        self.fields = fields

    def __repr__(self):
        return "Send(%s, %r)" % (self.name, self.fields)


class Ack:
    """A command from the room, acted on: the adapter calls endpoint.ack(message, status)."""

    def __init__(self, message, status):
        self.message = message
        self.status = status

    def __repr__(self):
        return "Ack(%s, %d)" % (self.message.name, self.status)


_WARNINGS = ("safety_stop", "forgery_alarm")


class LogEvent:
    """A log line: `name`, its `reason` and plain `fields`; `warning` for a safety stop or a
    forgery alarm (logged at WARNING, the rest at INFO)."""

    def __init__(self, name, reason, fields):
        self.name = name
        self.reason = reason
        self.fields = fields
        self.warning = name in _WARNINGS

    def __repr__(self):
        return "LogEvent(%s: %s %r)" % (self.name, self.reason, self.fields)


class _Outbox:
    """What PathReceiver sends and ACKs, kept for the adapter (the core touches no endpoint)."""

    def __init__(self):
        self.ops = []

    def send(self, name, fields=None):
        self.ops.append(Send(name, fields or {}))

    def ack(self, message, status=M.ACK_STATUS_OK):
        self.ops.append(Ack(message, status))


class AppStats(Counters):
    """What the robot core counted, in the one shape statistics have (protocol/wire/stats.py)."""

    NAMES = ("heartbeats", "fixes", "fixes_refused", "persons", "stops", "paths",
             "paths_refused", "dropped", "forgery_alarms", "nightstand_events")  # fmt: skip

    def __init__(self):
        Counters.__init__(self, self.NAMES)


class RobotApp:
    def __init__(self, cfg=None):
        cfg = cfg or {}
        try:  # the settings reader gives every option
            self._configure(cfg["base"], cfg["safety"], cfg["follower"])
        except KeyError:
            # A partial config (a script, a test): the rest from the table of options, imported
            # only now (under MicroPython the table was dropped from memory with the reader).
            from .options import defaults

            full = []
            for name in ("base", "safety", "follower"):
                sec = defaults(name)
                sec.update(cfg.get(name) or {})
                full.append(sec)
            self._configure(full[0], full[1], full[2])
        self.fusion = PoseFusion()
        self.clock = PeerClock()
        self._out = _Outbox()
        self.paths = PathReceiver(self._out)
        self.halt_now = False
        self.velocity = (0, 0)  # (mm/s, deg/s) for the base
        self.limit = self.gov.near_speed
        self.path_id = 0  # the path being followed (0: none)
        self.path_speed = self.max_speed
        self.mission = None  # the room's MissionState from its HEARTBEAT
        self.last_fix = None  # (local time, x, y, theta, outcome)
        self.stats = AppStats()
        self.trip = None  # [path_id, start time, odometry length at start] while driving a path
        self.last_trip = None  # {"path_id", "distance_m", "duration_s", "avg_speed_mps"}
        self._logs = []
        self._now = None
        self._next_pose = 0.0
        self._tray = None  # (selected, motion of the selected tray) last reported
        self._last_odo = None  # [x, y] odometry, for the trip's distance
        self._odo_len = 0.0

    def _configure(self, b, sf, fo):
        """The supervisor, speed governor and follower from the base, safety, follower options."""
        self.max_speed = b["max_speed_mps"]
        self.sup = S.SafetySupervisor(sf["radio_timeout_s"], sf["fix_max_age_s"])
        self.gov = S.SpeedGovernor(
            max_speed=self.max_speed,
            near_speed=min(sf["near_speed_mps"], self.max_speed),
            near_m=sf["near_person_m"],
            ramp_m=sf["ramp_m"],
            person_max_age_s=sf["person_max_age_s"],
            bedside=sf["bedside"],
        )
        self.follower = PathFollower(
            max_v=self.max_speed,
            max_w=math.radians(b["max_turn_dps"]),
            max_accel=fo["max_accel_mps2"],
            decel=fo["decel_mps2"],
            brake=b["stop_decel_mps2"],
            w_spinup=math.radians(b["turn_accel_dps2"]),
            lateral_accel=fo["lateral_accel_mps2"],
            lookahead_m=fo["lookahead_m"],
            goal_tol_m=fo["goal_tol_m"],
            heading_tol_rad=fo["heading_tol_rad"],
            max_off_path_m=fo["max_off_path_m"],
            max_fix_age_s=sf["fix_max_age_s"],
        )

    # -- what the adapter carries out ----------------------------------------------------------
    def take_radio(self):
        ops = self._out.ops
        if not ops:
            return _NOTHING  # the usual pass: no list made
        self._out.ops = []
        return ops

    def take_logs(self):
        logs = self._logs
        if not logs:
            return _NOTHING
        self._logs = []
        return logs

    def take_halt(self):
        h = self.halt_now
        self.halt_now = False
        return h

    def _log(self, name, reason, fields):
        self._logs.append(LogEvent(name, reason, fields))

    # -- safety ----------------------------------------------------------------------------------
    def _safety(self, ev):
        why = self.sup.handle(ev)
        if why is not None:
            self._stopped(why, ev.now)
        return why

    def _stopped(self, why, now):
        """The supervisor says stop now: the base brakes, the follower ramps from zero later."""
        self.halt_now = True
        self.velocity = (0, 0)
        self.follower.pause()
        self.stats.stops += 1
        self._log("safety_stop", why, {"state": self.sup.state_name, "path_id": self.path_id})
        reason = _STOP_REASONS.get(why)
        if reason is None:
            reason = M.ENUMS["StopReason"].get(why, M.STOP_REASON_HOST)
        self._out.send("MISSION_STATE", {"state": M.MISSION_STATE_STOPPED,
                                         "path_id": self.path_id, "reason": reason})  # fmt: skip

    def _drop_go(self, why, now):
        """A STOP or a reconnect: the path is given up; only a new path from the room drives,
        and only one whose chunks came after this (paths staged before it are forgotten)."""
        self.paths.discard_pending()
        if self.follower.has_path:
            self.follower.stop(why)
            self._follower_events(now)
        self._end_trip(now, why)

    # -- inputs ----------------------------------------------------------------------------------
    def base_connecting(self, now):
        self._now = now
        if self.sup.state == S.SHUTDOWN:
            return
        self._safety(S.Connecting(now))
        self._drop_go("reconnect", now)

    def base_event(self, ev, now):
        """A BaseSession event (Odometry, Connected, Lost, MotorsDisabled, HandshakeTimeout)."""
        self._now = now
        if isinstance(ev, Odometry):
            x = ev.x_mm / 1000.0
            y = ev.y_mm / 1000.0
            last = self._last_odo
            if last is not None:
                self._odo_len += math.sqrt((x - last[0]) ** 2 + (y - last[1]) ** 2)
                last[0] = x  # reused: one SIP every 100 ms allocates no list for this
                last[1] = y
            else:
                self._last_odo = [x, y]
            self.fusion.add_odometry(ev.t, x, y, ev.theta)
        elif isinstance(ev, Connected):
            self._safety(S.Connected(now))
            self._log("base", "connected", {"identity": ev.identity})
        elif isinstance(ev, Lost):
            # The session starts a new handshake by itself: that is a reconnect.
            self._log("base", "lost", {"silent_s": ev.silent_s})
            self.base_connecting(now)
        elif isinstance(ev, MotorsDisabled):
            self._log("base", "motors_disabled", {})
            if self.sup.may_drive:
                self._safety(S.Stop(now, "motors_disabled"))
                self._drop_go("motors_disabled", now)

    def radio_event(self, ev, now):
        self._now = now
        if isinstance(ev, Dropped):
            self.stats.dropped += 1
            return
        if isinstance(ev, ForgeryAlarm):
            self.stats.forgery_alarms += 1
            self._log("forgery_alarm", "forged frames keep coming", {"count": ev.count})
            return
        if isinstance(ev, PeerRestarted):
            self.paths.handle(ev, now)
            self._log("room_restarted", "a new session from a new boot of the room", {})
            return
        if not isinstance(ev, RadioMessage):
            return
        # Authenticated and fresh (the endpoint refused anything else): the room is there.
        self._safety(S.RadioHeard(now))
        if self.paths.handle(ev, now):
            go = False
            for p in self.paths.events():
                go = self._path_event(p, now) or go
            if go:
                self.tick(now)  # the base is told at once, not at the next control period
            return
        f = ev.fields
        name = ev.name
        if name == "HEARTBEAT":
            self.stats.heartbeats += 1
            self.clock.observe(f["t_ms"], now)
            self.mission = f["mission"]
        elif name == "POSE_FIX":
            self.clock.observe(f["t_ms"], now)  # a fix is a time stamp too
            self._fix(f, now)
        elif name == "PERSON":
            self.stats.persons += 1
            self.clock.observe(f["t_ms"], now)
            if f["flags"] & PERSON_KNOWN:
                self.gov.set_person(f["x_mm"] / 1000.0, f["y_mm"] / 1000.0,
                                    self.clock.to_local(f["t_ms"]))  # fmt: skip
            else:
                self.gov.forget_person()
        elif name == "STOP":
            reason = M.enum_name("StopReason", f["reason"]) or "stop_command"
            if ev.command:
                self._out.ack(ev, M.ACK_STATUS_OK)
            self._safety(S.Stop(now, reason))
            self._drop_go(reason, now)

    def _fix(self, f, now):
        t = self.clock.to_local(f["t_ms"])
        t = min(t, now)  # the minimum-delay offset may put it a hair in the future
        x, y, th = f["x_mm"] / 1000.0, f["y_mm"] / 1000.0, f["theta_mrad"] / 1000.0
        outcome = self.fusion.add_fix(t, x, y, th, f["confidence"] / 255.0)
        self.last_fix = (t, x, y, th, outcome)
        if outcome in ("accepted", "initialised", "reinitialised"):
            self.stats.fixes += 1
            self._safety(S.PoseFix(now, t))
        else:
            self.stats.fixes_refused += 1

    def _path_event(self, p, now):
        if isinstance(p, PathReady):
            pts = p.points
            self._end_trip(now, "superseded")
            self.follower.set_path(pts, goal_heading=p.goal_theta)
            self._follower_events(now)
            self.path_id = p.path_id
            # the room's speed for this path, never above the configured top speed
            self.path_speed = min(p.max_speed, self.max_speed) if p.max_speed else self.max_speed
            self.stats.paths += 1
            self._log("path", "accepted", {"path_id": p.path_id, "state": "accepted",
                                           "points": len(pts)})  # fmt: skip
            self._safety(S.Go(now))
            return True
        if isinstance(p, PathRejected):
            self.stats.paths_refused += 1
            self._log("path", status_name(p.status), {"path_id": p.path_id, "state": "rejected"})
        return False

    def board_event(self, ev, now):
        """A BoardSession event of the nightstand board: its Telemetry (DOOR_STATE, TRAY_STATE,
        LIFT_STATE), a Fault, or the StateChanged of a restart become NIGHTSTAND_EVENTs; the
        rest (handshake, commands) is not the room's business."""
        self._now = now
        E = M.ENUMS["NightstandEvent"]
        out = []
        if isinstance(ev, Fault):
            if ev.active:
                out.append((E["BOARD_FAULT"], ev.code, M.CAUSE_FAULT))
        elif isinstance(ev, StateChanged):
            if ev.restarted:  # READY again without asking: the board reset
                out.append((E["BOARD_RESET"], 0, M.CAUSE_RESET))
        elif isinstance(ev, Telemetry):
            f = ev.fields
            cause = f.get("cause", M.CAUSE_RESET)
            if cause == M.CAUSE_RESET:
                pass  # the board's state after its boot, not something a person did
            elif ev.msg_id == M.DOOR_STATE:
                pos = f["position"]
                if pos == M.DOOR_POSITION_OPEN:
                    out.append((E["DOOR_OPENED"], pos, cause))
                elif pos == M.DOOR_POSITION_CLOSED:
                    out.append((E["DOOR_CLOSED"], pos, cause))
            elif ev.msg_id == M.TRAY_STATE:
                sel, motion = f["selected"], f["motion"]
                last = self._tray
                if last is None or last[0] != sel:
                    out.append((E["TRAY_SELECTED"], sel, cause))
                if f["tray"] == sel and (last is None or last[1] != motion or last[0] != sel):
                    kind = E["TRAY_STOPPED"] if motion == M.TRAY_MOTION_STOP else E["TRAY_TURNING"]
                    out.append((kind, sel, cause))
                if f["tray"] == sel:
                    self._tray = (sel, motion)
            elif ev.msg_id == M.LIFT_STATE:
                if f["motion"] == M.LIFT_MOTION_STOP:
                    out.append((E["LIFT_STOPPED"], f["limits"], cause))
                else:
                    out.append((E["LIFT_MOVING"], f["motion"], cause))
        for event, value, cause in out:
            self.stats.nightstand_events += 1
            for _ in range(NIGHTSTAND_COPIES):
                self._out.send("NIGHTSTAND_EVENT", {"event": event, "value": value,
                                                    "cause": cause})  # fmt: skip
            self._log("nightstand", M.enum_name("Cause", cause),
                      {"event": M.enum_name("NightstandEvent", event), "value": value})  # fmt: skip

    def shutdown(self, now, why):
        self._now = now
        if self.sup.state != S.SHUTDOWN:
            self._safety(S.Shutdown(now, why))
        self.halt_now = True
        self.velocity = (0, 0)
        self._end_trip(now, "shutdown")

    # -- the control step ------------------------------------------------------------------------
    def tick(self, now):
        self._now = now
        self._safety(S.Tick(now))
        pose = self.fusion.pose
        x = pose[0] if pose else None
        y = pose[1] if pose else None
        limit = self.gov.limit(now, x, y)
        v_now = self.velocity[0] / 1000.0
        if pose is not None and v_now != 0.0:
            # Also where the robot will be by the time a slower command has taken effect (the
            # SIP period, the base's own deceleration): the slow zone is met at its edge.
            d = v_now * SLOW_AHEAD_S
            ahead = self.gov.limit(now, x + d * math.cos(pose[2]), y + d * math.sin(pose[2]))
            if ahead < limit:
                limit = ahead
        self.limit = min(limit, self.path_speed)
        if self.sup.may_drive and self.follower.has_path:
            v, w = self.follower.update(now, pose, self.fusion.pose_time, self.fusion.fix_time)
            if abs(v) > self.limit:  # keep the arc: scale both
                k = self.limit / abs(v)
                v *= k
                w *= k
            self.velocity = (int(round(v * 1000.0)), int(round(math.degrees(w))))
            if self.trip is None and v != 0.0:
                self.trip = [self.path_id, now, self._odo_len]
        else:
            self.velocity = (0, 0)
        self._follower_events(now)
        if now >= self._next_pose and pose is not None:
            self._next_pose = now + ROBOT_POSE_PERIOD_S
            self._send_pose(now, pose)

    def _follower_events(self, now):
        for ev in self.follower.events():  # FollowerChanged, the follower's only event
            fields = {"path_id": self.path_id, "state": ev.new}
            if ev.new == F.ARRIVED:
                self._end_trip(now, "arrived")
                if self.last_trip is not None:
                    fields.update(self.last_trip)
                self._log("arrived", "at the path's end", {"path_id": self.path_id})
            self._log("path", ev.reason, fields)
            self._next_pose = now  # the room hears of it at once

    def _end_trip(self, now, why):
        trip = self.trip
        self.trip = None
        if trip is None:
            return
        dist = self._odo_len - trip[2]
        dur = now - trip[1]
        self.last_trip = {"distance_m": round(dist, 3), "duration_s": round(dur, 3),
                          "avg_speed_mps": round(dist / dur, 3) if dur > 0 else 0.0,
                          "end": why}  # fmt: skip
        self._log("trip", why, dict(self.last_trip, path_id=trip[0]))

    def flags(self):
        state = self.follower.state
        if self.follower.has_path and self.sup.state == S.HOLDING:
            return FLAG_HOLDING
        if self.follower.has_path and self.sup.state in (S.STOPPED, S.CONNECTING):
            return FLAG_STOPPED
        return follower_flags(state)

    def _send_pose(self, now, pose):
        v, w = self.velocity
        th = math.atan2(math.sin(pose[2]), math.cos(pose[2]))
        self._out.send("ROBOT_POSE", {
            "t_ms": stamp_ms(now), "x_mm": int(round(pose[0] * 1000)),
            "y_mm": int(round(pose[1] * 1000)), "theta_mrad": int(round(th * 1000)),
            "v_mm_s": v, "w_mrad_s": int(round(math.radians(w) * 1000)),
            "path_id": self.path_id, "waypoint": 0, "flags": self.flags()})  # fmt: skip

    def next_deadline(self):
        """When tick() must run next (the supervisor's timeouts, the pose report, the follower).

        Asked on every pass of the main loop: it allocates no list."""
        best = self._next_pose if self.fusion.pose is not None else None
        t = self.sup.next_deadline()
        if t is not None and (best is None or t < best):
            best = t
        if self.follower.has_path and self._now is not None:
            t = self._now + CONTROL_PERIOD_S
            if best is None or t < best:
                best = t
        return best

    # -- what `status` shows -----------------------------------------------------------------
    def status(self, now):
        """One flat table for `nightstand robot status` (plain values a person reads)."""
        fix = self.last_fix
        pose = self.fusion.pose
        why = self.sup.reason
        fwhy = self.follower.reason
        out = {
            "safety": self.sup.state_name + (" (%s)" % why if why else ""),
            "follower": self.follower.state + (" (%s)" % fwhy if fwhy else ""),
            "path_id": self.path_id,
            "speed_limit": "%.2f m/s (%s)" % (self.limit, self.gov.reason),
            "pose": "none yet" if pose is None else "(%.2f, %.2f) m, %.0f deg"
            % (pose[0], pose[1], math.degrees(pose[2])),
            "last_fix": "none yet" if fix is None else "%.1f s ago at (%.2f, %.2f) m: %s"
            % (now - fix[0], fix[1], fix[2], fix[4]),
            "room_mission": "not heard" if self.mission is None
            else M.enum_name("MissionState", self.mission),
        }  # fmt: skip
        t = self.last_trip
        if t is not None:
            out["last_trip"] = "%.2f m in %.1f s, average %.2f m/s (%s)" % (
                t["distance_m"], t["duration_s"], t["avg_speed_mps"], t["end"])  # fmt: skip
        return out

"""The robot gateway's safety rules for the base, sans-I/O (MicroPython-compatible).

Two pieces, both pure (every input carries its time; nothing reads a clock or a port):

SpeedGovernor: the speed limit for where the robot is, given where the person is.

    gov = SpeedGovernor(max_speed=0.6, bedside=(x0, y0, x1, y1))
    gov.set_person(x, y, t)           # the room's latest estimate of the person (t: when seen)
    limit = gov.limit(now, x, y)      # m/s for a robot at (x, y) now; gov.reason says why

Within `near_m` (1 m) of the person the limit is `near_speed` (0.3 m/s); from `near_m + ramp_m`
on it is `max_speed`; in between it rises smoothly (smoothstep: no step in the limit, none in its
slope).  A person position older than `person_max_age_s`, never given, or not finite is unknown:
the person is then assumed to be anywhere in the `bedside` region (where a frail person at night
most likely is), the distance is measured to that region, and the limit never exceeds
`blind_speed`.  Without a bedside region an unknown person means `near_speed` everywhere.  An
unknown robot position (x or y None) means `near_speed`.

SafetySupervisor: may the base move at all, and when must it be told STOP.

    sup = SafetySupervisor(radio_timeout_s=0.4, fix_max_age_s=1.0)
    why = sup.handle(RadioHeard(now))  # any authenticated frame from the room
    why = sup.handle(Tick(now))        # at least at sup.next_deadline()
    if why is not None: base.halt()    # STOP now; `why` is the reason (a short word)
    sup.may_drive, sup.state, sup.reason

One state variable (`state`, one of the constants below) and typed events.  `handle()` returns
the reason when the base must be stopped *now* (on entering a non-driving state, and on every STOP
command), else None.  It stops on: radio silence > radio_timeout_s ("radio_silent"), a pose fix
older than fix_max_age_s ("fix_stale") or none yet ("no_fix"), a STOP command ("stop_command" or
the command's own reason), shutdown ("shutdown:<why>"), and before every (re)connect of the base
("reconnect").  DRIVING needs: connected, a GO since the last STOP/(re)connect, radio heard within
radio_timeout_s, a pose fix within fix_max_age_s.  HOLDING (GO given, a condition missing) goes
back to DRIVING by itself when the condition returns (the radio cut mid-drive: the trip resumes);
STOPPED needs a new GO; a base (re)connect drops the GO (a command from before the base's restart
is never carried out); SHUTDOWN is final.
Bad events raise SafetyError, whose `reason` says which rule they broke.
"""

from .angles import finite
from .compat import const

INIT = const(0)  # base not connected yet
CONNECTING = const(1)  # base (re)connecting: stopped before it began
STOPPED = const(2)  # connected, no GO: the base stays still
HOLDING = const(3)  # GO given, but radio or pose fix is missing: stopped, resumes by itself
DRIVING = const(4)  # the follower's commands go to the base (under the speed limit)
SHUTDOWN = const(5)  # final: stopped for good

STATE_NAMES = ("init", "connecting", "stopped", "holding", "driving", "shutdown")

# Small time slop between clocks of one machine (a fix stamped by the room's clock).
_MAX_LEAD_S = 0.3


class SafetyError(ValueError):
    """An event the supervisor cannot take; `reason` is a short word for logs and tests."""

    def __init__(self, reason, message):
        super().__init__("%s: %s" % (reason, message))
        self.reason = reason


def _time(value, what):
    if not finite(value):
        raise SafetyError("bad_time", "%s = %r: must be a finite number of seconds" % (what, value))
    return value


# -- events (typed: the supervisor dispatches on the class) ---------------------------------------
class Tick:
    """Time passes: check the timeouts."""

    def __init__(self, now):
        self.now = _time(now, "Tick.now")


class RadioHeard:
    """An authenticated, fresh frame from the room arrived at `now` (the radio checked it)."""

    def __init__(self, now):
        self.now = _time(now, "RadioHeard.now")


class PoseFix:
    """A pose fix taken at `t` (image time) was accepted by the fusion at `now`."""

    def __init__(self, now, t):
        self.now = _time(now, "PoseFix.now")
        self.t = _time(t, "PoseFix.t")


class Go:
    """The room's command to follow the current path."""

    def __init__(self, now):
        self.now = _time(now, "Go.now")


class Stop:
    """A STOP command (from the room, the person's nunchuck, the gateway itself)."""

    def __init__(self, now, reason="stop_command"):
        self.now = _time(now, "Stop.now")
        self.reason = reason


class Connecting:
    """The base is about to be (re)connected (its port (re)opened, a new handshake)."""

    def __init__(self, now):
        self.now = _time(now, "Connecting.now")


class Connected:
    """The base's handshake completed; SIPs are flowing."""

    def __init__(self, now):
        self.now = _time(now, "Connected.now")


class Shutdown:
    """The gateway is going away (SIGINT, SIGTERM, an exception): `why` says which."""

    def __init__(self, now, why="exit"):
        self.now = _time(now, "Shutdown.now")
        self.why = why


_EVENTS = (Tick, RadioHeard, PoseFix, Go, Stop, Connecting, Connected, Shutdown)


class SafetySupervisor:
    """Decides when the base may move; see the module docstring."""

    def __init__(self, radio_timeout_s=0.4, fix_max_age_s=1.0):
        for name, value in (("radio_timeout_s", radio_timeout_s), ("fix_max_age_s", fix_max_age_s)):
            if not finite(value) or value <= 0:
                raise SafetyError("bad_config", "%s = %r: must be a number > 0" % (name, value))
        self.radio_timeout_s = radio_timeout_s
        self.fix_max_age_s = fix_max_age_s
        self.state = INIT
        self.reason = "not_connected"
        self.stops = 0  # STOPs commanded so far
        self._radio_t = None  # when the room was last heard
        self._fix_t = None  # image time of the newest accepted fix
        self._now = None

    @property
    def state_name(self):
        return STATE_NAMES[self.state]

    @property
    def may_drive(self):
        return self.state == DRIVING

    def next_deadline(self):
        """When a Tick can next change something (None: only an event can)."""
        if self.state != DRIVING:
            return None
        return min(self._radio_t + self.radio_timeout_s, self._fix_t + self.fix_max_age_s)

    # -- the one entry point ------------------------------------------------------------------
    def handle(self, ev):
        """Take one event; return the reason if the base must be stopped now, else None."""
        cls = ev.__class__
        if cls not in _EVENTS:
            raise SafetyError("unknown_event", "%r is not a safety event" % (ev,))
        now = ev.now
        if self._now is not None and now < self._now - 1e-6:
            raise SafetyError(
                "time_backwards", "event at %.6f after one at %.6f: use one monotonic clock"
                % (now, self._now)
            )  # fmt: skip
        self._now = now
        if self.state == SHUTDOWN:
            return None  # already stopped for good; nothing moves again
        if cls is Tick:
            return self._check(now)
        if cls is RadioHeard:
            self._radio_t = now
            return self._check(now)
        if cls is PoseFix:
            if ev.t > now + _MAX_LEAD_S:
                raise SafetyError(
                    "fix_in_future", "fix taken at %.3f, now %.3f: clocks disagree" % (ev.t, now)
                )
            if self._fix_t is None or ev.t > self._fix_t:
                self._fix_t = ev.t  # an older fix arriving late says nothing newer
            return self._check(now)
        if cls is Go:
            if self.state in (INIT, CONNECTING):
                return None  # nothing to drive yet: a GO before the base is up is not kept
            if self.state == STOPPED:
                self.state = HOLDING
            return self._check(now)
        if cls is Stop:
            self.state = STOPPED if self.state not in (INIT, CONNECTING) else self.state
            return self._stop(ev.reason)
        if cls is Connecting:
            self.state = CONNECTING
            return self._stop("reconnect")
        if cls is Connected:
            if self.state == CONNECTING or self.state == INIT:
                self.state = STOPPED
                self.reason = "no_go"
            return self._check(now)
        # Shutdown (the only class left)
        self.state = SHUTDOWN
        return self._stop("shutdown:%s" % ev.why)

    # -- internals ----------------------------------------------------------------------------
    def _stop(self, reason):
        self.reason = reason
        self.stops += 1
        return reason

    def _doubt(self, now):
        """Why driving is not allowed now (None: it is)."""
        if self._radio_t is None or now - self._radio_t > self.radio_timeout_s:
            return "radio_silent"
        if self._fix_t is None:
            return "no_fix"
        if now - self._fix_t > self.fix_max_age_s:
            return "fix_stale"
        return None

    def _check(self, now):
        state = self.state
        if state != DRIVING and state != HOLDING:
            return None
        doubt = self._doubt(now)
        if doubt is None:
            if state == HOLDING:
                self.state = DRIVING
                self.reason = ""
            return None
        if state == DRIVING:
            self.state = HOLDING
            return self._stop(doubt)
        self.reason = doubt
        return None


# -- the speed limit ------------------------------------------------------------------------------
def _smoothstep(f):
    if f <= 0.0:
        return 0.0
    if f >= 1.0:
        return 1.0
    return f * f * (3.0 - 2.0 * f)


class SpeedGovernor:
    """The speed limit near the person; see the module docstring."""

    def __init__(
        self,
        max_speed=0.6,
        near_speed=0.3,
        near_m=1.0,
        ramp_m=0.5,
        person_max_age_s=1.0,
        bedside=None,
        blind_speed=None,
    ):
        for name, value in (
            ("max_speed", max_speed),
            ("near_speed", near_speed),
            ("near_m", near_m),
            ("ramp_m", ramp_m),
            ("person_max_age_s", person_max_age_s),
        ):
            if not finite(value) or value <= 0:
                raise SafetyError("bad_config", "%s = %r: must be a number > 0" % (name, value))
        if near_speed > max_speed:
            raise SafetyError(
                "bad_config",
                "near_speed = %r > max_speed = %r: the limit near the person must be the lower"
                % (near_speed, max_speed),
            )
        if blind_speed is None:
            blind_speed = (near_speed + max_speed) / 2.0
        if not finite(blind_speed) or not near_speed <= blind_speed <= max_speed:
            raise SafetyError(
                "bad_config",
                "blind_speed = %r: must be in near_speed..max_speed (%r..%r)"
                % (blind_speed, near_speed, max_speed),
            )
        if bedside is not None:
            if len(bedside) != 4 or not all(finite(v) for v in bedside):
                raise SafetyError(
                    "bad_config", "bedside = %r: must be (x0, y0, x1, y1)" % (bedside,)
                )
            x0, y0, x1, y1 = bedside
            bedside = (min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))
        self.max_speed = max_speed
        self.near_speed = near_speed
        self.near_m = near_m
        self.ramp_m = ramp_m
        self.person_max_age_s = person_max_age_s
        self.blind_speed = blind_speed
        self.bedside = bedside
        self.reason = "person_unknown"
        self._px = 0.0
        self._py = 0.0
        self._pt = None  # None: no usable person position

    def set_person(self, x, y, t):
        """The person seen at (x, y) (room frame, m) at time t; not finite -> unknown."""
        if finite(x) and finite(y) and finite(t):
            if self._pt is None or t >= self._pt:
                self._px, self._py, self._pt = x, y, t
            return True
        self._pt = None
        return False

    def forget_person(self):
        self._pt = None

    def _ramp(self, d):
        f = _smoothstep((d - self.near_m) / self.ramp_m)
        return self.near_speed + (self.max_speed - self.near_speed) * f

    def limit(self, now, x, y):
        """The speed limit (m/s) for a robot at (x, y) at time now; `reason` says which rule."""
        if x is None or y is None or not (finite(x) and finite(y)):
            self.reason = "robot_unknown"
            return self.near_speed
        pt = self._pt
        if pt is not None and -_MAX_LEAD_S <= now - pt <= self.person_max_age_s:
            dx = x - self._px
            dy = y - self._py
            v = self._ramp((dx * dx + dy * dy) ** 0.5)
            self.reason = "near_person" if v <= self.near_speed else "person_seen"
            return v
        why = "person_unknown" if pt is None else "person_stale"
        b = self.bedside
        if b is None:
            self.reason = why
            return self.near_speed
        # Distance to the bedside rectangle (0 inside it).
        dx = b[0] - x if x < b[0] else (x - b[2] if x > b[2] else 0.0)
        dy = b[1] - y if y < b[1] else (y - b[3] if y > b[3] else 0.0)
        v = self._ramp((dx * dx + dy * dy) ** 0.5)
        self.reason = why + ("_near_bed" if v <= self.near_speed else "")
        return v if v < self.blind_speed else self.blind_speed

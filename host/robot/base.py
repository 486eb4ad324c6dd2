"""Sans-I/O P2OS client session for the Pioneer P3-AT base (MicroPython-compatible).

Bytes are built and parsed only by protocol.wire.p2os.  The session never reads a clock or a port:

    session = BaseSession(max_v_mm_s=300, max_w_deg_s=60)
    session.feed(bytes_read, now)        # whatever arrived from the robot (any chunking)
    port.write(session.poll(now))        # call often (every <= 50 ms): what to send now
    for ev in session.events():          # Connected, Odometry, Lost, HandshakeTimeout, ...
    session.set_velocity(v_mm_s, w_deg_s)
    port.write(session.close(now))       # STOP then CLOSE

One state variable, `state`, moved only through TRANSITIONS (by `_go`):

    START --begin--> SYNC0 --echo--> SYNC1 --echo--> SYNC2 --echo--> OPENING --sip--> READY
    SYNC0 | SYNC1 | SYNC2 | OPENING --timeout--> SYNC0   (a new attempt; HandshakeTimeout)
    READY --silent--> SYNC0                              (no SIP for lost_after_s; Lost)
    any but CLOSED --close--> CLOSED                     (final)

Whether a handshake is the first one or a reconnect is data (`stats.lost`), not a state.
Each handshake attempt starts with CLOSE then SYNC0: a robot still open from an earlier host (one
that died without CLOSE) ignores a bare SYNC0 - its bytes are a PULSE then - so CLOSE puts it back
to waiting for SYNC0 first; a robot already waiting takes CLOSE as an out-of-order SYNC2 and stays
there.  Each step waits `sync_timeout_s` for its echo, the OPEN waits `open_timeout_s` for the first
SIP; a timeout starts a new attempt (forever: a gateway keeps trying and says so in its events).
Right after the SYNC2 reply the session sends OPEN, STOP, ENABLE 1 (and SETA -decel_mm_s2 and
SETRA +turn_accel_deg_s2 when given): the robot's watchdog resumes the *old* setpoints with the
first command after a reconnect, so the STOP must come first.  halt() sends STOP at once (the
safety supervisor's stops).

Velocity: set_velocity() clamps to the configured limits and rounds to the protocol's units
(mm/s, deg/s); VEL / RVEL go out when the rounded value changes.  Keep-alive: when nothing was sent
for `keepalive_s` (0.5 s, well inside the robot's 2 s watchdog) the setpoint is sent again while it
is non-zero or changed within the last `confirm_s` (P2OS has no acknowledgement: repeating a stop
covers a corrupted packet), otherwise a PULSE.  Losing the robot forgets the setpoint (zero): after
a reconnect nothing moves until the caller commands again.

Events (`events()` returns and clears them, oldest first; told apart with isinstance):
  Connected(identity)                  the SYNC2 reply's {"name", "class", "subclass"}
  Odometry                             one per SIP
  Lost(silent_s)                       no SIP for lost_after_s while READY (a new attempt begins)
  HandshakeTimeout(step, attempt)      a handshake step got no answer in time
  MotorsDisabled()                     the SIP says the motors went off while READY
Odometry (one per SIP): t (the SIP's time: `now` of the feed() that completed it, less its
transmission time at `baud`), x_mm, y_mm (unwrapped across the 15-bit counters), theta (rad,
unwrapped across 0..4095, counter-clockwise), v_mm_s, w_rad_s, battery_v, stall_left, stall_right,
motors_enabled, moving.  The unwrapping continues across reconnects (the robot keeps counting).
Errors: BaseError, whose `reason` is a short word (bad_argument, bad_transition).
"""

import math

from protocol.wire import p2os
from protocol.wire.stats import Counters

_INF = float("inf")
# Built once: the keep-alive and the stops go out often and must not allocate each time.
_PULSE = p2os.pulse()
_STOP = p2os.stop()
_CLOSE = p2os.close()
_SYNC0 = p2os.sync0()
_NOTHING = ()

# -- states (the one state variable's values) -----------------------------------------------------
START = "start"  # made, not polled yet: the first poll() begins the first attempt
SYNC0 = "sync0"  # CLOSE + SYNC0 sent: waiting for its echo
SYNC1 = "sync1"  # SYNC1 sent: waiting for its echo
SYNC2 = "sync2"  # SYNC2 sent: waiting for the reply with the robot's name
OPENING = "opening"  # OPEN, STOP, ENABLE sent: waiting for the first SIP
READY = "ready"  # SIPs flowing: velocity commands go out
CLOSED = "closed"  # close() was called: final

HANDSHAKE = (SYNC0, SYNC1, SYNC2, OPENING)

# -- inputs ---------------------------------------------------------------------------------------
BEGIN = "begin"
ECHO = "echo"  # the expected answer to the current handshake step
SIP = "sip"  # the first SIP after OPEN
TIMEOUT = "timeout"
SILENT = "silent"
CLOSE = "close"

TRANSITIONS = {
    (START, BEGIN): SYNC0,
    (SYNC0, ECHO): SYNC1,
    (SYNC1, ECHO): SYNC2,
    (SYNC2, ECHO): OPENING,
    (OPENING, SIP): READY,
    (SYNC0, TIMEOUT): SYNC0,
    (SYNC1, TIMEOUT): SYNC0,
    (SYNC2, TIMEOUT): SYNC0,
    (OPENING, TIMEOUT): SYNC0,
    (READY, SILENT): SYNC0,
    (START, CLOSE): CLOSED,
    (SYNC0, CLOSE): CLOSED,
    (SYNC1, CLOSE): CLOSED,
    (SYNC2, CLOSE): CLOSED,
    (OPENING, CLOSE): CLOSED,
    (READY, CLOSE): CLOSED,
}

# The echo each handshake step waits for (P2OS packet names).
_ECHO = {SYNC0: "SYNC0", SYNC1: "SYNC1", SYNC2: "SYNC2"}


class BaseError(ValueError):
    """A bad argument to the base session, or a transition the table does not have; `reason` is
    a short word (the wire never raises: bad bytes are counted)."""

    def __init__(self, reason, message):
        super().__init__(message)
        self.reason = reason


# -- events ---------------------------------------------------------------------------------------
class Connected:
    """The handshake completed (the first SIP after OPEN): `identity` is the SYNC2 reply's
    {"name", "class", "subclass"}."""

    def __init__(self, identity):
        self.identity = identity

    def __repr__(self):
        return "Connected(%r)" % (self.identity,)


class Lost:
    """No SIP for `silent_s` while READY: the setpoint is forgotten, a new attempt begins."""

    def __init__(self, silent_s):
        self.silent_s = silent_s

    def __repr__(self):
        return "Lost(silent %.3f s)" % self.silent_s


class HandshakeTimeout:
    """Handshake `step` (sync0, sync1, sync2, opening) got no answer in attempt `attempt`."""

    def __init__(self, step, attempt):
        self.step = step
        self.attempt = attempt

    def __repr__(self):
        return "HandshakeTimeout(%s, attempt %d)" % (self.step, self.attempt)


class MotorsDisabled:
    """A SIP says the motors went off while they were on (the robot's motor switch, an e-stop)."""

    def __repr__(self):
        return "MotorsDisabled()"


class BaseStats(Counters):
    NAMES = ("sips", "connects", "lost", "handshake_timeouts", "bytes_in", "bytes_out")

    def __init__(self):
        Counters.__init__(self, self.NAMES)


class Odometry:
    """One SIP's odometry, in the robot's odometry frame (see the module docstring)."""

    def __init__(
        self,
        t,
        x_mm,
        y_mm,
        theta,
        v_mm_s,
        w_rad_s,
        battery_v,
        stall_left,
        stall_right,
        motors_enabled,
        moving,
    ):
        self.t = t
        self.x_mm = x_mm
        self.y_mm = y_mm
        self.theta = theta
        self.v_mm_s = v_mm_s
        self.w_rad_s = w_rad_s
        self.battery_v = battery_v
        self.stall_left = stall_left
        self.stall_right = stall_right
        self.motors_enabled = motors_enabled
        self.moving = moving

    @property
    def pose_m(self):
        """(x m, y m, theta rad): what PoseFusion.add_odometry takes."""
        return (self.x_mm / 1000.0, self.y_mm / 1000.0, self.theta)

    def as_dict(self):
        return {
            "t": self.t,
            "x_mm": self.x_mm,
            "y_mm": self.y_mm,
            "theta": self.theta,
            "v_mm_s": self.v_mm_s,
            "w_rad_s": self.w_rad_s,
            "battery_v": self.battery_v,
            "stall_left": self.stall_left,
            "stall_right": self.stall_right,
            "motors_enabled": self.motors_enabled,
            "moving": self.moving,
        }

    def __repr__(self):
        return "Odometry(t=%.3f, x_mm=%d, y_mm=%d, theta=%.4f)" % (
            self.t,
            self.x_mm,
            self.y_mm,
            self.theta,
        )


def _wrap_delta(new, old, modulus):
    """The signed step from old to new on a counter that wraps at modulus (shortest way)."""
    d = (new - old) % modulus
    if d >= modulus // 2:
        d -= modulus
    return d


def _signed15(raw):
    return raw - 0x8000 if raw >= 0x4000 else raw


def _number(what, value):
    if not isinstance(value, (int, float)) or value != value:  # value != value: NaN
        raise BaseError("bad_argument", "%s must be a finite number, not %r" % (what, value))
    return value


class BaseSession:
    """The P2OS client state machine; see the module docstring for the protocol it follows."""

    def __init__(
        self,
        max_v_mm_s=300,
        max_w_deg_s=60,
        baud=9600,
        sync_timeout_s=0.5,
        open_timeout_s=1.0,
        lost_after_s=0.5,
        keepalive_s=0.5,
        confirm_s=2.0,
        enable_motors=True,
        decel_mm_s2=None,
        turn_accel_deg_s2=None,
    ):
        if max_v_mm_s <= 0 or max_v_mm_s > p2os.MAX_INT_ARG:
            raise BaseError(
                "bad_argument", "max_v_mm_s = %s: must be in 1..%d" % (max_v_mm_s, p2os.MAX_INT_ARG)
            )
        if max_w_deg_s <= 0 or max_w_deg_s > 360:
            raise BaseError("bad_argument", "max_w_deg_s = %s: must be in 1..360" % (max_w_deg_s,))
        # The robot stops on its own after ~2 s without a command; a keep-alive slower than
        # that would make it stutter.
        if not 0 < keepalive_s < 2.0:
            raise BaseError(
                "bad_argument",
                "keepalive_s = %s: must be > 0 and < 2 s (the watchdog)" % (keepalive_s,),
            )
        # SETA -decel after OPEN: how hard the robot brakes on STOP / a zero setpoint (None:
        # the robot's own setting).  The follower ramps its own commands, so this bounds only
        # the stops the host did not ramp: the safety stops.
        if decel_mm_s2 is not None and not 50 <= _number("decel_mm_s2", decel_mm_s2) <= 2000:
            raise BaseError(
                "bad_argument", "decel_mm_s2 = %s: must be in 50..2000 (or None)" % (decel_mm_s2,)
            )
        # SETRA +accel after OPEN: how fast the robot speeds up a turn (None: its own setting,
        # 100 deg/s^2 on a P3-AT; its firmware's top is 300).  Slowing a turn keeps the robot's.
        if (
            turn_accel_deg_s2 is not None
            and not 50 <= _number("turn_accel_deg_s2", turn_accel_deg_s2) <= 300
        ):
            raise BaseError(
                "bad_argument",
                "turn_accel_deg_s2 = %s: must be in 50..300 (or None)" % (turn_accel_deg_s2,),
            )
        self.decel_mm_s2 = decel_mm_s2
        self.turn_accel_deg_s2 = turn_accel_deg_s2
        self.max_v_mm_s = max_v_mm_s
        self.max_w_deg_s = max_w_deg_s
        self.baud = baud
        self.sync_timeout_s = sync_timeout_s
        self.open_timeout_s = open_timeout_s
        self.lost_after_s = lost_after_s
        self.keepalive_s = keepalive_s
        self.confirm_s = confirm_s
        self.enable_on_connect = enable_motors
        self.identity = None  # {"name", "class", "subclass"} from the SYNC2 reply
        self.odometry = None  # the latest Odometry
        self.stats = BaseStats()
        self._decoder = p2os.P2OSDecoder("server")
        self._events = []
        self._out = bytearray()
        self.state = START
        self._deadline = _INF
        self._attempt = 0
        self._last_sip = None  # time of the last SIP (feed's now)
        self._last_tx = -_INF
        self._raw = None  # (xpos, ypos, thpos) of the last SIP
        self._x = 0
        self._y = 0
        self._th = 0  # unwrapped angle units
        self._want = (0, 0)  # (mm/s, deg/s) the caller asked for, clamped and rounded
        self._sent = None  # what the robot was last told
        self._changed_at = -_INF
        self._motors = None

    # -- public -------------------------------------------------------------------------------
    @property
    def ready(self):
        return self.state == READY

    @property
    def velocity(self):
        """The (mm/s, deg/s) setpoint, after clamping and rounding."""
        return self._want

    def events(self):
        """What happened since the last call, oldest first (nothing allocated when empty)."""
        out = self._events
        if not out:
            return _NOTHING
        self._events = []
        return out

    def set_velocity(self, v_mm_s, w_deg_s):
        """Ask for a translational (mm/s) and rotational (deg/s, counter-clockwise) velocity.

        Clamped to +-max_v_mm_s / +-max_w_deg_s.  Ignored (kept at zero) unless ready: a command
        must never be replayed onto a robot that reconnects later.
        """
        v = _number("v_mm_s", v_mm_s)
        w = _number("w_deg_s", w_deg_s)
        v = int(round(max(-self.max_v_mm_s, min(self.max_v_mm_s, v))))
        w = int(round(max(-self.max_w_deg_s, min(self.max_w_deg_s, w))))
        if self.state != READY:
            return
        self._want = (v, w)

    def stop(self):
        """Zero velocity (sent at the next poll)."""
        self._want = (0, 0)

    def halt(self):
        """Stop now: P2OS STOP at the next poll, then VEL 0 / RVEL 0, repeated for confirm_s.

        STOP brakes at the robot's own deceleration whatever the setpoints were; the explicit
        zeros after it keep a later keep-alive from resuming an old speed.  Queued only while
        ready (otherwise the handshake's own STOP comes first, and nothing was moving).
        """
        self._want = (0, 0)
        if self.state == READY:
            self._send(_STOP)
            self._sent = None  # the next _drive sends VEL 0 and RVEL 0 explicitly

    def feed(self, data, now):
        """Bytes from the robot, any chunking.  Returns None; see events()."""
        if self.state == CLOSED or not data:
            return
        self.stats.bytes_in += len(data)
        for pkt in self._decoder.feed(data):
            self._packet(pkt, now)

    def poll(self, now):
        """Run the timers; return the bytes to write to the robot now (often b"")."""
        if self.state != CLOSED:
            self._timers(now)
        if not self._out:
            return b""  # the usual case: no allocation
        out = bytes(self._out)
        self._out = bytearray()
        self._last_tx = now
        self.stats.bytes_out += len(out)
        return out

    def close(self, now):
        """Stop the robot and close the connection: returns STOP + CLOSE (and anything queued)."""
        if self.state != CLOSED:
            self._send(_STOP)
            self._send(_CLOSE)
            self._go(CLOSE)
            self._want = (0, 0)
        return self.poll(now)

    @property
    def decoder_stats(self):
        return self._decoder.stats.as_dict()

    # -- the machine --------------------------------------------------------------------------
    def _go(self, what):
        new = TRANSITIONS.get((self.state, what))
        if new is None:
            raise BaseError("bad_transition", "base session: %s is not possible in %s"
                            % (what, self.state))  # fmt: skip
        self.state = new

    # -- internals ------------------------------------------------------------------------------
    def _send(self, packet):
        self._out += packet

    def _start_attempt(self, now, what):
        self._go(what)
        self._attempt += 1
        self._decoder.discard()  # a half packet from before means nothing
        self._send(_CLOSE)
        self._send(_SYNC0)
        self._deadline = now + self.sync_timeout_s

    def _timers(self, now):
        state = self.state
        if state == READY:
            if now - self._last_sip > self.lost_after_s:
                self.stats.lost += 1
                self._events.append(Lost(now - self._last_sip))
                self._want = (0, 0)
                self._sent = None
                self._attempt = 0
                self._start_attempt(now, SILENT)
                return
            self._drive(now)
            return
        if state == START:
            self._start_attempt(now, BEGIN)
            return
        if now >= self._deadline:
            self.stats.handshake_timeouts += 1
            self._events.append(HandshakeTimeout(state, self._attempt))
            self._start_attempt(now, TIMEOUT)

    def _drive(self, now):
        want = self._want
        sent = self._sent
        if sent is None or want != sent:
            if sent is None or want[0] != sent[0]:
                self._send(p2os.vel(want[0]))
            if sent is None or want[1] != sent[1]:
                self._send(p2os.rvel(want[1]))
            self._sent = want
            self._changed_at = now
        elif now - self._last_tx >= self.keepalive_s:
            if want != (0, 0) or now - self._changed_at < self.confirm_s:
                self._send(p2os.vel(want[0]))
                self._send(p2os.rvel(want[1]))
            else:
                self._send(_PULSE)

    def _packet(self, pkt, now):
        state = self.state
        name = pkt.name
        if state == READY:
            if name == "SIP":
                self._sip(pkt.fields, len(pkt.raw), now)
            return
        if state == OPENING:
            if name == "SIP":
                self._go(SIP)
                self._want = (0, 0)
                self._sent = None  # the first _drive sends VEL 0 / RVEL 0 explicitly
                self.stats.connects += 1
                self._events.append(Connected(dict(self.identity)))
                self._sip(pkt.fields, len(pkt.raw), now)
            return
        # Anything but the expected echo (SIPs of a robot that has not yet taken our CLOSE,
        # duplicate echoes of a retry) is ignored: only it moves the handshake on.
        if name != _ECHO.get(state):
            return
        if state == SYNC0:
            self._send(p2os.sync1())
            self._deadline = now + self.sync_timeout_s
        elif state == SYNC1:
            self._send(p2os.sync2())
            self._deadline = now + self.sync_timeout_s
        else:  # SYNC2: the reply names the robot
            f = pkt.fields
            self.identity = {
                "name": f.get("name", ""),
                "class": f.get("class", ""),
                "subclass": f.get("subclass", ""),
            }
            self._send(p2os.open_())
            self._send(_STOP)
            if self.enable_on_connect:
                self._send(p2os.enable(1))
            if self.decel_mm_s2 is not None:
                self._send(p2os.command(p2os.SETA, -int(self.decel_mm_s2)))
            if self.turn_accel_deg_s2 is not None:
                self._send(p2os.command(p2os.SETRA, int(self.turn_accel_deg_s2)))
            self._deadline = now + self.open_timeout_s
        self._go(ECHO)

    def _sip(self, f, nbytes, now):
        self.stats.sips += 1
        t = now - (nbytes * 10.0 / self.baud if self.baud else 0.0)
        raw = (f["xpos"], f["ypos"], f["thpos"] % 4096)
        prev_t = self.odometry.t if self.odometry is not None else None
        if self._raw is None:
            self._x = _signed15(raw[0])
            self._y = _signed15(raw[1])
            self._th = raw[2] - 4096 if raw[2] >= 2048 else raw[2]
            dth = 0
        else:
            self._x += _wrap_delta(raw[0], self._raw[0], 0x8000)
            self._y += _wrap_delta(raw[1], self._raw[1], 0x8000)
            dth = _wrap_delta(raw[2], self._raw[2], 4096)
            self._th += dth
        self._raw = raw
        if "rotvel" in f:
            w = math.radians(f["rotvel"] / 10.0)
        elif prev_t is not None and t > prev_t:
            w = dth * p2os.ANGLE_UNIT_RAD / (t - prev_t)
        else:
            w = 0.0
        battery = f["battery_x10"] if "battery_x10" in f else f["battery"]
        stall = f["stall_bumpers"]
        motors = bool(f["flags"] & p2os.FLAG_MOTORS_ENABLED)
        if self._motors and not motors:
            self._events.append(MotorsDisabled())
        self._motors = motors
        odo = Odometry(
            t,
            self._x,
            self._y,
            self._th * p2os.ANGLE_UNIT_RAD,
            (f["lvel"] + f["rvel"]) / 2.0,
            w,
            battery / 10.0,
            bool(stall & p2os.STALL_LEFT),
            bool(stall & p2os.STALL_RIGHT),
            motors,
            f["type"] == p2os.SIP_MOVING,
        )
        self.odometry = odo
        self._last_sip = now
        self._events.append(odo)

"""The emulated Pioneer P3-AT: an ARCOS/P2OS server on a pseudo-terminal, driving RobotBase.

A gateway opens `path` with pyserial (9600 8N1 like the real robot's first contact) and speaks
P2OS to it exactly as to the robot.  Packets are built and parsed with protocol.wire.p2os.  One
thread owns the pty: it reads commands, steps the kinematics at 100 Hz and sends a SIP every 100 ms,
all on absolute deadlines (no drift from sleep accumulation).

Connection states (what the real firmware does, as ARIA and MobileSim's emulation expect):
  wait_sync0 -> wait_sync1 -> wait_sync2 -> connected -> open (SIPs every 100 ms)
- SYNC0/1/2 are each echoed; SYNC2 is answered with name, class "Pioneer", subclass "p3at".
  Any other packet in the handshake, or a SYNC out of order, restarts it (ARCOS's documented
  behaviour: MobileSim's RESTART_ON_SYNC_ERROR); an out-of-order SYNC0 is taken as the new start and
  echoed.  Bytes that do not form a packet are dropped and counted (decoder stats).
- After the handshake the same bytes mean PULSE (0), OPEN (1), CLOSE (2): a host that restarts
  without CLOSE and sends SYNC0 to a connected robot gets no echo, only SIPs (if open) - ARIA then
  sends CLOSE and starts again.  OPEN starts the SIPs; commands are accepted from SYNC2 on.
- CLOSE stops the SIPs, stops the robot, disables the motors, and waits for SYNC0 again.
- Losing the serial link (PtyPort disconnect, scheduled or by `disconnect()`) also drops back to
  wait_sync0, but like an unplugged cable it does not touch the motors: the watchdog stops the
  robot, and the old setpoints come back with the first command after the new handshake.

Motors are disabled at power-up (the real robot needs the MOTORS button or ENABLE 1).  VEL, RVEL,
VEL2 and ROTATE received while they are disabled are ignored (not stored: nothing jumps when the
motors come on).  ENABLE 0 stops hard and forgets the setpoints; so does ESTOP, which we model,
as the brief asks, as also disabling the motors (a host must ENABLE 1 again).  STOP sets the
setpoints to zero and slows at the normal deceleration; the motors stay enabled.

Watchdog (ARCOS's WatchdogTime, 2 s by default, `watchdog_s`, 0 = off): when no command at all
has arrived for that long the robot stops as if its setpoints were zero, but remembers them.  The
first command afterwards (even a PULSE) clears it and the robot *resumes the old setpoints*
(reference/hardware.md) - which is why a host sends an explicit stop on (re)connect and on exit.
The handshake's SYNC packets do not count as commands.

SIP fields: xpos/ypos mm (15 bits, wrapping) and thpos (0..4095, 2*pi/4096 rad) from the drifting
odometry; lvel/rvel the encoder-measured wheel speeds (mm/s); battery 0.1 V; STALL bits from the
kinematics; control = thpos; flags bit 0 = motors enabled; type 0x33 while a wheel turns, else
0x32; rotvel (0.1 deg/s) in the standard optional fields.  Bumpers, sonar and compass: none.

Not emulated (accepted, recorded, otherwise ignored): MOVE, HEAD, DHEAD, HOSTBAUD, SONAR, CONFIG,
ENCODER, IOREQUEST and the rest.
"""

from __future__ import annotations

import math
import select
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from protocol.wire import p2os

from .faults import LinkFaults
from .pty_port import PtyPort
from .robot_base import BaseParams, Pose, RobotBase

STATES = ("wait_sync0", "wait_sync1", "wait_sync2", "connected", "open")
_MOTION = (p2os.VEL, p2os.RVEL, p2os.ROTATE, p2os.VEL2)


class PioneerEmulator:
    """An emulated P3-AT behind `path`.  start() / stop(); every accessor is thread-safe."""

    def __init__(
        self,
        path: str,
        *,
        baud: int = 9600,
        faults: LinkFaults | None = None,
        seed: int = 0,
        params: BaseParams | None = None,
        pose: Pose | None = None,
        collides: Callable[[Pose], bool] | None = None,
        name: str = "Nightstand",
        subclass: str = "p3at",
        watchdog_s: float = 2.0,
        sip_period_s: float = 0.1,
        step_hz: float = 100.0,
    ) -> None:
        self.path = path
        self.name = name
        self.robot_class = "Pioneer"
        self.subclass = subclass
        self.watchdog_s = watchdog_s
        self.sip_period_s = sip_period_s
        self.step_s = 1.0 / step_hz
        self._baud = baud
        self._faults = faults
        self._seed = seed
        self._lock = threading.RLock()
        self.base = RobotBase(params, pose, seed=seed, collides=collides)
        self._port: PtyPort | None = None
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._disconnect_for: float | None = None
        self._decoder = p2os.P2OSDecoder("client")
        self._state = "wait_sync0"
        self._connects_seen = 0
        self._last_command = time.monotonic()
        self._watchdog_tripped = False
        self._watchdog_trips = 0
        self._sip_times: deque[float] = deque(maxlen=1000)
        self._sips_sent = 0
        self._sips_skipped = 0  # deadlines missed by more than a whole period
        self._sips_dropped = 0  # the host was not reading and the pty was full
        self._last_encoders = (0.0, 0.0, time.monotonic())  # for lvel / rvel over a SIP period
        self._commands: deque[tuple[float, str, dict]] = deque(maxlen=10000)
        self._counts: dict[str, int] = {}
        self._handshake_restarts = 0
        self._late_steps = 0
        self._error: BaseException | None = None

    # -- lifecycle ------------------------------------------------------------------------------
    def start(self) -> PioneerEmulator:
        if self._thread:
            raise RuntimeError("PioneerEmulator already started")
        self._port = PtyPort(self.path, self._baud, self._faults, self._seed)
        self._connects_seen = self._port.connects
        self._stopping.clear()
        self._thread = threading.Thread(target=self._run, name=f"pioneer:{self.path}", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the thread (joined) and remove the pty and its symlink."""
        self._stopping.set()
        if self._thread:
            self._thread.join(timeout)
            if self._thread.is_alive():
                raise RuntimeError(f"pioneer emulator thread did not stop within {timeout} s")
            self._thread = None
        if self._port:
            self._port.close()
            self._port = None

    def __enter__(self) -> PioneerEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def disconnect(self, for_s: float) -> None:
        """Unplug the serial cable now, plug it back in after for_s seconds (same path)."""
        with self._lock:
            self._disconnect_for = for_s

    # -- accessors (thread-safe) ------------------------------------------------------------------
    @property
    def state(self) -> str:
        with self._lock:
            return self._state

    def true_pose(self) -> Pose:
        with self._lock:
            return self.base.pose

    def set_true_pose(self, pose: Pose) -> None:
        """For the world model: put the robot somewhere (odometry does not notice)."""
        with self._lock:
            self.base.set_pose(pose)

    @contextmanager
    def locked(self) -> Iterator[RobotBase]:
        """The RobotBase with the emulator thread kept out, for a world model's compound updates."""
        with self._lock:
            yield self.base

    def set_collides(self, collides: Callable[[Pose], bool]) -> None:
        """For the world model: the hook that says whether a pose hits something."""
        with self._lock:
            self.base.collides = collides

    def odometry(self) -> Pose:
        with self._lock:
            return self.base.odometry

    def velocity(self) -> tuple[float, float]:
        """True (v m/s, w rad/s)."""
        with self._lock:
            return self.base.velocity

    @property
    def collisions(self) -> int:
        with self._lock:
            return self.base.collisions

    @property
    def stalled(self) -> bool:
        with self._lock:
            return self.base.stalled

    @property
    def motors_enabled(self) -> bool:
        with self._lock:
            return self.base.motors_enabled

    @property
    def watchdog_tripped(self) -> bool:
        with self._lock:
            return self._watchdog_tripped

    def truth(self) -> dict:
        """The base's ground truth for tests: true wheel speed (v m/s, w rad/s), the setpoint
        it carries out (what it was last told), braking at the emergency rate, motors, watchdog."""
        with self._lock:
            b = self.base
            v, w = b.velocity
            return {"v": v, "w": w, "speed": max(abs(b.vl), abs(b.vr)), "v_set": b._v_set,
                    "w_set": b._w_set, "emergency": b._emergency,
                    "motors_enabled": b.motors_enabled, "state": self._state,
                    "watchdog_tripped": self._watchdog_tripped,
                    "watchdog_trips": self._watchdog_trips}  # fmt: skip

    def commands(self) -> list[tuple[float, str, dict]]:
        """(monotonic time, name, fields) of every packet received, oldest first."""
        with self._lock:
            return list(self._commands)

    def command_counts(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counts)

    def sip_times(self) -> list[float]:
        """Monotonic times at which SIPs were handed to the port (the emulator's stamps)."""
        with self._lock:
            return list(self._sip_times)

    def stats(self) -> dict:
        with self._lock:
            return {
                "state": self._state,
                "sips_sent": self._sips_sent,
                "sips_skipped": self._sips_skipped,
                "sips_dropped": self._sips_dropped,
                "late_steps": self._late_steps,
                "handshake_restarts": self._handshake_restarts,
                "watchdog_trips": self._watchdog_trips,
                "collisions": self.base.collisions,
                "decoder": self._decoder.stats.as_dict(),
                "port": self._port.stats() if self._port else {},
                "error": repr(self._error) if self._error else None,
            }

    # -- the thread -----------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as e:  # surfaced by stats(); a test sees the robot go silent
            self._error = e
            raise

    def _loop(self) -> None:
        port = self._port
        assert port is not None
        now = time.monotonic()
        next_step = now + self.step_s
        next_sip = math.inf
        while not self._stopping.is_set():
            with self._lock:
                if self._disconnect_for is not None:
                    port.disconnect(self._disconnect_for)
                    self._disconnect_for = None
                next_sip = self._check_link(port, next_sip)
            now = time.monotonic()
            wake = min(next_step, next_sip, port.next_deadline(), now + 0.05)
            data = port.read(max(0.0, wake - now))
            now = time.monotonic()
            with self._lock:
                if data:
                    for pkt in self._decoder.feed(data):
                        next_sip = self._handle(pkt, now, port, next_sip)
                # Fixed steps keep simulated time equal to real time; after a long stall of
                # the process, catch up at most half a second and drop the rest.
                if now - next_step > 0.5:
                    self._late_steps += int((now - next_step) / self.step_s)
                    next_step = now
                while now >= next_step:
                    self.base.step(self.step_s)
                    next_step += self.step_s
                self._check_watchdog(now)
                if now >= next_sip:
                    self._send_sip(port, now)
                    next_sip += self.sip_period_s
                    if now - next_sip > self.sip_period_s:
                        missed = int((now - next_sip) / self.sip_period_s)
                        self._sips_skipped += missed
                        next_sip += missed * self.sip_period_s
            port.pump()

    def _check_link(self, port: PtyPort, next_sip: float) -> float:
        """A new pty (the cable came back) means a new host: it must handshake again."""
        if port.connects != self._connects_seen or not port.connected:
            self._connects_seen = port.connects
            if self._state != "wait_sync0":
                self._state = "wait_sync0"
            self._decoder = p2os.P2OSDecoder("client")
            return math.inf
        return next_sip

    def _check_watchdog(self, now: float) -> None:
        # P2OS's watchdog guards an open connection: before a client has opened the server (or
        # after CLOSE) there is no one whose silence would mean anything.
        if (
            self.watchdog_s
            and self._state == "open"
            and not self._watchdog_tripped
            and now - self._last_command > self.watchdog_s
        ):
            self._watchdog_tripped = True
            self._watchdog_trips += 1
            self.base.hold = True

    def _record(self, now: float, name: str, fields: dict) -> None:
        self._commands.append((now, name, dict(fields)))
        self._counts[name] = self._counts.get(name, 0) + 1

    # -- packets --------------------------------------------------------------------------------
    def _handle(self, pkt, now: float, port: PtyPort, next_sip: float) -> float:
        fields = pkt.fields
        cmd = fields["cmd"]
        bare = "arg" not in fields and "arg_str" not in fields
        if self._state in ("wait_sync0", "wait_sync1", "wait_sync2"):
            expect = STATES.index(self._state)
            self._record(now, f"SYNC{cmd}" if bare and cmd <= 2 else pkt.name, fields)
            if not (bare and cmd == expect):
                if expect:
                    self._handshake_restarts += 1
                self._state = "wait_sync0"
                if not (bare and cmd == p2os.SYNC0):
                    return next_sip
                expect = 0
            if expect == 2:
                port.write(p2os.encode_sync2_reply(self.name, self.robot_class, self.subclass))
                self._state = "connected"
            else:
                port.write(p2os.command(expect))
                self._state = STATES[expect + 1]
            return next_sip

        self._record(now, pkt.name, fields)
        self._last_command = now
        if self._watchdog_tripped:
            self._watchdog_tripped = False
            self.base.hold = False  # the old setpoints come back
        base = self.base
        arg = fields.get("arg", 0)
        if bare and cmd == p2os.OPEN:
            if self._state != "open":
                self._state = "open"
                return now  # the first SIP right away, then every period
        elif bare and cmd == p2os.CLOSE:
            base.stop()
            base.enable_motors(False)
            self._state = "wait_sync0"
            return math.inf
        elif cmd == p2os.ENABLE:
            base.enable_motors(arg != 0)
        elif cmd == p2os.VEL:
            base.set_velocity(v=arg / 1000.0)
        elif cmd in (p2os.RVEL, p2os.ROTATE):
            base.set_velocity(w=math.radians(arg))
        elif cmd == p2os.VEL2:
            left, right = p2os.vel2_split(arg)
            base.set_wheels(left / 1000.0, right / 1000.0)
        elif cmd == p2os.STOP:
            base.stop()
        elif cmd == p2os.ESTOP:
            base.enable_motors(False)
        elif cmd == p2os.SETO:
            base.reset_odometry()
        elif cmd == p2os.SETV:
            base.set_limits(vel_max=abs(arg) / 1000.0)
        elif cmd == p2os.SETRV:
            base.set_limits(rot_vel_max=math.radians(abs(arg)))
        elif cmd == p2os.SETA:
            key = "decel" if arg < 0 else "accel"
            if arg:
                base.set_limits(**{key: abs(arg) / 1000.0})
        elif cmd == p2os.SETRA:
            key = "rot_decel" if arg < 0 else "rot_accel"
            if arg:
                base.set_limits(**{key: math.radians(abs(arg))})
        return next_sip

    def _sip_fields(self, now: float) -> dict:
        b = self.base
        odo = b.odometry
        th = int(round(odo.theta / p2os.ANGLE_UNIT_RAD)) % 4096
        stall = p2os.STALL_LEFT if b.stall_left else 0
        stall |= p2os.STALL_RIGHT if b.stall_right else 0
        # Wheel speeds as the firmware measures them: encoder counts over the last SIP period.
        el, er, t0 = self._last_encoders
        self._last_encoders = (b.encoder_left, b.encoder_right, now)
        span = now - t0
        if 0.0 < span < 2.0 * self.sip_period_s:
            ml, mr = (b.encoder_left - el) / span, (b.encoder_right - er) / span
        else:
            ml, mr = b.meas_vl, b.meas_vr
        rotvel = (mr - ml) / (b.params.track_m * (1.0 + b.track_scale))
        return {
            "type": p2os.SIP_MOVING if b.moving else p2os.SIP_STOPPED,
            "xpos": int(round(odo.x * 1000.0)) & 0x7FFF,
            "ypos": int(round(odo.y * 1000.0)) & 0x7FFF,
            "thpos": th,
            "lvel": _clip16(ml * 1000.0),
            "rvel": _clip16(mr * 1000.0),
            "battery": min(255, int(round(b.battery_v * 10.0))),
            "stall_bumpers": stall,
            "control": th,
            "flags": p2os.FLAG_MOTORS_ENABLED if b.motors_enabled else 0,
            "compass": 0,
            "battery_x10": int(round(b.battery_v * 10.0)),
            "rotvel": _clip16(math.degrees(rotvel) * 10.0),
        }

    def _send_sip(self, port: PtyPort, now: float) -> None:
        if not _writable(port):
            self._sips_dropped += 1  # nobody reads: a real UART would lose them too
            return
        port.write(p2os.encode_sip(self._sip_fields(now)))
        self._sip_times.append(now)
        self._sips_sent += 1


def _clip16(value: float) -> int:
    return max(-32768, min(32767, int(round(value))))


def _writable(port: PtyPort) -> bool:
    """Whether the pty can take more bytes now (PtyPort would otherwise wait up to 1 s)."""
    fd = port.fileno()
    if fd < 0:
        return False
    try:
        return bool(select.select([], [fd], [], 0)[1])
    except (OSError, ValueError):
        return False

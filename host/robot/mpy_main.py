"""The robot gateway's main loop under MicroPython (the unix port; CPython runs it too).

    python -m host.robot.json_config robot.toml          # once, on CPython: robot.json beside it
    python -m host.robot.mpy_build                       # once: the .mpy tree in build/mpy
    MICROPYPATH=build/mpy micropython -X heapsize=256K -m host.robot.mpy_main robot.json

The same RobotApp (host/robot/app.py), BaseSession, PeerLearningEndpoint and BoardSession as
`nightstand robot run` (host/robot/gateway.py), driven by one select.poll loop instead of the
reactor: the three devices are SerialPorts (host/robot/mpy_port.py: termios, reopened with
backoff), the config is robot.json read by the gateway's own reader (host/gateway/settings.py,
the same keys, ranges and one-line errors as robot.toml), and what the gateway keeps in its state
directory is kept the same way: the radio's state (radio-robot.json), status.json (so that
`nightstand robot status` reads it), JSON log lines on stderr.

Each pass: (re)open the ports that are due, wait in poll() until a port has bytes or the earliest
core deadline (at most PASS_S), feed what arrived, tick the core when due, then carry out what it
asks at once (a stop is written to the base in the pass that decided it), exactly as the
CPython gateway's `_apply`.  The idle pass allocates nothing but the floats of its clock
readings (boxed on a 64-bit unix port); the config reader is dropped from memory after start.

Stopping: SIGINT (KeyboardInterrupt) or an exception stops the base (STOP + CLOSE), sends the
last MISSION_STATE, closes the ports and writes the last status.  MicroPython's unix port has no
`signal` module, so SIGTERM cannot be caught: stop it with SIGINT (systemd: KillSignal=SIGINT);
a SIGTERM or SIGKILL leaves the base to its own 2 s watchdog, as a crash would.
Differences from the CPython gateway (the port has no fcntl, fsync or getpid): the state
directory's lock is a pid file checked against /proc, state files are written by rename without
fsync, device URLs (spy://, socket://) are not supported, only paths.
"""

import gc
import json
import os
import select
import sys
import time

from host.boards.session import READY, BoardSession, Fault, NoHello, StateChanged, Telemetry
from host.radio.endpoint import PeerLearningEndpoint
from protocol.wire import messages as M
from protocol.wire import xbee as X

from .app import RobotApp
from .base import BaseSession, Connected, Lost
from .mpy_port import SerialPort

MPY = sys.implementation.name == "micropython"
ROOM_LINK_ID = 1  # the radio's link ids (host/robot/gateway.py): the room signs as 1
ROBOT_LINK_ID = 2
RADIO_STATE_FILE = "radio-robot.json"
STATUS_FILE = "status.json"  # host/gateway/status.py's format 1
STATUS_FORMAT = 1
STATUS_PERIOD_S = 0.5
PASS_S = 0.05  # the longest wait in poll(): BaseSession wants a poll at least this often
BOARD_BAUD = 115200
LEVELS = {"debug": 10, "info": 20, "warning": 30, "error": 40}
_NAMES = {10: "debug", 20: "info", 30: "warning", 40: "error"}

if MPY:
    _T0 = time.ticks_us()

    def clock():
        return time.ticks_diff(time.ticks_us(), _T0) / 1e6

else:
    clock = time.monotonic


class GatewayError(Exception):
    """Something at start that stops the gateway: `reason` is the one line to show."""

    def __init__(self, reason):
        Exception.__init__(self, reason)
        self.reason = reason


# -- logs: one JSON object per line (host/logs.py's format) ----------------------------------------
class Log:
    def __init__(self, level="info", out=None):
        self.level = LEVELS[level]
        self.out = out or sys.stderr

    def event(self, name, reason=None, level=20, **fields):
        if level < self.level:
            return
        t = time.time()
        g = time.gmtime(int(t))
        rec = {"time": "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ"
               % (g[0], g[1], g[2], g[3], g[4], g[5], int((t % 1) * 1000)),
               "level": _NAMES[level], "logger": "nightstand.robot", "event": name,
               "reason": reason}  # fmt: skip
        for k in fields:
            rec[k if k not in rec else "field_" + k] = fields[k]  # as host/logs.py does
        try:
            line = json.dumps(rec)
        except TypeError:  # a value JSON cannot hold: its text instead
            line = json.dumps({k: rec[k] if isinstance(rec[k], (str, int, float, bool, list,
                               dict, type(None))) else repr(rec[k]) for k in rec})  # fmt: skip
        self.out.write(line + "\n")


# -- the state directory -------------------------------------------------------------------------
def _join(a, b):
    return a.rstrip("/") + "/" + b


def _exists(path):
    try:
        os.stat(path)
        return True
    except OSError:
        return False


def _pid():
    with open("/proc/self/stat") as f:
        return int(f.read().split()[0])


def write_json(path, obj):
    """A temporary file, then rename over the old one: the file is the old or the new one."""
    tmp = "%s.%d.tmp" % (path, _pid())
    with open(tmp, "w") as f:
        f.write(json.dumps(obj))
    os.rename(tmp, path)


def read_json(path):
    """The object in a state file, None when there is none; GatewayError when it is not ours."""
    try:
        with open(path) as f:
            text = f.read()
    except OSError:
        return None
    try:
        obj = json.loads(text)
    except ValueError as e:
        raise GatewayError("%s: not valid JSON (%s): move it away (the gateway then starts as "
                           "on its first day)" % (path, e)) from None  # fmt: skip
    if not isinstance(obj, dict):
        raise GatewayError("%s: expected a JSON object: move it away" % path)
    return obj


def read_key(path):
    """The shared radio key (host/statedir.read_key's rules): hex, >= 16 bytes, mode 0600."""
    try:
        mode = os.stat(path)[0]
        with open(path) as f:
            text = f.read().strip()
    except OSError as e:
        raise GatewayError("radio key %s: %s: `nightstand robot init DIR --key FILE` copies the "
                           "room's key" % (path, e)) from None  # fmt: skip
    if mode & 0o077:
        raise GatewayError("radio key %s can be read by other users (mode %04o): anyone who "
                           "reads it can drive the robot; run: chmod 600 %s"
                           % (path, mode & 0o7777, path))  # fmt: skip
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise GatewayError("radio key %s is not hex digits on one line" % path) from None
    if len(key) < 16:
        raise GatewayError("radio key %s has %d bytes, at least 16 are needed" % (path, len(key)))
    return key


def take_lock(state_dir):
    """gateway.lock holds the pid of the gateway using this state directory; a live one stops
    a second gateway (no flock on this port: the pid is checked against /proc)."""
    path = _join(state_dir, "gateway.lock")
    try:
        with open(path) as f:
            other = int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        other = None
    if other is not None and other != _pid() and _exists("/proc/%d" % other):
        raise GatewayError("%s is used by another gateway (pid %d): stop it first, or give this "
                           "one its own state_dir" % (state_dir, other))  # fmt: skip
    with open(path, "w") as f:
        f.write("%d micropython robot gateway\n" % _pid())
    return path


# -- the config ------------------------------------------------------------------------------------
def load_settings(path):
    """robot.json through the gateway's own reader, as plain values; the reader is then
    dropped from memory (it is needed only at start)."""
    from host.config import ConfigError
    from host.gateway.settings import load_gateway_config

    try:
        s = load_gateway_config(path, "robot")
    except ConfigError as e:
        raise GatewayError(e.reason) from None
    except ImportError:
        raise GatewayError("%s: MicroPython reads the config as JSON only (no devices_file "
                           "in TOML): write it with `python -m host.robot.json_config`"
                           % path) from None  # fmt: skip
    dev = s.devices
    for name in ("nightstand", "pioneer", "xbee_robot"):
        url = getattr(dev, name)
        if "://" in url:
            raise GatewayError("%s: devices.%s = %s: under MicroPython a device is a path "
                               "(/dev/serial/by-id/...), not a URL"
                               % (path, name, url))  # fmt: skip
    cfg = {
        "file": path,
        "state_dir": s.state_dir,
        "devices": {"nightstand": dev.nightstand, "pioneer": dev.pioneer,
                    "xbee_robot": dev.xbee_robot},
        "radio": s.radio.as_dict(),
        "log_level": s.logging.level,
        "app": {"base": s.base.as_dict(), "safety": s.safety.as_dict(),
                "follower": s.follower.as_dict()},
    }  # fmt: skip
    import host

    for name in ("host.gateway.settings", "host.gateway", "host.config"):
        sys.modules.pop(name, None)
    for name in ("gateway", "config"):  # the package keeps its submodules as attributes too
        if name in host.__dict__:
            delattr(host, name)
    return cfg


# -- the gateway -----------------------------------------------------------------------------------
class Gateway:
    def __init__(self, cfg, log):
        self.cfg = cfg
        self.log = log
        self.state_dir = cfg["state_dir"]
        if not _exists(self.state_dir):
            os.mkdir(self.state_dir)
        self.lock = take_lock(self.state_dir)
        rs = cfg["radio"]
        key = read_key(rs["key_file"])
        self.app = RobotApp(cfg["app"])
        dev = cfg["devices"]
        self.poller = select.poll()
        # the radio: its persisted state written before anything is sent
        self.radio_file = _join(self.state_dir, RADIO_STATE_FILE)
        auto = rs["peer"] == "auto"
        dest = X.ADDR64_BROADCAST if auto else bytes.fromhex(rs["peer"])
        self.ep = PeerLearningEndpoint(key, ROBOT_LINK_ID, {ROOM_LINK_ID: key}, dest,
                                       state=read_json(self.radio_file), protocol=rs["protocol"],
                                       peer="room gateway", learn=auto)  # fmt: skip
        self._persist()
        self.radio = SerialPort(dev["xbee_robot"], rs["baud"], 0.2, 1.0)
        # the base: stopped before every (re)connect
        b = cfg["app"]["base"]
        self.session = BaseSession(
            max_v_mm_s=int(round(b["max_speed_mps"] * 1000)),
            max_w_deg_s=int(round(b["max_turn_dps"])), baud=b["baud"],
            decel_mm_s2=int(round(b["stop_decel_mps2"] * 1000)),
        )  # fmt: skip
        self.base = SerialPort(dev["pioneer"], b["baud"], 0.2, 1.0)
        # the nightstand board
        self.board = BoardSession(dev["nightstand"], expected_kind=M.BOARD_KIND_NIGHTSTAND)
        self.board_port = SerialPort(dev["nightstand"], BOARD_BAUD, 0.2, 1.0)
        for port in (self.radio, self.base, self.board_port):
            port.watch(self.poller)
        self.ports = (self.radio, self.base, self.board_port)
        self.started = time.time()
        self.devices = {}
        for name, port in (("nightstand", self.board_port), ("pioneer", self.base),
                           ("xbee_robot", self.radio)):  # fmt: skip
            self._device(name, port.path, False, "", port.last_error)
        self._next_status = 0.0
        self._peer_logged = False
        self.passes = 0
        self.max_pass_s = 0.0
        self.peak = 0  # the most the heap held (after a collection), sampled with the status
        self.app.base_connecting(clock())

    # -- the state directory ---------------------------------------------------------------------
    def _persist(self):
        state = self.ep.to_persist()
        if state is not None:
            write_json(self.radio_file, state)

    def _device(self, name, url, connected, state, reason):
        old = self.devices.get(name)
        since = old["since"] if old and old["connected"] == connected else time.time()
        self.devices[name] = {"url": url, "connected": connected, "since": since,
                              "state": state, "reason": reason}  # fmt: skip

    def write_status(self, now, stopped=None):
        app, ep, s = self.app, self.ep, self.session
        base_ok = self.base.connected and s.ready
        self._device("pioneer", self.base.path, base_ok, s.state,
                     s.state if self.base.connected else self.base.last_error)  # fmt: skip
        up = ep.session_up
        why = "session up" if up else "waiting for the room's session"
        if not self.radio.connected:
            why = self.radio.last_error or "port not open"
        self._device("xbee_robot", self.radio.path, self.radio.connected,
                     "up" if up else "no session", why)  # fmt: skip
        if not self.board_port.connected:
            self._device("nightstand", self.board_port.path, False, self.board.state,
                         self.board_port.last_error)  # fmt: skip
        st = ep.stats
        peer = ep.dest64.hex()
        if ep.learning:
            peer = "auto (not learnt yet)"
        elif ep.learnt is not None:
            peer += " (learnt)"
        if MPY:
            gc.collect()
            self.peak = max(self.peak, gc.mem_alloc())
        doc = {
            "format": STATUS_FORMAT, "gateway": "robot", "pid": _pid(), "started": self.started,
            "written": time.time(), "devices": self.devices,
            "sections": {
                "robot": app.status(now),
                "radio": {"peer": peer, "session_up": up, "accepted": st.accepted,
                          "forged": st.forged, "replayed": st.replayed,
                          "stale_session": st.stale_session, "expired": st.expired,
                          "future": st.future, "dropped": st.dropped,
                          "lost": ep.link.stats.rx_lost, "tx_failed": st.tx_failed},
                "robot_counters": dict(app.counters),
                "base": {"state": s.state, "velocity": list(s.velocity), "sips": s.stats.sips,
                         "connects": s.stats.connects, "opens": self.base.opens},
                "micropython": {"heap_peak": self.peak, "passes": self.passes,
                                "max_pass_ms": round(self.max_pass_s * 1000, 1)},
            },
        }  # fmt: skip
        if stopped is not None:
            doc["stopped"] = stopped
        write_json(_join(self.state_dir, STATUS_FILE), doc)

    # -- carrying out what the core asks (host/robot/gateway.py's _apply) -------------------------
    def apply(self, now):
        app, s, ep = self.app, self.session, self.ep
        if app.take_halt():
            s.halt()
        v, w = app.velocity
        if v == 0 and w == 0:
            s.stop()
        else:
            s.set_velocity(v, w)
        self.base.write(s.poll(now), 200, now)
        ops = app.take_radio()
        if ops:
            for op in ops:
                if op[0] == "send":
                    ep.send(op[1], op[2])
                else:
                    ep.ack(op[1], op[2])
        self.radio.write(ep.poll(now), 200, now)
        if self.board_port.connected:
            self.board_port.write(self.board.poll(now), 200, now)
        logs = app.take_logs()
        if logs:
            for name, reason, fields in logs:
                warn = name == "safety_stop" or name == "forgery_alarm"
                self.log.event(name, reason, 30 if warn else 20, **fields)

    # -- events in -------------------------------------------------------------------------------
    def _on_base(self, now):
        for ev in self.session.events():
            self.app.base_event(ev, now)
            if isinstance(ev, Connected) or isinstance(ev, Lost):
                up = isinstance(ev, Connected)
                self._device("pioneer", self.base.path, up, self.session.state,
                             "connected" if up else "lost")  # fmt: skip

    def _on_radio(self, now):
        for ev in self.ep.events():
            self.app.radio_event(ev, now)
        self._persist()
        if self.ep.learnt is not None and not self._peer_logged:
            self._peer_logged = True
            self.log.event("radio_peer", "learnt from a fresh signed frame",
                           address=self.ep.learnt.hex())  # fmt: skip

    def _on_board(self, now):
        for ev in self.board.events():
            if isinstance(ev, StateChanged):
                self.log.event("board_state", ev.reason, 20 if ev.new == READY else 30,
                               device="nightstand", old=ev.old, new=ev.new)  # fmt: skip
                self._device("nightstand", self.board_port.path, ev.new == READY, ev.new,
                             ev.reason)  # fmt: skip
                if ev.new == READY and ev.restarted:
                    self.app.board_event("RESET", {}, now)
            elif isinstance(ev, NoHello):
                self.log.event("no_hello", ev.reason, 30, device="nightstand")
            elif isinstance(ev, Fault):
                self.log.event(
                    "board_fault",
                    ev.code_name,
                    30 if ev.active else 20,
                    device="nightstand",
                    active=ev.active,
                    detail=ev.detail,
                )
                self.app.board_event("FAULT", ev.fields, now)
            elif isinstance(ev, Telemetry):
                self.app.board_event(ev.name, ev.fields, now)

    def _opened(self, port, now):
        self.log.event("port_open", "opened", device=port.path, opens=port.opens)
        if port is self.base:
            if port.opens > 1:  # the first open is covered at start
                self.app.base_connecting(now)
        elif port is self.radio:
            self.ep.serial_reset()
        else:
            self.board.port_opened(now)

    def _lost(self, port, now):
        why = port.last_error
        self.log.event("port_lost", why, 30, device=port.path)
        if port is self.base:
            self.app.base_connecting(now)
            self._device("pioneer", port.path, False, "lost", why)
        elif port is self.board_port:
            self.board.port_lost(now, why)
            self._on_board(now)

    def _read(self, port, now):
        n = port.readinto(0, now)
        if not port.connected:
            self._lost(port, now)
            return
        if not n:
            return
        data = memoryview(port.buffer)[:n]
        if port is self.base:
            self.session.feed(data, now)
            self._on_base(now)
        elif port is self.radio:
            self.ep.feed(bytes(data), now)
            self._on_radio(now)
        else:
            self.board.feed(bytes(data), now)
            self._on_board(now)

    # -- the loop --------------------------------------------------------------------------------
    def _deadline(self, now):
        t = now + PASS_S
        d = self.app.next_deadline()
        if d is not None and d < t:
            t = d
        d = self.ep.next_deadline()
        if d is not None and d < t:
            t = d
        if self.board_port.connected:
            d = self.board.next_deadline()
            if d is not None and d < t:
                t = d
        for port in self.ports:
            d = port.next_deadline()
            if d is not None and d < t:
                t = d
        return t

    def step(self):
        """One pass: open what is due, wait for bytes or a deadline, run the cores."""
        now = clock()
        for port in self.ports:
            was = port.failures
            if port.maintain(now):
                self._opened(port, now)
            elif port.failures != was and port.failures == 1:
                self.log.event("port_unavailable", port.last_error, 30, device=port.path)
        wait = self._deadline(now) - now
        ms = int(wait * 1000) if wait > 0 else 0
        t0 = clock()
        if MPY:
            for obj, _flags in self.poller.ipoll(ms):
                self._ready(obj, clock())
        else:
            for obj, _flags in self.poller.poll(ms):
                self._ready(obj, clock())
        now = clock()
        busy = now - t0
        due = self.app.next_deadline()
        if due is not None and now >= due:
            self.app.tick(now)
        self.apply(now)
        self.passes += 1
        if busy > self.max_pass_s and self.passes > 10:
            self.max_pass_s = busy  # poll's wait included: the figure is an upper bound
        if now >= self._next_status:
            self._next_status = now + STATUS_PERIOD_S
            self.write_status(now)

    def _ready(self, obj, now):
        for port in self.ports:
            if port.owns(obj):
                self._read(port, now)
                return

    def stop(self, why):
        """The base gets STOP (and CLOSE) before anything else is taken down."""
        now = clock()
        try:
            self.app.shutdown(now, why)
            self.apply(now)
        finally:
            self.base.write(self.session.close(now), 500, now)
            self.log.event("base_stopped", why)
            self.radio.write(self.ep.poll(now), 200, now)  # the last MISSION_STATE
            for port in self.ports:
                port.close()
            self.write_status(now, stopped=why)
            try:
                os.remove(self.lock)
            except OSError:
                pass

    def run(self):
        self.log.event(
            "started",
            "config %s" % self.cfg["file"],
            state_dir=self.state_dir,
            devices=self.cfg["devices"],
            implementation=sys.implementation.name,
        )
        why = "signal SIGINT"
        rc = 0
        try:
            while True:
                self.step()
        except KeyboardInterrupt:
            pass
        except Exception as e:  # any doubt: the base stops, then the error is told
            why = "error: %r" % (e,)
            rc = 1
            self.log.event("error", why, 40)
            if MPY:
                sys.print_exception(e)
            else:
                import traceback

                traceback.print_exc()
        self.stop(why)
        self.log.event(
            "stopped",
            why,
            40 if rc else 20,
            heap_peak=self.peak,
            passes=self.passes,
            max_pass_ms=round(self.max_pass_s * 1000, 1),
        )
        return rc


def main(argv):
    if len(argv) != 1:
        sys.stderr.write("usage: micropython -m host.robot.mpy_main robot.json\n")
        return 2
    log = Log()
    try:
        cfg = load_settings(argv[0])
        log = Log(cfg["log_level"])
        gc.collect()
        gw = Gateway(cfg, log)
    except GatewayError as e:
        log.event("error", e.reason, 40)
        sys.stderr.write("nightstand robot: %s\n" % e.reason)
        return 2
    return gw.run()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

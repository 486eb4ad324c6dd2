"""The robot gateway's loop under MicroPython: the Gateway on three SerialPorts (see
host/robot/mpy_main.py, which starts it, for what it does and how it differs from the CPython
gateway).  MicroPython-compatible; its imports are the big modules, which mpy_main imports first,
largest first, with a collection after each (a fragmented 256 KB heap has no room for them later).
"""

import gc
import os
import select
import sys
import time

from host.boards.session import READY, BoardSession, Fault, NoHello, StateChanged
from host.radio.endpoint import ROBOT_LINK_ID, ROOM_LINK_ID, PeerLearningEndpoint
from protocol.wire import messages as M
from protocol.wire import p2os
from protocol.wire import xbee as X

from .app import RobotApp, Send
from .base import BaseSession, Connected, Lost
from .mpy_port import SerialPort
from .mpy_state import (
    MPY,
    RADIO_STATE_FILE,
    clock,
    exists,
    join,
    pid,
    read_json,
    read_key,
    take_lock,
    write_json,
)


def _allocated():
    """Bytes the heap has handed out since start (MicroPython's memory statistics; 0 on CPython)."""
    if MPY:
        import micropython

        return micropython.mem_total()
    return 0


STATUS_FILE = "status.json"  # host/gateway/status.py's format 1
STATUS_FORMAT = 1
STATUS_PERIOD_S = 0.5
PASS_S = 0.05  # the longest wait in poll(): BaseSession wants a poll at least this often
BOARD_BAUD = 115200
# SIGINT's first write, built once: STOP and CLOSE (see Gateway._halt).
_STOP_CLOSE = p2os.stop() + p2os.close()


class Gateway:
    def __init__(self, cfg, log):
        self.cfg = cfg
        self.log = log
        self.state_dir = cfg["state_dir"]
        if not exists(self.state_dir):
            os.mkdir(self.state_dir)
        self.lock = take_lock(self.state_dir)
        rs = cfg["radio"]
        key = read_key(rs["key_file"])
        self.app = RobotApp(cfg["app"])
        dev = cfg["devices"]
        self.poller = select.poll()
        # the radio: its persisted state written before anything is sent
        self.radio_file = join(self.state_dir, RADIO_STATE_FILE)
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
            turn_accel_deg_s2=int(round(b["turn_accel_dps2"])),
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
        self._alloc0 = None  # (bytes allocated, passes) at the first status: the loop's rate
        self.sigint = 0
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

    def alloc_per_pass(self):
        """Bytes allocated per pass of the loop since the first status (start-up left out)."""
        if self._alloc0 is None:
            return 0
        return (_allocated() - self._alloc0[0]) // max(1, self.passes - self._alloc0[1])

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
        if self._alloc0 is None:
            self._alloc0 = (_allocated(), self.passes)
        doc = {
            "format": STATUS_FORMAT, "gateway": "robot", "pid": pid(), "started": self.started,
            "written": time.time(), "devices": self.devices,
            "sections": {
                "robot": app.status(now),
                "radio": {"peer": peer, "session_up": up, "accepted": st.accepted,
                          "forged": st.forged, "replayed": st.replayed,
                          "stale_session": st.stale_session, "expired": st.expired,
                          "future": st.future, "dropped": st.dropped,
                          "lost": ep.link.stats.rx_lost, "tx_failed": st.tx_failed},
                "robot_counters": app.stats.as_dict(),
                "base": {"state": s.state, "velocity": list(s.velocity), "sips": s.stats.sips,
                         "connects": s.stats.connects, "opens": self.base.opens},
                "micropython": {"heap_peak": self.peak, "passes": self.passes,
                                "alloc_per_pass": self.alloc_per_pass(),
                                "max_pass_ms": round(self.max_pass_s * 1000, 1)},
            },
        }  # fmt: skip
        if stopped is not None:
            doc["stopped"] = stopped
        write_json(join(self.state_dir, STATUS_FILE), doc)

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
        for op in app.take_radio():
            if isinstance(op, Send):
                ep.send(op.name, op.fields)
            else:
                ep.ack(op.message, op.status)
        self.radio.write(ep.poll(now), 200, now)
        if self.board_port.connected:
            self.board_port.write(self.board.poll(now), 200, now)
        for ev in app.take_logs():
            self.log.event(ev.name, ev.reason, 30 if ev.warning else 20, **ev.fields)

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
            self.app.board_event(ev, now)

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
        busy = 0.0  # the pass's own work, poll's wait left out: the loop's stall
        for obj, _flags in self.poller.ipoll(ms) if MPY else self.poller.poll(ms):
            t = clock()
            self._ready(obj, t)
            busy += clock() - t
        now = clock()
        due = self.app.next_deadline()
        if due is not None and now >= due:
            self.app.tick(now)
        self.apply(now)
        self.passes += 1
        if now >= self._next_status:  # (its collection and file write count as work too)
            self._next_status = now + STATUS_PERIOD_S
            self.write_status(now)
        busy += clock() - now
        if busy > self.max_pass_s and self.passes > 10:  # start-up left out
            self.max_pass_s = busy

    def _ready(self, obj, now):
        for port in self.ports:
            if port.owns(obj):
                self._read(port, now)
                return

    def stop(self, why):
        """The base gets STOP (and CLOSE) before anything else is taken down.

        Each step runs to its end whatever further SIGINTs arrive (an impatient second Ctrl-C):
        after one, STOP + CLOSE go out again (_halt) and the step is run again (each may be); a
        step that fails is logged and passed over, so that the status still tells why."""
        now = clock()
        i = 0
        while True:  # (a `while i < n` test would be a place outside the try to raise in)
            try:
                while i < 4:
                    try:
                        self._stop_step(i, now, why)
                    except Exception as e:  # any doubt: the next step still runs
                        self.log.event("stop_error", repr(e), 40, step=i)
                    i += 1
                return
            except KeyboardInterrupt:
                self.sigint += 1
                self._halt()

    def _stop_step(self, i, now, why):
        if i == 0:
            self.app.shutdown(now, why)
            self.apply(now)
        elif i == 1:
            self.base.write(self.session.close(now), 500, now)
            self.log.event("base_stopped", why)
        elif i == 2:
            self.radio.write(self.ep.poll(now), 200, now)  # the last MISSION_STATE
            for port in self.ports:
                port.close()
        else:
            self.write_status(now, stopped=why)
            try:
                os.remove(self.lock)
            except OSError:
                pass

    def _halt(self):
        """SIGINT's first act: STOP + CLOSE to the base from prebuilt bytes, before anything else.

        MicroPython's unix port (MICROPY_ASYNC_KBD_INTR, the default of its threaded builds)
        raises KeyboardInterrupt by a longjmp out of the signal handler, out of whatever C code
        runs at that instant, past the `try` around it.  Out of a collection it leaves the heap
        locked (every allocation then fails: the stop died silently, no STOP sent, in 3 of 16
        SIGINTs mid-drive), so nothing here allocates before the STOP has gone out, and a heap
        left locked is unlocked by a whole collection (collecting every time instead crashed the
        process after the STOP in 3 of 16 trials)."""
        self.base.write_now(_STOP_CLOSE)
        try:
            bytearray(1)  # the heap is usable, or a collection cut short left it locked:
        except MemoryError:
            gc.collect()  # a whole one ends unlocking it

    def run(self):
        self.log.event(
            "started",
            "config %s" % self.cfg["file"],
            state_dir=self.state_dir,
            devices=self.cfg["devices"],
            implementation=sys.implementation.name,
            # precompiled bytecode or sources compiled on the device (which needs far more heap)
            code="mpy" if __file__.endswith(".mpy") else "py",
        )
        why = "signal SIGINT"
        rc = 0
        try:
            while True:
                self.step()
        except KeyboardInterrupt:
            self.sigint = 1
            self._halt()
        except Exception as e:  # any doubt: the base stops, then the error is told
            why = "error: %r" % (e,)
            rc = 1
            self.log.event("error", why, 40)
            if MPY:
                sys.print_exception(e)
            else:
                import traceback

                traceback.print_exc()
        try:
            self.stop(why)
        except KeyboardInterrupt:  # one more in the few steps stop() cannot cover
            self.sigint += 1
            self._halt()
        self.log.event(
            "stopped",
            why,
            40 if rc else 20,
            heap_peak=self.peak,
            passes=self.passes,
            alloc_per_pass=self.alloc_per_pass(),
            max_pass_ms=round(self.max_pass_s * 1000, 1),
            sigints=self.sigint,
        )
        return rc

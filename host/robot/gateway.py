"""`nightstand robot run`: the robot gateway as a service, the CPython adapter of host/robot/app.py.

    settings = load_gateway_config("robot.toml", "robot")
    sys.exit(RobotGateway(settings).run())

One process on the reactor (host/reactor.py), with the Service lifecycle (host/gateway/service.py:
logs, state-dir lock, radio key, status file, safe stop on any error).  Three devices by URL, each
reopened with backoff by itself: the nightstand board (host/boards), the Pioneer base (BaseSerial)
and the robot's XBee (RadioSerial, its persisted state in the state directory's
`radio-robot.json`).
Everything the robot decides is RobotApp's; this module only carries events in and what the core
asks out, at once (a stop is written to the base in the same callback that decided it).

The room's radio address: configured, or "auto" (host.radio.endpoint.PeerLearningEndpoint).
The same RobotApp and endpoint run under MicroPython in host/robot/mpy_main.py.
"""

from __future__ import annotations

import logging
import os
import time
from typing import Any

from host import logs
from host.gateway.service import Service
from host.radio.endpoint import ROBOT_LINK_ID, ROOM_LINK_ID, PeerLearningEndpoint
from host.radio.serial_io import RadioSerial
from host.radio.state_file import StateFile, StateFileError
from host.reactor import NEVER, NOW
from host.statedir import StateError
from protocol.wire import messages as M
from protocol.wire import xbee as X

from .app import RobotApp, Send, app_config
from .base import BaseSession, Connected, Lost
from .mpy_state import RADIO_STATE_FILE
from .serial_io import BaseSerial

STATUS_PERIOD_S = 0.5


class RobotGateway:
    def __init__(self, settings: Any, log_level: str | None = None,
                 clock=time.monotonic) -> None:  # fmt: skip
        self.svc = Service(settings, log_level=log_level)
        self.settings = settings
        self.clock = clock
        self.log = logging.getLogger("nightstand.robot")
        self.app = RobotApp(app_config(settings))
        r = self.reactor = self.svc.reactor
        self.reactor.on_safe_stop("stop the base", self._safe_stop)
        self.reactor.on_shutdown("close the radio", self._close_radio)
        dev = settings.devices
        try:
            # the radio
            rs = settings.radio
            self.radio_store = StateFile(os.path.join(settings.state_dir, RADIO_STATE_FILE))
            auto = rs.peer == "auto"
            dest = X.ADDR64_BROADCAST if auto else bytes.fromhex(rs.peer)
            try:
                saved = self.radio_store.load()
            except StateFileError as e:
                raise StateError(str(e)) from None
            self.ep = PeerLearningEndpoint(
                self.svc.key, ROBOT_LINK_ID, {ROOM_LINK_ID: self.svc.key}, dest,
                state=saved, protocol=rs.protocol, peer="room gateway", learn=auto,
            )  # fmt: skip
            self.radio = RadioSerial(dev.xbee_robot, self.ep, baud=rs.baud,
                                     state_file=self.radio_store)  # fmt: skip
            self.radio.attach(r, self._on_radio)
            # the base: stopped before every (re)connect
            b = settings.base
            self.session = BaseSession(
                max_v_mm_s=int(round(b.max_speed_mps * 1000)),
                max_w_deg_s=int(round(b.max_turn_dps)), baud=b.baud,
                decel_mm_s2=int(round(b.stop_decel_mps2 * 1000)),
                turn_accel_deg_s2=int(round(b.turn_accel_dps2)),
            )  # fmt: skip
            self.base = BaseSerial(dev.pioneer, self.session, baud=b.baud)
            self.base.io.name = dev.pioneer
            self.base.io.on_open = self._base_opened
            self.base.io.on_lost = self._base_lost
            self.app.base_connecting(self.clock())
            self.base.attach(r, self._on_base)
            # the nightstand board
            self.board = self.svc.add_board("nightstand", M.BOARD_KIND_NIGHTSTAND,
                                            on_event=self._on_board)  # fmt: skip
        except BaseException:
            self.svc.lock.release()
            raise
        self._peer_logged = False
        self._told = (0, 0)  # the last (mm/s, deg/s) a debug line said the base was told
        self.core_timer = r.add_timer(self._on_core, NOW, name="robot core")
        r.add_timer(self._on_status, NOW, name="robot status")
        self._apply(self.clock())

    # -- carrying out what the core asks --------------------------------------------------------
    def _apply(self, now: float) -> None:
        app, s = self.app, self.session
        if app.take_halt():
            s.halt()
        v, w = app.velocity
        if v == 0 and w == 0:
            s.stop()
        else:
            s.set_velocity(v, w)
        if self.log.isEnabledFor(logging.DEBUG):
            self._log_command(v, w)
        self.base.write(s.poll(now))
        for op in app.take_radio():
            if isinstance(op, Send):
                self.ep.send(op.name, op.fields)
            else:
                self.ep.ack(op.message, op.status)
        self.radio.write(self.ep.poll(now))
        for ev in app.take_logs():
            level = logging.WARNING if ev.warning else logging.INFO
            logs.event(self.log, ev.name, reason=ev.reason, level=level, **ev.fields)
        nxt = app.next_deadline()
        self.reactor.update_timer(self.core_timer, NEVER if nxt is None else max(nxt, now))

    def _log_command(self, v: float, w: float) -> None:
        """--log-level debug: every change of what the base is told, with the follower's state
        (what a researcher tuning the follower reads next to the room's track)."""
        told = (int(v), int(w))  # app.velocity is the base's own units already
        if told != self._told:
            self._told = told
            f = self.app.follower
            logs.event(self.log, "base_command", level=logging.DEBUG, reason=f.reason or f.state,
                       v_mm_s=told[0], w_deg_s=told[1], follower=f.state)  # fmt: skip

    # -- events in --------------------------------------------------------------------------------
    def _on_radio(self, events: list) -> None:
        now = self.clock()
        for ev in events:
            self.app.radio_event(ev, now)
        if self.ep.learnt is not None and not self._peer_logged:
            self._peer_logged = True
            logs.event(self.log, "radio_peer", reason="learnt from a fresh signed frame",
                       address=self.ep.learnt.hex())  # fmt: skip
        self._apply(now)

    def _on_base(self, events: list) -> None:
        now = self.clock()
        for ev in events:
            self.app.base_event(ev, now)
            if isinstance(ev, (Connected, Lost)):
                up = isinstance(ev, Connected)
                self.svc.status.device("pioneer", self.base.path, up, self.session.state,
                                       "connected" if up else "lost")  # fmt: skip
        self._apply(now)

    def _base_opened(self) -> None:
        if self.base.io.opens > 1:  # the first open is covered at start
            self.app.base_connecting(self.clock())
            self._apply(self.clock())

    def _base_lost(self, why: str) -> None:
        self.app.base_connecting(self.clock())
        self.svc.status.device("pioneer", self.base.path, False, "lost", why)
        self._apply(self.clock())

    def _on_board(self, ev: Any) -> None:
        now = self.clock()
        self.app.board_event(ev, now)
        self._apply(now)

    def _on_core(self, eventtime: float) -> float:
        now = self.clock()
        self.app.tick(now)
        self._apply(now)
        nxt = self.app.next_deadline()
        return NEVER if nxt is None else max(nxt, now)

    # -- status -----------------------------------------------------------------------------------
    def _on_status(self, eventtime: float) -> float:
        now = self.clock()
        st = self.svc.status
        dev = self.settings.devices
        base_ok = self.base.connected and self.session.ready
        base_why = self.session.state if self.base.connected else (self.base.last_error or "")
        st.device("pioneer", dev.pioneer, base_ok, self.session.state, base_why)
        radio_why = "session up" if self.ep.session_up else "waiting for the room's session"
        if not self.radio.connected:
            radio_why = self.radio.last_error or "port not open"
        st.device("xbee_robot", dev.xbee_robot, self.radio.connected,
                  "up" if self.ep.session_up else "no session", radio_why)  # fmt: skip
        st.section("robot", self.app.status(now))
        rstats = self.ep.stats
        peer = self.ep.dest64.hex()
        if self.ep.learning:
            peer = "auto (not learnt yet)"
        elif self.ep.learnt is not None:
            peer += " (learnt)"
        st.section("radio", {
            "peer": peer, "session_up": self.ep.session_up, "accepted": rstats.accepted,
            "forged": rstats.forged, "replayed": rstats.replayed,
            "stale_session": rstats.stale_session, "expired": rstats.expired,
            "future": rstats.future, "dropped": rstats.dropped,
            "lost": self.ep.link.stats.rx_lost, "tx_failed": rstats.tx_failed})  # fmt: skip
        st.section("robot_counters", self.app.stats.as_dict())
        st.section("base", {"state": self.session.state, "velocity": list(self.session.velocity),
                            "sips": self.session.stats.sips,
                            "connects": self.session.stats.connects,
                            "opens": self.base.opens})  # fmt: skip
        return eventtime + STATUS_PERIOD_S

    # -- stopping ---------------------------------------------------------------------------------
    def _safe_stop(self, reason: str) -> None:
        """The base gets STOP (and CLOSE) before anything else is taken down."""
        now = self.clock()
        self.app.shutdown(now, reason)
        try:
            self._apply(now)
        finally:
            self.base.close()  # STOP + CLOSE, then the port
            logs.event(self.log, "base_stopped", reason=reason)

    def _close_radio(self, reason: str) -> None:
        self.radio.write(self.ep.poll(self.clock()))  # the last MISSION_STATE, if it can go
        self.radio.close()
        st = self.reactor.stats
        logs.event(self.log, "loop_stats", reason="the loop's worst stall", passes=st.passes,
                   max_stall_s=round(st.max_stall_s, 4), max_stall_name=st.max_stall_name,
                   max_late_s=round(st.max_late_s, 4))  # fmt: skip

    def run(self) -> int:
        return self.svc.run()

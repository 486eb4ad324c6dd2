"""A gateway process's lifecycle, which both gateways share: start, run, stop safely.

    settings = load_gateway_config("room.toml", "room")
    svc = Service(settings, log_level=args.log_level)  # logs, state-dir lock, radio key: or stop
    bed = svc.add_board("bedsense", M.BOARD_KIND_BEDSENSE, on_event=tracker_feed)
    svc.reactor.on_safe_stop("stop the base", ...)      # what makes the robot safe comes first
    sys.exit(svc.run())                                 # until SIGINT/SIGTERM or an error

Start-up refuses to go on when the config, the radio key or the state directory is wrong (one
line each; see host/config.py and host/statedir.py), and when another gateway of the same side
holds the state directory.  While it runs, every device's state change is logged as a JSON
event and the status file (host/gateway/status.py) is rewritten every second.  Any stop (a
signal, an exception in any callback) runs the reactor's chain: the safe stops first, then the
devices are closed, the last status is written with the reason, and the lock is released.
"""

from __future__ import annotations

import copy
import logging
import threading
from collections.abc import Callable
from typing import Any

from host import logs
from host.boards.serial_io import BoardSerial
from host.boards.session import READY, Fault, NoHello, StateChanged
from host.reactor import NOW, Reactor
from host.statedir import StateDir, read_key

from .status import STATUS_FILE, StatusWriter

STATUS_PERIOD_S = 1.0


class Service:
    def __init__(self, settings: Any, log_level: str | None = None) -> None:
        self.settings = settings
        self.side = settings.side
        lg = settings.logging
        logs.setup(log_level or lg.level, lg.file, lg.max_bytes, lg.backups)
        self.log = logging.getLogger(f"nightstand.{self.side}")
        self.state = StateDir(settings.state_dir)
        self.lock = self.state.lock(self.side, f"{self.side} gateway")
        try:
            self.key = read_key(settings.radio.key_file)
        except BaseException:
            self.lock.release()
            raise
        self.reactor = Reactor()
        self.status = StatusWriter(self.state, self.side)
        self.devices: dict[str, Any] = {}
        self._status_writing = False
        self._pending: dict[str, dict] = {}  # write_later: the latest document of each file
        self._writing: set[str] = set()
        self._status_lock = threading.Lock()  # one writer of status.json at a time
        self._status_final = False
        self.reactor.add_timer(self._write_status, NOW, name="status file")
        self.reactor.on_shutdown("close devices", self._close_devices)
        self.reactor.on_shutdown("last status", self._last_status)

    # -- devices ----------------------------------------------------------------------------------
    def add_board(self, name: str, kind: int,
                  on_event: Callable[[Any], None] | None = None) -> BoardSerial:  # fmt: skip
        """One of the config's [devices] boards, run on the loop; `on_event` gets its events."""
        url = getattr(self.settings.devices, name)
        board = BoardSerial(url, kind)
        self.devices[name] = board
        self.status.device(name, url, False, board.state, board.last_error or "")

        def on_events(events: list) -> None:
            for ev in events:
                if isinstance(ev, StateChanged):
                    level = logging.INFO if ev.new == READY else logging.WARNING
                    logs.event(self.log, "board_state", reason=ev.reason, level=level,
                               device=name, old=ev.old, new=ev.new)  # fmt: skip
                    self.status.device(name, url, ev.new == READY, ev.new, ev.reason)
                elif isinstance(ev, NoHello):
                    logs.event(self.log, "no_hello", reason=ev.reason, level=logging.WARNING,
                               device=name)  # fmt: skip
                elif isinstance(ev, Fault):
                    logs.event(self.log, "board_fault", reason=ev.code_name, device=name,
                               level=logging.WARNING if ev.active else logging.INFO,
                               active=ev.active, detail=ev.detail)  # fmt: skip
                if on_event is not None:
                    on_event(ev)

        board.attach(self.reactor, on_events)
        return board

    def write_later(self, name: str, doc: dict) -> None:
        """Write a state file off the loop (its two fsyncs can take 100+ ms on a busy disk); the
        latest document wins, and writes of one file never overlap or reorder."""
        self._pending[name] = copy.deepcopy(doc)
        if name not in self._writing:
            self._next_write(name)

    def _next_write(self, name: str) -> None:
        doc = self._pending.pop(name, None)
        if doc is None:
            self._writing.discard(name)
            return
        self._writing.add(name)
        self.reactor.run_in_thread(
            self.state.write_json, name, doc, on_done=lambda _r: self._next_write(name),
            on_error=lambda e: self._write_failed(name, e), name=f"write {name}",
        )  # fmt: skip

    def _write_failed(self, name: str, e: BaseException) -> None:
        logs.event(self.log, "state_not_written", reason=repr(e), level=logging.WARNING,
                   file=name)  # fmt: skip
        self._next_write(name)

    def flush_writes(self) -> None:
        """At shutdown: what is still pending, written now (the loop is stopping anyway)."""
        for name, doc in list(self._pending.items()):
            self.state.write_json(name, doc)
        self._pending.clear()

    # -- running ----------------------------------------------------------------------------------
    def _write_status(self, eventtime: float) -> float:
        for name, dev in self.devices.items():
            if not dev.connected:  # the port's own reason, while no session event says more
                entry = self.status.doc["devices"][name]
                if entry["connected"] or not entry["reason"]:
                    self.status.device(name, entry["url"], False, dev.state, dev.last_error or "")
        if not self._status_writing:
            # The atomic write fsyncs twice: tens of ms on a busy disk, so not on the loop.  A
            # copy goes to the worker; the next one waits until this one is on disk.
            self._status_writing = True
            doc = copy.deepcopy(self.status.doc)
            self.reactor.run_in_thread(
                self._write_status_doc, doc, on_done=self._status_written,
                on_error=self._status_failed, name="status write",
            )  # fmt: skip
        return eventtime + STATUS_PERIOD_S

    def _write_status_doc(self, doc: dict) -> None:  # a worker thread
        with self._status_lock:
            if self._status_final:  # the last status is written: nothing after it
                return
            doc["written"] = self.status.clock()
            self.state.write_json(STATUS_FILE, doc)

    def _status_written(self, _result: None) -> None:
        self._status_writing = False

    def _status_failed(self, e: BaseException) -> None:
        self._status_writing = False
        logs.event(self.log, "status_not_written", reason=repr(e), level=logging.WARNING)

    def _close_devices(self, reason: str) -> None:
        for dev in self.devices.values():
            dev.close()

    def _last_status(self, reason: str) -> None:
        self.status.doc["stopped"] = reason
        for name, entry in self.status.doc["devices"].items():
            self.status.device(name, entry["url"], False, "STOPPED", reason)
        with self._status_lock:
            self._status_final = True
            self.status.write()

    def run(self) -> int:
        """Run until a signal or an error; 0 after a clean stop, 1 after an error."""
        self.reactor.handle_signals()
        devices = {k: getattr(self.settings.devices, k) for k in self.devices}
        logs.event(self.log, "started", reason=f"config {self.settings.config_file}",
                   state_dir=self.settings.state_dir, devices=devices)  # fmt: skip
        try:
            reason = self.reactor.run()
        finally:
            self.reactor.close()
            self.lock.release()
        logs.event(self.log, "stopped", reason=reason,
                   level=logging.ERROR if self.reactor.error else logging.INFO)  # fmt: skip
        return 1 if self.reactor.error is not None else 0

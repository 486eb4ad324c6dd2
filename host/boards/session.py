"""A board on a serial link, as a sans-I/O state machine: handshake, commands, telemetry, and
coming back by itself after an unplug or a reset.

Nothing here reads a clock or touches a port.  The caller (host/boards/serial_io.py, on the
reactor or stepped) feeds received bytes with `feed(data, now)`, writes what `poll(now)` returns,
calls `port_opened(now)` / `port_lost(now, reason)` as the port comes and goes, wakes it again
at `next_deadline()`, and reads what happened from `events()`.

One state variable, `state`, moved only through TRANSITIONS:

    PORT_DOWN --port_opened--> HANDSHAKE --hello_ok--> READY
                                   |  \\--hello_bad--> REFUSED
    READY --silent--> HANDSHAKE     (no frame for keepalive_s and the PING that asked failed)
    READY --hello_ok--> READY       (an unasked HELLO: the board restarted; commands in flight
                                     are failed, never resent into the new boot)
    READY --hello_bad--> REFUSED    (it came back with foreign firmware)
    REFUSED --hello_ok--> READY     (re-flashed and reset while we watched)
    any --port_lost--> PORT_DOWN

In HANDSHAKE the session asks for HELLO every `hello_retry_s` (an Arduino's bootloader holds the
board for up to ~2 s after the port opens), says once that no HELLO came within `hello_timeout_s`
(NoHello, with the advice), and keeps asking every `hello_slow_s` after that.  A HELLO is checked
with protocol.wire.handshake.check_hello: a foreign schema hash is refused with the `make flash`
line that fixes it.  Until a HELLO has been accepted nothing the board sends is decoded (a
foreign catalog's bytes mean something else); an accepted HELLO comes as StateChanged and then as
Telemetry (the message itself, for a complete log).
"""

from __future__ import annotations

from typing import Any

from protocol.wire import messages as M
from protocol.wire.errors import ProtocolError
from protocol.wire.frame import Frame, FrameDecoder, encode_frame
from protocol.wire.handshake import check_hello, describe
from protocol.wire.link import CommandDone, CommandFailed, Link, Received

# The events this session makes (their own module: RobotApp consumes them without the session).
from .events import Fault, NoHello, StateChanged, Telemetry  # noqa: F401 (importers take them here)

# -- states ---------------------------------------------------------------------------------------
PORT_DOWN = "PORT_DOWN"  # the port is not open (not yet, or unplugged)
HANDSHAKE = "HANDSHAKE"  # the port is open; asking for HELLO
READY = "READY"  # HELLO accepted: commands and telemetry flow
REFUSED = "REFUSED"  # HELLO refused (foreign schema, wrong board): waiting for a good one

# -- inputs ---------------------------------------------------------------------------------------
PORT_OPENED = "port_opened"
PORT_LOST = "port_lost"
HELLO_OK = "hello_ok"
HELLO_BAD = "hello_bad"
SILENT = "silent"

TRANSITIONS = {
    (PORT_DOWN, PORT_OPENED): HANDSHAKE,
    (PORT_DOWN, PORT_LOST): PORT_DOWN,
    (HANDSHAKE, HELLO_OK): READY,
    (HANDSHAKE, HELLO_BAD): REFUSED,
    (HANDSHAKE, PORT_LOST): PORT_DOWN,
    (READY, HELLO_OK): READY,
    (READY, HELLO_BAD): REFUSED,
    (READY, SILENT): HANDSHAKE,
    (READY, PORT_LOST): PORT_DOWN,
    (REFUSED, HELLO_OK): READY,
    (REFUSED, HELLO_BAD): REFUSED,
    (REFUSED, PORT_LOST): PORT_DOWN,
}

HELLO_RETRY_S = 0.25
HELLO_TIMEOUT_S = 3.0
HELLO_SLOW_S = 1.0
KEEPALIVE_S = 1.0  # READY and nothing heard for this long: PING; its failure means silent
LATE_HELLO_S = 0.6  # a HELLO this soon after our HELLO_REQ answers it (not a restart)


class BoardSessionError(ProtocolError):
    """A request the session cannot take now (a command while not READY); `reason` says why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class SessionStats:
    """The session's counters (the project's one stats shape: attributes and as_dict())."""

    def __init__(self) -> None:
        self.connects = 0  # HELLOs accepted (first connection and every restart)
        self.restarts = 0  # unasked HELLOs while READY: the board reset
        self.refusals = 0
        self.port_losses = 0
        self.silences = 0
        self.hello_requests = 0
        self.frames_before_hello = 0  # frames seen while no HELLO was accepted: not decoded
        self.commands_cancelled = 0  # in flight when the board went away or restarted
        self.unknown_messages = 0  # ids not in this catalog (after an accepted HELLO)

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class BoardSession:
    def __init__(
        self,
        port: str,
        expected_kind: int | None = None,
        schema_hash: int = M.SCHEMA_HASH,
        hello_retry_s: float = HELLO_RETRY_S,
        hello_timeout_s: float = HELLO_TIMEOUT_S,
        hello_slow_s: float = HELLO_SLOW_S,
        keepalive_s: float = KEEPALIVE_S,
    ) -> None:
        self.port = port  # named in every reason
        self.expected_kind = expected_kind
        self.schema_hash = schema_hash
        self.hello_retry_s = hello_retry_s
        self.hello_timeout_s = hello_timeout_s
        self.hello_slow_s = hello_slow_s
        self.keepalive_s = keepalive_s
        self.state = PORT_DOWN
        self.hello: dict | None = None  # the accepted HELLO's fields
        self.board = f"board on {port}"  # "nightstand board on /dev/ttyACM0" once known
        self.stats = SessionStats()
        self.decoder = FrameDecoder()
        self.link = Link(peer=self.board)
        self._events: list = []
        self._out = bytearray()
        self._handshake_at = 0.0
        self._next_ask = 0.0
        self._last_ask = -1e9
        self._asks = 0  # HELLO_REQs sent in this handshake
        self._unanswered = 0  # of those, asks whose HELLO may still come in
        self._no_hello_said = False
        self._last_rx = 0.0
        self._ping: int | None = None  # handle of our keep-alive PING
        self._ping_token = 0

    # -- the machine ------------------------------------------------------------------------------
    def _go(self, what: str, reason: str, **info: Any) -> None:
        new = TRANSITIONS.get((self.state, what))
        if new is None:
            raise BoardSessionError(f"{self.board}: {what} is not possible in {self.state}")
        old, self.state = self.state, new
        self._events.append(StateChanged(old, new, reason, **info))

    # -- what the port adapter calls --------------------------------------------------------------
    def port_opened(self, now: float) -> None:
        self.decoder = FrameDecoder()  # nothing half-received survives a reopen
        self._go(PORT_OPENED, f"{self.port} opened")
        self._start_handshake(now)

    def port_lost(self, now: float, reason: str) -> None:
        if self.state == PORT_DOWN:
            return
        self.stats.port_losses += 1
        self._cancel(f"{self.board} went away ({reason}); the command was not sent again")
        self._go(PORT_LOST, reason)

    def feed(self, data: bytes, now: float) -> None:
        """Bytes read from the port."""
        for frame in self.decoder.feed(data):
            self._last_rx = now
            self._frame(frame, now)

    def poll(self, now: float) -> bytes:
        """Run the timers (HELLO retries, keep-alive, retransmissions); the bytes to write."""
        if self.state == HANDSHAKE:
            if now >= self._next_ask:
                self._ask_hello(now)
            if not self._no_hello_said and now - self._handshake_at >= self.hello_timeout_s:
                self._no_hello_said = True
                self._events.append(NoHello(
                    f"no HELLO from {self.port} within {self.hello_timeout_s:.1f} s: check the "
                    "port, the baud rate (115200) and that the board runs Nightstand firmware "
                    "(make flash); still asking"
                ))  # fmt: skip
        elif self.state == READY:
            if self._ping is None and now - self._last_rx >= self.keepalive_s:
                self._ping_token = (self._ping_token + 1) & 0xFFFFFFFF
                ping = M.encode(M.PING, {"token": self._ping_token})
                self._ping = self.link.command(M.PING, ping, self._ms(now))
            for ev in self.link.poll(self._ms(now)):
                self._link_event(ev, now)
        out = bytearray(self._out)
        self._out = bytearray()
        for f in self.link.outgoing():
            out += encode_frame(f)
        return bytes(out)

    def next_deadline(self) -> float | None:
        """The `now` at which poll() has work to do (None: only bytes or the port can wake it)."""
        if self.state == HANDSHAKE:
            d = self._next_ask
            if not self._no_hello_said:
                d = min(d, self._handshake_at + self.hello_timeout_s)
            return d
        if self.state == READY:
            d = self.link.next_deadline()
            nxt = d / 1000.0 if d is not None else None
            if self._ping is None:
                k = self._last_rx + self.keepalive_s
                nxt = k if nxt is None else min(nxt, k)
            return nxt
        return None

    def events(self) -> list:
        ev, self._events = self._events, []
        return ev

    # -- commands ---------------------------------------------------------------------------------
    def command(self, msg: str | int, fields: dict | None, now: float) -> int:
        """Send a command; its CommandDone / CommandFailed event carries the returned handle."""
        if self.state != READY:
            raise BoardSessionError(
                f"{M.message_name(M.message_id(msg))} not sent: {self.board} is {self.state}"
                + (" (refused: see its error)" if self.state == REFUSED else ", not ready yet")
            )
        return self.link.command(M.message_id(msg), M.encode(msg, fields or {}), self._ms(now))

    def send(self, msg: str | int, fields: dict | None = None) -> None:
        """An unacknowledged message (rare towards a board); only when READY."""
        if self.state != READY:
            raise BoardSessionError(f"{self.board} is {self.state}: nothing can be sent to it")
        self.link.send(M.message_id(msg), M.encode(msg, fields or {}))

    # -- inside -----------------------------------------------------------------------------------
    @staticmethod
    def _ms(now: float) -> int:
        return int(now * 1000)

    def _start_handshake(self, now: float) -> None:
        self._asks = 0
        self._handshake_at = now
        self._next_ask = now
        self._no_hello_said = False

    def _ask_hello(self, now: float) -> None:
        self.stats.hello_requests += 1
        self._asks += 1
        self._out += encode_frame(Frame(0, M.HELLO_REQ))
        self._last_ask = now
        late = now - self._handshake_at >= self.hello_timeout_s
        self._next_ask = now + (self.hello_slow_s if late else self.hello_retry_s)

    def _cancel(self, reason: str) -> None:
        for ev in self.link.cancel_all(reason):
            self.stats.commands_cancelled += 1
            self._link_event(ev, None)

    def _frame(self, frame: Frame, now: float) -> None:
        if frame.msg_id == M.HELLO:
            self._on_hello(frame, now)
            return
        if self.state != READY:
            self.stats.frames_before_hello += 1
            return
        for ev in self.link.receive(frame, self._ms(now)):
            self._link_event(ev, now)

    def _on_hello(self, frame: Frame, now: float) -> None:
        try:
            hello = M.decode(M.HELLO, frame.payload)
        except ValueError:
            self.stats.frames_before_hello += 1
            return  # a HELLO that does not decode is a damaged frame; the next ask gets another
        if (
            self.state == READY
            and hello == self.hello
            and self._unanswered > 0
            and (now - self._last_ask < LATE_HELLO_S)
        ):
            self._unanswered -= 1  # the answer to one of our earlier asks, not a restart
            return
        if self.state == PORT_DOWN:
            return
        try:
            check_hello(hello, self.port, self.expected_kind, self.schema_hash, frame.legacy)
        except ProtocolError as e:
            self.stats.refusals += 1
            self._cancel(f"{self.board} was refused: {e}")
            self.hello = None
            self._go(HELLO_BAD, str(e), error=e)
            return
        restarted = self.state == READY
        if not restarted:
            # This HELLO may be the board's own boot HELLO (queued before we opened the port)
            # rather than an answer: any of our asks may still be answered.
            self._unanswered = self._asks
        if restarted:
            self.stats.restarts += 1
            self._cancel(f"{self.board} restarted before acknowledging it; not sent again")
        self.stats.connects += 1
        self.link.forget_peer()
        self.hello = hello
        kind = M.enum_name("BoardKind", hello["board_kind"])
        self.board = f"{kind.lower() if kind else 'unknown'} board on {self.port}"
        self.link.peer = self.board
        self._ping = None
        self._last_rx = now
        why = "the board restarted (HELLO while connected)" if restarted else "HELLO checked"
        self._go(HELLO_OK, f"{why}: {describe(hello)}", hello=hello, restarted=restarted)
        self._events.append(Telemetry(frame, hello))  # the HELLO itself, for a full log

    def _link_event(self, ev: Any, now: float | None) -> None:
        if isinstance(ev, (CommandDone, CommandFailed)) and ev.handle == self._ping:
            self._ping = None
            if isinstance(ev, CommandFailed) and now is not None and self.state == READY:
                self.stats.silences += 1
                self._cancel(f"{self.board} stopped answering; the command was not sent again")
                self._go(SILENT, f"{self.board} is silent: {ev.reason}")
                self._start_handshake(now)
            return
        if isinstance(ev, Received):
            if ev.frame.ack_req:  # boards send no commands to the host
                self.link.ack(ev.frame, M.ACK_STATUS_UNSUPPORTED)
                return
            if ev.fields is None:
                self.stats.unknown_messages += 1  # an id this catalog does not know
                return
            cls = Fault if ev.frame.msg_id == M.FAULT else Telemetry
            self._events.append(cls(ev.frame, ev.fields))
            return
        self._events.append(ev)  # CommandDone / CommandFailed for the caller

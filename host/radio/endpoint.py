"""One end of the room <-> robot radio link, as a sans-I/O object (CPython and MicroPython).

Layers, outermost last on the way out:
  catalog message  --M.encode-->  Link Frame (seq, ACK_REQ)  --frame.encode_body-->  body
  body  --session.Sessions.seal-->  signed RF payload  --xbee.tx_request-->  API frame
and the reverse on the way in (xbee.XBeeDecoder -> rx packet -> Sessions.open -> parse_body ->
Link.receive).  The reliable-command machinery is protocol.wire.link.Link: commands (PATH_COMMIT,
STOP, ...) are ACKed by the peer and retransmitted with the same seq until they are; telemetry is
sent once.  The XBee radio retries each frame at the MAC level by itself, so the Link only has to
cover what the radio gave up on; its timeouts are longer than on the board link because a radio
round trip is ~20 ms with rare 50..250 ms spikes.

    ep = RadioEndpoint(key, link_id=1, peer_keys={2: key}, dest64=ROBOT64, state=saved)
    save(ep.to_persist())                 # whenever it is not None (at start, and rarely after)
    h = ep.command("STOP", {"reason": M.STOP_REASON_HOST}, now)
    port.write(ep.poll(now))
    ep.feed(port.read(...), now)
    for ev in ep.events(): ...      # RadioMessage / CommandDone / CommandFailed / TxFailed / ...

Rules the object enforces:
- An RF payload never exceeds NP (84 bytes, ZigBee unicast; learnt from the radio with
  `at("NP")`): `send`/`command` raise MessageTooLargeError before anything is queued.
- Sessions (host/radio/session.py, docs/radio.md): nothing goes out until the peer has given this
  side a session (a handshake of one round trip at start, after a restart of either side and
  every 10 minutes); until then frames wait (at most MAX_HELD, never past their ttl).  Frames
  from before a restart of either side, replayed, stamped in the future or past their ttl are
  refused.
- Nothing is carried out late: a command has a deadline (default 2.5 s), fails with a reason when
  it passes, and the receiver refuses it after that on its own clock; STOP and PATH_COMMIT are
  never queued behind an outage.
- Received frames that fail any check are dropped, counted in `stats` and reported as Dropped
  events (forged ones rate-limited, with a ForgeryAlarm when they keep coming); they never reach
  the Link.
- A received command must be answered with `ack(message, status)` after acting on it (the Link
  then re-ACKs retransmissions without a second RadioMessage).  Commands with an id that is not
  in the catalog are answered UNKNOWN_MESSAGE here.

Nothing here reads a clock or touches a port.
"""

from protocol.wire import envelope
from protocol.wire import messages as M
from protocol.wire import xbee as X
from protocol.wire.errors import FrameError, ProtocolError
from protocol.wire.frame import HEADER_LEN, encode_body, parse_body
from protocol.wire.frame import MAX_PAYLOAD as BODY_MAX_PAYLOAD
from protocol.wire.link import CommandDone, CommandFailed, Link
from protocol.wire.stats import Counters

from .session import Sessions

NP_ZIGBEE = X.NP_ZIGBEE
NP_802 = X.NP_802
ZIGBEE = X.ZIGBEE
IEEE802 = X.IEEE802

# The link ids each gateway signs with (the room's frames carry 1, the robot's 2).
ROOM_LINK_ID = 1
ROBOT_LINK_ID = 2

# Radio link timing: the first retransmission after 100 ms (well above a normal radio round trip),
# doubling to 500 ms, 6 tries: a command fails after ~1.7 s without any ACK.
RTO_MS = 100
RTO_MAX_MS = 500
MAX_TRIES = 6
COMMAND_DEADLINE_S = 2.5  # a command not acknowledged by then fails and is never sent later
TELEMETRY_TTL_MS = 1000  # telemetry (and ACKs) older than this on arrival is refused
MAX_QUEUE = 8
MAX_HELD = 16  # frames waiting for a session (start-up, the peer restarted): oldest dropped
# Messages that make the robot move or stop: never queued behind an outage (protocol.wire.link).
MOTION = (M.STOP, M.PATH_COMMIT)
# Forged frames: an alarm when FORGED_ALARM of them arrive within FORGED_WINDOW_S, at most one
# alarm and FORGED_ALARM Dropped events per window (the counters still count every one).
FORGED_ALARM = 5
FORGED_WINDOW_S = 10.0

# Frame ids we use for TX requests: 1..255 (0 would ask the radio not to report).
_MAX_TRACKED = 64


class MessageTooLargeError(ProtocolError):
    """A message would make an RF payload larger than the radio's NP."""

    reason = "too_large"


class RadioMessage:
    """A catalog message from the peer.

    name, msg_id, fields: the message; seq: its link seq; command: True when it asks for an ACK
    (answer with endpoint.ack(message, status)); timestamp: the sender's envelope timestamp
    (10 us ticks of this side's session clock); ttl_ms: how long it was valid; src64: the radio it
    came from; rx_lost: frames of the peer lost so far (gaps in its seq), a link-quality figure.
    """

    def __init__(self, name, msg_id, fields, frame, timestamp, src64, rx_lost, ttl_ms=0):
        self.name = name
        self.msg_id = msg_id
        self.fields = fields
        self.frame = frame
        self.seq = frame.seq
        self.command = frame.ack_req
        self.timestamp = timestamp
        self.ttl_ms = ttl_ms
        self.src64 = src64
        self.rx_lost = rx_lost

    def __repr__(self):
        return "RadioMessage(%s, %r%s)" % (
            self.name, self.fields, ", command" if self.command else ""
        )  # fmt: skip


class TxFailed:
    """The local radio could not deliver a frame (its TX status): `name`/`text` say why."""

    def __init__(self, msg_name, seq, status, name, text, retries):
        self.msg_name = msg_name
        self.seq = seq
        self.status = status
        self.name = name
        self.text = text
        self.retries = retries

    def __repr__(self):
        return "TxFailed(%s seq %d: %s)" % (self.msg_name, self.seq, self.name)


class Dropped:
    """A received frame was dropped: reason is one of unsigned, unknown_link, forged,
    stale_session, replayed, future, expired, malformed, unknown_message; detail is a sentence."""

    def __init__(self, reason, detail):
        self.reason = reason
        self.detail = detail

    def __repr__(self):
        return "Dropped(%s: %s)" % (self.reason, self.detail)


class AtResponse:
    """Answer of the local radio to endpoint.at(): ok, status name, data (bytes)."""

    def __init__(self, command, ok, status_name, text, data):
        self.command = command
        self.ok = ok
        self.status_name = status_name
        self.text = text
        self.data = data

    def __repr__(self):
        return "AtResponse(%s %s %r)" % (self.command, self.status_name, self.data)


class ModemStatus:
    """Unsolicited radio status (hardware_reset, joined, ...): the radio rebooted or (re)joined."""

    def __init__(self, status, name):
        self.status = status
        self.name = name

    def __repr__(self):
        return "ModemStatus(%s)" % self.name


class ForgeryAlarm:
    """Forged frames are arriving: `count` within the last `window_s` (total: since start).
    Someone is sending with a wrong key (an attacker, or a gateway misconfigured)."""

    def __init__(self, count, window_s, total):
        self.count = count
        self.window_s = window_s
        self.total = total
        self.reason = "forged"

    def __repr__(self):
        return "ForgeryAlarm(%d forged frames in %.0f s, %d in all)" % (
            self.count, self.window_s, self.total
        )  # fmt: skip


class PeerRestarted:
    """The peer gateway restarted (a handshake from a new boot): commands it sent before mean
    nothing now, and its seq numbers start again."""

    def __init__(self, link_id):
        self.link_id = link_id

    def __repr__(self):
        return "PeerRestarted(link %d)" % self.link_id


class EndpointStats(Counters):
    NAMES = ("tx_ok", "tx_failed", "tx_status_stray", "too_large", "dropped", "unknown_message",
             "non_data_frames", "accepted", "unsigned", "unknown_link", "forged", "stale_session",
             "replayed", "future", "expired", "malformed", "held", "held_dropped", "held_expired",
             "forged_alarms", "events_suppressed")  # fmt: skip

    def __init__(self):
        Counters.__init__(self, self.NAMES)


class RadioEndpoint:
    """One end of the radio link.  See the module docstring.

    key: this side's signing key (bytes, >= 16); link_id: this side's link id (0..255);
    peer_keys: {peer link id: key} accepted from the peer; dest64: the peer radio's 64-bit address
    (8 bytes or int); escaped: AP=2 (True) or AP=1; state: what to_persist() returned in the
    previous run (None on the first start); np: the radio's maximum RF payload until the radio
    tells otherwise (at("NP")); protocol: "zigbee" (0x10/0x90/0x8B) or "802.15.4"
    (0x00/0x80+0x81/0x89); peer: how failures name the other side; rng: random source for the
    first boot number (tests); command_deadline_s, telemetry_ttl_ms, max_queue: see the module
    constants.
    """

    def __init__(
        self,
        key,
        link_id,
        peer_keys,
        dest64,
        escaped=True,
        state=None,
        np=None,
        protocol=ZIGBEE,
        rto_ms=RTO_MS,
        rto_max_ms=RTO_MAX_MS,
        max_tries=MAX_TRIES,
        peer="the peer gateway",
        rng=None,
        command_deadline_s=COMMAND_DEADLINE_S,
        telemetry_ttl_ms=TELEMETRY_TTL_MS,
        max_queue=MAX_QUEUE,
    ):
        if protocol not in (ZIGBEE, IEEE802):
            raise ValueError("protocol %r: expected 'zigbee' or '802.15.4'" % (protocol,))
        if isinstance(dest64, int):
            dest64 = dest64.to_bytes(8, "big")
        if len(dest64) != 8:
            raise ValueError("dest64 must be the peer radio's 8-byte address (SH+SL)")
        self.protocol = protocol
        self.dest64 = bytes(dest64)
        self.escaped = escaped
        self.np = np if np is not None else (NP_ZIGBEE if protocol == ZIGBEE else NP_802)
        self.sessions = Sessions(key, link_id, peer_keys, state, rng)
        self.link = Link(rto_ms, rto_max_ms, max_tries, window=1, peer=peer, max_queue=max_queue,
                         command_deadline_ms=int(command_deadline_s * 1000))  # fmt: skip
        self.decoder = X.XBeeDecoder(escaped=escaped)
        self.peer = peer
        self.telemetry_ttl_ms = telemetry_ttl_ms
        self._events = []
        self._raw_out = bytearray()  # AT frames and the like, written before link frames
        self._frame_id = 0
        self._tx_frames = {}  # XBee frame id -> (msg name, seq), until its TX status
        self._at_pending = {}  # frame id -> AT command
        self._held = []  # (frame, deadline_ms or None, held since ms): waiting for a session
        self._forged_times = []  # arrival times of recent forged frames
        self._alarm_until = -1e18
        self._drop_events = 0  # forged Dropped events in the current window
        self._drop_window_end = -1e18
        self.last_tx_failure = None
        self.stats = EndpointStats()

    # -- persistence and sessions ------------------------------------------------------------------
    def to_persist(self):
        """A dict to write durably now (host/radio/state_file.py), or None: pass what was written
        back as `state=` after a restart.  Written at start and very rarely after."""
        return self.sessions.to_persist()

    @property
    def session_up(self):
        """True when the peer has given us a session: frames go out instead of waiting."""
        return self.sessions.up

    # -- sending -----------------------------------------------------------------------------------
    def _payload(self, msg_name, fields, command):
        msg_id = M.message_id(msg_name)
        if command and msg_id not in M.COMMANDS:
            raise ValueError(
                "%s is not a command in the catalog: send it with send()" % M.NAMES[msg_id]
            )
        if not command and msg_id in M.COMMANDS:
            raise ValueError(
                "%s is a command: send it with command() so that it is acknowledged"
                % M.NAMES[msg_id]
            )
        payload = M.encode(msg_id, fields)
        size = envelope.OVERHEAD + HEADER_LEN + len(payload)
        if size > self.np or len(payload) > BODY_MAX_PAYLOAD:
            self.stats.too_large += 1
            raise MessageTooLargeError(
                "%s would be a %d-byte RF payload (%d envelope + %d header + %d payload), above "
                "the radio's NP of %d bytes (and the body limit of %d payload bytes): split it "
                "into smaller messages (paths go as PATH_CHUNKs)"
                % (
                    M.NAMES[msg_id],
                    size,
                    envelope.OVERHEAD,
                    HEADER_LEN,
                    len(payload),
                    self.np,
                    BODY_MAX_PAYLOAD,
                )  # fmt: skip
            )
        return msg_id, payload

    def send(self, msg_name, fields=None):
        """Queue an unacknowledged message (telemetry, events, PATH_CHUNK, PATH_STATUS)."""
        msg_id, payload = self._payload(msg_name, fields, False)
        self.link.send(msg_id, payload)

    def command(self, msg_name, fields, now, deadline_s=None):
        """Queue a reliable command; returns the handle its CommandDone/CommandFailed carries.

        deadline_s: the `now` by which it must be acknowledged (default now +
        command_deadline_s); the receiver refuses it after that too, on its own clock.  STOP and
        PATH_COMMIT are motion commands: never queued, and the newest decision wins: a newer one
        supersedes an older one, a STOP cancels a PATH_COMMIT still in flight, and a PATH_COMMIT
        a STOP still in flight (sent in an outage, it would otherwise be retransmitted once the
        link is back and stop the path decided after it; the receiver stops on the silence
        itself).
        """
        msg_id, payload = self._payload(msg_name, fields, True)
        now_ms = int(now * 1000)
        motion = msg_id in MOTION
        if msg_id == M.STOP:
            self.link.cancel(
                M.PATH_COMMIT, "PATH_COMMIT to %s was cancelled by a STOP before it was "
                "acknowledged" % self.peer,
            )  # fmt: skip
        elif msg_id == M.PATH_COMMIT:
            self.link.cancel(
                M.STOP, "STOP to %s was superseded by a newer PATH_COMMIT before it was "
                "acknowledged" % self.peer,
            )  # fmt: skip
        deadline = None if deadline_s is None else int(deadline_s * 1000)
        return self.link.command(msg_id, payload, now_ms, deadline, motion)

    def ack(self, received, status=M.ACK_STATUS_OK):
        """Acknowledge a received command after acting on it (or refusing it with a status)."""
        if not received.command:
            raise ValueError("%s was not sent as a command: nothing to ACK" % received.name)
        self.link.ack(received.frame, status)

    def busy(self):
        """True while commands are in flight or queued."""
        return self.link.busy()

    def at(self, command, parameter=b""):
        """Send an AT command to the local radio (query with no parameter); see AtResponse."""
        fid = self._next_frame_id()
        self._at_pending[fid] = command
        self._raw_out += X.encode_frame(X.at_command(fid, command, parameter), self.escaped)

    def _next_frame_id(self):
        self._frame_id = self._frame_id % 255 + 1
        return self._frame_id

    def poll(self, now):
        """Run the timers (handshake, retransmissions, deadlines); return the bytes to write."""
        now_ms = int(now * 1000)
        for rf in self.sessions.poll(now):
            self._raw_out += self._tx(rf, "handshake", 0)
        self._session_events(now)
        for ev in self.link.poll(now_ms):
            if isinstance(ev, CommandFailed) and ev.status is None:
                if not self.sessions.up:
                    ev.reason += "; no session with %s (its handshake went unanswered)" % self.peer
                elif self.last_tx_failure:
                    ev.reason += "; the radio last reported: " + self.last_tx_failure
            self._events.append(ev)
        out = self._raw_out  # AT frames and handshakes, written before the link's frames
        for frame, deadline in self.link.outgoing_timed():
            for i in range(len(self._held)):
                if self._held[i][0] is frame:  # a retransmission of a frame still waiting
                    del self._held[i]
                    self.stats.held -= 1
                    break
            self._held.append((frame, deadline, now_ms))
            self.stats.held += 1
        if len(self._held) > MAX_HELD:
            self.stats.held_dropped += len(self._held) - MAX_HELD
            self._held = self._held[len(self._held) - MAX_HELD :]
        if not out and (not self.sessions.up or not self._held):
            return b""  # the usual case: nothing made on every pass of a main loop
        self._raw_out = bytearray()
        if not self.sessions.up:
            return bytes(out)
        for frame, deadline, since in self._held:
            if deadline is None:
                ttl = self.telemetry_ttl_ms - (now_ms - since)
            else:
                ttl = deadline - now_ms
            if ttl <= 0:
                self.stats.held_expired += 1  # never sent late
                continue
            rf = self.sessions.seal(encode_body(frame), now, ttl)
            out += self._tx(rf, M.NAMES.get(frame.msg_id, "0x%02x" % frame.msg_id), frame.seq)
        self.stats.held -= len(self._held)
        self._held = []
        return bytes(out)

    def _tx(self, rf, name, seq):
        fid = self._next_frame_id()
        self._tx_frames[fid] = (name, seq)
        if len(self._tx_frames) > _MAX_TRACKED:
            # A radio that never reports (frame ids wrapped, or statuses lost on the UART).
            for k in list(self._tx_frames)[: len(self._tx_frames) - _MAX_TRACKED]:
                del self._tx_frames[k]
        if self.protocol == ZIGBEE:
            fd = X.tx_request(fid, self.dest64, rf)
        else:
            fd = X.tx64(fid, self.dest64, rf)
        return X.encode_frame(fd, self.escaped)

    def _session_events(self, now):
        for ev in self.sessions.events():
            if ev.kind == "peer_session" and ev.restarted:
                self.link.forget_peer()  # its seqs start again: no false duplicates
                self._events.append(PeerRestarted(ev.link_id))
                self.sessions.handshake(now)  # the session it gave us died with it

    def next_deadline(self):
        """Seconds at which poll() has timer work to do, or None."""
        if self._held and self.sessions.up:
            return 0.0
        best = self.sessions.next_deadline()
        d = self.link.next_deadline()  # no list: asked on every pass of a main loop
        if d is not None and (best is None or d / 1000.0 < best):
            best = d / 1000.0
        return best

    # -- receiving ---------------------------------------------------------------------------------
    def feed(self, data, now):
        """Bytes read from the radio's serial port."""
        for frame in self.decoder.feed(data):
            self._frame(frame, now)

    def serial_reset(self):
        """The port was reopened: drop a half-received API frame (counted as truncated)."""
        self.decoder.flush()

    def _frame(self, d, now):
        n = d.name
        f = d.fields
        if n == "rx_packet" or n == "rx64" or n == "rx16":
            self._rf(f["data"], f.get("src64"), now)
        elif n == "tx_status" or n == "tx_status_802":
            self._tx_status(d)
        elif n == "at_response":
            self._at_response(d)
        elif n == "modem_status":
            s = f["status"]
            self._events.append(ModemStatus(s, X.MODEM_STATUS_NAMES.get(s, "0x%02x" % s)))
        else:
            self.stats.non_data_frames += 1

    def _drop(self, reason, detail, now=0.0):
        self.stats.dropped += 1
        setattr(self.stats, reason, getattr(self.stats, reason) + 1)
        if reason == "forged":
            self._forged(now)
            if now >= self._drop_window_end:
                self._drop_window_end = now + FORGED_WINDOW_S
                self._drop_events = 0
            if self._drop_events >= FORGED_ALARM:
                self.stats.events_suppressed += 1  # a flood must not flood the application
                return
            self._drop_events += 1
        self._events.append(Dropped(reason, detail))

    def _forged(self, now):
        t = self._forged_times
        t.append(now)
        while t and t[0] <= now - FORGED_WINDOW_S:
            t.pop(0)
        if now >= self._alarm_until and len(t) >= FORGED_ALARM:
            self._alarm_until = now + FORGED_WINDOW_S
            self.stats.forged_alarms += 1
            self._events.append(ForgeryAlarm(len(t), FORGED_WINDOW_S, self.stats.forged))

    def _rf(self, payload, src64, now):
        try:
            opened = self.sessions.open(payload, now)
        except ProtocolError as e:
            self._drop(getattr(e, "reason", "malformed"), str(e), now)
            return
        finally:
            self._flush_session_replies(now)
        if opened is None:
            return  # a handshake frame
        self.stats.accepted += 1
        ts = opened.timestamp
        try:
            frame = parse_body(opened.body)
        except FrameError as e:
            self._drop("malformed", str(e))
            return
        before = self.link.stats.rx_malformed
        for ev in self.link.receive(frame, int(now * 1000)):
            if isinstance(ev, CommandDone) or isinstance(ev, CommandFailed):  # from an ACK
                self._events.append(ev)
                continue
            if ev.fields is None:
                if frame.ack_req:
                    self.link.ack(frame, M.ACK_STATUS_UNKNOWN_MESSAGE)
                self._drop(
                    "unknown_message",
                    "message id 0x%02x is not in this catalog (schema 0x%08x): update the "
                    "gateway that sent it or this one" % (frame.msg_id, M.SCHEMA_HASH),
                )
                continue
            self._events.append(
                RadioMessage(
                    M.NAMES[frame.msg_id],
                    frame.msg_id,
                    ev.fields,
                    frame,
                    ts,
                    src64,
                    self.link.stats.rx_lost,
                    opened.ttl_ms,
                )  # fmt: skip
            )
        if self.link.stats.rx_malformed != before:
            self._drop(
                "malformed",
                "payload of %s does not fit its message"
                % M.NAMES.get(frame.msg_id, "0x%02x" % frame.msg_id),
            )

    def _flush_session_replies(self, now):
        # Handshake answers go out with the next poll(), before any data.
        for rf in self.sessions.poll(now):
            self._raw_out += self._tx(rf, "handshake", 0)
        self._session_events(now)

    def _tx_status(self, d):
        fid = d.fields["frame_id"]
        sent = self._tx_frames.pop(fid, None)
        if sent is None:
            self.stats.tx_status_stray += 1
            return
        ok, name, text = X.delivery_outcome(d)
        if ok:
            self.stats.tx_ok += 1
            self.last_tx_failure = None
            return
        self.stats.tx_failed += 1
        self.last_tx_failure = "%s (%s)" % (name, text)
        if sent[0] == "handshake":
            return  # retried by the session layer; a command that fails says why
        retries = d.fields.get("retries", 0)
        status = d.fields.get("delivery", d.fields.get("status"))
        self._events.append(TxFailed(sent[0], sent[1], status, name, text, retries))

    def _at_response(self, d):
        f = d.fields
        command = self._at_pending.pop(f["frame_id"], f["command"])
        ok, name, text = X.delivery_outcome(d)
        data = bytes(f["data"])
        if ok and command.upper() == "NP" and data:
            self.np = int.from_bytes(data, "big")
        self._events.append(AtResponse(command, ok, name, text, data))

    def events(self):
        """Events since the last call, oldest first."""
        ev = self._events
        self._events = []
        return ev

    def all_stats(self):
        """Counters of every layer, as one dict of plain values."""
        return {
            "radio": self.stats.as_dict(),
            "session": self.sessions.stats.as_dict(),
            "link": self.link.stats.as_dict(),
            "serial": self.decoder.stats.as_dict(),
            "np": self.np,
        }


class PeerLearningEndpoint(RadioEndpoint):
    """A RadioEndpoint whose peer address may be learnt (learn=True, the config's peer "auto"):
    frames go out by broadcast until the peer's radio has proved itself (a CHALLENGE that echoes
    our fresh SYN nonce, or a fresh data frame in a session we made: neither can be replayed or
    forged without the key), then to that address (`learnt`)."""

    def __init__(self, *args, learn=False, **kw):
        RadioEndpoint.__init__(self, *args, **kw)
        self.learning = learn
        self.learnt = None

    def _rf(self, payload, src64, now):
        accepted = self.stats.accepted
        handshakes = self.sessions.stats.handshakes
        RadioEndpoint._rf(self, payload, src64, now)
        if (
            self.learning
            and src64
            and (accepted != self.stats.accepted or handshakes != self.sessions.stats.handshakes)
        ):
            self.dest64 = self.learnt = bytes(src64)
            self.learning = False


__all__ = (
    "AtResponse",
    "CommandDone",
    "CommandFailed",
    "Dropped",
    "ForgeryAlarm",
    "MessageTooLargeError",
    "ModemStatus",
    "PeerLearningEndpoint",
    "PeerRestarted",
    "RadioEndpoint",
    "RadioMessage",
    "TxFailed",
)

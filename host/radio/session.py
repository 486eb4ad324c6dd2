"""Radio sessions: who may send what to whom, and when it stops being valid (docs/radio.md).

Sans-I/O and MicroPython-compatible.  One object per gateway holds both halves:
- incoming: for each peer link id, the one live session this side made for it.  A session is
  made on every SYN, so a frame signed before either side restarted (or before the last
  handshake) names a dead session and is refused.  Within a session: timestamps only go forward
  (replays refused), a timestamp ahead of this side's session clock is refused and never adopted
  (so it cannot block later frames), and a frame whose ttl has run out on this side's clock is
  refused (a command held back is never carried out).
- outgoing: the session the peer made for us, learnt from its CHALLENGE, which must echo our
  latest SYN nonce (a replayed CHALLENGE is ignored); our timestamps estimate the peer's session
  clock from that CHALLENGE, so "expired" is judged on the receiver's clock.

Session ids are this side's boot counter (persisted, one write per start) and a per-boot
counter: unique for the life of the gateway without trusting a random generator.  Nothing else
is persisted: a restart of either side makes new sessions, so no high-water mark has to survive
it.  `to_persist()` says what to write (host/radio/state_file.py writes it atomically).
"""

from struct import pack, unpack_from

from protocol.wire import envelope as E
from protocol.wire.errors import ExpiredError, FutureError, ReplayError, StaleSessionError
from protocol.wire.stats import Counters

TPS = E.TICKS_PER_SECOND
SYN_RTO_S = 0.1  # first SYN retry; doubles up to SYN_RTO_MAX_S
SYN_RTO_MAX_S = 0.4  # a peer that comes up is heard within this (the lockout after both restart)
REKEY_S = 600.0  # a fresh handshake this often bounds the clock drift a session accumulates
FUTURE_TOLERANCE_S = 0.05  # receiver clock vs the sender's estimate of it (jitter)
DRIFT_PPM = 200  # two crystals of +-100 ppm
NOSESSION_INTERVAL_S = 0.2  # at most one NOSESSION per peer this often (no amplification)
# A SYN from an earlier boot of the peer than the one its live session was made for is refused
# while that session has carried a frame within this long (a handshake captured off the air
# and replayed must not end it); after that it is honoured (the peer may have lost its state
# file and started again at a lower, random boot: locked out for at most this, plus a SYN retry).
PEER_QUIET_S = 2.0
_NOTHING = ()  # what poll() and events() return when empty: nothing allocated


def _random_u32(rng):
    if rng is not None:
        return rng() & 0xFFFFFFFF
    try:
        import os

        return unpack_from("<I", os.urandom(4), 0)[0]
    except (ImportError, AttributeError, NotImplementedError):
        import random

        return random.getrandbits(32)


class _Incoming:
    def __init__(self, sid, nonce, created, peer_boot):
        self.sid = sid
        self.nonce = nonce  # the SYN that made it: the same SYN again only re-announces it
        self.created = created
        self.hw = -1  # the newest timestamp accepted
        self.heard = created  # when the last frame of this session was accepted
        self.peer_boot = peer_boot
        self.next_nosession = 0.0


class SessionEvent:
    """What the session layer tells the endpoint: kind is "up" (our outgoing session to link_id
    is live), "peer_session" (a peer made a new session with us; restarted: its boot changed)."""

    def __init__(self, kind, link_id, restarted=False):
        self.kind = kind
        self.link_id = link_id
        self.restarted = restarted

    def __repr__(self):
        return "SessionEvent(%s, link %d%s)" % (
            self.kind,
            self.link_id,
            ", restarted" if self.restarted else "",
        )


class Sessions:
    """key: own key; link_id: own link id; peer_keys: {peer link id: key}; state: what
    to_persist() returned last time (None on first start); rng: a callable giving random ints
    (tests), default os.urandom."""

    def __init__(self, key, link_id, peer_keys, state=None, rng=None, rekey_s=REKEY_S):
        if not 0 <= link_id <= 0xFF:
            raise ValueError("link_id must be 0..255, got %r" % (link_id,))
        self.mac = E.Mac(E.check_key(key))
        self.link_id = link_id
        self.macs = {}
        for lid in peer_keys:
            self.macs[lid] = E.Mac(E.check_key(peer_keys[lid], "peer key for link %d" % lid))
        if link_id in peer_keys:
            raise ValueError(
                "link id %d is both ours and a peer's: give each gateway its own" % link_id
            )
        self.rng = rng
        self.rekey_s = rekey_s
        boot = None
        if state is not None:
            boot = state.get("boot")
            if not isinstance(boot, int) or not 0 <= boot <= 0xFFFFFFFF:
                raise ValueError("persisted radio state has no valid boot counter: %r" % (state,))
        # A first start begins at a random boot, so that a lost state file is unlikely to
        # reuse old session ids.
        self.boot = ((boot + 1) if boot is not None else (_random_u32(rng) >> 1)) & 0xFFFFFFFF
        self._persist = {"boot": self.boot}
        self._counter = 0  # sessions made (incoming) and SYNs sent this boot
        self._in = {}
        # outgoing
        self.out_sid = None
        self.out_link = None  # the peer link id that made it
        self._epoch = None  # local time at which the peer's session clock read 0 (estimate)
        self._last_ts = 0
        self._nonce = None
        self._syn_due = 0.0
        self._syn_rto = SYN_RTO_S
        self._rekey_at = None
        self._out = []  # control payloads to send
        self._events = []
        self.stats = Counters(("sessions_made", "handshakes", "syn_sent", "stale_challenge",
                               "nosession_sent", "nosession_heeded", "stale_syn"))  # fmt: skip

    # -- persistence -----------------------------------------------------------------------------
    def to_persist(self):
        """A dict to write durably now (before relying on it), or None when nothing changed."""
        p = self._persist
        self._persist = None
        return p

    def _next_counter(self):
        self._counter += 1
        if self._counter > 0xFFFF:  # 65535 sessions in one boot: move to a new boot number
            self.boot = (self.boot + 1) & 0xFFFFFFFF
            self._counter = 1
            self._persist = {"boot": self.boot}
        return self._counter

    def _new_sid(self):
        return pack("<IH", self.boot, self._next_counter())

    # -- outgoing --------------------------------------------------------------------------------
    @property
    def up(self):
        return self.out_sid is not None

    def handshake(self, now):
        """Drop our outgoing session and ask the peer for a new one (start, rekey, NOSESSION)."""
        self.out_sid = None
        self._nonce = pack("<II", self.boot, self._next_counter())
        self._syn_due = now
        self._syn_rto = SYN_RTO_S

    def poll(self, now):
        """Control payloads to transmit now (SYNs and their retries, answers, rekeys)."""
        if self._nonce is None:
            self.handshake(now)
        if self.out_sid is not None and self._rekey_at is not None and now >= self._rekey_at:
            self.handshake(now)
        if self.out_sid is None and now >= self._syn_due:
            self._syn_due = now + self._syn_rto
            self._syn_rto = min(self._syn_rto * 2, SYN_RTO_MAX_S)
            self.stats.syn_sent += 1
            self._control(E.syn(self._nonce))
        out = self._out
        if not out:
            return _NOTHING  # the usual case: no list made on every pass of a main loop
        self._out = []
        return out

    def next_deadline(self):
        if self._nonce is None:
            return 0.0
        if self.out_sid is None:
            return self._syn_due
        return self._rekey_at

    def _control(self, body):
        self._out.append(E.seal(self.mac, self.link_id, E.NO_SESSION, 0, 0, body))

    def seal(self, body, now, ttl_ms):
        """The signed payload for `body` in our outgoing session, or None when there is none."""
        if self.out_sid is None:
            return None
        ts = int((now - self._epoch) * TPS)
        if ts <= self._last_ts:
            ts = self._last_ts + 1
        self._last_ts = ts
        return E.seal(self.mac, self.link_id, self.out_sid, ts, max(0, min(E.TTL_MAX_MS, ttl_ms)),
                      body)  # fmt: skip

    # -- incoming --------------------------------------------------------------------------------
    def open(self, payload, now):
        """The Opened data frame, or None for a handshake frame (handled here); raises an
        EnvelopeError (with `reason`) for anything refused."""
        o = E.open_signed(payload, self.macs)
        if o.control:
            self._on_control(o, now)
            return None
        s = self._in.get(o.link_id)
        if s is None or o.session != s.sid:
            if s is not None and now >= s.next_nosession:
                s.next_nosession = now + NOSESSION_INTERVAL_S
                self._nosession(o)
            elif s is None:
                # No session with this peer at all (we restarted): tell it, rate-limited.
                s0 = self._in.setdefault(o.link_id, _Incoming(None, None, now, None))
                if now >= s0.next_nosession:
                    s0.next_nosession = now + NOSESSION_INTERVAL_S
                    self._nosession(o)
            raise StaleSessionError(
                "radio frame on link %d belongs to a session that is not live here (from before "
                "a restart or the last handshake): refused" % o.link_id
            )
        clock = int((now - s.created) * TPS)
        if o.timestamp <= s.hw:
            raise ReplayError(
                "radio frame on link %d has timestamp %d, not newer than %d: replayed or "
                "duplicated" % (o.link_id, o.timestamp, s.hw)
            )
        tol = int(FUTURE_TOLERANCE_S * TPS) + (clock * DRIFT_PPM) // 1000000
        if o.timestamp > clock + tol:
            raise FutureError(
                "radio frame on link %d is stamped %.3f s ahead of this side's session clock: "
                "refused (not adopted)" % (o.link_id, (o.timestamp - clock) / TPS)
            )
        age = clock - o.timestamp
        if age > o.ttl_ms * (TPS // 1000) + tol:
            raise ExpiredError(
                "radio frame on link %d arrived %.3f s after it was sent, past its %d ms ttl: "
                "refused" % (o.link_id, age / TPS, o.ttl_ms)
            )
        s.hw = o.timestamp
        s.heard = now
        return o

    def _nosession(self, o):
        self.stats.nosession_sent += 1
        self._control(E.nosession(o.session, o.timestamp))

    def _on_control(self, o, now):
        try:
            kind, f = E.parse_control(o.body)
        except ValueError:
            kind = None
        if kind is None:
            raise StaleSessionError("signed handshake frame on link %d is malformed" % o.link_id)
        if kind == E.SYN:
            self._on_syn(o.link_id, f["nonce"], now)
        elif kind == E.CHALLENGE:
            self._on_challenge(o.link_id, f, now)
        else:
            # Heed it only for a frame we really sent in our current session: a replayed old
            # NOSESSION names a dead session and changes nothing.
            if self.out_sid is not None and f["session"] == self.out_sid:
                if f["timestamp"] <= self._last_ts and self.out_link == o.link_id:
                    self.stats.nosession_heeded += 1
                    self.handshake(now)

    def _on_syn(self, link_id, nonce, now):
        s = self._in.get(link_id)
        peer_boot, peer_n = unpack_from("<II", nonce, 0)
        if s is not None and s.nonce is not None and s.nonce != nonce:
            boot, n = unpack_from("<II", s.nonce, 0)
            if boot == peer_boot and peer_n < n:
                # An older SYN of the peer's current run (replayed): it must not end the live
                # session.
                self.stats.stale_syn += 1
                return
            if peer_boot < boot and now - s.heard < PEER_QUIET_S:
                # A SYN of an earlier run of the peer (captured, replayed) while the run that
                # made the live session is still talking: it cannot be newer.  (Boots start
                # below 2**31 and only count up: no wrap to compare across.)
                self.stats.stale_syn += 1
                return
        if s is None or s.sid is None or s.nonce != nonce:
            # A new session: every earlier one of this peer is dead from now on.
            restarted = s is not None and s.peer_boot is not None and s.peer_boot != peer_boot
            s = _Incoming(self._new_sid(), nonce, now, peer_boot)
            self._in[link_id] = s
            self.stats.sessions_made += 1
            self._events.append(SessionEvent("peer_session", link_id, restarted))
        # The same SYN again (its answer was lost, or it is replayed): announce the same session.
        self._control(E.challenge(nonce, s.sid, int((now - s.created) * TPS)))

    def _on_challenge(self, link_id, f, now):
        if self._nonce is None or f["echo"] != self._nonce:
            self.stats.stale_challenge += 1
            return
        epoch = now - f["clock"] / TPS
        if self.out_sid == f["session"] and self.out_link == link_id:
            # A repeated answer: keep the estimate that waited least in the radio.
            if epoch < self._epoch:
                self._epoch = epoch
            return
        self.out_sid = f["session"]
        self.out_link = link_id
        self._epoch = epoch
        self._last_ts = 0
        self._rekey_at = now + self.rekey_s
        self.stats.handshakes += 1
        self._events.append(SessionEvent("up", link_id))

    def events(self):
        ev = self._events
        if not ev:
            return _NOTHING
        self._events = []
        return ev

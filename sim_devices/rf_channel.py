"""The simulated 2.4 GHz channel between emulated XBee radios: a pure (sans-I/O) object.

Events in, events out, time passed in: `transmit(now, Transmission)` decides the whole fate of a
frame at once (attempts, losses, retries, delivery time, TX status), with one seeded RNG, and
queues the resulting `Delivery` / `TxResult` events; `poll(now)` hands back the ones that are due
and `next_deadline()` says when the next one is.  No threads, no clock: a test drives it with
made-up times, and the same seed with the same calls gives the same events.

Channel model (all parameters settable at run time; a change applies to frames transmitted after
it, a frame already decided keeps its fate):

- Latency of one attempt (radio queue + CSMA + airtime + stack, what the paper's "~8 ms between
  transmissions" measured): `LatencyModel`, a lognormal body plus rare long spikes.  Defaults:
  overall mean 8 ms, lognormal shape sigma 0.5 (p50 ~5.7 ms, p99 ~19 ms for the body), and with
  probability 1 % a spike uniform in 50..250 ms on top (the paper's one unexplained long delay).
  The body's mean is chosen so that the *overall* mean, spikes included, is `mean_s`.
- Loss: each attempt (data frame + its MAC ACK) is lost with probability `loss`.  A lost attempt
  costs its latency plus `ack_timeout_s` (1 ms) of waiting for the ACK.
- Fades: with probability `fade` a frame meets a fade that outlasts all its attempts (losses
  come in bursts: the retries follow within milliseconds, in the same fade), so it is lost
  whatever the retries; a broadcast likewise.  Drawn only while `fade` > 0, so a night without
  fades keeps the RNG stream it had.
- Retries: a unicast gets 1 + `retries` attempts (the radio's RR, default 3); ZigBee TX option
  0x01 (802.15.4: 0x01 "no ACK") allows one.  The TX status reports the retry count; when every
  attempt fails: 0x01 MAC ACK failure (802.15.4: no ACK), or 0x02 CCA failure if the last attempt
  found the channel jammed.
- Jamming (`jam(now, seconds)`): an attempt starting in the window fails clear-channel assessment
  after `cca_fail_s` (5 ms, about the CSMA-CA backoffs a real MAC does before giving up).
- A cut (`cut(now, seconds)`: the robot behind a wall, out of range): every attempt starting in
  the window is lost, as with `loss` = 1 (the RNG is drawn as usual).
- Capture (`capture(True)`: a sniffer on the air): every frame transmitted from then on is kept
  (at most CAPTURE_MAX, oldest dropped), lost ones too; `captured()` hands them back.  `inject(now,
  src, dst, data)` puts a frame on the air as if radio `src` sent it (an attacker's replay or
  forgery, close by): `dst` hears it at once, unless it is powered off.
- Each radio transmits one frame at a time: a frame queued behind another starts when the
  previous one's last attempt ends (so a burst shows the queueing a real radio has).
- Broadcast: one attempt, no ACK, no retries; every other radio of the network hears it unless
  its own loss draw says otherwise; the TX status is success (as ZigBee reports it).
- ZigBee addressing: a 64-bit destination not in the network is looked for with address
  discovery and reported after `discovery_timeout_s` (250 ms; real radios take seconds) as
  0x24 address not found, discovery status 0x01.  The first unicast to a 64-bit address with
  16-bit 0xFFFE reports discovery status 0x01 (address discovery), later ones 0x00.  Addressed to
  itself: 0x23.  dest64 0 means the coordinator.  802.15.4 has no discovery: an unknown address
  simply gets no ACK.
- A radio is in the network when its protocol and PAN ID match; a radio that is powered off
  (`Node.up` False) hears nothing and ACKs nothing.
"""

from __future__ import annotations

import heapq
import math
import random
from collections import deque
from dataclasses import dataclass, field

from protocol.wire import xbee as _X

# The radios' wire facts are defined once, in protocol.wire.xbee; these are its names for them.
ZIGBEE = _X.ZIGBEE
IEEE802 = _X.IEEE802
PROTOCOLS = _X.PROTOCOLS

ADDR64_COORDINATOR = _X.ADDR64_COORDINATOR
ADDR64_BROADCAST = _X.ADDR64_BROADCAST
ADDR64_UNKNOWN = _X.ADDR64_UNKNOWN
ADDR16_UNKNOWN = _X.ADDR16_UNKNOWN
ADDR16_BROADCASTS = _X.ADDR16_BROADCASTS

# Delivery statuses (ZigBee 0x8B; the 802.15.4 0x89 codes 0..2 mean the same things).
SUCCESS = _X.DELIVERY_SUCCESS
MAC_ACK_FAILURE = _X.DELIVERY_MAC_ACK_FAILURE
CCA_FAILURE = _X.DELIVERY_CCA_FAILURE
SELF_ADDRESSED = _X.DELIVERY_SELF_ADDRESSED
ADDRESS_NOT_FOUND = _X.DELIVERY_ADDRESS_NOT_FOUND
PAYLOAD_TOO_LARGE = _X.DELIVERY_PAYLOAD_TOO_LARGE

DISCOVERY_NONE = _X.DISCOVERY_NONE
DISCOVERY_ADDRESS = _X.DISCOVERY_ADDRESS

OPT_NO_RETRIES = _X.OPT_NO_RETRIES
OPT_802_NO_ACK = _X.OPT_802_NO_ACK
OPT_802_BROADCAST_PAN = _X.OPT_802_BROADCAST_PAN

CAPTURE_MAX = 4096  # frames a capture keeps (a sniffer's buffer)


@dataclass
class LatencyModel:
    """Per-attempt latency: lognormal body + rare uniform spikes; `mean_s` is the overall mean."""

    mean_s: float = 0.008
    sigma: float = 0.5
    tail_p: float = 0.01
    tail_s: tuple[float, float] = (0.05, 0.25)

    def __post_init__(self) -> None:
        lo, hi = self.tail_s
        if self.sigma < 0 or not 0.0 <= self.tail_p < 1.0 or not 0.0 <= lo <= hi:
            raise ValueError(
                f"bad latency model {self}: need sigma >= 0, 0 <= tail_p < 1, 0 <= lo <= hi"
            )
        if self.body_mean_s <= 0:
            raise ValueError(
                f"latency mean {self.mean_s * 1e3:.2f} ms is too small for its spikes "
                f"(p={self.tail_p}, {lo * 1e3:.0f}..{hi * 1e3:.0f} ms): "
                "lower tail_p or raise the mean"
            )

    @property
    def body_mean_s(self) -> float:
        lo, hi = self.tail_s
        return self.mean_s - self.tail_p * (lo + hi) / 2

    def sample(self, rng: random.Random) -> float:
        # Always the same number of draws per sample, so one setting never shifts the RNG stream
        # of the next frame differently from another.
        body = self.body_mean_s
        mu = math.log(body) - self.sigma**2 / 2  # lognormal mean = exp(mu + sigma^2 / 2)
        x = rng.lognormvariate(mu, self.sigma) if self.sigma > 0 else body
        spike = rng.random() < self.tail_p
        extra = rng.uniform(*self.tail_s)
        return x + (extra if spike else 0.0)


@dataclass
class Node:
    """What the channel knows of a radio.  The radio owns it and keeps it up to date."""

    name: str
    addr64: bytes
    addr16: bytes = ADDR16_UNKNOWN
    protocol: str = ZIGBEE
    pan_id: int = 0
    coordinator: bool = False
    end_device: bool = False
    up: bool = True
    retries: int = 3  # the radio's RR


@dataclass
class Transmission:
    """A frame a radio was asked to send.  `api` is the request frame: tx_request, tx64 or tx16."""

    src: str
    api: str
    frame_id: int
    data: bytes
    dest64: bytes = ADDR64_UNKNOWN
    dest16: bytes = ADDR16_UNKNOWN
    options: int = 0


@dataclass
class Delivery:
    """A frame arriving at radio `dst`.  `src16` is None when the sender used 64-bit addressing."""

    at: float
    dst: str
    src64: bytes
    src16: bytes | None
    data: bytes
    broadcast: bool
    acked: bool
    from_end_device: bool
    protocol: str
    pan_broadcast: bool = False


@dataclass
class TxResult:
    """The TX status radio `src` reports for frame `frame_id` (the radio skips frame id 0)."""

    at: float
    src: str
    api: str
    frame_id: int
    status: int
    retries: int = 0
    dest16: bytes = ADDR16_UNKNOWN
    discovery: int = DISCOVERY_NONE


@dataclass
class NodeStats:
    sent: int = 0  # frames handed to the channel
    attempts: int = 0
    lost: int = 0  # attempts sent but not acknowledged (or not heard)
    cca_failures: int = 0  # attempts that found the channel jammed
    retries: int = 0
    delivered: int = 0  # unicasts acknowledged, broadcasts sent
    failed: int = 0  # unicasts that ran out of attempts
    not_found: int = 0
    self_addressed: int = 0
    broadcasts: int = 0
    received: int = 0  # frames this radio heard


@dataclass
class RfChannel:
    seed: int = 0
    latency: LatencyModel = field(default_factory=LatencyModel)
    loss: float = 0.0
    fade: float = 0.0
    ack_timeout_s: float = 0.001
    cca_fail_s: float = 0.005
    discovery_timeout_s: float = 0.25

    def __post_init__(self) -> None:
        self.set_loss(self.loss)
        self.set_fade(self.fade)
        self._fading = False  # the frame being transmitted meets a fade
        self.rng = random.Random(self.seed)
        self.nodes: dict[str, Node] = {}
        self.node_stats: dict[str, NodeStats] = {}
        self._events: list[tuple[float, int, Delivery | TxResult]] = []
        self._seq = 0
        self._busy_until: dict[str, float] = {}
        self._known: dict[str, set[bytes]] = {}  # per source: 64-bit addresses already discovered
        self._jam = (0.0, 0.0)
        self._cut = (0.0, 0.0)
        self._captured: deque[tuple[float, str, bytes]] | None = None
        self.injected = 0

    # -- configuration -----------------------------------------------------------------------------
    def add_node(self, node: Node) -> Node:
        if node.name in self.nodes:
            raise ValueError(f"a radio named {node.name!r} is already on the channel")
        if node.protocol not in PROTOCOLS:
            raise ValueError(f"protocol {node.protocol!r}: expected one of {PROTOCOLS}")
        self.nodes[node.name] = node
        self.node_stats[node.name] = NodeStats()
        self._busy_until[node.name] = 0.0
        self._known[node.name] = set()
        return node

    def set_loss(self, p: float) -> None:
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"loss probability {p} must be between 0 and 1")
        self.loss = float(p)

    def set_fade(self, p: float) -> None:
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"fade probability {p} must be between 0 and 1")
        self.fade = float(p)

    def set_latency(self, model: LatencyModel) -> None:
        self.latency = model

    def jam(self, now: float, seconds: float) -> None:
        """Jam the channel from `now` for `seconds` (0 ends a jam)."""
        self._jam = (now, now + max(0.0, seconds))

    def jammed(self, t: float) -> bool:
        return self._jam[0] <= t < self._jam[1]

    def cut(self, now: float, seconds: float) -> None:
        """No attempt gets through from `now` for `seconds` (0 ends a cut)."""
        self._cut = (now, now + max(0.0, seconds))

    def is_cut(self, t: float) -> bool:
        return self._cut[0] <= t < self._cut[1]

    def capture(self, on: bool) -> None:
        """Start keeping every transmitted frame (what was kept before is dropped), or stop."""
        self._captured = deque(maxlen=CAPTURE_MAX) if on else None

    def captured(self) -> list[tuple[float, str, bytes]]:
        """(time, sending radio, RF payload) of the frames kept since capture(True)."""
        return list(self._captured or ())

    def inject(self, now: float, src: str, dst: str, data: bytes) -> bool:
        """A frame on the air as if `src` sent it, heard by `dst` now; False if `dst` is off."""
        for name in (src, dst):
            if name not in self.nodes:
                raise ValueError(f"no radio {name!r} on the channel; have {sorted(self.nodes)}")
        if src == dst:
            raise ValueError(f"a frame from {src!r} to itself is not heard")
        self.injected += 1
        target = self.nodes[dst]
        if not target.up:
            return False
        self._deliver(now, self.nodes[src], target, Transmission(src, "tx_request", 0, bytes(data)),
                      broadcast=False, acked=False)  # fmt: skip
        return True

    # -- events ------------------------------------------------------------------------------------
    def next_deadline(self) -> float | None:
        return self._events[0][0] if self._events else None

    def poll(self, now: float) -> list[Delivery | TxResult]:
        out = []
        while self._events and self._events[0][0] <= now:
            out.append(heapq.heappop(self._events)[2])
        return out

    def _emit(self, ev: Delivery | TxResult) -> None:
        self._seq += 1
        heapq.heappush(self._events, (ev.at, self._seq, ev))

    # -- transmission ------------------------------------------------------------------------------
    def transmit(self, now: float, tx: Transmission) -> None:
        src = self.nodes[tx.src]
        st = self.node_stats[tx.src]
        st.sent += 1
        if self._captured is not None:
            self._captured.append((now, tx.src, bytes(tx.data)))
        start = max(now, self._busy_until[tx.src])
        self._fading = self.fade > 0.0 and self.rng.random() < self.fade
        try:
            if src.protocol == ZIGBEE:
                end = self._transmit_zigbee(start, src, st, tx)
            else:
                end = self._transmit_802(start, src, st, tx)
        finally:
            self._fading = False
        self._busy_until[tx.src] = end

    def _network(self, src: Node, any_pan: bool = False) -> list[Node]:
        return [
            n
            for n in self.nodes.values()
            if n is not src and n.protocol == src.protocol and (any_pan or n.pan_id == src.pan_id)
        ]

    def _transmit_zigbee(self, t: float, src: Node, st: NodeStats, tx: Transmission) -> float:
        result = TxResult(t, src.name, tx.api, tx.frame_id, SUCCESS)
        others = self._network(src)
        dest64, dest16 = tx.dest64, tx.dest16
        if dest64 == ADDR64_BROADCAST or (dest64 == ADDR64_UNKNOWN and dest16 in ADDR16_BROADCASTS):
            return self._broadcast(t, src, st, tx, others, result)
        if dest64 == ADDR64_UNKNOWN:
            target = next((n for n in others if n.addr16 == dest16), None)
            is_self = dest16 == src.addr16
        elif dest64 == ADDR64_COORDINATOR:
            target = next((n for n in others if n.coordinator), None)
            is_self = src.coordinator
        else:
            target = next((n for n in others if n.addr64 == dest64), None)
            is_self = dest64 == src.addr64
        if is_self:
            st.self_addressed += 1
            result.status = SELF_ADDRESSED
            self._emit(result)
            return t
        # Address discovery: needed for a 64-bit destination whose 16-bit address we were not
        # given and have not learnt yet; it fails when nobody (powered) answers for it.
        key = dest64 if dest64 != ADDR64_UNKNOWN else dest16
        discovering = dest16 == ADDR16_UNKNOWN and key not in self._known[src.name]
        if discovering:
            result.discovery = DISCOVERY_ADDRESS
        if target is None or (discovering and not target.up):
            st.not_found += 1
            result.at = t + self.discovery_timeout_s
            result.status = ADDRESS_NOT_FOUND
            self._emit(result)
            return result.at
        end, ok = self._unicast(t, src, st, tx, target, tx.options & OPT_NO_RETRIES == 0, result)
        if ok:
            self._known[src.name].add(key)
            result.dest16 = target.addr16
        return end

    def _transmit_802(self, t: float, src: Node, st: NodeStats, tx: Transmission) -> float:
        result = TxResult(t, src.name, tx.api, tx.frame_id, SUCCESS)
        others = self._network(src, any_pan=bool(tx.options & OPT_802_BROADCAST_PAN))
        if tx.api == "tx16":
            if tx.dest16 == b"\xff\xff":
                return self._broadcast(t, src, st, tx, others, result)
            target = next((n for n in others if n.addr16 == tx.dest16 != ADDR16_UNKNOWN), None)
        else:
            if tx.dest64 == ADDR64_BROADCAST:
                return self._broadcast(t, src, st, tx, others, result)
            target = next((n for n in others if n.addr64 == tx.dest64), None)
        if tx.options & OPT_802_NO_ACK:
            # Sent once, nobody acknowledges, and the radio reports success regardless.
            self._attempt_count(st, 0)
            t2, heard = self._attempt(t, target, st, count_loss=False)
            if heard:
                self._deliver(t2, src, target, tx, broadcast=False, acked=False)
            result.at = t2
            self._emit(result)
            st.delivered += 1
            return t2
        end, _ = self._unicast(t, src, st, tx, target, True, result)
        return end

    def _attempt_count(self, st: NodeStats, k: int) -> None:
        st.attempts += 1
        if k:
            st.retries += 1

    def _attempt(self, t: float, target: Node | None, st: NodeStats, count_loss: bool = True):
        """One attempt starting at t -> (end time, heard by target, failed on CCA)."""
        if self.jammed(t):
            st.cca_failures += 1
            return t + self.cca_fail_s, False
        # Draw latency and loss every time, even for an unreachable target, so that the RNG
        # stream does not depend on who happens to be listening.
        t += self.latency.sample(self.rng)
        lost = self.rng.random() < self.loss or self.is_cut(t) or self._fading
        heard = target is not None and target.up and not lost
        if not heard and count_loss:
            st.lost += 1
        return t, heard

    def _unicast(self, t, src, st, tx, target, retry: bool, result: TxResult):
        attempts = 1 + (max(0, src.retries) if retry else 0)
        for k in range(attempts):
            self._attempt_count(st, k)
            cca = self.jammed(t)
            t, heard = self._attempt(t, target, st)
            if heard:
                self._deliver(t, src, target, tx, broadcast=False, acked=True)
                st.delivered += 1
                result.at, result.retries = t, k
                self._emit(result)
                return t, True
            if not cca:
                t += self.ack_timeout_s
        st.failed += 1
        result.at, result.retries = t, attempts - 1
        result.status = CCA_FAILURE if cca else MAC_ACK_FAILURE
        self._emit(result)
        return t, False

    def _broadcast(self, t, src, st, tx, others, result: TxResult) -> float:
        st.broadcasts += 1
        self._attempt_count(st, 0)
        if self.jammed(t):
            st.cca_failures += 1
            result.at, result.status = t + self.cca_fail_s, CCA_FAILURE
            self._emit(result)
            return result.at
        t += self.latency.sample(self.rng)
        for n in others:
            if self.rng.random() >= self.loss and n.up and not self.is_cut(t) and not self._fading:
                self._deliver(t, src, n, tx, broadcast=True, acked=False)
        st.delivered += 1
        result.at = t
        self._emit(result)
        return t

    def _deliver(self, t, src: Node, dst: Node, tx: Transmission, broadcast: bool, acked: bool):
        self.node_stats[dst.name].received += 1
        # ZigBee always carries both source addresses.  802.15.4 carries the 16-bit one only if
        # the sender has one (MY below 0xFFFE); otherwise the receiver sees an RX64 frame.
        short = src.protocol == ZIGBEE or src.addr16 not in (ADDR16_UNKNOWN, b"\xff\xff")
        self._emit(
            Delivery(
                at=t,
                dst=dst.name,
                src64=src.addr64,
                src16=src.addr16 if short else None,
                data=bytes(tx.data),
                broadcast=broadcast,
                acked=acked,
                from_end_device=src.end_device,
                protocol=src.protocol,
                pan_broadcast=bool(src.protocol == IEEE802 and tx.options & OPT_802_BROADCAST_PAN),
            )
        )

    def stats(self, name: str) -> dict[str, int]:
        return dict(vars(self.node_stats[name]))

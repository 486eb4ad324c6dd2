"""XBee API frames (AP=1 and AP=2): sans-I/O codec, builders, parser and streaming decoder.

Wire format: `7E lenH lenL frame-data checksum`, where len counts the *unescaped* frame data and
checksum = 0xFF - (sum(frame-data) & 0xFF).  In AP=2 every byte after the start delimiter
(length and checksum included) that is 0x7E, 0x7D, 0x11 or 0x13 is sent as `7D (b ^ 0x20)`, so a
raw 0x7E can only ever be a start delimiter.  In AP=1 nothing is escaped and 0x7E may appear
anywhere, which is why the decoder rescans a rejected frame for a start delimiter inside it.

Layers, each usable on its own:
- `encode_frame` / `decode_frame`: frame data <-> one whole wire frame (one-shot, raises).
- builders (`tx_request`, `rx_packet`, ...): fields -> frame data.  Every builder's keyword
  arguments are exactly the `fields` that `parse_frame_data` returns for that frame, so
  `BUILDERS[d.name](**d.fields)` re-creates the frame data of any known frame.
- `parse_frame_data`: frame data -> `Decoded(name, fields, raw)`; unknown frame types are kept.
- `XBeeDecoder`: a byte stream in arbitrary chunks -> `Decoded` frames; drops and counts bad
  bytes, never raises for bad input.
- `delivery_outcome`: TX status / AT response codes -> (ok, short name, sentence for a human).

Addresses are bytes, big-endian as on the wire (dest64 8 bytes, dest16 2 bytes); builders also
accept ints for them.  AT commands are 2-character str.  MicroPython-compatible: builtins only.
The radio's side (the builders of what a radio sends, TX16 and AT queue, BUILDERS / build, and
decode_frame / decode) is protocol/wire/xbee_radio.py, reached through this module's attributes
too (`xbee.rx_packet`) and imported on first use: a gateway's heap holds only what it sends and
parses.
"""

from .errors import XBeeError
from .stream import Decoded, DecoderStats

START = 0x7E
ESCAPE = 0x7D
XON = 0x11
XOFF = 0x13
ESCAPE_XOR = 0x20
# Bytes AP=2 escapes.  A bytes object, so `in` is a fast membership test on both Pythons.
SPECIAL = bytes((START, ESCAPE, XON, XOFF))

# Longest frame data we accept: a 256-byte RF payload (above any NP of the radios we use, and
# the size of ZigBee's fragmented maximum) behind the longest header we might see (explicit
# addressing 0x11: 20 bytes).  The decoder treats a longer length field as corruption instead of
# waiting for up to 64 KiB that will never come.
MAX_PAYLOAD = 256
MAX_FRAME_DATA = MAX_PAYLOAD + 20
# Delimiter, 2 length bytes and the checksum around the frame data (before escaping).
OVERHEAD = 4
# Longest wire frame, for sizing buffers: AP=2 can at most double everything after the delimiter.
MAX_WIRE_FRAME = 1 + 2 * (MAX_FRAME_DATA + OVERHEAD - 1)

# -- frame types -------------------------------------------------------------------------------
# 802.15.4 (Series 1)
TX64 = 0x00
TX16 = 0x01
RX64 = 0x80
RX16 = 0x81
TX_STATUS_802 = 0x89
# ZigBee
TX_REQUEST = 0x10
RX_PACKET = 0x90
TX_STATUS = 0x8B
# Both
AT_COMMAND = 0x08
AT_QUEUE = 0x09  # like AT_COMMAND, but the radio applies it only on AC (or a later 0x08)
AT_RESPONSE = 0x88
MODEM_STATUS = 0x8A

FRAME_NAMES = {
    TX64: "tx64",
    TX16: "tx16",
    RX64: "rx64",
    RX16: "rx16",
    TX_STATUS_802: "tx_status_802",
    TX_REQUEST: "tx_request",
    RX_PACKET: "rx_packet",
    TX_STATUS: "tx_status",
    AT_COMMAND: "at_command",
    AT_QUEUE: "at_queue",
    AT_RESPONSE: "at_response",
    MODEM_STATUS: "modem_status",
}
FRAME_TYPES = {name: code for code, name in FRAME_NAMES.items()}

# -- well-known addresses ----------------------------------------------------------------------
ADDR64_COORDINATOR = b"\x00" * 8
ADDR64_BROADCAST = b"\x00\x00\x00\x00\x00\x00\xff\xff"
ADDR64_UNKNOWN = b"\xff" * 8
ADDR16_UNKNOWN = b"\xff\xfe"  # "use the 64-bit address" (ZigBee) / "no 16-bit address" (802.15.4)
ADDR16_BROADCAST = b"\xff\xff"
ADDR16_BROADCASTS = (b"\xff\xff", b"\xff\xfc", b"\xff\xfd")

# -- the radios' protocols and limits (the one definition; host/radio and sim_devices import it) --
ZIGBEE = "zigbee"
IEEE802 = "802.15.4"
PROTOCOLS = (ZIGBEE, IEEE802)
# NP, the largest RF payload: ZigBee unicast 84 (66 with encryption, EE=1), broadcasts 8 more
# (no APS ACK overhead); 802.15.4: 100.
NP_ZIGBEE = 84
NP_ZIGBEE_ENCRYPTED = 66
NP_BROADCAST_EXTRA = 8
NP_802 = 100
# BD, the UART's rate, by its code (0..10): what ATBD reads and writes.
BAUD_RATES = (1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)
FACTORY_BAUD = 9600  # BD=3: a radio out of the box, in transparent mode (AP=0)
# Transparent mode's way into command mode: GT of silence, CC three times, GT of silence; the
# radio says "OK\r" and leaves command mode after CT of no command (or on ATCN).
GUARD_TIME_MS = 1000  # GT's default
COMMAND_CHAR = 0x2B  # CC's default, "+"
COMMAND_TIMEOUT_MS = 10000  # CT's default (0x64, in units of 100 ms)
# Delivery status codes the radios' TX status carries (ZigBee 0x8B; 0x89 uses 0..3 alike).
DELIVERY_SUCCESS = 0x00
DELIVERY_MAC_ACK_FAILURE = 0x01
DELIVERY_CCA_FAILURE = 0x02
DELIVERY_SELF_ADDRESSED = 0x23
DELIVERY_ADDRESS_NOT_FOUND = 0x24
DELIVERY_PAYLOAD_TOO_LARGE = 0x74
DISCOVERY_NONE = 0x00
DISCOVERY_ADDRESS = 0x01
# TX options: ZigBee 0x10 bit 0 disables retries and route repair; 802.15.4 bit 0 disables the
# ACK, bit 2 sends to every PAN.
OPT_NO_RETRIES = 0x01
OPT_802_NO_ACK = 0x01
OPT_802_BROADCAST_PAN = 0x04


# -- errors ------------------------------------------------------------------------------------
# Subclasses so that callers can tell a corrupt frame from a caller's mistake; `reason` is the
# same word the streaming decoder counts in its stats.
class XBeeDelimiterError(XBeeError):
    """A frame does not start with 0x7E."""

    reason = "delimiter"


class XBeeLengthError(XBeeError):
    """The length field is 0, too large, or does not match the bytes that follow."""

    reason = "length"


class XBeeChecksumError(XBeeError):
    """sum(frame data) + checksum is not 0xFF."""

    reason = "checksum"


class XBeeEscapeError(XBeeError):
    """AP=2: a 0x7D not followed by an escaped special byte, or a raw 0x7E inside a frame."""

    reason = "escape"


class XBeeFieldError(XBeeError):
    """Frame data too short/long for its frame type, or a builder argument out of range."""

    reason = "malformed"


# -- framing -----------------------------------------------------------------------------------
def checksum(frame_data):
    return 0xFF - (sum(frame_data) & 0xFF)


def _escape(body):
    out = bytearray()
    for b in body:
        if b in SPECIAL:
            out.append(ESCAPE)
            out.append(b ^ ESCAPE_XOR)
        else:
            out.append(b)
    return out


def encode_frame(frame_data, escaped=True):
    """Frame data (frame type first) -> complete wire frame; `escaped` selects AP=2."""
    frame_data = _bytes(frame_data, "frame_data")
    n = len(frame_data)
    if n == 0:
        raise XBeeLengthError("empty frame data: a frame carries at least its frame type")
    if n > MAX_FRAME_DATA:
        raise XBeeLengthError(
            f"frame data is {n} bytes; at most {MAX_FRAME_DATA} are allowed (MAX_FRAME_DATA)"
        )
    body = bytes((n >> 8, n & 0xFF)) + frame_data + bytes((checksum(frame_data),))
    if escaped:
        body = _escape(body)
    return bytes((START,)) + bytes(body)


# -- argument checks for builders ------------------------------------------------------------
def _bytes(value, name):
    if isinstance(value, (bytes, bytearray, memoryview)):
        return bytes(value)
    raise XBeeFieldError(f"{name} must be bytes, got {type(value).__name__}")


def _u8(value, name):
    if not isinstance(value, int) or not 0 <= value <= 0xFF:
        raise XBeeFieldError(f"{name} must be an int 0..255, got {value!r}")
    return value


def _addr(value, size, name):
    """An address as `size` big-endian bytes; an int in range is converted for convenience."""
    if isinstance(value, int):
        if not 0 <= value < (1 << (8 * size)):
            raise XBeeFieldError(f"{name} 0x{value:X} does not fit in {size} bytes")
        return value.to_bytes(size, "big")
    value = _bytes(value, name)
    if len(value) != size:
        raise XBeeFieldError(f"{name} must be {size} bytes, got {len(value)}")
    return value


def _command(value):
    """A 2-character AT command as its 2 bytes (chars 0..255 map 1:1, like the parser)."""
    if isinstance(value, str):
        if len(value) != 2 or ord(value[0]) > 0xFF or ord(value[1]) > 0xFF:
            raise XBeeFieldError(f"AT command must be 2 characters like 'NP', got {value!r}")
        return bytes((ord(value[0]), ord(value[1])))
    value = _bytes(value, "command")
    if len(value) != 2:
        raise XBeeFieldError(f"AT command must be 2 bytes, got {value!r}")
    return value


# -- builders: fields -> frame data ----------------------------------------------------------
def tx_request(frame_id, dest64, data, dest16=ADDR16_UNKNOWN, radius=0, options=0):
    """ZigBee 0x10.  frame_id 0 asks the radio not to send a TX status."""
    return (
        bytes((TX_REQUEST, _u8(frame_id, "frame_id")))
        + _addr(dest64, 8, "dest64")
        + _addr(dest16, 2, "dest16")
        + bytes((_u8(radius, "radius"), _u8(options, "options")))
        + _bytes(data, "data")
    )


def tx64(frame_id, dest64, data, options=0):
    """802.15.4 0x00 (options bit 0: disable ACK, bit 2: broadcast PAN)."""
    return (
        bytes((TX64, _u8(frame_id, "frame_id")))
        + _addr(dest64, 8, "dest64")
        + bytes((_u8(options, "options"),))
        + _bytes(data, "data")
    )


def at_command(frame_id, command, parameter=b""):
    """0x08: query (empty parameter) or set a local register, e.g. at_command(1, "AP", b"\\x02")."""
    return (
        bytes((AT_COMMAND, _u8(frame_id, "frame_id")))
        + _command(command)
        + _bytes(parameter, "parameter")
    )


# -- parser: frame data -> Decoded -----------------------------------------------------------
# frame type -> (minimum frame data length, exact?, layout in words for error messages)
_LAYOUT = {
    TX64: (11, False, "type frame_id dest64 options data"),
    TX16: (5, False, "type frame_id dest16 options data"),
    RX64: (11, False, "type src64 rssi options data"),
    RX16: (5, False, "type src16 rssi options data"),
    TX_STATUS_802: (3, True, "type frame_id status"),
    TX_REQUEST: (14, False, "type frame_id dest64 dest16 radius options data"),
    RX_PACKET: (12, False, "type src64 src16 options data"),
    TX_STATUS: (7, True, "type frame_id dest16 retries delivery discovery"),
    AT_COMMAND: (4, False, "type frame_id command parameter"),
    AT_QUEUE: (4, False, "type frame_id command parameter"),
    AT_RESPONSE: (5, False, "type frame_id command status data"),
    MODEM_STATUS: (2, True, "type status"),
}


def _fields(t, d):
    """Fields of a known frame type from frame data `d` whose length was checked."""
    if t == TX_REQUEST:
        return {
            "frame_id": d[1],
            "dest64": d[2:10],
            "dest16": d[10:12],
            "radius": d[12],
            "options": d[13],
            "data": d[14:],
        }
    if t == RX_PACKET:
        return {"src64": d[1:9], "src16": d[9:11], "options": d[11], "data": d[12:]}
    if t == TX_STATUS:
        return {
            "frame_id": d[1],
            "dest16": d[2:4],
            "retries": d[4],
            "delivery": d[5],
            "discovery": d[6],
        }
    if t == TX64:
        return {"frame_id": d[1], "dest64": d[2:10], "options": d[10], "data": d[11:]}
    if t == TX16:
        return {"frame_id": d[1], "dest16": d[2:4], "options": d[4], "data": d[5:]}
    if t == RX64:
        return {"src64": d[1:9], "rssi": d[9], "options": d[10], "data": d[11:]}
    if t == RX16:
        return {"src16": d[1:3], "rssi": d[3], "options": d[4], "data": d[5:]}
    if t == TX_STATUS_802:
        return {"frame_id": d[1], "status": d[2]}
    # chr() keeps any byte value, so parse and build round-trip even for a corrupt command.
    command = chr(d[2]) + chr(d[3]) if len(d) >= 4 else ""
    if t == AT_COMMAND or t == AT_QUEUE:
        return {"frame_id": d[1], "command": command, "parameter": d[4:]}
    if t == AT_RESPONSE:
        return {"frame_id": d[1], "command": command, "status": d[4], "data": d[5:]}
    return {"status": d[1]}  # MODEM_STATUS


def parse_frame_data(frame_data):
    """Frame data -> Decoded(name, fields, raw=frame data).  Raises XBeeFieldError if short.

    An unknown frame type is not an error: it decodes to name "unknown_0xNN" with fields
    {"frame_type": NN, "payload": the bytes after the type}, so a link can be debugged.
    """
    d = _bytes(frame_data, "frame_data")
    if len(d) == 0:
        raise XBeeFieldError("empty frame data: no frame type")
    t = d[0]
    name = FRAME_NAMES.get(t)
    if name is None:
        return Decoded(f"unknown_0x{t:02X}", {"frame_type": t, "payload": d[1:]}, d)
    need, exact, layout = _LAYOUT[t]
    if len(d) < need or (exact and len(d) != need):
        raise XBeeFieldError(
            f"{name} (0x{t:02X}) frame data is {len(d)} bytes; it needs "
            f"{'exactly' if exact else 'at least'} {need} ({layout})"
        )
    return Decoded(name, _fields(t, d), d)


# -- outcomes ----------------------------------------------------------------------------------
# The outcome tables, as text: one "code name sentence" line each (code: 2 hex digits), read by
# _outcome() a line at a time.  As dicts of tuples they took ~5 KB of a board's heap (each string
# and tuple an object); this module's __getattr__ still gives them as ZIGBEE_DELIVERY,
# DELIVERY_802 and AT_STATUS ({code: (short name, what it means / what to do)}).
# ZigBee 0x8B delivery status.
_ZIGBEE_DELIVERY = """
00 success Delivered.
01 mac_ack_failure No MAC ACK from the next hop: it is off, asleep or out of range.
02 cca_failure Channel busy (CCA failure): interference; retry or change channel.
03 purged Purged: the transmission was attempted before the stack was up.
15 invalid_endpoint Invalid destination endpoint.
18 no_buffers The radio has no free buffers; slow down.
21 network_ack_failure No network ACK from the destination: it may be off or gone.
22 not_joined This radio has not joined a network; check ID/CH and the coordinator.
23 self_addressed The frame was addressed to this radio itself.
24 address_not_found Destination address not found in the network.
25 route_not_found No route to the destination.
26 broadcast_failed No neighbour was heard relaying the broadcast.
2B invalid_binding_index Invalid binding table index.
2C invalid_endpoint Invalid endpoint.
2D broadcast_aps Attempted broadcast with APS transmission.
2E broadcast_aps_ee0 Attempted APS transmission with encryption off (EE=0).
31 software_error The radio reported a software error.
32 resource_error The radio ran out of buffers or timers; slow down.
34 no_secure_session No secure session established.
35 encryption_failure Encryption failure.
74 payload_too_large RF payload exceeds NP; split it.
75 indirect_unrequested Indirect message unrequested: the end device never polled.
"""

# 802.15.4 0x89 status.
_DELIVERY_802 = """
00 success Delivered (ACK received, or no ACK was requested).
01 no_ack No ACK from the destination: off, out of range or a wrong address.
02 cca_failure Channel busy (CCA failure): interference; retry or change channel.
03 purged Purged: the sleeping destination did not poll for the message in time.
"""

# 0x88 AT response status.
_AT_STATUS = """
00 ok OK.
01 error The radio answered ERROR.
02 invalid_command Invalid command: this firmware has no such AT command.
03 invalid_parameter Invalid parameter: the value is out of range for this command.
04 tx_failure Transmission of the (remote) command failed.
"""

_TABLES = {"ZIGBEE_DELIVERY": _ZIGBEE_DELIVERY, "DELIVERY_802": _DELIVERY_802,
           "AT_STATUS": _AT_STATUS}  # fmt: skip


def _outcome(table, code):
    """(name, sentence) of `code` in a table's text, or None."""
    i = table.find("\n%02X " % code)
    if i < 0:
        return None
    j = table.find(" ", i + 4)
    return (table[i + 4 : j], table[j + 1 : table.find("\n", j)])


def _as_dict(table):
    out = {}
    for line in table.split("\n")[1:-1]:
        code = int(line[:2], 16)
        out[code] = _outcome(table, code)
    return out


MODEM_STATUS_NAMES = {
    0x00: "hardware_reset",
    0x01: "watchdog_reset",
    0x02: "joined",
    0x03: "disassociated",
    0x06: "coordinator_started",
    0x07: "security_key_updated",
    0x0D: "voltage_limit_exceeded",
    0x11: "config_changed_while_joining",
}

_OUTCOME_TABLES = {
    TX_STATUS: (_ZIGBEE_DELIVERY, "delivery"),
    TX_STATUS_802: (_DELIVERY_802, "status"),
    AT_RESPONSE: (_AT_STATUS, "status"),
}


def delivery_outcome(frame, status=None):
    """(ok, name, text) for a TX status (0x8B, 0x89) or AT response (0x88).

    `frame` is a Decoded of one of those frames (its status field is used), or a frame type
    code together with `status`.  Unknown codes give (False, "unknown_0xNN", a sentence).
    """
    if isinstance(frame, Decoded):
        t = FRAME_TYPES.get(frame.name)
        if t in _OUTCOME_TABLES and status is None:
            status = frame.fields[_OUTCOME_TABLES[t][1]]
    else:
        t = frame
    if t not in _OUTCOME_TABLES:
        raise XBeeFieldError(
            f"no delivery outcome for frame {frame!r}; use a TX status or AT response"
        )
    _u8(status, "status")
    table = _OUTCOME_TABLES[t][0]
    # The upper bits of an AT response status are reserved/flags on newer firmware, so fall
    # back to the low nibble as digi-xbee does.
    entry = _outcome(table, status) or (
        _outcome(table, status & 0x0F) if t == AT_RESPONSE else None
    )
    if entry is None:
        return (
            False,
            f"unknown_0x{status:02X}",
            f"Unknown status 0x{status:02X}; see the XBee manual.",
        )
    return (entry[0] in ("success", "ok"), entry[0], entry[1])


# -- streaming decoder -------------------------------------------------------------------------
class XBeeDecoder:
    """Streaming decoder: `feed(chunk)` returns the intact frames (Decoded, raw = wire bytes).

    Never raises for bad input.  Bytes that are not part of an intact frame are dropped and
    counted in `self.stats` (a DecoderStats) under one of these reasons:
      garbage    bytes outside any frame (before a 0x7E)
      truncated  AP=2: a frame cut short by a new 0x7E; or flush() gave up on a partial frame
      escape     AP=2: 0x7D followed by a byte that is not an escaped 7E/7D/11/13
      length     length field 0
      oversize   length field above max_frame_data (a corrupt length: resync, don't wait)
      checksum   checksum mismatch
      malformed  checksum fine, but too short/long for its frame type
    Each drop counts one event under its reason (a run of garbage: one event per feed() call
    it spans) and its bytes in `stats.dropped_bytes`, so after flush() every byte fed is either
    in a returned frame's `raw` or in dropped_bytes.  `last_error` holds a sentence about the
    latest non-garbage drop.

    In AP=1, data bytes may be 0x7E, so after any rejected frame the decoder rescans its bytes
    from the first 0x7E after the failed delimiter: a real frame that began inside the bad one
    is not lost.  In AP=1 a frame cut short is only noticed when the checksum fails, or never if
    the line goes quiet; call flush() after an idle period (e.g. a read timeout) to give up on
    the partial frame and rescan it.
    """

    def __init__(self, escaped=True, max_frame_data=MAX_FRAME_DATA):
        self.escaped = escaped
        self.max_frame_data = max_frame_data
        self.stats = DecoderStats()
        self._error = None  # (reason, message or (format, args)): formatted only when read
        self._garbage = 0
        # AP=1: the undecided bytes (empty while hunting), and their running sum mod 256:
        # _ps[i] = sum(_buf[:i]) & 0xFF, so any candidate's checksum is one subtraction.
        self._buf = bytearray()
        self._ps = bytearray(1)
        # AP=2: the frame in progress (None while hunting), its unescaped bytes and escape state.
        self._raw = None
        self._data = bytearray()
        self._esc = False
        self._need = 0
        self._used = 0  # bytes of its input the last _take2 consumed

    @property
    def last_error(self):
        """A sentence about the latest non-garbage drop, or None."""
        if self._error is None:
            return None
        reason, message = self._error
        if isinstance(message, tuple):
            message = message[0] % message[1]
        return "%s: %s" % (reason, message)

    @property
    def pending(self):
        """Bytes held in a frame in progress (not yet counted as a frame or a drop)."""
        if self.escaped:
            return 0 if self._raw is None else len(self._raw)
        return len(self._buf)

    def feed(self, chunk):
        out = []
        if self.escaped:
            self._feed_ap2(chunk, out)
        else:
            chunk = bytes(chunk)
            if not self._buf:  # hunting: nothing before the first 0x7E needs keeping
                k = chunk.find(b"\x7e")
                if k < 0:
                    self._garbage += len(chunk)
                    self._flush_garbage()
                    return out
                self._garbage += k
                chunk = chunk[k:]
            self._append1(chunk)
            self._scan_ap1(out)
        self._flush_garbage()
        return out

    def _append1(self, chunk):
        ps = self._ps
        i = len(ps)
        acc = ps[i - 1]
        ps.extend(bytes(len(chunk)))
        for b in chunk:
            acc = (acc + b) & 0xFF
            ps[i] = acc
            i += 1
        self._buf += chunk

    def flush(self):
        """The line went idle: drop the partial frame (rescanning it in AP=1), return frames."""
        out = []
        if self.escaped:
            if self._raw is not None:
                self._fail2("truncated", "partial frame of %d bytes given up" % len(self._raw))
        else:
            while self._buf:
                buf = self._buf
                k = self._drop1(buf, 0, len(buf), "truncated",
                                "partial frame of %d bytes given up" % len(buf))  # fmt: skip
                self._buf = buf[k:]
                self._ps = self._ps[k:]
                self._scan_ap1(out)
        self._flush_garbage()
        return out

    # -- internals ---------------------------------------------------------------------------
    def _flush_garbage(self):
        if self._garbage:
            self.stats.drop("garbage", self._garbage)
            self._garbage = 0

    # AP=1.  Linear in the input whatever it holds: each candidate 0x7E costs O(1) Python
    # steps plus one C-level sum over its claimed frame (bounded by max_frame_data); a failed
    # candidate moves on to the next 0x7E found by bytes.find, never byte by byte.
    def _drop1(self, buf, pos, seen, reason, message):
        """Drop the candidate at pos, of which `seen` bytes were looked at: up to the first 0x7E
        among them (rescanned), or all of them.  Returns where scanning goes on."""
        k = buf.find(b"\x7e", pos + 1, pos + seen)
        if k < 0:
            k = pos + seen
        self.stats.drop(reason, k - pos)
        self._error = (reason, message)
        return k

    def _scan_ap1(self, out):
        buf = self._buf
        ps = self._ps
        n = len(buf)
        pos = 0
        while pos < n:
            if buf[pos] != START:
                k = buf.find(b"\x7e", pos)
                if k < 0:
                    self._garbage += n - pos
                    pos = n
                    break
                self._garbage += k - pos
                pos = k
            self._flush_garbage()
            if n - pos < 3:
                break
            length = (buf[pos + 1] << 8) | buf[pos + 2]
            if length == 0:
                pos = self._drop1(buf, pos, 3, "length", "length field is 0")
                continue
            if length > self.max_frame_data:
                msg = ("length field %d > %d", (length, self.max_frame_data))
                pos = self._drop1(buf, pos, 3, "oversize", msg)
                continue
            end = pos + length + 4
            if n < end:
                break  # wait for the rest
            total = (ps[end] - ps[pos + 3]) & 0xFF
            if total != 0xFF:
                ck = buf[end - 1]
                msg = ("checksum 0x%02X, expected 0x%02X", (ck, (0x1FE - total + ck) & 0xFF))
                pos = self._drop1(buf, pos, end - pos, "checksum", msg)
                continue
            try:
                frame = parse_frame_data(bytes(buf[pos + 3 : end - 1]))
            except XBeeError as e:
                pos = self._drop1(buf, pos, end - pos, "malformed", str(e))
                continue
            self.stats.frames += 1
            out.append(Decoded(frame.name, frame.fields, bytes(buf[pos:end])))
            pos = end
        # One copy per feed: only the undecided tail (at most one partial frame) is kept.
        if pos:
            self._buf = buf[pos:]
            self._ps = ps[pos:]

    # AP=2: a raw 0x7E is always a delimiter, so nothing is ever rescanned; runs of plain bytes
    # are copied with slices, escapes handled one pair at a time.
    def _fail2(self, reason, message):
        self.stats.drop(reason, len(self._raw))
        self._error = (reason, message)
        self._raw = None

    def _feed_ap2(self, chunk, out):
        # Every raw 0x7E is a delimiter: split at C speed, then decide each part between two
        # delimiters with a few slices (one step per escape).  Only the first part (the end of
        # a frame begun in an earlier chunk) and the last (one still arriving) go byte-run wise.
        parts = bytes(chunk).split(b"\x7e")
        last = len(parts) - 1
        first = parts[0]
        if self._raw is not None:
            self._take2(first, 0, len(first), out)
            used = len(first) if self._raw is not None else self._used
            if self._raw is not None and last > 0:
                self._fail2("truncated", ("frame cut short after %d bytes", (len(self._raw),)))
            self._garbage += len(first) - used
        else:
            self._garbage += len(first)
        for n in range(1, last + 1):
            part = parts[n]
            if self._garbage:
                self._flush_garbage()
            used = self._part2(part, n < last, out)
            if used < 0:  # the last part, a frame still arriving
                self._raw = bytearray(b"\x7e")
                self._data = bytearray()
                self._esc = False
                self._need = 0
                self._take2(part, 0, len(part), out)
                used = len(part) if self._raw is not None else self._used
            self._garbage += len(part) - used

    def _part2(self, part, ended, out):
        """Decide the frame whose bytes after its 0x7E are `part` (`ended`: the next 0x7E
        follows).  Returns the bytes of part it used, or -1 when it needs bytes still to come."""
        lim = len(part)
        data = None
        need = 0
        i = 0
        if part.find(b"\x7d") < 0:  # no escape: the common case, and the worst case's
            if lim < 2 or not 0 < ((part[0] << 8) | part[1]) <= self.max_frame_data:
                if not ended and lim < 2:
                    return -1
            else:
                need = ((part[0] << 8) | part[1]) + 3
                if lim >= need:
                    return self._done2(part[:need], need, part[:need], out)
                if not ended:
                    return -1
                self.stats.drop("truncated", 1 + lim)
                self._error = ("truncated", ("frame cut short after %d bytes", (1 + lim,)))
                return lim
            need = 0
        elif ended and lim < 4:
            return self._short2(part, lim)
        while True:
            if data is None:
                data = bytearray()
            want = (2 if need == 0 else need) - len(data)
            e = part.find(b"\x7d", i)
            stop = lim if e < 0 else e
            if stop - i >= want:
                data += part[i : i + want]
                i += want
            else:
                data += part[i:stop]
                i = stop
                if e < 0 or e + 1 >= lim:
                    if not ended:
                        return -1
                    self.stats.drop("truncated", 1 + lim)
                    self._error = ("truncated", ("frame cut short after %d bytes", (1 + lim,)))
                    return lim
                v = part[e + 1] ^ ESCAPE_XOR
                if v not in SPECIAL:
                    self.stats.drop("escape", e + 3)
                    self._error = ("escape", ("bad escape 7D %02X", (part[e + 1],)))
                    return e + 2
                data.append(v)
                i = e + 2
            if need == 0:
                if len(data) < 2:
                    continue
                length = (data[0] << 8) | data[1]
                if length == 0:
                    self.stats.drop("length", 1 + i)
                    self._error = ("length", "length field is 0")
                    return i
                if length > self.max_frame_data:
                    self.stats.drop("oversize", 1 + i)
                    self._error = ("oversize", ("length field %d > %d",
                                                (length, self.max_frame_data)))  # fmt: skip
                    return i
                need = length + 3
                continue
            if len(data) < need:
                continue
            return self._done2(data, i, part[:i], out)

    def _short2(self, part, lim):
        """A part of under 4 bytes with an escape, ended by the next 0x7E: too short for any
        frame, so only which error it is remains to be found (the escape-laden worst case)."""
        hi = -1
        j = 0
        while j < lim:
            b = part[j]
            if b == ESCAPE:
                if j + 1 >= lim:
                    break  # the escape itself is cut short
                b = part[j + 1] ^ ESCAPE_XOR
                if b not in SPECIAL:
                    self.stats.drop("escape", j + 3)
                    self._error = ("escape", ("bad escape 7D %02X", (part[j + 1],)))
                    return j + 2
                j += 2
            else:
                j += 1
            if hi < 0:
                hi = b
                continue
            length = (hi << 8) | b
            if length == 0 or length > self.max_frame_data:
                reason = "length" if length == 0 else "oversize"
                self.stats.drop(reason, 1 + j)
                self._error = (reason, ("length field %d (0 or above %d)",
                                        (length, self.max_frame_data)))  # fmt: skip
                return j
            break
        self.stats.drop("truncated", 1 + lim)
        self._error = ("truncated", ("frame cut short after %d bytes", (1 + lim,)))
        return lim

    def _done2(self, data, used, wire_part, out):
        """A frame whose unescaped bytes (length .. checksum) are all in `data`."""
        n = len(data)
        total = sum(memoryview(data)[2:]) & 0xFF
        if total != 0xFF:
            ck = data[n - 1]
            self.stats.drop("checksum", 1 + used)
            self._error = ("checksum", ("checksum 0x%02X, expected 0x%02X",
                                        (ck, (0x1FE - total + ck) & 0xFF)))  # fmt: skip
            return used
        try:
            frame = parse_frame_data(bytes(data[2 : n - 1]))
        except XBeeError as err:
            self.stats.drop("malformed", 1 + used)
            self._error = ("malformed", str(err))
            return used
        self.stats.frames += 1
        out.append(Decoded(frame.name, frame.fields, b"\x7e" + bytes(wire_part)))
        return used

    def _take2(self, chunk, i, end, out):
        """Consume chunk[i:end] (no raw 0x7E in it) into the frame in progress, stopping where it
        completes or fails; returns the index reached."""
        raw = self._raw
        data = self._data
        start = i
        while i < end and self._raw is not None:
            if self._esc:
                b = chunk[i]
                raw.append(b)
                i += 1
                self._esc = False
                v = b ^ ESCAPE_XOR
                if v not in SPECIAL:
                    self._fail2("escape", "bad escape 7D %02X" % b)
                    self._used = i - start
                    return i
                data.append(v)
            else:
                want = (2 if self._need == 0 else self._need) - len(data)
                j = chunk.find(b"\x7d", i, end)
                stop = end if j < 0 else j
                if stop - i > want:
                    stop = i + want
                if stop > i:
                    part = chunk[i:stop]
                    raw += part
                    data += part
                    i = stop
                elif j == i:
                    raw.append(ESCAPE)
                    i += 1
                    self._esc = True
                    continue
            self._check2(out)
        self._used = i - start
        return i

    def _check2(self, out):
        data = self._data
        n = len(data)
        if self._need == 0:
            if n < 2:
                return
            length = (data[0] << 8) | data[1]
            if length == 0:
                self._fail2("length", "length field is 0")
                return
            if length > self.max_frame_data:
                self._fail2("oversize", "length field %d > %d" % (length, self.max_frame_data))
                return
            self._need = length + 3
            return
        if n < self._need:
            return
        if sum(memoryview(data)[2:]) & 0xFF != 0xFF:
            self._fail2("checksum", "checksum 0x%02X, expected 0x%02X"
                        % (data[n - 1], checksum(memoryview(data)[2 : n - 1])))  # fmt: skip
            return
        try:
            frame = parse_frame_data(bytes(data[2 : n - 1]))
        except XBeeError as e:
            self._fail2("malformed", str(e))
            return
        wire = bytes(self._raw)
        self._raw = None
        self.stats.frames += 1
        out.append(Decoded(frame.name, frame.fields, wire))


def __getattr__(name):
    """ZIGBEE_DELIVERY, DELIVERY_802 and AT_STATUS as dicts (made from the text tables, kept once
    asked for); the radio's side, protocol/wire/xbee_radio.py (rx_packet, tx_status, build,
    decode, ...), imported on first use: the robot gateway needs none of it, and under
    MicroPython its code would take heap for good."""
    if name in _TABLES:
        globals()[name] = table = _as_dict(_TABLES[name])
        return table
    from . import xbee_radio

    try:
        return getattr(xbee_radio, name)
    except AttributeError:
        raise AttributeError("module %r has no attribute %r" % (__name__, name)) from None

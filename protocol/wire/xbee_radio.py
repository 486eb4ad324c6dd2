"""The radio's side of the XBee API frames, and the one-shot decoder: the builders of what a radio
sends (RX packets, TX status, AT responses, modem status) and of the frames the host never sends
(TX16, AT queue), `BUILDERS` / `build`, and `decode_frame` / `decode` (a whole frame at once), for
the emulated radios, the tools and the tests (protocol/wire/xbee.py has the rest).  Every name here
is also an attribute of protocol.wire.xbee (its module __getattr__ imports this module on first
use), so `xbee.rx_packet` works as before; the robot gateway's radio endpoint never uses them, and
under MicroPython this code then takes no heap.  MicroPython-compatible: builtins only.
"""

from .stream import Decoded
from .xbee import (
    AT_QUEUE,
    AT_RESPONSE,
    ESCAPE,
    ESCAPE_XOR,
    MAX_FRAME_DATA,
    MODEM_STATUS,
    RX16,
    RX64,
    RX_PACKET,
    SPECIAL,
    START,
    TX16,
    TX_STATUS,
    TX_STATUS_802,
    XBeeChecksumError,
    XBeeDelimiterError,
    XBeeEscapeError,
    XBeeFieldError,
    XBeeLengthError,
    _addr,
    _bytes,
    _command,
    _u8,
    at_command,
    checksum,
    parse_frame_data,
    tx64,
    tx_request,
)


def _unescape(body):
    """Strict AP=2 unescaping of everything after the delimiter."""
    out = bytearray()
    i = 0
    n = len(body)
    while i < n:
        b = body[i]
        if b == START:
            # Only a delimiter may be a raw 0x7E in AP=2: a new frame starts inside this one.
            raise XBeeEscapeError(f"raw 0x7E at byte {i + 1} inside an AP=2 frame")
        if b == ESCAPE:
            if i + 1 == n:
                raise XBeeEscapeError("frame ends in the middle of an escape (trailing 0x7D)")
            v = body[i + 1] ^ ESCAPE_XOR
            # The radio escapes only the four special bytes; anything else after 0x7D is
            # corruption, and rejecting it catches errors the 8-bit checksum could miss.
            if v not in SPECIAL:
                raise XBeeEscapeError(
                    f"bad escape 7D {body[i + 1]:02X} at byte {i + 1}: only 7E 7D 11 13 are escaped"
                )
            out.append(v)
            i += 2
        else:
            # A raw 0x11/0x13 should have been escaped, but it cannot be mistaken for anything,
            # so accept it (as digi-xbee does) rather than lose a frame over it.
            out.append(b)
            i += 1
    return out


def decode_frame(raw, escaped=True):
    """One whole wire frame -> its frame data (bytes).  Raises an XBeeError subclass."""
    raw = _bytes(raw, "raw")
    if len(raw) == 0:
        raise XBeeDelimiterError("empty input: no frame")
    if raw[0] != START:
        raise XBeeDelimiterError(f"frame starts with 0x{raw[0]:02X}, not the 0x7E delimiter")
    body = _unescape(raw[1:]) if escaped else raw[1:]
    if len(body) < 2:
        raise XBeeLengthError(f"frame of {len(raw)} bytes ends inside its length field")
    length = (body[0] << 8) | body[1]
    if length == 0:
        raise XBeeLengthError("length field is 0: a frame carries at least its frame type")
    if length > MAX_FRAME_DATA:
        raise XBeeLengthError(f"length field {length} exceeds the {MAX_FRAME_DATA}-byte maximum")
    if len(body) != length + 3:
        raise XBeeLengthError(
            f"length field says {length} bytes of frame data (+1 checksum byte), "
            f"but {len(body) - 2} bytes follow it"
        )
    frame_data = bytes(body[2:-1])
    if (sum(frame_data) + body[-1]) & 0xFF != 0xFF:
        raise XBeeChecksumError(
            f"bad checksum 0x{body[-1]:02X}; "
            f"the frame data needs checksum 0x{checksum(frame_data):02X}"
        )
    return frame_data


def rx_packet(src64, src16, options, data):
    """ZigBee 0x90 (options bit 1: broadcast, bit 0: acknowledged)."""
    return (
        bytes((RX_PACKET,))
        + _addr(src64, 8, "src64")
        + _addr(src16, 2, "src16")
        + bytes((_u8(options, "options"),))
        + _bytes(data, "data")
    )


def tx_status(frame_id, dest16, retries, delivery, discovery):
    """ZigBee 0x8B; see delivery_outcome() for `delivery`."""
    return (
        bytes((TX_STATUS, _u8(frame_id, "frame_id")))
        + _addr(dest16, 2, "dest16")
        + bytes((_u8(retries, "retries"), _u8(delivery, "delivery"), _u8(discovery, "discovery")))
    )


def tx16(frame_id, dest16, data, options=0):
    """802.15.4 0x01."""
    return (
        bytes((TX16, _u8(frame_id, "frame_id")))
        + _addr(dest16, 2, "dest16")
        + bytes((_u8(options, "options"),))
        + _bytes(data, "data")
    )


def rx64(src64, rssi, options, data):
    """802.15.4 0x80.  rssi is the byte as sent: the signal strength is -rssi dBm."""
    return (
        bytes((RX64,))
        + _addr(src64, 8, "src64")
        + bytes((_u8(rssi, "rssi"), _u8(options, "options")))
        + _bytes(data, "data")
    )


def rx16(src16, rssi, options, data):
    """802.15.4 0x81."""
    return (
        bytes((RX16,))
        + _addr(src16, 2, "src16")
        + bytes((_u8(rssi, "rssi"), _u8(options, "options")))
        + _bytes(data, "data")
    )


def tx_status_802(frame_id, status):
    """802.15.4 0x89; see delivery_outcome() for `status`."""
    return bytes((TX_STATUS_802, _u8(frame_id, "frame_id"), _u8(status, "status")))


def at_queue(frame_id, command, parameter=b""):
    """0x09: like at_command, but queued until AC is applied."""
    return (
        bytes((AT_QUEUE, _u8(frame_id, "frame_id")))
        + _command(command)
        + _bytes(parameter, "parameter")
    )


def at_response(frame_id, command, status, data=b""):
    """0x88: the radio's answer to 0x08/0x09; see delivery_outcome() for `status`."""
    return (
        bytes((AT_RESPONSE, _u8(frame_id, "frame_id")))
        + _command(command)
        + bytes((_u8(status, "status"),))
        + _bytes(data, "data")
    )


def modem_status(status):
    """0x8A, sent unsolicited by the radio (0 = hardware reset, 2 = joined, ...)."""
    return bytes((MODEM_STATUS, _u8(status, "status")))


BUILDERS = {
    "tx64": tx64,
    "tx16": tx16,
    "rx64": rx64,
    "rx16": rx16,
    "tx_status_802": tx_status_802,
    "tx_request": tx_request,
    "rx_packet": rx_packet,
    "tx_status": tx_status,
    "at_command": at_command,
    "at_queue": at_queue,
    "at_response": at_response,
    "modem_status": modem_status,
}


def build(name, fields):
    """Frame data from a frame name and its fields (the inverse of parse_frame_data)."""
    if name not in BUILDERS:
        raise XBeeFieldError(f"no builder for frame {name!r}; known: {sorted(BUILDERS)}")
    return BUILDERS[name](**fields)


def decode(raw, escaped=True):
    """One whole wire frame -> Decoded with raw = the wire bytes (as XBeeDecoder returns it)."""
    frame = parse_frame_data(decode_frame(raw, escaped))
    return Decoded(frame.name, frame.fields, bytes(raw))

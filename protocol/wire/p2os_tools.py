"""The host's side of P2OS that the robot gateway never uses: the commands it does not send
(SONAR, SETO, E-STOP, VEL2, HOSTBAUD), whole-packet parsing, and decoding in the client and "auto"
directions (a command, or a capture with both directions), for the emulated base, its tests and
the capture tools, which import them from here (`p2os_tools.vel2(...)`); protocol.wire.p2os
imports this module only when asked to decode in those directions.  Under MicroPython this code
then takes no heap on the robot.  MicroPython-compatible.
"""

from .errors import P2OSError
from .p2os import (
    ESTOP,
    HOSTBAUD,
    MAX_COUNT,
    SETO,
    SIP_MIN_LEN,
    SIP_TYPES,
    SONAR,
    SYNC2,
    VEL2,
    VEL2_MAX_UNITS,
    VEL2_UNIT_MM_S,
    _as_bytes,
    _generic,
    _number,
    checksum,
    command,
    decode_data,
    decode_sip,
    decode_sync2_reply,
)
from .p2os_server import parse_command

HOSTBAUD_CODES = {9600: 0, 19200: 1, 38400: 2, 57600: 3, 115200: 4}


def parse_packet(raw):
    """Check one whole packet and return its data (type/command byte first)."""
    raw = _as_bytes(raw, "packet")
    if len(raw) < 6:
        raise P2OSError(
            f"packet too short: {len(raw)} bytes, a P2OS packet has at least 6 "
            "(FA FB count data ck ck)"
        )
    if raw[0] != 0xFA or raw[1] != 0xFB:
        raise P2OSError(f"bad header {raw[0]:02X} {raw[1]:02X}, expected FA FB")
    count = raw[2]
    if count < 3 or count > MAX_COUNT:
        raise P2OSError(f"count byte {count} out of range 3..{MAX_COUNT}")
    if len(raw) != count + 3:
        raise P2OSError(
            f"count mismatch: count byte {count} means a {count + 3}-byte packet, got "
            f"{len(raw)} bytes"
        )
    data = raw[3:-2]
    sent = (raw[-2] << 8) | raw[-1]
    calc = checksum(data)
    if sent != calc:
        raise P2OSError(
            f"checksum mismatch: packet carries 0x{sent:04X}, data sums to 0x{calc:04X}"
        )
    return data


# -- commands (client -> robot) the robot gateway does not send ---------------------------------
def sonar(on):
    return command(SONAR, 1 if on else 0)


def seto():
    return command(SETO)


def estop():
    return command(ESTOP)


def vel2_arg(left_mm_s, right_mm_s):
    """The signed 16-bit VEL2 argument: left wheel high byte, right low byte, 20 mm/s units."""
    lo = -VEL2_MAX_UNITS * VEL2_UNIT_MM_S
    hi = VEL2_MAX_UNITS * VEL2_UNIT_MM_S
    units = []
    for what, v in (("VEL2 left mm/s", left_mm_s), ("VEL2 right mm/s", right_mm_s)):
        v = _number(what, v)
        if v < lo or v > hi:
            raise P2OSError(f"{what} = {v} out of range {lo}..{hi}")
        units.append(int(round(v / VEL2_UNIT_MM_S)))
    word = ((units[0] & 0xFF) << 8) | (units[1] & 0xFF)
    return word - 0x10000 if word & 0x8000 else word


def vel2(left_mm_s, right_mm_s):
    """VEL2: independent wheel velocities in mm/s, sent in 20 mm/s (2 cm/s) steps."""
    return command(VEL2, vel2_arg(left_mm_s, right_mm_s))


def hostbaud(baud):
    if baud not in HOSTBAUD_CODES:
        raise P2OSError(f"HOSTBAUD: unsupported baud {baud!r}, use one of 9600 .. 115200")
    return command(HOSTBAUD, HOSTBAUD_CODES[baud])


# -- decoding in the client and auto directions ----------------------------------------------------
def decode_client(data, direction, raw):
    """p2os.decode_data's "client" and "auto" directions (data checked non-empty, raw made)."""
    if direction == "client":
        return parse_command(data, raw)
    if len(data) == 1:
        return parse_command(data, raw)
    tries = []
    if data[0] in SIP_TYPES and len(data) >= SIP_MIN_LEN:
        tries.append(decode_sip)
    if data[0] == SYNC2:
        tries.append(decode_sync2_reply)
    tries.append(parse_command)
    for fn in tries:
        try:
            return fn(data, raw)
        except P2OSError:
            pass
    return _generic(data, raw)


def decode_packet(raw, direction="auto"):
    """parse_packet + decode_data for one whole packet."""
    raw = _as_bytes(raw, "packet")
    return decode_data(parse_packet(raw), direction, raw)

"""The robot's (server's) side of P2OS: what a Pioneer's firmware builds (SIPs, the SYNC2 reply)
and parses (commands), for the emulated base and the tools (protocol/wire/p2os.py has the host's
side).  Every name here is also an attribute of protocol.wire.p2os (its module __getattr__
imports this module on first use), so `p2os.encode_sip` works as before; the robot gateway
never uses them, and under MicroPython this code then takes no heap.  MicroPython-compatible.
"""

import struct

from .errors import P2OSError
from .p2os import (
    _BASE_FMT,
    _BASE_NAMES,
    _GROUPS,
    _SONAR_FMT,
    ARG_INT,
    ARG_NINT,
    ARG_STR,
    COMMAND_NAMES,
    MAX_DATA,
    MAX_INT_ARG,
    OPTIONAL_FIELDS,
    SIP_STOPPED,
    SIP_TYPES,
    STANDARD_GROUPS,
    SYNC2,
    SYNC_NAMES,
    VEL2_UNIT_MM_S,
    _as_bytes,
    _check_int,
    _frame,
    _latin1,
    build_packet,
    command_name,
)
from .stream import Decoded

# command name -> number (the SYNCs' too), for a command given by name
COMMAND_NUMBERS = {}
for _n, _s in COMMAND_NAMES.items():
    COMMAND_NUMBERS[_s] = _n
for _n, _s in SYNC_NAMES.items():
    COMMAND_NUMBERS[_s] = _n

_RANGES = {
    "B": (0, 0xFF),
    "b": (-0x80, 0x7F),
    "H": (0, 0xFFFF),
    "h": (-0x8000, 0x7FFF),
    "I": (0, 0xFFFFFFFF),
}
_FIELD_CODES = {}
for _i, _c in enumerate(_BASE_FMT[1:-1]):
    _FIELD_CODES[_BASE_NAMES[_i]] = _c
for _g in _GROUPS:
    for _i, _name in enumerate(_g[1]):
        _FIELD_CODES[_name] = _g[0][1 + _i]
_SIP_KEYS = ("type", "sonars", "optional", "extra") + _BASE_NAMES + OPTIONAL_FIELDS


def parse_command(data, raw=None):
    """Decode command data (client -> robot) into Decoded(name, {"cmd", "arg" | "arg_str"}).

    0..2 without an argument are named PULSE/OPEN/CLOSE with "sync": "SYNC0".."SYNC2", since the
    handshake sends the same bytes.  "arg_str" is bytes (SAY and TTY strings are binary).
    """
    data = _as_bytes(data, "command data")
    if not data:
        raise P2OSError("command data is empty")
    cmd = data[0]
    name = command_name(cmd)
    fields = {"cmd": cmd}
    n = len(data)
    if n == 1:
        if cmd in SYNC_NAMES:
            fields["sync"] = SYNC_NAMES[cmd]
    else:
        kind = data[1]
        if kind == ARG_INT or kind == ARG_NINT:
            if n != 4:
                raise P2OSError(
                    f"{name}: an integer argument is 2 bytes after the type byte, got {n - 2}"
                )
            mag = data[2] | (data[3] << 8)
            if mag > MAX_INT_ARG:
                raise P2OSError(
                    f"{name}: integer argument magnitude {mag} out of range 0..{MAX_INT_ARG}"
                )
            fields["arg"] = -mag if kind == ARG_NINT else mag
        elif kind == ARG_STR:
            if n < 3:
                raise P2OSError(f"{name}: string argument without its length byte")
            if n != 3 + data[2]:
                raise P2OSError(f"{name}: string length byte says {data[2]} bytes, {n - 3} follow")
            fields["arg_str"] = data[3:]
        else:
            raise P2OSError(
                f"{name}: bad argument type byte 0x{kind:02X}, expected 0x3B (+int), "
                "0x1B (-int) or 0x2B (string)"
            )
    return Decoded(name, fields, _frame(data) if raw is None else raw)


def vel2_split(arg):
    """Inverse of vel2_arg for an emulator: (left_mm_s, right_mm_s) from the int argument."""
    word = arg & 0xFFFF
    left = word >> 8
    right = word & 0xFF
    if left & 0x80:
        left -= 0x100
    if right & 0x80:
        right -= 0x100
    return left * VEL2_UNIT_MM_S, right * VEL2_UNIT_MM_S


def encode_sync2_reply(name, robot_class, subclass):
    """The robot's answer to SYNC2: 0x02, then name, class, subclass NUL-terminated."""
    out = bytearray((SYNC2,))
    for what, s in (("robot name", name), ("robot class", robot_class), ("subclass", subclass)):
        b = _latin1(s, what)
        if 0 in b:
            raise P2OSError(f"{what} must not contain NUL")
        out += b + b"\x00"
    return build_packet(out)


def _sip_groups(fields):
    """How many optional groups to write: from fields["optional"], else standard + given."""
    if "optional" in fields:
        wanted = list(fields["optional"])
        total = 0
        names = []
        while total < len(_GROUPS) and len(names) < len(wanted):
            names.extend(_GROUPS[total][1])
            total += 1
        if names != wanted:
            raise P2OSError(
                "SIP 'optional' must list whole field groups in wire order (a prefix of "
                + ", ".join(OPTIONAL_FIELDS)
                + f"), got {wanted}"
            )
        for g in _GROUPS[total:]:
            for name in g[1]:
                if name in fields:
                    raise P2OSError(f"SIP field {name!r} is given but not listed in 'optional'")
        return total
    total = STANDARD_GROUPS
    for gi in range(STANDARD_GROUPS, len(_GROUPS)):
        for name in _GROUPS[gi][1]:
            if name in fields:
                total = gi + 1
    return total


def encode_sip(fields):
    """Build a whole SIP packet from a fields dict (missing fields are 0).

    Writes the full standard P3 layout (through fault_flags), plus later groups when their fields
    are given; fields["optional"] (as returned by decode_sip) selects exactly which optional
    groups to write, e.g. [] for the oldest firmware.
    """
    if not isinstance(fields, dict):
        raise P2OSError(f"SIP fields must be a dict, not {type(fields).__name__}")
    for key in fields:
        if key not in _SIP_KEYS:
            raise P2OSError(f"unknown SIP field {key!r}")
    sip_type = fields.get("type", SIP_STOPPED)
    if sip_type not in SIP_TYPES:
        raise P2OSError(f"SIP type {sip_type!r}: expected 0x32 (stopped) or 0x33 (moving)")
    out = bytearray((sip_type,))
    for name in _BASE_NAMES:
        code = _FIELD_CODES[name]
        lo, hi = _RANGES[code]
        if name == "xpos" or name == "ypos":
            hi = 0x7FFF  # 15-bit counters
        out += struct.pack(
            "<" + code, _check_int(f"SIP field {name!r}", fields.get(name, 0), lo, hi)
        )
    sonars = fields.get("sonars", [])
    if not isinstance(sonars, (list, tuple)):
        raise P2OSError("SIP 'sonars' must be a list of {'number', 'range'} dicts")
    _check_int("SIP sonar count", len(sonars), 0, 255)
    out.append(len(sonars))
    for i, reading in enumerate(sonars):
        if not isinstance(reading, dict):
            raise P2OSError(f"SIP sonar reading {i} must be a dict with 'number' and 'range'")
        number = _check_int(f"SIP sonar {i} number", reading.get("number"), 0, 0xFF)
        rng = _check_int(f"SIP sonar {i} range (mm)", reading.get("range"), 0, 0xFFFF)
        out += struct.pack(_SONAR_FMT, number, rng)
    ngroups = _sip_groups(fields)
    for group in _GROUPS[:ngroups]:
        for i, name in enumerate(group[1]):
            code = group[0][1 + i]
            lo, hi = _RANGES[code]
            value = _check_int(f"SIP field {name!r}", fields.get(name, 0), lo, hi)
            out += struct.pack("<" + code, value)
    if "extra" in fields:
        if ngroups != len(_GROUPS):
            raise P2OSError("SIP 'extra' bytes can only follow the last known field (flags3)")
        out += _as_bytes(fields["extra"], "SIP extra")
    if len(out) > MAX_DATA:
        raise P2OSError(
            f"SIP too long: {len(out)} bytes of data, at most {MAX_DATA}; send fewer sonar "
            "readings per SIP"
        )
    return _frame(out)

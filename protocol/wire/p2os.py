"""Sans-I/O codec for the Pioneer P2OS/ARCOS serial protocol (Pioneer P3-AT base).

Runs unchanged on CPython and MicroPython (only `struct` and builtins; no dataclasses, enum,
typing; no `del bytearray[a:b]`; MicroPython's `struct.pack` does not range-check, so every value
is checked here before packing).

Packet: ``FA FB count data... ckH ckL``.  ``count`` = len(data) + 2 (the checksum bytes), at most
200.  The checksum is the sum of the data as big-endian 16-bit words mod 2**16, an odd trailing
byte XORed in, sent MSB first; every integer *inside* the data is little-endian.
Command data: ``cmd [argtype arg]``; argtype 0x3B = positive int, 0x1B = negative int (magnitude
follows), both as u16 LSB first; 0x2B = string, length byte first.

Sources the layouts and conventions below were checked against:
ARIA (reedhedges/AriaCoda: ArCommands.h, ArRobot::processMotorPacket, ArRobotPacket::calcCheckSum,
ArRobotPacketSender::com2Bytes, params/p3at-sh.p), the ROS p2os driver (allenh1/p2os: sip.cpp,
robot_params.hpp) and MobileSim's ARCOS emulation (reedhedges/AMRISim: EmulatePioneer.cc).

Direction names: "client" = host -> robot (commands), "server" = robot -> host (SIPs, SYNC echoes,
the SYNC2 identification reply, other robot packets).  The robot's own side (building SIPs and the
SYNC2 reply, parsing commands: what the emulated base does) is protocol/wire/p2os_server.py,
reached through this module's attributes too (`p2os.encode_sip`) and imported on first use.  The
host's calls the robot gateway never makes (SONAR, SETO, E-STOP, VEL2, HOSTBAUD, whole-packet
parsing with decode_packet, the client and "auto" decoding) are protocol/wire/p2os_tools.py,
imported from there (`from protocol.wire import p2os_tools`): on the robot their code would take
MicroPython heap for good.
"""

import struct
from array import array

from .errors import P2OSError
from .stream import Decoded, DecoderStats

HEADER = b"\xfa\xfb"
# Limit on the count byte (data + 2 checksum bytes).  MobileSim treats a SIP over 200 bytes as a
# protocol violation and caps sonar readings per SIP to stay under it; ARIA's receiver would
# take up to 255.  The streaming decoder uses it to reject bogus counts quickly.
MAX_COUNT = 200
MAX_DATA = MAX_COUNT - 2
MAX_INT_ARG = 32767  # the firmware reads a signed 16-bit argument
MAX_STR_ARG = MAX_DATA - 3  # cmd, 0x2B, length byte, then the string

ARG_INT = 0x3B  # positive integer follows, u16 LSB first
ARG_NINT = 0x1B  # negative integer: its absolute value follows, u16 LSB first
ARG_STR = 0x2B  # string: length byte, then the bytes (not NUL-terminated)

# -- command numbers (client -> robot) ---------------------------------------------------------
# The handshake numbers coincide with PULSE/OPEN/CLOSE: the bytes on the wire are identical and
# only the connection state says which is meant (SYNC0..2 before the SYNC2 reply, after it the
# others).
SYNC0 = 0
SYNC1 = 1
SYNC2 = 2
PULSE = 0  # keep-alive (resets the watchdog)
OPEN = 1  # start the servers after the handshake
CLOSE = 2  # close the connection, stop the robot
POLLING = 3  # str: sonar polling sequence
ENABLE = 4  # int: 1 enable / 0 disable the motors
SETA = 5  # int: translational accel (+) / decel (-), mm/s^2
SETV = 6  # int: max translational velocity, mm/s
SETO = 7  # reset odometry to 0, 0, 0
MOVE = 8  # int: translate by mm
ROTATE = 9  # int: rotational velocity, deg/s (duplicate of RVEL)
SETRV = 10  # int: max rotational velocity, deg/s
VEL = 11  # int: translational velocity, mm/s
HEAD = 12  # int: absolute heading, degrees
DHEAD = 13  # int: heading change, degrees
SAY = 15  # str: (duration 20 ms units, tone) byte pairs
CONFIG = 18  # int: request a configuration packet (type 0x20)
ENCODER = 19  # int: >0 stream encoder packets (type 0x90), 0 stop
RVEL = 21  # int: rotational velocity, deg/s
SETRA = 23  # int: rotational accel (+) / decel (-), deg/s^2
SONAR = 28  # int: 1 enable / 0 disable the sonar
STOP = 29  # stop the robot
DIGOUT = 30  # int: set the digital output lines
VEL2 = 32  # int: independent wheel velocities, see p2os_tools.vel2()
IOREQUEST = 40  # int: request IO packets (type 0xF0)
BUMPSTALL = 44  # int: stall on bumper hit, 0 none, 1 front, 2 rear, 3 both
HOSTBAUD = 50  # int: host port baud code, see p2os_tools.HOSTBAUD_CODES
ESTOP = 55  # emergency stop, overrides deceleration

COMMAND_NAMES = {
    PULSE: "PULSE",
    OPEN: "OPEN",
    CLOSE: "CLOSE",
    POLLING: "POLLING",
    ENABLE: "ENABLE",
    SETA: "SETA",
    SETV: "SETV",
    SETO: "SETO",
    MOVE: "MOVE",
    ROTATE: "ROTATE",
    SETRV: "SETRV",
    VEL: "VEL",
    HEAD: "HEAD",
    DHEAD: "DHEAD",
    SAY: "SAY",
    CONFIG: "CONFIG",
    ENCODER: "ENCODER",
    RVEL: "RVEL",
    SETRA: "SETRA",
    SONAR: "SONAR",
    STOP: "STOP",
    DIGOUT: "DIGOUT",
    VEL2: "VEL2",
    IOREQUEST: "IOREQUEST",
    BUMPSTALL: "BUMPSTALL",
    HOSTBAUD: "HOSTBAUD",
    ESTOP: "ESTOP",
}
SYNC_NAMES = {SYNC0: "SYNC0", SYNC1: "SYNC1", SYNC2: "SYNC2"}
# COMMAND_NUMBERS (name -> number, the SYNCs' too) is in p2os_server.py: only a command given by
# name needs it.

# VEL2 argument: left wheel in the high byte, right wheel in the low byte, each a signed byte in
# units of VEL2_UNIT_MM_S (ARIA ArRobotPacketSender::com2Bytes(VEL2, left, right) and
# Vel2Divisor 20 in params/p3at-sh.p; ArCommands.h: "first 8 bits = right, second 8 bits = left").
# The two bytes are sent as one *signed* 16-bit int, so a negative left wheel gives a 0x1B
# argument.  +-127 units, so that the combined value always fits the +-32767 argument range.
VEL2_UNIT_MM_S = 20
VEL2_MAX_UNITS = 127

# -- robot -> client packet types --------------------------------------------------------------
SIP_STOPPED = 0x32  # standard SIP, motors stopped
SIP_MOVING = 0x33  # standard SIP, robot moving
# ARIA accepts 0x32/0x33; the p2os driver also treats 0x30, 0x31 and 0x34 as standard SIPs.
SIP_TYPES = (0x30, 0x31, 0x32, 0x33, 0x34)
CONFIGPAC = 0x20  # answer to CONFIG
ENCODERPAC = 0x90
IOPAC = 0xF0

# P3-AT (ARCOS, ARIA params/p3at-sh.p) units.
ANGLE_UNIT_RAD = 0.001534  # THPOS/CONTROL: 2*pi/4096 rad per unit
FLAG_MOTORS_ENABLED = 0x0001  # FLAGS bit 0
FLAG_SONARS = 0x001E  # FLAGS bits 1-4: sonar arrays enabled
FLAG_ESTOP = 0x0020  # FLAGS bit 5: e-stop pressed (ARIA isEStopPressed)
STALL_LEFT = 0x0001  # STALL_AND_BUMPERS bit 0; bits 1-7: rear bumpers
STALL_RIGHT = 0x0100  # STALL_AND_BUMPERS bit 8; bits 9-15: front bumpers

# -- standard SIP layout (all little-endian) -----------------------------------------------------
# type:u8, then these fixed fields (ARIA processMotorPacket, p2os SIP::ParseStandard):
#   xpos u16     mm, 15-bit wrapping odometry counter (bit 15 is not position: masked off)
#   ypos u16     mm, likewise
#   thpos i16    heading, ANGLE_UNIT_RAD units
#   lvel i16     left wheel velocity, mm/s
#   rvel i16     right wheel velocity, mm/s
#   battery u8   battery voltage, 0.1 V
#   stall_bumpers u16  STALL_LEFT/STALL_RIGHT plus bumper bits
#   control i16  heading setpoint, ANGLE_UNIT_RAD units
#   flags u16    FLAG_* bits
#   compass u8   heading in 2-degree units (0 / 255: no compass)
#   sonar count u8, then per reading: number u8, range u16 (mm)
_BASE_FMT = "<HHhhhBHhHBB"
_BASE_NAMES = (
    "xpos",
    "ypos",
    "thpos",
    "lvel",
    "rvel",
    "battery",
    "stall_bumpers",
    "control",
    "flags",
    "compass",
)
SIP_MIN_LEN = 1 + struct.calcsize(_BASE_FMT)  # 20 bytes of data with no sonar readings
_SONAR_FMT = "<BH"
_SONAR_LEN = 3

# Optional trailing field groups, in wire order.  Older firmware stops after any whole group
# (ARIA reads each group only "if bytes remain"); a SIP that ends inside a group is malformed.
#   grip_state u8, anport u8 (selected analog port), analog u8 (0..255 = 0..5 V),
#   digin u8, digout u8           -- one group: ARIA reads all five after a single check
#   battery_x10 u16              battery voltage, 0.1 V (u16 so it can exceed 25.5 V)
#   charge_state u8              0 not charging, 1 bulk, 2 overcharge, 3 float, 4 balance
#   rotvel i16                   rotational velocity, 0.1 deg/s
#   fault_flags u16
# -- the standard P3 layout ends here (encode_sip writes up to here by default) --
#   latvel i16                   lateral velocity, mm/s (Seekur-type robots)
#   temperature i8               deg C (MobileSim sends -127 = no sensor)
#   state_of_charge u8           battery charge, percent
#   uc_time u32                  microcontroller clock, us (MTX firmware)
#   flags3 u32
_GROUPS = (
    ("<BBBBB", ("grip_state", "anport", "analog", "digin", "digout")),
    ("<H", ("battery_x10",)),
    ("<B", ("charge_state",)),
    ("<h", ("rotvel",)),
    ("<H", ("fault_flags",)),
    ("<h", ("latvel",)),
    ("<b", ("temperature",)),
    ("<B", ("state_of_charge",)),
    ("<I", ("uc_time",)),
    ("<I", ("flags3",)),
)
STANDARD_GROUPS = 5  # grip_state .. fault_flags
_GROUP_SIZES = tuple(struct.calcsize(g[0]) for g in _GROUPS)
OPTIONAL_FIELDS = tuple(name for g in _GROUPS for name in g[1])
# The keys decode_sip's dict literal holds room for (the standard groups' and "optional").
_SIP_ROOM = ("optional",) + OPTIONAL_FIELDS[:9]


# -- helpers --------------------------------------------------------------------------------------
def _as_bytes(data, what):
    # bytes(5) would silently make five zero bytes, so insist on a real byte string.
    if isinstance(data, (bytes, bytearray, memoryview)):
        return bytes(data)
    raise P2OSError(f"{what} must be bytes, not {type(data).__name__}")


def _is_int(value):
    # MicroPython's bool is not an int subclass; CPython's is.  Accept both, reject floats.
    return isinstance(value, int) or value is True or value is False


def _check_int(what, value, lo, hi):
    if not _is_int(value):
        raise P2OSError(f"{what} must be an int, not {type(value).__name__}")
    value = int(value)
    if value < lo or value > hi:
        raise P2OSError(f"{what} = {value} out of range {lo}..{hi}")
    return value


def _latin1(text, what):
    # A total, reversible str <-> bytes mapping that behaves identically on MicroPython (which
    # only has UTF-8 codecs): robot names and string arguments are bytes on the wire.
    if isinstance(text, str):
        out = bytearray()
        for ch in text:
            code = ord(ch)
            if code > 0xFF:
                raise P2OSError(f"{what}: character {ch!r} does not fit one byte")
            out.append(code)
        return bytes(out)
    return _as_bytes(text, what)


def _from_latin1(raw):
    return "".join([chr(b) for b in raw])


# -- framing --------------------------------------------------------------------------------------
def checksum(data):
    """P2OS checksum of `data`: big-endian 16-bit word sum mod 2**16, odd last byte XORed in."""
    n = len(data)
    c = 0
    i = 0
    while i + 1 < n:
        c = (c + ((data[i] << 8) | data[i + 1])) & 0xFFFF
        i += 2
    if n & 1:
        c ^= data[n - 1]
    return c


def _frame(data):
    c = checksum(data)
    return HEADER + bytes((len(data) + 2,)) + bytes(data) + bytes((c >> 8, c & 0xFF))


def build_packet(data):
    """Wrap `data` (type/command byte first) as ``FA FB count data ckH ckL``."""
    data = _as_bytes(data, "packet data")
    if not data:
        raise P2OSError("packet data is empty: it needs at least a command/type byte")
    if len(data) > MAX_DATA:
        raise P2OSError(
            f"packet data too long: {len(data)} bytes, at most {MAX_DATA} (count byte <= "
            f"{MAX_COUNT})"
        )
    return _frame(data)


# -- commands (client -> robot) -------------------------------------------------------------------
def command_name(cmd):
    return COMMAND_NAMES.get(cmd, f"CMD_{cmd}")


def command(cmd, arg=None):
    """Build the packet for command `cmd` (number or name) with no, an int or a string argument."""
    if isinstance(cmd, str):
        from .p2os_server import COMMAND_NUMBERS

        if cmd not in COMMAND_NUMBERS:
            raise P2OSError(f"unknown command name {cmd!r}")
        cmd = COMMAND_NUMBERS[cmd]
    cmd = _check_int("command number", cmd, 0, 255)
    if arg is None:
        return _frame(bytes((cmd,)))
    if _is_int(arg):
        value = _check_int(f"{command_name(cmd)} integer argument", arg, -MAX_INT_ARG, MAX_INT_ARG)
        mag = -value if value < 0 else value
        kind = ARG_NINT if value < 0 else ARG_INT
        return _frame(bytes((cmd, kind, mag & 0xFF, mag >> 8)))
    if isinstance(arg, (str, bytes, bytearray, memoryview)):
        s = _latin1(arg, f"{command_name(cmd)} string argument")
        if len(s) > MAX_STR_ARG:
            raise P2OSError(
                f"{command_name(cmd)} string argument too long: {len(s)} bytes, at most "
                f"{MAX_STR_ARG} fit in a packet"
            )
        return _frame(bytes((cmd, ARG_STR, len(s))) + s)
    raise P2OSError(
        f"{command_name(cmd)} argument must be None, an int, str or bytes, not {type(arg).__name__}"
    )


def _number(what, value):
    # Convenience builders take physical values (often floats from a controller) and round them.
    if isinstance(value, float):
        if not (-1e9 < value < 1e9):  # also false for NaN
            raise P2OSError(f"{what} = {value!r} is not a finite number")
        return int(round(value))
    return _check_int(what, value, -(1 << 31), 1 << 31)


def sync0():
    return command(SYNC0)


def sync1():
    return command(SYNC1)


def sync2():
    return command(SYNC2)


def open_():
    return command(OPEN)


open_server = open_


def close():
    return command(CLOSE)


def pulse():
    return command(PULSE)


def enable(on):
    return command(ENABLE, 1 if on else 0)


def stop():
    return command(STOP)


def vel(mm_s):
    """VEL: translational velocity in mm/s (rounded)."""
    return command(VEL, _number("VEL mm/s", mm_s))


def rvel(deg_s):
    """RVEL: rotational velocity in deg/s (rounded), counter-clockwise positive."""
    return command(RVEL, _number("RVEL deg/s", deg_s))


# -- SYNC2 reply (robot -> client) ----------------------------------------------------------------


def decode_sync2_reply(data, raw=None):
    data = _as_bytes(data, "SYNC2 reply data")
    if not data or data[0] != SYNC2:
        raise P2OSError("not a SYNC2 reply: first byte must be 0x02")
    parts = data[1:].split(b"\x00")
    # Three NUL-terminated strings leave exactly one empty part after the last NUL.
    if len(parts) != 4 or parts[3] != b"":
        found = data[1:].count(b"\x00")
        raise P2OSError(
            "SYNC2 reply: expected 3 NUL-terminated strings (name, class, subclass) and "
            f"nothing after them, found {found} NUL(s) in {len(data) - 1} bytes"
        )
    fields = {
        "cmd": SYNC2,
        "name": _from_latin1(parts[0]),
        "class": _from_latin1(parts[1]),
        "subclass": _from_latin1(parts[2]),
    }
    return Decoded("SYNC2", fields, _frame(data) if raw is None else raw)


# -- standard SIP (robot -> client) ---------------------------------------------------------------
def decode_sip(data, raw=None):
    """Decode a standard SIP into Decoded("SIP", fields); see the layout above.

    fields holds "type", the fixed fields, "sonars" (list of {"number", "range"}), every optional
    field present, "optional" (the names of the optional fields present, in wire order) and,
    only if unknown bytes follow the last known field, "extra" (bytes).
    """
    data = _as_bytes(data, "SIP data")
    if not data or data[0] not in SIP_TYPES:
        raise P2OSError(
            "not a SIP: type byte "
            + (f"0x{data[0]:02X}" if data else "missing")
            + ", expected 0x32 (stopped) / 0x33 (moving)"
        )
    n = len(data)
    if n < SIP_MIN_LEN:
        raise P2OSError(
            f"SIP too short: {n} bytes, the fixed fields (type .. sonar count) need {SIP_MIN_LEN}"
        )
    v = struct.unpack_from(_BASE_FMT, data, 1)
    # One literal, its table sized once, rather than a key at a time: a dict grown to 22 keys is
    # rebuilt four times, for every SIP (10 a second) on a robot board.  The keys after "sonars"
    # only hold room: deleted at once, they are set again below if present, in wire order.
    fields = {"type": data[0], "xpos": v[0] & 0x7FFF, "ypos": v[1] & 0x7FFF, "thpos": v[2],
              "lvel": v[3], "rvel": v[4], "battery": v[5], "stall_bumpers": v[6],
              "control": v[7], "flags": v[8], "compass": v[9], "sonars": None, "optional": None,
              "grip_state": 0, "anport": 0, "analog": 0, "digin": 0, "digout": 0,
              "battery_x10": 0, "charge_state": 0, "rotvel": 0, "fault_flags": 0}  # fmt: skip
    for name in _SIP_ROOM:
        del fields[name]
    count = v[-1]
    off = SIP_MIN_LEN
    if n - off < count * _SONAR_LEN:
        raise P2OSError(
            f"SIP too short: sonar count {count} needs {count * _SONAR_LEN} bytes of "
            f"readings, {n - off} left"
        )
    sonars = []
    for _ in range(count):
        number, rng = struct.unpack_from(_SONAR_FMT, data, off)
        sonars.append({"number": number, "range": rng})
        off += _SONAR_LEN
    fields["sonars"] = sonars
    present = []
    for gi, group in enumerate(_GROUPS):
        left = n - off
        if left == 0:
            break
        size = _GROUP_SIZES[gi]
        if left < size:
            raise P2OSError(
                "SIP too short: it ends inside optional field(s) "
                + "/".join(group[1])
                + f" ({size} bytes, {left} left)"
            )
        vals = struct.unpack_from(group[0], data, off)
        for i, name in enumerate(group[1]):
            fields[name] = vals[i]
            present.append(name)
        off += size
    fields["optional"] = present
    if off < n:
        fields["extra"] = data[off:]
    return Decoded("SIP", fields, _frame(data) if raw is None else raw)


# -- direction-aware decoding ---------------------------------------------------------------------
DIRECTIONS = ("auto", "client", "server")


def _generic(data, raw):
    return Decoded("PACKET", {"type": data[0], "data": data[1:]}, raw)


def decode_data(data, direction="auto", raw=None):
    """Decode packet data (checksum already verified) in the given direction.

    "client": a command (raises P2OSError if malformed).  Its decoding and "auto"'s are in
    protocol/wire/p2os_tools.py (the robot gateway decodes only "server").
    "server": SYNC echo, SYNC2 reply, SIP (raise if malformed) or, for any other type byte,
    Decoded("PACKET", {"type", "data"}).
    "auto" (a capture with both directions) never raises; per packet:
      1. one byte: a command without argument.  The SYNC0/1/2 echoes are the same bytes, so
         they come out as PULSE/OPEN/CLOSE with "sync": "SYNCn".
      2. type 0x30..0x34 and >= 20 bytes that decode as a SIP: a SIP.  Commands 48..52 with an
         argument are 4 bytes, so only a long string argument could be mistaken for one.
      3. 0x02 followed by three NUL-terminated strings: the SYNC2 reply.
      4. anything that parses as a command: that command.
      5. otherwise a generic robot packet ("PACKET": encoder 0x90, config 0x20, IO 0xF0 ...).
    """
    data = _as_bytes(data, "packet data")
    if raw is None:
        raw = _frame(data)
    if not data:
        raise P2OSError("packet data is empty")
    if direction == "server":
        t = data[0]
        if len(data) == 1 and t in SYNC_NAMES:
            return Decoded(SYNC_NAMES[t], {"cmd": t}, raw)
        if t == SYNC2:
            return decode_sync2_reply(data, raw)
        if t in SIP_TYPES:
            return decode_sip(data, raw)
        return _generic(data, raw)
    if direction not in DIRECTIONS:
        raise P2OSError(f"direction must be one of {DIRECTIONS}, not {direction!r}")
    from .p2os_tools import decode_client  # (what the robot gateway never decodes: see there)

    return decode_client(data, direction, raw)


# -- streaming ------------------------------------------------------------------------------------
class P2OSDecoder:
    """Streaming decoder: feed() arbitrary chunks, get the intact packets, never raises on input.

    Dropped bytes are counted in self.stats by reason:
      "garbage"   bytes before a header (one count per run, however it was chunked)
      "count"     a header followed by a count byte outside 3..max_count
      "checksum"  a header whose packet fails the checksum (a corrupt or truncated packet)
      "malformed" an intact packet whose body is not valid for the direction
      "truncated" the header of the incomplete packet flush() gave up on
    After a bad count or checksum only the two header bytes are dropped and the scan for the next
    FA FB restarts right after them, so a real packet inside a truncated one is not lost.  At most
    one incomplete packet (<= 3 + max_count bytes) is held back between feeds.
    Invariant: bytes fed == bytes of returned packets + stats.dropped_bytes + self.pending.
    """

    def __init__(self, direction="auto", max_count=MAX_COUNT):
        if direction not in DIRECTIONS:
            raise P2OSError("direction must be one of %s, not %r" % (DIRECTIONS, direction))
        self.direction = direction
        self.max_count = _check_int("max_count", max_count, 3, 255)
        self.stats = DecoderStats()
        # Fixed buffers, allocated once (a robot board's heap must not be cut up per SIP): the
        # held-back partial packet (< 3 + max_count bytes) and as much new input again; a longer
        # chunk is taken in pieces.  _n bytes of _buf are in use.
        self._cap = 2 * (3 + self.max_count)
        self._buf = bytearray(self._cap)
        self._n = 0
        # Running word sums of _buf for O(1) checksums of any candidate (linear worst case):
        # _hi[i] weights even positions by 256 and odd ones by 1; _lo the other way round.
        zeros = bytes(2 * (self._cap + 1))  # both Pythons: a bytes initializer is the raw items
        self._hi = array("H", zeros)
        self._lo = array("H", zeros)
        self._in_garbage = False

    def _garbage(self, nbytes):
        if self._in_garbage:
            self.stats.dropped_bytes += nbytes
        else:
            self.stats.drop("garbage", nbytes)
            self._in_garbage = True

    def _append(self, chunk, k, take):
        """chunk[k:k + take] onto the buffer (which has room), the running sums with it."""
        buf, hi, lo, n = self._buf, self._hi, self._lo, self._n
        h, w = hi[n], lo[n]
        odd = n & 1
        for x in range(k, k + take):
            b = chunk[x]
            if odd:
                h = (h + b) & 0xFFFF
                w = (w + (b << 8)) & 0xFFFF
            else:
                h = (h + (b << 8)) & 0xFFFF
                w = (w + b) & 0xFFFF
            buf[n] = b
            n += 1
            hi[n] = h
            lo[n] = w
            odd ^= 1
        self._n = n

    def _checksum_at(self, start, n):
        """checksum(self._buf[start:start + n]) from the running sums."""
        sums = self._hi if not start & 1 else self._lo
        end = start + (n & ~1)
        c = (sums[end] - sums[start]) & 0xFFFF
        if n & 1:
            c ^= self._buf[start + n - 1]
        return c

    def feed(self, chunk):
        if not isinstance(chunk, (bytes, bytearray, memoryview)):
            _as_bytes(chunk, "chunk")  # the one-line error
        out = []
        k, total = 0, len(chunk)
        while True:
            take = min(total - k, self._cap - self._n)  # > 0 until the chunk is in: see _scan
            if take:
                self._append(chunk, k, take)
                k += take
            self._scan(out)
            if k >= total:
                return out

    def _scan(self, out):
        """Decode what the buffer holds into out; keep only the undecided tail (at most one
        partial packet, so at least half the buffer is free again)."""
        buf = self._buf
        n = self._n
        i = 0
        while i < n:
            if buf[i] != 0xFA or (i + 1 < n and buf[i + 1] != 0xFB):
                j = buf.find(HEADER, i + 1, n)
                if j < 0:
                    # Keep a trailing FA: it may be the first half of the next header.
                    j = n - 1 if buf[n - 1] == 0xFA else n
                self._garbage(j - i)
                i = j
                continue
            if i + 3 > n:
                break  # wait for the second header byte / the count
            self._in_garbage = False
            count = buf[i + 2]
            if count < 3 or count > self.max_count:
                self.stats.drop("count", 2)
                i += 2
                continue
            end = i + 3 + count
            if end > n:
                break  # wait for the rest of the packet
            if self._checksum_at(i + 3, count - 2) != (buf[end - 2] << 8) | buf[end - 1]:
                self.stats.drop("checksum", 2)
                i += 2
                continue
            data = bytes(buf[i + 3 : end - 2])
            try:
                decoded = decode_data(data, self.direction, bytes(buf[i:end]))
            except P2OSError:
                self.stats.drop("malformed", end - i)
                i = end
                continue
            self.stats.frames += 1
            out.append(decoded)
            i = end
        if i:  # move the tail to the front in place (no new buffers)
            hi, lo = self._hi, self._lo
            t = n - i
            for x in range(t):
                buf[x] = buf[i + x]
            for x in range(t + 1):
                hi[x] = hi[i + x]
                lo[x] = lo[i + x]
            if i & 1:  # the kept bytes started at an odd position: parities swap
                self._hi, self._lo = lo, hi
            self._n = t

    @property
    def pending(self):
        """Bytes held back waiting for the rest of a packet."""
        return self._n

    def discard(self):
        """Forget the bytes held back, uncounted (a new connection attempt: half a packet from
        before it means nothing).  The buffers and the stats are kept: nothing is allocated, so
        a base that reconnects again and again does not cut the heap up."""
        self._n = 0
        self._hi[0] = self._lo[0] = 0
        self._in_garbage = False

    def flush(self):
        """End of stream (or an idle line): give up on the packet being waited for.

        The held-back bytes always start with a header whose packet is incomplete.  Its two
        header bytes are dropped as "truncated" and the rest is scanned again, so packets hidden
        behind a bogus count (garbage FA FB c, or a truncated packet) are still returned.
        """
        out = []
        while self._n:
            head = 2 if self._n >= 2 else 1
            self.stats.drop("truncated", head)
            rest = bytes(self._buf[head : self._n])
            self._n = 0
            self._in_garbage = False
            out.extend(self.feed(rest))
        return out


def __getattr__(name):
    """The robot's (server's) side, protocol/wire/p2os_server.py (encode_sip, parse_command, ...),
    imported on first use: the robot gateway needs none of it, and under MicroPython its code
    would take heap for good.  (The host's calls the robot gateway never makes are imported from
    protocol/wire/p2os_tools.py by their users, not through here.)"""
    from . import p2os_server

    try:
        return getattr(p2os_server, name)
    except AttributeError:
        raise AttributeError("module %r has no attribute %r" % (__name__, name)) from None

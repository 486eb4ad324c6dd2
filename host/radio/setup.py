"""`nightstand radio setup PORT`: an XBee, factory-fresh or set up before, to what the gateways
expect: API mode 2 (escaped), the link's baud rate, the home's PAN id, a node name, the room's
radio as the ZigBee coordinator, and the radios' own link encryption when asked for.

A radio out of the box is in transparent mode (AP=0) at 9600 baud: it is reached through command
mode (GT of silence, "+++", GT of silence, then `AT...` lines).  One set up before answers API
AT frames (0x08) at the link's rate.  `find()` tries each way at each likely rate, `plan()` (pure)
says what must change and why, `apply()` writes it (WR, so it survives a power cycle) and
`verify()` reads it back over API frames at the new rate.  Every read is bounded.

The PAN id comes from the shared radio key (the one `nightstand room init` wrote to both sides),
so the two radios set up from their own configs land on the same network without a number to
copy by hand.  CPython only (pyserial).
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import serial

from protocol.wire import xbee as X

API_WAIT_S = 0.3  # an API AT frame's answer
LINE_WAIT_S = 1.0  # a command-mode line's answer
GUARD_MARGIN_S = 0.1  # silence a little longer than GT, so a slow USB adapter cannot shorten it
NODE_NAMES = {"room": "NS ROOM", "robot": "NS ROBOT"}


class SetupError(Exception):
    """The radio could not be set up: `reason` says what to check."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class Target:
    """What the gateways expect of a radio."""

    baud: int
    pan_id: int
    node_id: str
    coordinator: bool
    protocol: str = X.ZIGBEE
    link_key: bytes | None = None  # KY with EE=1 (ZigBee); None: no radio-level encryption

    def values(self) -> dict[str, Any]:
        v: dict[str, Any] = {"AP": 2, "BD": X.BAUD_RATES.index(self.baud), "ID": self.pan_id,
                             "NI": self.node_id}  # fmt: skip
        if self.protocol == X.ZIGBEE:
            v["CE"] = 1 if self.coordinator else 0
            v["EE"] = 1 if self.link_key else 0
        return v


@dataclass(frozen=True)
class Change:
    cmd: str
    old: Any
    new: Any
    why: str


@dataclass
class Found:
    baud: int
    mode: str  # "api" (AP=1/2 frames) or "command" (transparent mode's command mode)
    escaped: bool = True
    values: dict[str, Any] = field(default_factory=dict)


WHY = {
    "AP": "API mode 2 (escaped frames), what the gateways speak",
    "BD": "the link's baud rate",
    "ID": "the home's PAN id (from the shared radio key)",
    "NI": "the node name",
    "CE": "the room's radio coordinates the ZigBee network, the robot's joins it",
    "EE": "the radios' own link encryption",
}
QUERIED = ("VR", "SH", "SL", "AP", "BD", "ID", "NI", "CE", "EE")


def pan_from_key(key: bytes, protocol: str = X.ZIGBEE) -> int:
    """The PAN id both sides derive from the shared key: 64 bits for ZigBee, 16 for 802.15.4
    (never 0, which lets a ZigBee coordinator pick one at random, nor 0xFFFF)."""
    digest = hashlib.sha256(b"nightstand pan id\0" + bytes(key)).digest()
    if protocol == X.ZIGBEE:
        return int.from_bytes(digest[:8], "big") or 1
    v = int.from_bytes(digest[:2], "big")
    return v if 0 < v < 0xFFFF else 0x4E53


def plan(found: dict[str, Any], target: Target) -> list[Change]:
    """What to write, in order (the framing and rate last: they change how we talk to it)."""
    out = []
    want = target.values()
    for cmd in ("ID", "NI", "CE", "EE", "BD", "AP"):
        if cmd not in want:
            continue
        if found.get(cmd) != want[cmd]:
            out.append(Change(cmd, found.get(cmd), want[cmd], WHY[cmd]))
    if target.link_key:  # never readable back: written every time it is asked for
        out.insert(len(out) - sum(c.cmd in ("BD", "AP") for c in out),
                   Change("KY", "(not readable)", "(the link key)", "the link key"))  # fmt: skip
    return out


def describe(cmd: str, value: Any) -> str:
    if cmd == "BD" and isinstance(value, int) and 0 <= value < len(X.BAUD_RATES):
        return f"{X.BAUD_RATES[value]} baud"
    if cmd == "ID" and isinstance(value, int):
        return f"0x{value:X}"
    if cmd == "AP" and isinstance(value, int):
        return {0: "transparent", 1: "API", 2: "API, escaped"}.get(value, str(value))
    return repr(value) if isinstance(value, str) else str(value)


# -- talking to the radio -------------------------------------------------------------------------
class ApiLink:
    """AT commands as API frames (0x08 / 0x88), every answer awaited at most API_WAIT_S."""

    def __init__(self, port: Any, escaped: bool) -> None:
        self.port = port
        self.escaped = escaped
        self.decoder = X.XBeeDecoder(escaped=escaped)
        self.frame_id = 0

    def at(self, cmd: str, param: bytes = b"", queued: bool = False) -> bytes:
        """One AT frame and its answer; `queued` (0x09) waits for a later 0x08 to apply."""
        self.frame_id = self.frame_id % 255 + 1
        fid = self.frame_id
        build = X.at_queue if queued else X.at_command
        self.port.write(X.encode_frame(build(fid, cmd, param), escaped=self.escaped))
        end = time.monotonic() + API_WAIT_S
        while time.monotonic() < end:
            for fr in self.decoder.feed(self.port.read(256)):
                f = fr.fields
                if fr.name == "at_response" and f["frame_id"] == fid:
                    if f["status"] != 0:
                        raise SetupError(f"AT{cmd}: the radio answered status {f['status']} "
                                         f"({X.AT_STATUS.get(f['status'], '?')})")  # fmt: skip
                    return bytes(f["data"])
        raise SetupError(f"AT{cmd}: no answer within {API_WAIT_S:g} s")

    def query(self, cmd: str) -> Any:
        data = self.at(cmd)
        return data.decode("latin-1").strip() if cmd == "NI" else int.from_bytes(data, "big")

    def write(self, cmd: str, value: Any) -> None:
        # queued: the rate and the framing must not change under the writes that follow
        self.at(cmd, _param(cmd, value), queued=True)


class CommandLink:
    """Transparent mode's command mode: `AT<cmd>[value]\\r` lines, answers up to "\\r"."""

    def __init__(self, port: Any, guard_s: float = X.GUARD_TIME_MS / 1000) -> None:
        self.port = port
        self.guard_s = guard_s
        self.buf = bytearray()

    def enter(self, sleep: Callable[[float], None] = time.sleep) -> bool:
        """GT of silence, "+++", GT of silence: True when the radio says OK.  A radio left in
        command mode (an earlier run cut short) answers a bare "AT" at once."""
        self.port.reset_input_buffer()
        self.port.write(b"\rAT\r")
        try:
            if self._line(0.3) in ("OK", "ERROR") and self._line(0.3) == "OK":
                return True
        except SetupError:
            pass
        self.buf.clear()
        sleep(self.guard_s + GUARD_MARGIN_S)
        self.port.write(b"+++")
        self.port.flush()
        sleep(self.guard_s + GUARD_MARGIN_S)
        try:
            return self._line(LINE_WAIT_S) == "OK"
        except SetupError:
            return False

    def _line(self, wait: float) -> str:
        end = time.monotonic() + wait
        while b"\r" not in self.buf:
            if time.monotonic() >= end:
                raise SetupError(f"no answer within {wait:g} s in command mode")
            self.buf += self.port.read(64)
        line, _, rest = bytes(self.buf).partition(b"\r")
        self.buf = bytearray(rest)
        return line.decode("latin-1").strip()

    def at(self, text: str) -> str:
        self.port.write(b"AT" + text.encode("latin-1") + b"\r")
        answer = self._line(LINE_WAIT_S)
        if answer == "ERROR":
            raise SetupError(f"AT{text}: the radio answered ERROR")
        return answer

    def query(self, cmd: str) -> Any:
        answer = self.at(cmd)
        if cmd == "NI":
            return answer
        try:
            return int(answer, 16)
        except ValueError:
            raise SetupError(f"AT{cmd}: not a hex number: {answer!r}") from None

    def write(self, cmd: str, value: Any) -> None:
        if cmd == "KY":
            text = bytes(value).hex().upper()
        elif cmd == "NI":
            text = str(value)
        else:
            text = f"{int(value):X}"
        if self.at(cmd + text) != "OK":
            raise SetupError(f"AT{cmd}: the radio did not say OK")


def _param(cmd: str, value: Any) -> bytes:
    if cmd == "NI":
        return str(value).encode("latin-1")
    if cmd == "KY":
        return bytes(value)
    size = 8 if cmd == "ID" and value > 0xFFFF else (2 if cmd == "ID" else 1)
    return int(value).to_bytes(size, "big")


def open_port(url: str, baud: int) -> Any:
    try:
        return serial.serial_for_url(url, baudrate=baud, timeout=0.05, write_timeout=1.0)
    except (serial.SerialException, OSError, ValueError) as e:
        raise SetupError(f"{url}: cannot open it ({e}); check the path (ls /dev/serial/by-id/) "
                         "and that no gateway has it open") from None  # fmt: skip


def read_all(link: ApiLink | CommandLink) -> dict[str, Any]:
    return {cmd: link.query(cmd) for cmd in QUERIED}


def find(url: str, bauds: list[int], opener: Callable[[str, int], Any] = open_port,
         guard_s: float = X.GUARD_TIME_MS / 1000) -> tuple[Found, Any]:  # fmt: skip
    """The rate and mode the radio answers at: API frames first (quick), then command mode."""
    tried = []
    # API frames are quick to try; "+++" costs two guard times: first where a radio most likely
    # is (set up before: the link's rate; out of the box: 9600), then everywhere else.
    likely = bauds[:2]
    passes = [(b, "api") for b in likely] + [(b, "command") for b in reversed(likely)]
    passes += [(b, m) for b in bauds[2:] for m in ("api", "command")]
    for baud, mode in passes:
        port = opener(url, baud)
        if mode == "api":
            for escaped in (True, False):
                try:
                    api = ApiLink(port, escaped)
                    api.at("VR")
                    return Found(baud, "api", escaped, read_all(api)), port
                except SetupError:
                    port.reset_input_buffer()
            tried.append(f"{baud} (API)")
        else:
            cmd = CommandLink(port, guard_s)
            if cmd.enter():
                return Found(baud, "command", values=read_all(cmd)), port
            tried.append(f"{baud} (+++)")
        port.close()
    raise SetupError(f"{url}: no XBee answered at {', '.join(tried)}; check the cable and the "
                     "radio's power, and that it runs the ZigBee or 802.15.4 firmware")  # fmt: skip


def leave(port: Any, found: Found) -> None:
    """Back out of command mode without applying anything (a dry run)."""
    if found.mode == "command":
        CommandLink(port).at("CN")


def apply(port: Any, found: Found, changes: list[Change], target: Target) -> None:
    """Write the changes and WR; command mode leaves with CN, which applies them."""
    if found.mode == "command":
        link: ApiLink | CommandLink = CommandLink(port)
    else:
        link = ApiLink(port, found.escaped)
    for c in changes:
        link.write(c.cmd, target.link_key if c.cmd == "KY" else c.new)
    link.at("WR")  # API: a 0x08 applies the queued writes, after its answer in the old framing
    if found.mode == "command":
        link.at("CN")  # applies: from here the radio speaks API at the new rate
    port.flush()


def verify(url: str, target: Target, opener: Callable[[str, int], Any] = open_port) -> dict:
    """Read the settings back over API frames at the link's rate: they must be the target's."""
    port = opener(url, target.baud)
    try:
        link = ApiLink(port, escaped=True)
        got = read_all(link)
    finally:
        port.close()
    want = target.values()
    wrong = [f"{k} is {describe(k, got.get(k))}, not {describe(k, v)}" for k, v in want.items()
             if got.get(k) != v]  # fmt: skip
    if wrong:
        raise SetupError("after setup " + "; ".join(wrong) + ": run `nightstand radio setup` again")
    return got


def setup(url: str, target: Target, bauds: list[int] | None = None,
          say: Callable[[str], None] = print,
          opener: Callable[[str, int], Any] = open_port) -> list[Change]:  # fmt: skip
    """The whole job: find, plan, apply, verify; says each step."""
    order = bauds or likely_bauds(target.baud)
    found, port = find(url, order, opener)
    try:
        v = found.values
        mode = "API" if found.mode == "api" else "transparent"
        say(f"found an XBee at {found.baud} baud in {mode}"
            f" mode: firmware {v.get('VR', 0):X}, address {v.get('SH', 0):08X}{v.get('SL', 0):08X},"
            f" PAN 0x{v.get('ID', 0):X}, name {v.get('NI', '')!r}")  # fmt: skip
        changes = plan(v, target)
        if not changes:
            say("nothing to change: it is set up as the gateways expect")
            return []
        for c in changes:
            say(f"  {c.cmd}: {describe(c.cmd, c.old)} -> {describe(c.cmd, c.new)} ({c.why})")
        apply(port, found, changes, target)
    finally:
        port.close()
    got = verify(url, target, opener)
    say(
        f"checked over API frames at {target.baud} baud: address "
        f'{got["SH"]:08X}{got["SL"]:08X} (the [radio] peer of the other side, or "auto")'
    )
    return changes


def likely_bauds(link_baud: int) -> list[int]:
    """The link's rate (set up before), the factory rate, then the rest, each once."""
    out = [link_baud, X.FACTORY_BAUD] + [b for b in (115200, 57600, 38400, 19200, 230400)]
    return list(dict.fromkeys(out))

"""Two emulated XBee radios (API mode) on pseudo-terminals, joined by a simulated RF channel.

`XBeeRadio` is one module, sans-I/O: `receive_serial(bytes, now)` takes what the host wrote,
`take_output()` returns what the module writes back, and it talks to an `RfChannel`
(sim_devices/rf_channel.py, which documents the channel model).  `RadioPair` is the I/O: one
thread, two `PtyPort`s (a stable symlink path each, baud pacing, byte faults, unplug/replug),
the channel's timers.

What a host sees is what a ZigBee XBee 3 (or, with protocol="802.15.4", an XBee 3 running the
802.15.4 firmware) shows on its UART in API mode:

- API frames through protocol.wire.xbee; AP=2 (escaped) by default, AP=1 selectable.  Writing
  AP switches the framing right after the AT response (which still goes out in the old mode),
  as a real radio does.  AP=4 (MicroPython) is refused (status 3).
- AP=0, transparent mode, as a radio comes out of the box (`factory=True`: AP=0, 9600 baud,
  PAN 0, no name): bytes written are sent to DH:DL once RO character times pass without one
  (or NP bytes are waiting), and what arrives is written out as it is.  GT of silence, "+++"
  and GT of silence again enter command mode ("OK\r"): one `AT<cmd>[param]\r` per line
  (or comma-separated, `ATAP2,WR,CN`), numbers in hex, answered "OK\r", the value, or
  "ERROR\r"; changes apply on AC or CN, or when CT passes without a command.
- The UART's rate is BD's: the pty is paced at it and, when `strict_baud`, bytes written or
  read while the host's port is set to another rate arrive as garbage (zeros), as on a wire.
- Bytes that do not form an intact frame (bad checksum, bad escape, ...) are dropped silently and
  counted, like a real radio; the radio keeps working.
- 0x08 AT command applies at once (and applies queued values); 0x09 queues a write until AC or
  the next 0x08.  Queries answer the pending value if one is queued.  Unknown commands: status 2;
  writing a read-only parameter or a value out of range: status 3.  Frame id 0: no response.
- ZigBee: 0x10 -> 0x8B, 0x90 at the receiver.  802.15.4: 0x00 / 0x01 -> 0x89, 0x80 / 0x81 at the
  receiver (0x81 when the sender has a 16-bit address MY < 0xFFFE).  Frames of the other
  protocol and other frame types (0x11, 0x17, ...) are ignored and counted as `unsupported`.
- A payload above the radio's limit gets delivery status 0x74 and is not sent: ZigBee NP = 84
  unicast, 92 broadcast (66 / 74 with EE=1); 802.15.4 NP = 100.
- Unplugging the USB cable (PtyPort disconnect) powers the module off: it hears nothing while
  down, and when it comes back it has rebooted: unsaved (not WR) settings are lost, and it says
  0x8A "hardware reset" then "coordinator started" / "joined".  FR does the same (0x8A
  "watchdog reset"), without the gap.
"""

from __future__ import annotations

import os
import random
import select
import threading
import time
from collections import deque
from dataclasses import dataclass

from protocol.wire import xbee as X

from .faults import LinkFaults
from .pty_port import PtyPort
from .rf_channel import (
    IEEE802,
    PAYLOAD_TOO_LARGE,
    ZIGBEE,
    Delivery,
    LatencyModel,
    Node,
    RfChannel,
    Transmission,
    TxResult,
)

# AT response statuses.
AT_OK = 0
AT_INVALID_COMMAND = 2
AT_INVALID_PARAMETER = 3

# Modem statuses.
MS_HARDWARE_RESET = 0x00
MS_WATCHDOG_RESET = 0x01
MS_JOINED = 0x02
MS_COORDINATOR_STARTED = 0x06

# Identity of the emulated hardware.  digi-xbee's XBeeProtocol.determine_protocol maps HV 0x42
# (XBee 3 TH) with a VR not starting with 2 or 3 to ZIGBEE; VR 0x2xxx to RAW_802_15_4.
HV_XBEE3_TH = 0x4241
VR_ZIGBEE = 0x100D  # XBee 3 Zigbee 3.0 firmware 100D
VR_802 = 0x2012  # XBee 3 802.15.4 firmware 2012

NP_ZIGBEE = X.NP_ZIGBEE
NP_ZIGBEE_ENCRYPTED = X.NP_ZIGBEE_ENCRYPTED
BROADCAST_EXTRA = X.NP_BROADCAST_EXTRA  # ZigBee broadcasts carry no APS ACK overhead
NP_802 = X.NP_802

RSSI = 0x28  # -40 dBm: the radios sit in the same room

_BYTES = "bytes"  # a parameter holding text (NI)
_SECRET = "secret"  # a parameter that is written but reads back empty (KY)


@dataclass(frozen=True)
class Param:
    size: int  # bytes in a query response (numbers: big-endian, fixed width)
    lo: int = 0
    hi: int = 0
    writable: bool = True
    kind: str = "int"


def _params(protocol: str) -> dict[str, Param]:
    ro = {"writable": False}
    p = {
        "AP": Param(1, 0, 2),
        "GT": Param(2, 2, 0x0CE4),
        "CT": Param(2, 2, 0x1770),
        "CC": Param(1, 0, 0xFF),
        "RO": Param(1, 0, 0xFF),
        "KY": Param(16, kind=_SECRET),  # the link key: written, never read back
        "SH": Param(4, **ro),
        "SL": Param(4, **ro),
        "NI": Param(20, kind=_BYTES),
        "HV": Param(2, **ro),
        "VR": Param(2, **ro),
        "NP": Param(2, **ro),
        "CE": Param(1, 0, 1),
        "SM": Param(1, 0, 6),
        "AI": Param(1, **ro),
        "DH": Param(4, 0, 0xFFFFFFFF),
        "DL": Param(4, 0, 0xFFFFFFFF),
        "BD": Param(4, 0, 0x0A),
        "RR": Param(1, 0, 6),  # retries; on a real ZigBee XBee 3 this is fixed (sim extension)
        "EE": Param(1, 0, 1),
        "PL": Param(1, 0, 4),
        "PM": Param(1, 0, 1),
        "DB": Param(1, **ro),
        "%V": Param(2, **ro),
        "TP": Param(2, **ro),
        "DD": Param(4, 0, 0xFFFFFFFF),
        "NT": Param(1, 0x20, 0xFF),
        "NO": Param(1, 0, 7),
    }
    if protocol == ZIGBEE:
        p.update(
            {
                "MY": Param(2, **ro),  # assigned by the network
                "ID": Param(8, 0, 0xFFFFFFFFFFFFFFFF),
                "OP": Param(8, **ro),
                "OI": Param(2, **ro),
                "CH": Param(1, **ro),  # chosen by the coordinator
                "SC": Param(2, 1, 0xFFFF),
                "NH": Param(1, 0, 0xFF),
                "ZS": Param(1, 0, 2),
                "AO": Param(1, 0, 0),  # explicit (0x91) output is not emulated
            }
        )
    else:
        p.update(
            {
                "MY": Param(2, 0, 0xFFFF),
                "ID": Param(2, 0, 0xFFFF),
                "CH": Param(1, 0x0B, 0x1A),
                "MM": Param(1, 0, 3),
                "A1": Param(1, 0, 0x0F),
                "A2": Param(1, 0, 0x0F),
            }
        )
    return p


EXECUTE = ("AC", "WR", "RE", "FR", "NR")


def _int(value: bytes) -> int:
    return int.from_bytes(value, "big") if value else 0


class XBeeRadio:
    """One emulated XBee module (sans-I/O).  See the module docstring for the behaviour."""

    def __init__(
        self,
        name: str,
        channel: RfChannel,
        addr64: int,
        *,
        node_id: str,
        addr16: int = 0xFFFE,
        coordinator: bool = False,
        protocol: str = ZIGBEE,
        ap: int = 2,
        pan_id: int | None = None,
        retries: int = 3,
        factory: bool = False,
    ) -> None:
        if protocol not in (ZIGBEE, IEEE802):
            raise ValueError(f"protocol {protocol!r}: expected {ZIGBEE!r} or {IEEE802!r}")
        if ap not in (0, 1, 2):
            raise ValueError(f"AP={ap}: the emulator speaks AP=0 (transparent), 1 or 2")
        self.name = name
        self.protocol = protocol
        self.channel = channel
        self.params = _params(protocol)
        zb = protocol == ZIGBEE
        if pan_id is None:
            pan_id = 0x4E5354 if zb else 0x3332
        self.factory: dict[str, int | bytes] = {
            "AP": ap,
            "SH": addr64 >> 32,
            "SL": addr64 & 0xFFFFFFFF,
            "NI": node_id.encode(),
            "HV": HV_XBEE3_TH,
            "VR": VR_ZIGBEE if zb else VR_802,
            "CE": 1 if coordinator else 0,
            "SM": 0,
            "AI": 0,
            "DH": 0,
            "DL": 0 if zb else 0xFFFF,
            "BD": 7,  # 115200
            "RR": retries,
            "EE": 0,
            "PL": 4,
            "PM": 1,
            "DB": RSSI,
            "%V": 3300,
            "TP": 25,
            "DD": 0x120000 if zb else 0x140000,
            "NT": 0x3C if zb else 0x19,
            "NO": 0,
            "MY": (0 if coordinator else addr16) if zb else addr16,
            "ID": pan_id,
            "GT": X.GUARD_TIME_MS,
            "CT": X.COMMAND_TIMEOUT_MS // 100,
            "CC": X.COMMAND_CHAR,
            "RO": 3,
            "KY": b"",
        }
        if factory:  # out of the box: transparent, 9600 baud, no network, no name
            self.factory.update({"AP": 0, "BD": X.BAUD_RATES.index(X.FACTORY_BAUD), "ID": 0,
                                 "CE": 0, "NI": b"", "MY": 0xFFFE if zb else 0})  # fmt: skip
        if zb:
            self.factory.update({"SC": 0x7FFF, "NH": 0x1E, "ZS": 0, "AO": 0, "CH": 0x14})
        else:
            self.factory.update({"CH": 0x0C, "MM": 0, "A1": 0, "A2": 0})
        self.saved = dict(self.factory)  # what WR stored: survives a reset
        self.values = dict(self.saved)
        self.pending: dict[str, int | bytes] = {}
        self.node = channel.add_node(Node(name, addr64.to_bytes(8, "big"), protocol=protocol))
        self._sync_node()
        self.decoder = X.XBeeDecoder(escaped=ap == 2)
        self._old_decoders: list = []  # stats of decoders replaced by a reset
        self.powered = True
        self._out = bytearray()
        self._tp = _Transparent()
        self.counters = {
            "at_lines": 0,
            "transparent_packets": 0,
            "api_frames": 0,
            "at_commands": 0,
            "tx_requests": 0,
            "oversize": 0,
            "unsupported": 0,
            "rx_frames": 0,
            "tx_status_frames": 0,
            "lost_while_off": 0,
            "resets": 0,
        }
        self._emit(X.modem_status(MS_HARDWARE_RESET))
        self._emit(X.modem_status(self._up_status()))

    # -- serial side -------------------------------------------------------------------------------
    @property
    def escaped(self) -> bool:
        return self.values["AP"] == 2

    @property
    def transparent(self) -> bool:
        return self.values["AP"] == 0

    @property
    def baud(self) -> int:
        return X.BAUD_RATES[int(self.values["BD"])]

    def receive_serial(self, data: bytes, now: float) -> None:
        if not self.powered:
            return
        if self.transparent:
            self._transparent_in(data, now)
            return
        for frame in self.decoder.feed(data):
            self.counters["api_frames"] += 1
            self._handle(frame, now)

    def take_output(self) -> bytes:
        out, self._out = bytes(self._out), bytearray()
        return out

    def _emit(self, frame_data: bytes) -> None:
        if self.powered and not self.transparent:  # AP=0 writes no API frames
            self._out += X.encode_frame(frame_data, escaped=self.escaped)

    # -- transparent mode (AP=0) and its command mode ----------------------------------------------
    def _guard_s(self) -> float:
        return int(self.values["GT"]) / 1000.0

    def _transparent_in(self, data: bytes, now: float) -> None:
        tp = self._tp
        for b in data:
            if tp.command:
                tp.command_until = now + int(self.values["CT"]) / 10.0
                if b == 0x0D:
                    line, tp.line = bytes(tp.line), bytearray()
                    self._at_line(line.decode("latin-1"), now)
                    if not self.transparent or not tp.command:
                        tp.line = bytearray()
                elif len(tp.line) < 128:
                    tp.line.append(b)
                continue
            cc = int(self.values["CC"])
            quiet = now - tp.last_rx >= self._guard_s()
            soon = now - tp.plus_at < self._guard_s()
            if b == cc and (tp.plus == 0 and quiet and not tp.data or 0 < tp.plus < 3 and soon):
                tp.plus += 1
                tp.plus_at = now
            else:
                if tp.plus:  # not a command sequence after all: those were data
                    tp.data += bytes([cc]) * tp.plus
                    tp.plus = 0
                tp.data.append(b)
            tp.last_rx = now

    def poll(self, now: float) -> None:
        """Time-driven parts of AP=0: the guard time after "+++", CT, the packetization gap."""
        if not self.transparent or not self.powered:
            return
        tp = self._tp
        if tp.command:
            if now >= tp.command_until:
                self._leave_command(now)
            return
        if tp.plus == 3 and now - tp.plus_at >= self._guard_s():
            tp.plus = 0
            tp.command = True
            tp.command_until = now + int(self.values["CT"]) / 10.0
            self._out += b"OK\r"
            return
        if tp.plus and now - tp.plus_at >= self._guard_s():  # "+" or "++" alone: data
            tp.data += bytes([int(self.values["CC"])]) * tp.plus
            tp.plus = 0
        np_ = self.max_payload(broadcast=False)
        gap = max(1, int(self.values["RO"])) * 10.0 / self.baud
        while tp.data and (len(tp.data) >= np_ or now - tp.last_rx >= gap):
            chunk, tp.data = bytes(tp.data[:np_]), tp.data[np_:]
            self.counters["transparent_packets"] += 1
            dh, dl = int(self.values["DH"]), int(self.values["DL"])
            if self.protocol == IEEE802 and dh == 0 and dl == 0xFFFF:
                dest64 = X.ADDR64_BROADCAST
            else:
                dest64 = ((dh << 32) | dl).to_bytes(8, "big")
            self._tx(now, "tx_request" if self.protocol == ZIGBEE else "tx64", 0, chunk, 0,
                     dest64, b"\xff\xfe")  # fmt: skip

    def next_deadline(self) -> float | None:
        if not self.transparent:
            return None
        tp = self._tp
        if tp.command:
            return tp.command_until
        if tp.plus:
            return tp.plus_at + self._guard_s()
        if tp.data:
            return tp.last_rx + max(1, int(self.values["RO"])) * 10.0 / self.baud
        return None

    def _leave_command(self, now: float) -> None:
        self._tp.command = False
        self._tp.last_rx = now
        self._commit()

    def _at_line(self, line: str, now: float) -> None:
        """One command-mode line: `AT` then commands separated by commas."""
        self.counters["at_lines"] += 1
        line = line.strip()
        if not line.upper().startswith("AT"):
            self._out += b"ERROR\r"
            return
        for item in line[2:].split(","):
            item = item.strip()
            if not item:  # a bare "AT": the radio is there
                self._out += b"OK\r"
                continue
            if not self._at_text(item[:2].upper(), item[2:].strip(), now):
                break

    def _at_text(self, cmd: str, arg: str, now: float) -> bool:
        """One command in text form; False once command mode is left (CN) or on an error."""
        self.counters["at_commands"] += 1
        if cmd == "CN":
            self._out += b"OK\r"
            self._leave_command(now)
            return False
        if cmd in EXECUTE:
            self._out += b"OK\r"
            if cmd == "WR":  # stored with what is pending; applied only on AC / CN, as a radio
                self.saved = {**self.values, **self.pending}
            elif cmd == "AC":
                self._commit()
            elif cmd == "RE":
                self.pending = dict(self.factory)
            elif cmd == "FR":
                self.reset(MS_WATCHDOG_RESET)
                return False
            return True
        p = self.params.get(cmd)
        if p is None:
            self._out += b"ERROR\r"
            return False
        if not arg:
            if p.kind == _SECRET:
                self._out += b"\r"  # a key is never read back
            elif p.kind == _BYTES:
                self._out += bytes(self._get(cmd)) + b"\r"
            else:
                self._out += b"%X\r" % int(self._get(cmd))
            return True
        if p.kind in (_BYTES, _SECRET):
            raw = arg.encode("latin-1")
            if p.kind == _SECRET:
                try:
                    raw = bytes.fromhex(arg) if len(arg) % 2 == 0 else b"x" * 99
                except ValueError:
                    raw = b"x" * 99
        else:
            try:
                v = int(arg, 16)
            except ValueError:
                self._out += b"ERROR\r"
                return False
            raw = v.to_bytes(max(1, (v.bit_length() + 7) // 8), "big")
        if self._check(cmd, raw) != AT_OK:
            self._out += b"ERROR\r"
            return False
        self.pending[cmd] = raw if p.kind in (_BYTES, _SECRET) else _int(raw)
        self._out += b"OK\r"
        return True

    def _handle(self, frame: X.Decoded, now: float) -> None:
        f = frame.fields
        name = frame.name
        if name in ("at_command", "at_queue"):
            self.counters["at_commands"] += 1
            self._at(f["frame_id"], f["command"], f["parameter"], queued=name == "at_queue")
        elif name == "tx_request" and self.protocol == ZIGBEE:
            self._tx(now, name, f["frame_id"], f["data"], f["options"], f["dest64"], f["dest16"])
        elif name == "tx64" and self.protocol == IEEE802:
            self._tx(now, name, f["frame_id"], f["data"], f["options"], dest64=f["dest64"])
        elif name == "tx16" and self.protocol == IEEE802:
            self._tx(now, name, f["frame_id"], f["data"], f["options"], dest16=f["dest16"])
        else:
            self.counters["unsupported"] += 1

    # -- AT commands -------------------------------------------------------------------------------
    def _get(self, cmd: str) -> int | bytes:
        if cmd == "NP":
            return self.max_payload(broadcast=False)
        if cmd == "OP":
            return self._value("ID")
        if cmd == "OI":
            return (self._value("ID") * 0x9E37) & 0x3FFF  # the coordinator's pick, stable per ID
        return self._value(cmd)

    def _value(self, cmd: str) -> int | bytes:
        return self.pending.get(cmd, self.values[cmd])

    def _encode(self, cmd: str, value: int | bytes) -> bytes:
        p = self.params[cmd]
        if p.kind == _BYTES:
            return bytes(value) or b" "  # an empty NI reads back as one space
        return int(value).to_bytes(p.size, "big")

    def _at(self, frame_id: int, cmd: str, param: bytes, queued: bool) -> None:
        status, data = AT_OK, b""
        cmd_u = cmd.upper()
        if cmd_u in EXECUTE:
            pass
        elif cmd_u not in self.params:
            status = AT_INVALID_COMMAND
        elif not param:
            p = self.params[cmd_u]
            data = b"" if p.kind == _SECRET else self._encode(cmd_u, self._get(cmd_u))
        else:
            status = self._check(cmd_u, param)
            if status == AT_OK:
                p = self.params[cmd_u]
                raw = p.kind in (_BYTES, _SECRET)
                self.pending[cmd_u] = bytes(param) if raw else _int(param)
        if frame_id:
            self._emit(X.at_response(frame_id, cmd, status, data))
        # Everything below happens after the response is on its way (AP switches here).
        if status != AT_OK:
            return
        if cmd_u == "FR":
            self.reset(MS_WATCHDOG_RESET)
        elif cmd_u == "RE":
            self.pending = dict(self.factory)
            if not queued:
                self._commit()
        elif cmd_u == "WR":
            self._commit()
            self.saved = dict(self.values)
        elif cmd_u == "AC" or not queued:
            self._commit()

    def _check(self, cmd: str, param: bytes) -> int:
        p = self.params[cmd]
        if not p.writable:
            return AT_INVALID_PARAMETER
        if p.kind == _BYTES:
            return AT_OK if len(param) <= p.size else AT_INVALID_PARAMETER
        if p.kind == _SECRET:
            return AT_OK if len(param) in (0, p.size) else AT_INVALID_PARAMETER
        if len(param) > p.size:
            return AT_INVALID_PARAMETER
        return AT_OK if p.lo <= _int(param) <= p.hi else AT_INVALID_PARAMETER

    def _commit(self) -> None:
        was_transparent = self.transparent
        self.values.update(self.pending)
        self.pending.clear()
        self.decoder.escaped = self.escaped
        if was_transparent != self.transparent:
            self._tp = _Transparent()  # the other framing starts clean
        self._sync_node()

    def _sync_node(self) -> None:
        v = self.values
        n = self.node
        n.addr16 = int(v["MY"]).to_bytes(2, "big")
        n.pan_id = int(v["ID"])
        n.coordinator = v["CE"] == 1
        n.end_device = self.protocol == ZIGBEE and v["CE"] == 0 and v["SM"] != 0
        n.retries = int(v["RR"])

    def _up_status(self) -> int:
        return MS_COORDINATOR_STARTED if self.values["CE"] == 1 else MS_JOINED

    def max_payload(self, broadcast: bool) -> int:
        if self.protocol == IEEE802:
            return NP_802
        np_ = NP_ZIGBEE_ENCRYPTED if self.values["EE"] else NP_ZIGBEE
        return np_ + (BROADCAST_EXTRA if broadcast else 0)

    # -- power -------------------------------------------------------------------------------------
    def power_off(self) -> None:
        self.powered = False
        self.node.up = False
        self._out.clear()

    def reset(self, reason: int = MS_HARDWARE_RESET) -> None:
        """Reboot: back to the saved settings, nothing half-received, say so on the UART."""
        self.counters["resets"] += 1
        self.powered = True
        self.node.up = True
        self.pending.clear()
        self.values = dict(self.saved)
        self._tp = _Transparent()
        self._old_decoders.append(self.decoder.stats)
        self.decoder = X.XBeeDecoder(escaped=self.escaped)
        self._sync_node()
        self._emit(X.modem_status(reason))
        self._emit(X.modem_status(self._up_status()))

    # -- RF side -----------------------------------------------------------------------------------
    def _tx(self, now, api, frame_id, data, options, dest64=b"\xff" * 8, dest16=b"\xff\xfe"):
        self.counters["tx_requests"] += 1
        broadcast = dest64 == X.ADDR64_BROADCAST or (
            dest16 in (b"\xff\xff", b"\xff\xfc", b"\xff\xfd") and dest64 == b"\xff" * 8
        )
        if len(data) > self.max_payload(broadcast):
            self.counters["oversize"] += 1
            self._tx_status(TxResult(now, self.name, api, frame_id, PAYLOAD_TOO_LARGE))
            return
        self.channel.transmit(
            now, Transmission(self.name, api, frame_id, data, dest64, dest16, options)
        )

    def _tx_status(self, r: TxResult) -> None:
        if not r.frame_id:
            return
        self.counters["tx_status_frames"] += 1
        if r.api == "tx_request":
            self._emit(X.tx_status(r.frame_id, r.dest16, r.retries, r.status, r.discovery))
        else:
            self._emit(X.tx_status_802(r.frame_id, r.status))

    def on_channel_event(self, ev: Delivery | TxResult) -> None:
        if not self.powered:
            if isinstance(ev, Delivery):
                self.counters["lost_while_off"] += 1
            return
        if isinstance(ev, TxResult):
            self._tx_status(ev)
            return
        self.counters["rx_frames"] += 1
        if self.transparent:  # what arrives goes out as it is
            self._out += ev.data
            return
        if self.protocol == ZIGBEE:
            opts = (0x02 if ev.broadcast else 0) | (0x01 if ev.acked else 0)
            opts |= 0x40 if ev.from_end_device else 0
            self._emit(X.rx_packet(ev.src64, ev.src16, opts, ev.data))
            return
        opts = (0x02 if ev.broadcast else 0) | (0x04 if ev.pan_broadcast else 0)
        if ev.src16 is None:
            self._emit(X.rx64(ev.src64, RSSI, opts, ev.data))
        else:
            self._emit(X.rx16(ev.src16, RSSI, opts, ev.data))

    def stats(self) -> dict:
        d = dict(self.counters)
        d.update(self.channel.stats(self.name))
        errors: dict[str, int] = {}
        dropped = 0
        for st in self._old_decoders + [self.decoder.stats]:
            dropped += st.dropped_bytes
            for k, v in st.errors.items():
                errors[k] = errors.get(k, 0) + v
        d["serial_dropped_bytes"] = dropped
        d["serial_errors"] = errors
        return d


class _Transparent:
    """AP=0's serial-side state: data waiting to be sent, the "+++" seen, command mode."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.last_rx = -1e9  # long silent: a "+++" right at power-up counts
        self.plus = 0
        self.plus_at = 0.0
        self.command = False
        self.command_until = 0.0
        self.line = bytearray()


# -- the pair, with I/O ----------------------------------------------------------------------------
ROOM, ROBOT = "xbee_room", "xbee_robot"
ROOM_ADDR64 = 0x0013A2004E530001
ROBOT_ADDR64 = 0x0013A2004E530002


class RadioPair:
    """The room's and the robot's XBee on two ptys, with the RF channel between them.

    `where` is a directory (the ports are DIR/xbee_room and DIR/xbee_robot) or a mapping
    {"xbee_room": path, "xbee_robot": path}.  The room radio is the ZigBee coordinator (CE=1,
    MY=0000, NI "ROOM"), the robot a router (MY drawn from the seed, NI "ROBOT").  Everything
    random (channel, byte faults, the robot's MY) follows `seed`.
    """

    def __init__(
        self,
        where: str | os.PathLike | dict[str, str],
        seed: int = 0,
        latency: LatencyModel | None = None,
        loss: float = 0.0,
        faults_room: LinkFaults | None = None,
        faults_robot: LinkFaults | None = None,
        *,
        protocol: str = ZIGBEE,
        ap: int = 2,
        retries: int = 3,
        baud: int = 115200,
        discovery_timeout_s: float = 0.25,
        factory: bool = False,
        strict_baud: bool = False,
    ) -> None:
        if isinstance(where, dict):
            self.paths = {ROOM: str(where[ROOM]), ROBOT: str(where[ROBOT])}
        else:
            self.paths = {n: os.path.join(os.fspath(where), n) for n in (ROOM, ROBOT)}
        self.seed = seed
        self.baud = X.FACTORY_BAUD if factory else baud
        self.strict_baud = strict_baud or factory
        self._faults = {ROOM: faults_room, ROBOT: faults_robot}
        self.channel = RfChannel(
            seed=seed,
            latency=latency or LatencyModel(),
            loss=loss,
            discovery_timeout_s=discovery_timeout_s,
        )
        rng = random.Random(f"xbee-my-{seed}")
        zb = protocol == ZIGBEE
        self.radios = {
            ROOM: XBeeRadio(
                ROOM,
                self.channel,
                ROOM_ADDR64,
                node_id="ROOM",
                coordinator=True,
                addr16=0x0000 if zb else 0xFFFE,
                protocol=protocol,
                ap=ap,
                retries=retries,
                factory=factory,
            ),
            ROBOT: XBeeRadio(
                ROBOT,
                self.channel,
                ROBOT_ADDR64,
                node_id="ROBOT",
                addr16=rng.randrange(0x0001, 0xFFF0) if zb else 0xFFFE,
                protocol=protocol,
                ap=ap,
                retries=retries,
                factory=factory,
            ),
        }
        self.ports: dict[str, PtyPort] = {}
        self._connects: dict[str, int] = {}
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._calls: deque = deque()
        self._wake_r = self._wake_w = -1
        self.error: BaseException | None = None

    # -- lifecycle ---------------------------------------------------------------------------------
    def start(self) -> RadioPair:
        if self._thread is not None:
            raise RuntimeError("RadioPair already started")
        for i, (name, path) in enumerate(self.paths.items()):
            self.ports[name] = PtyPort(path, self.radios[name].baud, self._faults[name],
                                       seed=self.seed * 2 + i,
                                       strict_baud=self.strict_baud)  # fmt: skip
            self._connects[name] = self.ports[name].connects
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="xbee-radio-pair", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._wake()
            self._thread.join(timeout=5)
            if self._thread.is_alive():
                raise RuntimeError("radio pair thread did not stop within 5 s")
            self._thread = None
        for port in self.ports.values():
            port.close()
        self.ports.clear()
        for fd in (self._wake_r, self._wake_w):
            if fd >= 0:
                os.close(fd)
        self._wake_r = self._wake_w = -1

    def __enter__(self) -> RadioPair:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- control (thread-safe: runs on the radio thread) -------------------------------------------
    def set_loss(self, p: float) -> None:
        self._call(lambda: self.channel.set_loss(p))

    def set_fade(self, p: float) -> None:
        """A share `p` of frames lost whatever the retries (rf_channel's fades)."""
        self._call(lambda: self.channel.set_fade(p))

    def set_latency(self, model: LatencyModel | float, **kw) -> None:
        """A LatencyModel, or a mean in seconds plus LatencyModel fields (sigma, tail_p, tail_s)."""
        if not isinstance(model, LatencyModel):
            model = LatencyModel(mean_s=model, **kw)
        self._call(lambda: self.channel.set_latency(model))

    def jam(self, seconds: float) -> None:
        """Jam the channel for `seconds` from now: attempts fail with CCA failure (0x02)."""
        self._call(lambda: self.channel.jam(time.monotonic(), seconds))

    def cut(self, seconds: float) -> None:
        """Nothing gets through the air for `seconds` from now (out of range; 0 ends it)."""
        self._call(lambda: self.channel.cut(time.monotonic(), seconds))

    def capture(self, on: bool) -> None:
        """Start (afresh) or stop keeping every frame sent on the air (rf_channel's capture)."""
        self._call(lambda: self.channel.capture(on))

    def captured(self) -> list[tuple[float, str, bytes]]:
        return self._call(self.channel.captured)

    def inject(self, dst: str, data: bytes) -> bool:
        """An RF frame heard by radio `dst` now, as if the other radio had sent it."""
        if dst not in self.radios:
            raise ValueError(f"no radio {dst!r}; have {sorted(self.radios)}")
        src = ROBOT if dst == ROOM else ROOM
        return self._call(lambda: self.channel.inject(time.monotonic(), src, dst, data))

    def disconnect(self, name: str, for_s: float) -> None:
        """Unplug radio `name` for `for_s` seconds (it powers off, and reboots when back)."""
        self._call(lambda: self.ports[name].disconnect(for_s))

    def stats(self) -> dict:
        def collect():
            out = {}
            for name, radio in self.radios.items():
                out[name] = radio.stats()
                if name in self.ports:
                    out[name]["port"] = self.ports[name].stats()
            ch = self.channel
            out["channel"] = {
                "loss": ch.loss,
                "fade": ch.fade,
                "latency": vars(ch.latency),
                "jammed": ch.jammed(time.monotonic()),
                "cut": ch.is_cut(time.monotonic()),
                "injected": ch.injected,
            }
            return out

        return self._call(collect)

    def _call(self, fn):
        if self._thread is None or not self._thread.is_alive():
            return fn()
        done = threading.Event()
        box: list = []

        def run():
            try:
                box.append((True, fn()))
            except BaseException as e:  # handed back to the caller
                box.append((False, e))
            done.set()

        self._calls.append(run)
        self._wake()
        if not done.wait(5):
            raise TimeoutError("radio pair thread did not run the call within 5 s")
        ok, value = box[0]
        if not ok:
            raise value
        return value

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"x")
        except (BlockingIOError, OSError):
            pass  # already awake (pipe full) or shutting down

    # -- the loop ----------------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self._step()
        except BaseException as e:  # keep it for the tests to see; the ports stay for stop()
            self.error = e
            raise

    def _step(self) -> None:
        while self._calls:
            self._calls.popleft()()
        now = time.monotonic()
        # Power first, for every radio, then the UARTs: a radio unplugged by a call above must be
        # off before any other radio's bytes read in this same step can transmit to it.
        for name, port in self.ports.items():
            port.pump()
            self._track_power(name, port, self.radios[name])
        for name, port in self.ports.items():
            radio = self.radios[name]
            port.baud = radio.baud  # BD, as the host last set it
            data = port.read(0)
            if data:
                radio.receive_serial(data, now)
            radio.poll(now)
        for ev in self.channel.poll(time.monotonic()):
            self.radios[ev.dst if isinstance(ev, Delivery) else ev.src].on_channel_event(ev)
        for name, port in self.ports.items():
            out = self.radios[name].take_output()
            if out:
                port.write(out)
        deadline = now + 0.05
        nd = self.channel.next_deadline()
        if nd is not None:
            deadline = min(deadline, nd)
        for port in self.ports.values():
            deadline = min(deadline, port.next_deadline())
        for radio in self.radios.values():
            rd = radio.next_deadline()
            if rd is not None:
                deadline = min(deadline, rd)
        fds = [p.fileno() for p in self.ports.values() if p.connected] + [self._wake_r]
        r, _, _ = select.select(fds, [], [], max(0.0, deadline - time.monotonic()))
        if self._wake_r in r:
            try:
                os.read(self._wake_r, 4096)
            except BlockingIOError:
                pass

    def _track_power(self, name: str, port: PtyPort, radio: XBeeRadio) -> None:
        if not port.connected:
            if radio.powered:
                radio.power_off()
        elif port.connects != self._connects[name]:
            self._connects[name] = port.connects
            radio.reset(MS_HARDWARE_RESET)

"""The real board firmware (firmware/build/<board>-<mcu>.elf) on simavr with modelled
peripherals: the host protocol end to end, and each command's effect at the pins.

Build the ELFs with `make -C firmware all`.  Written to the issue's contract: a failure here
names the behaviour the firmware does not (yet) have.
"""

from __future__ import annotations

import time
from pathlib import Path

import board_client
import pytest
import serial

from protocol.wire import messages as M
from protocol.wire.frame import Frame, FrameDecoder, encode_frame
from sim_devices.avr.harness import Harness

ROOT = Path(__file__).resolve().parent.parent
FW_BUILD = ROOT / "firmware" / "build"
MCUS = ("atmega328p", "atmega168")


_elf = board_client.avr_elf  # the ELF, or a skip (a failure in CI) saying what is missing


class Board(board_client.Board):
    """The shared test client (tests/board_client.py) on a simulated board, with its harness."""

    def __init__(self, harness: Harness, kind: int) -> None:
        self.h = harness
        super().__init__(harness.link, kind)

    def config(self, key: str) -> int:
        n = len(self.messages)
        self.command("CONFIG_GET", {"key": getattr(M, f"CONFIG_KEY_{key}")})
        return self.wait_for("CONFIG_VALUE", lambda f: f["key"] == getattr(M, f"CONFIG_KEY_{key}"),
                             since=n)["value"]  # fmt: skip


@pytest.fixture
def nightstand():
    with Harness("nightstand", _elf("nightstand")) as h:
        b = Board(h, M.BOARD_KIND_NIGHTSTAND)
        yield b
        b.close()


@pytest.fixture
def bedsense():
    with Harness("bedsense", _elf("bedsense")) as h:
        b = Board(h, M.BOARD_KIND_BEDSENSE)
        yield b
        b.close()


# ---- identity ---------------------------------------------------------------------------------
@pytest.mark.parametrize("mcu", MCUS)
@pytest.mark.parametrize("board", ["nightstand", "bedsense"])
def test_handshake_and_schema_hash(board, mcu):
    kind = M.BOARD_KIND_NIGHTSTAND if board == "nightstand" else M.BOARD_KIND_BEDSENSE
    with Harness(board, _elf(board, mcu)) as h:
        b = Board(h, kind)  # identify() checks the schema hash and the board kind
        assert b.hello["schema_hash"] == M.SCHEMA_HASH
        assert b.hello["proto_version"] == M.PROTO_VERSION
        assert h.get()["mcu"] == mcu.rstrip("p")  # simavr's core name: atmega328 / atmega168
        b.command("PING", {"token": 0xC0FFEE})
        assert b.wait_for("PONG")["token"] == 0xC0FFEE
        b.close()


# ---- what a simulated second costs ----------------------------------------------------------
@pytest.mark.parametrize("board", ["nightstand", "bedsense"])
def test_the_firmware_idles_between_passes_so_simavr_skips_the_idle_time(board, held):
    """Unpaced (as fast as simavr goes), a host reading the reports: AVR seconds per CPU second
    of the harness process.  A main loop that spins between passes costs simavr a CPU second
    per AVR second or more (and a board paced to real time falls behind on a loaded machine);
    one that sleeps until the next tick or byte, with no per-cycle polling left in simavr, is
    skipped over."""
    kind = M.BOARD_KIND_NIGHTSTAND if board == "nightstand" else M.BOARD_KIND_BEDSENSE
    with Harness(board, _elf(board), speed=0) as h:
        b = Board(h, kind)
        try:
            b.pump(0.3)
            a = h.get()["pacing"]
            n = len(b.messages)
            b.pump(1.5)
            z = h.get()["pacing"]
        finally:
            b.close()
    assert len(b.messages) > n  # the board kept reporting to its host all along
    avr_s, cpu_s = z["avr_s"] - a["avr_s"], z["cpu_s"] - a["cpu_s"]
    held(f"firmware: {board} AVR seconds per CPU second, unpaced", avr_s / max(cpu_s, 1e-3),
         ">=", 10, "AVR-s/CPU-s")  # fmt: skip


# ---- nightstand commands and their pins -----------------------------------------------------
def test_door_command_moves_the_door_servo(nightstand):
    b, h = nightstand, nightstand.h
    open_us, closed_us = b.config("DOOR_OPEN_US"), b.config("DOOR_CLOSED_US")
    n = len(b.messages)
    b.command("DOOR_CMD", {"action": M.DOOR_ACTION_OPEN})
    h.wait_until(lambda s: abs(s["servo_us"][0] - open_us) < 5 and s["servos"]["door"]["active"])
    st = b.wait_for("DOOR_STATE", lambda f: f["position"] == M.DOOR_POSITION_OPEN, since=n)
    assert st["cause"] == M.CAUSE_HOST and st["pulse_us"] == open_us
    b.command("DOOR_CMD", {"action": M.DOOR_ACTION_CLOSE})
    h.wait_until(lambda s: abs(s["servo_us"][0] - closed_us) < 5)
    b.command("DOOR_CMD", {"action": M.DOOR_ACTION_RELEASE})
    h.wait_until(lambda s: not s["servos"]["door"]["active"], timeout=3)  # limp: no pulses


def test_tray_command_turns_the_right_servo_the_right_way(nightstand):
    # Every pulse within +-2 us of its command: continuous-rotation servos creep on any error.
    b, h = nightstand, nightstand.h
    speed = b.config("TRAY_SPEED")
    stop = h.wait_until(lambda s: s["servos"]["tray1"]["active"])["servo_us"]
    assert all(abs(w - 1500) <= 2 for w in stop[1:]), stop  # continuous servos at rest
    b.command("TRAY_CMD", {"tray": 1, "motion": M.TRAY_MOTION_CW, "duration_ms": 0})
    s = h.wait_until(lambda s: abs(s["servo_us"][2] - (1500 - speed)) <= 2)
    assert abs(s["servo_us"][1] - 1500) <= 2 and abs(s["servo_us"][3] - 1500) <= 2, s["servo_us"]
    b.command("TRAY_CMD", {"tray": 1, "motion": M.TRAY_MOTION_CCW, "duration_ms": 0})
    s = h.wait_until(lambda s: abs(s["servo_us"][2] - (1500 + speed)) <= 2)
    assert abs(s["servo_us"][1] - 1500) <= 2 and abs(s["servo_us"][3] - 1500) <= 2, s["servo_us"]
    b.command("TRAY_CMD", {"tray": 1, "motion": M.TRAY_MOTION_STOP, "duration_ms": 0})
    s = h.wait_until(lambda s: abs(s["servo_us"][2] - 1500) <= 2)
    assert all(abs(w - 1500) <= 2 for w in s["servo_us"][1:]), s["servo_us"]


def test_tilt_left_turns_the_selected_tray_clockwise(nightstand):
    b, h = nightstand, nightstand.h
    speed = b.config("TRAY_SPEED")
    b.command("TRAY_SELECT", {"tray": 2})
    n = len(b.messages)
    h.control({"cmd": "set", "nunchuck": {"accel_x": 512 - 200}})  # rolled left
    st = b.wait_for("TRAY_STATE", lambda f: f["motion"] != M.TRAY_MOTION_STOP, since=n)
    assert st["tray"] == 2 and st["motion"] == M.TRAY_MOTION_CW
    assert st["cause"] == M.CAUSE_NUNCHUCK
    h.wait_until(lambda s: abs(s["servo_us"][3] - (1500 - speed)) < 15)  # below stop: CW
    h.control({"cmd": "set", "nunchuck": {"accel_x": 512}})
    h.wait_until(lambda s: abs(s["servo_us"][3] - 1500) < 15)


def test_lift_pins_and_limit_switch(nightstand):
    b, h = nightstand, nightstand.h
    b.command("LIFT_CMD", {"motion": M.LIFT_MOTION_UP, "duration_ms": 0})
    s = h.wait_until(lambda s: s["lift"]["in1"] == 1)
    assert s["lift"]["in2"] == 0
    s = h.wait_until(lambda s: s["lift"]["pwm_duty"] > 0.5)
    n = len(b.messages)
    h.control({"cmd": "set", "limits": {"top": True}})
    h.wait_until(lambda s: s["lift"]["in1"] == 0 and s["lift"]["in2"] == 0)
    st = b.wait_for("LIFT_STATE", lambda f: f["motion"] == M.LIFT_MOTION_STOP, since=n)
    assert st["cause"] == M.CAUSE_LIMIT_SWITCH and st["limits"] & 1
    b.command("LIFT_CMD", {"motion": M.LIFT_MOTION_DOWN, "duration_ms": 300})
    h.wait_until(lambda s: s["lift"]["in2"] == 1 and s["lift"]["in1"] == 0)
    h.wait_until(lambda s: s["lift"]["in2"] == 0, timeout=2)  # the duration ran out


def test_light_pwm(nightstand):
    b, h = nightstand, nightstand.h
    b.command("LIGHT_CMD", {"pattern": M.LIGHT_PATTERN_ON, "brightness": 128})
    h.wait_until(lambda s: abs(s["light_duty"] - 128 / 255) < 0.02)
    b.command("LIGHT_CMD", {"pattern": M.LIGHT_PATTERN_OFF, "brightness": 0})
    h.wait_until(lambda s: s["light_duty"] == 0)


def test_ir_dwell_toggles_the_door_once(nightstand):
    b, h = nightstand, nightstand.h
    dwell = b.config("IR_DWELL_MS")
    n = len(b.messages)
    h.control({"cmd": "set", "ir_mv": 2500})  # a hand at ~9 cm
    b.pump(dwell / 1000 + 1.0)  # held well past the dwell time
    h.control({"cmd": "set", "ir_mv": 400})
    b.pump(0.3)
    doors = [f for f in b.received("DOOR_STATE", n) if f["cause"] == M.CAUSE_IR_TOUCH]
    assert len(doors) == 1, b.received("DOOR_STATE", n)


def test_nunchuck_unplugged_faults_and_recovers(nightstand):
    b, h = nightstand, nightstand.h
    n = len(b.messages)
    h.control({"cmd": "nunchuck", "state": "unplugged"})
    b.wait_for("FAULT", lambda f: f["code"] == M.FAULT_CODE_NUNCHUCK_ABSENT and f["active"],
               since=n)  # fmt: skip
    b.command("PING", {"token": 7})  # the board still answers
    assert b.wait_for("PONG", lambda f: f["token"] == 7)
    inits = h.get()["nunchuck"]["inits"]
    n = len(b.messages)
    h.control({"cmd": "nunchuck", "state": "uninitialised"})  # plugged back in
    b.wait_for("FAULT", lambda f: f["code"] == M.FAULT_CODE_NUNCHUCK_ABSENT and not f["active"],
               since=n, timeout=5)  # fmt: skip
    s = h.wait_until(lambda s: s["nunchuck"]["state"] == "ok", timeout=3)
    assert s["nunchuck"]["inits"] > inits


# ---- link behaviour -----------------------------------------------------------------------------
class RawPort:
    """Frames written and read by hand, to send what a correct host never would."""

    def __init__(self, link: str) -> None:
        self.port = serial.Serial(link, 115200, timeout=0.02)
        self.decoder = FrameDecoder()

    def send(self, raw: bytes) -> None:
        self.port.write(raw)

    def frames(self, seconds: float) -> list[Frame]:
        out, deadline = [], time.monotonic() + seconds
        while time.monotonic() < deadline:
            out += self.decoder.feed(self.port.read(256))
        return out

    def close(self) -> None:
        self.port.close()


def _acks(frames, seq):
    return [f for f in frames if f.msg_id == M.ACK and M.decode(M.ACK, f.payload)["seq"] == seq]


def test_corrupt_frame_dropped_and_duplicate_not_reexecuted(nightstand):
    b, h = nightstand, nightstand.h
    # From a known door position (at reset the door is limp: no pulses to compare with).
    b.command("DOOR_CMD", {"action": M.DOOR_ACTION_CLOSE})
    h.wait_until(lambda s: s["servos"]["door"]["active"] and s["servo_us"][0] > 0)
    b.close()
    raw = RawPort(h.link)
    toggle = encode_frame(Frame(200, M.DOOR_CMD, M.encode("DOOR_CMD", {"action": 2}), True))
    bad = bytearray(toggle)
    bad[4] ^= 0x40
    raw.send(bytes(bad))
    assert not _acks(raw.frames(0.3), 200)  # corrupt: no ACK, not executed
    before = h.get()["servo_us"][0]
    assert before > 0, "the door servo must be driven (closed) before the toggle"
    raw.send(toggle)
    raw.send(toggle)  # a retransmission of the same seq
    frames = raw.frames(0.5)
    assert len(_acks(frames, 200)) == 2  # both ACKed ...
    doors = [f for f in frames if f.msg_id == M.DOOR_STATE]
    assert len(doors) == 1  # ... executed once
    after = h.wait_until(lambda s: abs(s["servo_us"][0] - before) > 100, timeout=2)["servo_us"][0]
    assert abs(after - before) > 100  # the door moved (closed -> open) once
    n0 = h.get()["uart"]["frames_in"]
    raw.send(encode_frame(Frame(201, M.STATS_REQ, b"", True)))
    stats = [M.decode(M.STATS, f.payload) for f in raw.frames(0.5) if f.msg_id == M.STATS]
    assert stats and stats[-1]["rx_dropped"] >= 1 and stats[-1]["rx_duplicates"] >= 1
    assert h.get()["uart"]["frames_in"] > n0
    # The check can fail: the same toggle under a new seq is executed, and seen to be (a second
    # DOOR_STATE, the door back), as a re-executed duplicate would have been above.
    raw.send(encode_frame(Frame(202, M.DOOR_CMD, M.encode("DOOR_CMD", {"action": 2}), True)))
    frames = raw.frames(0.5)
    assert len(_acks(frames, 202)) == 1
    assert len([f for f in frames if f.msg_id == M.DOOR_STATE]) == 1
    back = h.wait_until(lambda s: abs(s["servo_us"][0] - after) > 100, timeout=2)["servo_us"][0]
    assert abs(back - before) < 100  # open -> closed again
    raw.close()


def test_reboot_is_a_watchdog_reset_and_the_board_comes_back(nightstand):
    b, h = nightstand, nightstand.h
    b.pump(0.3)  # let the boot-time telemetry settle
    b.command("REBOOT", {"magic": 0x5AFE})
    s = h.wait_until(lambda s: s["resets"] == 1, timeout=3)
    assert s["watchdog_resets"] == 1
    n = len(b.messages)
    hello = b.wait_for("HELLO", since=n, timeout=3)  # sent unsolicited after the reset
    assert hello["schema_hash"] == M.SCHEMA_HASH
    b.link.link.forget_peer()
    b.command("PING", {"token": 99})
    assert b.wait_for("PONG", lambda f: f["token"] == 99)
    b.command("DOOR_CMD", {"action": M.DOOR_ACTION_OPEN})
    h.wait_until(lambda s: s["servos"]["door"]["active"])


# ---- measurements: command handling time, servo jitter under UART load ----------------------
def test_command_frame_cycles_and_servo_jitter_while_uart_busy(nightstand, record_property, held):
    b, h = nightstand, nightstand.h
    b.command("DOOR_CMD", {"action": M.DOOR_ACTION_OPEN})
    b.pump(0.2)
    h.control("clear_stats")
    for i in range(40):
        b.command("PING", {"token": i})
        b.command("TRAY_SELECT", {"tray": i % 3})
    ft = h.control("frame_timing")["frame_timing"]
    s = h.get()
    cycles = sorted(f["cycles"] for f in ft["frames"])
    median, worst = cycles[len(cycles) // 2], cycles[-1]
    for mid in (M.PING, M.TRAY_SELECT):
        own = sorted(f["cycles"] for f in ft["frames"] if f["msg_id"] == mid)
        first = sorted(f["first_tx_cycles"] for f in ft["frames"] if f["msg_id"] == mid)
        print(
            f"\n{M.message_name(mid)}: to its ACK median {own[len(own) // 2]} max {own[-1]} "
            f"cycles; to the first byte of any answer median {first[len(first) // 2]} "
            f"max {first[-1]} cycles"
        )
    jitter = max(s["servo_jitter_uart_busy_us"])
    record_property("cycles_per_command_median", median)
    record_property("cycles_per_command_max", worst)
    record_property("servo_jitter_uart_busy_us", jitter)
    print(f"\ncommand frame -> ACK: median {median} cycles ({median / 16:.0f} us), worst {worst} "
          f"cycles ({worst / 16:.0f} us) over {len(cycles)} frames; servo jitter while the "
          f"UART is busy: {s['servo_jitter_uart_busy_us']} us")  # fmt: skip
    # The README's figures ("Firmware sizes and timing"), each with a noise margin.  Cycles are
    # the simulated AVR's, paced at line rate by the bridge, so they hardly depend on the host.
    first = sorted(f["first_tx_cycles"] for f in ft["frames"])
    assert len(cycles) >= 80
    # the answer starts ~2 100 cycles after the frame (16 MHz: ~130 us)
    held("firmware: frame -> first byte of the answer, median", first[len(first) // 2], "<=",
         2100 * 1.2, "cycles")  # fmt: skip
    held("firmware: frame -> first byte of the answer, worst", first[-1], "<=", 2500 * 1.3,
         "cycles")  # fmt: skip
    # ACK: median 23 000 (TRAY_SELECT) - 29 000 (PING); worst with a periodic report ahead of it
    held("firmware: frame -> its ACK, median", median, "<=", 29000 * 1.15, "cycles")
    # (29 200-33 100 with none ahead, 55 005 with one: 14 runs)
    held("firmware: frame -> its ACK, worst", worst, "<=", 55000 * 1.2, "cycles")
    # the worst of the four servos: 0.94-1.375 us over 14 runs, 1.0 in most (resolution 1/16 us)
    held("firmware: servo jitter while the UART is busy", jitter, "<=", 1.25 * 1.6, "us")


# ---- bedsense ---------------------------------------------------------------------------------
@pytest.mark.parametrize("rate", [10, 80])
def test_load_samples_equal_the_modelled_loads_at_the_configured_rate(bedsense, rate):
    b, h = bedsense, bedsense.h
    loads = [120000, -3000, 456789, -1]
    h.control({"cmd": "set", "loads": loads})
    b.command("CONFIG_SET", {"key": M.CONFIG_KEY_SAMPLE_RATE_HZ, "value": rate})
    b.pump(0.6)  # the HX711 settle after a rate change (400 ms at 10 Hz)
    n = len(b.messages)
    b.pump(2.0)
    samples = b.received("LOAD_SAMPLE", n)
    assert abs(len(samples) - 2.0 * rate) <= max(2, 0.1 * 2 * rate), len(samples)
    assert all(s["loads"] == loads and s["status"] == 0 for s in samples[1:])
    dts = [(b2["t_us"] - a["t_us"]) % 2**32 for a, b2 in zip(samples, samples[1:], strict=False)]
    assert abs(sum(dts) / len(dts) - 1e6 / rate) < 0.05 * 1e6 / rate
    assert h.get()["hx711"]["rate_hz"] == rate


def test_missing_hx711_is_reported(bedsense):
    b, h = bedsense, bedsense.h
    n = len(b.messages)
    h.control({"cmd": "hx711", "missing": [3]})
    f = b.wait_for("FAULT", lambda f: f["code"] == M.FAULT_CODE_HX711_MISSING and f["active"],
                   since=n, timeout=3)  # fmt: skip
    assert f["detail"] & 0b1000
    b.wait_for("LOAD_SAMPLE", lambda s: s["status"] & 0b1000, since=n)

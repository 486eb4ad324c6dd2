"""The simavr harness (sim_devices/avr) and its peripheral models, checked with small probe
firmwares of our own (tests/avr_probes/), compiled with avr-gcc at test time."""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import serial

from protocol.wire.nunchuck import decode_report, encode_report
from sim_devices.avr.harness import Harness, HarnessError, build, missing_tools

ROOT = Path(__file__).resolve().parent.parent
PROBES = ROOT / "tests" / "avr_probes"
PINS = ROOT / "firmware" / "include"


def _require_tools() -> None:
    why = missing_tools()
    if not why and not shutil.which("avr-gcc"):
        why = "avr-gcc not found: apt-get install gcc-avr avr-libc binutils-avr"
    if why:
        if os.environ.get("CI"):
            pytest.fail(why)
        pytest.skip(why)


def compile_probe(name: str, out_dir: Path, mcu: str = "atmega328p", section: bool = True) -> Path:
    out = out_dir / f"{name}-{mcu}{'' if section else '-nosection'}.elf"
    cmd = [
        "avr-gcc",
        f"-mmcu={mcu}",
        "-DF_CPU=16000000UL",
        f'-DPROBE_MCU="{mcu}"',
        "-Os",
        "-Wall",
        "-I/usr/include/simavr",
        f"-I{PINS}",
        str(PROBES / f"{name}.c"),
        "-o",
        str(out),
    ]
    if not section:
        cmd.insert(1, "-DNO_MCU_SECTION")
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture(scope="module")
def probes(tmp_path_factory) -> dict[str, Path]:
    _require_tools()
    build()
    d = tmp_path_factory.mktemp("probes")
    return {
        "nightstand": compile_probe("probe_nightstand", d),
        "bedsense": compile_probe("probe_bedsense", d),
        "nightstand168": compile_probe("probe_nightstand", d, "atmega168", section=False),
    }


class Probe:
    """A probe board on its harness: one-letter commands, one line back."""

    def __init__(self, harness: Harness) -> None:
        self.h = harness
        self.port = serial.Serial(harness.link, 115200, timeout=2)
        time.sleep(0.05)  # the boot line may or may not have reached the port: drop it
        self.port.reset_input_buffer()

    def line(self, timeout: float = 2.0) -> str:
        self.port.timeout = timeout
        raw = self.port.readline()
        assert raw.endswith(b"\n"), f"no line within {timeout} s (got {raw!r})"
        return raw.decode().strip()

    def cmd(self, data: bytes, timeout: float = 2.0) -> str:
        self.port.write(data)
        return self.line(timeout)

    def close(self) -> None:
        self.port.close()


@pytest.fixture
def nightstand(probes):
    with Harness("nightstand", probes["nightstand"]) as h:
        p = Probe(h)
        # the boot line went out before the port was open; reset so that it is seen
        h.control("reset")
        assert p.line().startswith("B ")
        yield p
        p.close()


@pytest.fixture
def bedsense(probes):
    with Harness("bedsense", probes["bedsense"]) as h:
        p = Probe(h)
        h.control("reset")
        assert p.line() == "B"
        yield p
        p.close()


# ---- build, launcher, lifecycle ---------------------------------------------------------------
def test_build_is_incremental(probes):
    first = build().stat().st_mtime_ns
    assert build().stat().st_mtime_ns == first


def test_launcher_prints_ready_then_exits_cleanly_on_sigterm(probes, tmp_path):
    link, ctl = tmp_path / "board.tty", tmp_path / "ctl.sock"
    proc = subprocess.Popen(
        [sys.executable, "-m", "sim_devices.avr", "--board", "nightstand", "--elf",
         str(probes["nightstand"]), "--link", str(link), "--control", str(ctl)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert proc.stdout.readline() == f"ready {link}\n"
        assert os.path.islink(link) and os.readlink(link).startswith("/dev/pts/")
        with serial.Serial(str(link), 115200, timeout=2) as port:
            port.write(b"T")
            lines = [port.readline() for _ in range(2)]  # the boot line may be cut by the open
            assert any(x.startswith(b"T ") for x in lines), lines
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0
    assert out == ""  # exactly one line in all
    assert not os.path.lexists(link) and not os.path.exists(ctl)


def test_launcher_reports_a_missing_elf(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "sim_devices.avr", "--board", "bedsense", "--elf",
         str(tmp_path / "nope.elf"), "--link", str(tmp_path / "x.tty")],
        cwd=ROOT, capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    assert proc.returncode == 2 and "not found" in proc.stderr and proc.stdout == ""


def test_harness_stop_leaves_nothing_behind(probes):
    h = Harness("bedsense", probes["bedsense"]).start()
    link, ctl, pid = h.link, h.control_path, h.proc.pid
    assert h.stop() == 0
    assert not os.path.lexists(link) and not os.path.exists(ctl)
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # reaped: no zombie


def test_mcu_falls_back_to_the_option_without_an_mcu_section(probes):
    with Harness("nightstand", probes["nightstand168"], mcu="atmega168") as h:
        assert h.get()["mcu"] == "atmega168" and h.get()["mcu_source"] == "--mcu"
        p = Probe(h)
        assert p.cmd(b"T").startswith("T ")
        p.close()


def test_mcu_from_the_compilers_device_note_without_a_section(probes):
    with Harness("nightstand", probes["nightstand168"]) as h:
        s = h.get()
        assert s["mcu"] == "atmega168" and s["mcu_source"] == "device note"


def test_control_from_several_threads_gets_each_its_own_answer(nightstand):
    # the emulated home asks from its sensor driver and from its control API's thread at once
    h = nightstand.h
    wrong: list[str] = []

    def ask(cmd: str, keys: set[str]) -> None:
        for _ in range(150):
            try:
                answer = h.control(cmd)
            except (HarnessError, ValueError) as e:
                wrong.append(repr(e))
                return
            if not keys <= set(answer) or (cmd != "get" and set(answer) != keys):
                wrong.append(f"{cmd} answered {sorted(answer)}")

    threads = [threading.Thread(target=ask, args=a)
               for a in [("get", {"servos", "pacing"}), ("frame_timing", {"ok", "frame_timing"})]
               * 2]  # fmt: skip
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert not wrong, wrong[:3]


def test_control_errors_are_answered_not_fatal(nightstand):
    h = nightstand.h
    with pytest.raises(HarnessError, match="unknown cmd"):
        h.control("fly")
    with pytest.raises(HarnessError, match="accel_x"):
        h.control({"cmd": "set", "nunchuck": {"accel_x": 5000}})
    with pytest.raises(HarnessError, match="HX711"):
        h.control({"cmd": "hx711", "missing": [1]})
    h._sock.sendall(b"{not json\n")
    assert h._sock.recv(1000).startswith(b'{"ok":false')
    assert h.get()["cpu_state"] in ("running", "sleeping")


# ---- UART bridge ------------------------------------------------------------------------------
def test_uart_echo_many_bytes_both_directions_no_loss(nightstand):
    port = nightstand.port
    port.write(b"E")
    rng = random.Random(7)  # one generator: Random(7) per byte would make every byte the same
    data = bytes(rng.randrange(256) for _ in range(12000))
    got = bytearray()

    def reader():
        deadline = time.monotonic() + 15
        while len(got) < len(data) and time.monotonic() < deadline:
            got.extend(port.read(max(1, port.in_waiting)))

    port.timeout = 0.05
    t = threading.Thread(target=reader)
    t0 = time.monotonic()
    t.start()
    for i in range(0, len(data), 500):  # faster than the line: the pty buffer pushes back
        port.write(data[i : i + 500])
    t.join()
    elapsed = time.monotonic() - t0
    assert bytes(got) == data
    # line rate: 117647 baud, 11-bit frames in simavr: 93.5 us a byte.  The probe writes UBRR0
    # before U2X0, which simavr alone would run at half that speed (the harness fixes it).
    assert 0.9 * len(data) * 93.5e-6 < elapsed < 1.4 * len(data) * 93.5e-6, elapsed
    s = nightstand.h.get()
    assert s["uart"]["tx_dropped_overflow"] == 0 and s["uart"]["rx_dropped_rx_disabled"] == 0
    # the probe's servo ISR competes with its UART ISRs: a few microseconds at most
    assert s["servos"]["door"]["steady_pulses"] > 20
    assert 0 < max(s["servo_jitter_uart_busy_us"]) < 15, s["servo_jitter_uart_busy_us"]


def test_host_may_open_and_close_the_port_at_will(nightstand):
    nightstand.close()
    for _ in range(5):
        with serial.Serial(nightstand.h.link, 115200, timeout=1):
            pass
    nightstand.port = serial.Serial(nightstand.h.link, 115200, timeout=2)
    assert nightstand.cmd(b"T").startswith("T ")
    assert nightstand.h.get()["uart"]["host_connected"] is True


# ---- Nunchuck on TWI ------------------------------------------------------------------------
def _statuses(line: str) -> list[int]:
    return [int(x, 16) for x in line.split()[1].split(",")]


def test_nunchuck_init_and_report(nightstand):
    state = {"joy_x": 17, "joy_y": 240, "accel_x": 301, "accel_y": 722, "accel_z": 1023,
             "c": True, "z": False}  # fmt: skip
    nightstand.h.control({"cmd": "set", "nunchuck": state})
    st = _statuses(nightstand.cmd(b"I"))
    # START, SLA+W ACK (0x18 on hardware; simavr 1.6 reports 0x28), two data ACKs, twice
    assert st[0] == 0x08 and st[1] in (0x18, 0x28) and st[2:4] == [0x28, 0x28]
    line = nightstand.cmd(b"R")
    st = _statuses(line)
    assert st[:3] == [0x08, st[1], 0x28] and st[1] in (0x18, 0x28)
    assert st[3:] == [0x08, 0x40, 0x50, 0x50, 0x50, 0x50, 0x50, 0x58]
    raw = bytes.fromhex(line.split()[2])
    assert raw == encode_report(state)  # byte for byte
    assert decode_report(raw) == state


def test_nunchuck_unplugged_naks_and_replug_needs_init(nightstand):
    h = nightstand.h
    h.control({"cmd": "nunchuck", "state": "unplugged"})
    st = _statuses(nightstand.cmd(b"R"))
    # SLA+W NACK is 0x20 on hardware; simavr 1.6 reports 0x30 (its 0x28 quirk, NACKed)
    assert st[0] == 0x08 and st[1] in (0x20, 0x30) and st[2:] == [0x08, 0x48]
    assert h.get()["nunchuck"]["naks"] == 2
    h.control({"cmd": "nunchuck", "state": "uninitialised"})
    assert nightstand.cmd(b"R").split()[2] == "ff" * 6
    nightstand.cmd(b"I")
    assert h.get()["nunchuck"]["state"] == "ok"
    raw = bytes.fromhex(nightstand.cmd(b"R").split()[2])
    assert decode_report(raw)["joy_x"] == 128


# ---- ADC, limit switches, PWM, servos ---------------------------------------------------------
@pytest.mark.parametrize("mv", [0, 400, 1500, 3100, 5000])
def test_ir_millivolts_on_adc0(nightstand, mv):
    nightstand.h.control({"cmd": "set", "ir_mv": mv})
    adc = int(nightstand.cmd(b"A").split()[1], 16)
    assert abs(adc - mv * 1024 / 5000) <= 2, adc  # simavr scales by 1023: within 1 count


def test_limit_switches_read_through_pull_ups(nightstand):
    h = nightstand.h
    assert nightstand.cmd(b"L") == "L 11"  # both open, pull-ups on
    h.control({"cmd": "set", "limits": {"top": True}})
    assert nightstand.cmd(b"L") == "L 01"
    h.control({"cmd": "set", "limits": {"top": False, "bottom": True}})
    assert nightstand.cmd(b"L") == "L 10"
    assert nightstand.cmd(b"l") == "L 00"  # no pull-up: an open switch floats (reads low here)
    assert nightstand.cmd(b"L") == "L 10"


def test_int1_at_low_level_fires_while_enabled_and_low(nightstand):
    # the harness turns simavr's per-cycle level polling off while INT1 is disabled (the
    # nightstand's light is on INT1's pin): enabled, a low pin must still fire it again and
    # again, whether it was low before INT1 was enabled or went low after
    assert nightstand.cmd(b"X") == "X 32 32"


def test_servo_pulses_are_measured(nightstand):
    h = nightstand.h
    time.sleep(0.1)
    s = h.get()
    for got, want in zip(s["servo_us"], [1500, 1000, 2000, 1250], strict=True):
        assert abs(got - want) < 5, s["servo_us"]
    assert all(abs(v["period_us"] - 20000) < 5 for v in s["servos"].values())
    assert nightstand.cmd(b"S\x01\x06\xa4") == "S"  # tray0 -> 1700 us
    s = h.wait_until(lambda st: abs(st["servo_us"][1] - 1700) < 5, timeout=2)
    assert s["servos"]["tray0"]["width_changes"] >= 1
    assert max(s["servo_jitter_us"]) < 10


def st_active(s):
    return s["lift"]["pwm"]["active"]


def test_lift_pwm_duty_from_the_pin(nightstand):
    h = nightstand.h
    assert nightstand.cmd(b"P\x40") == "P"

    # OCR0A = 0 already gave 1/256 spikes.  Connecting OC0A mid-period gives one partial period
    # (a rise off the timer's BOTTOM), whose width/period may already look right: wait for a
    # whole period at the new compare value, then hold the pin there for a while.
    def steady(st: dict) -> bool:
        return (abs(st["lift"]["pwm_duty"] - 65 / 256) < 0.01
                and abs(st["lift"]["pwm"]["period_us"] - 1024) < 2)  # fmt: skip

    s = h.wait_until(steady, timeout=2)
    assert st_active(s)
    assert s["lift"]["ocr0a"] == 64
    for _ in range(5):
        time.sleep(0.01)
        assert steady(h.get())


# ---- resets -----------------------------------------------------------------------------------
def test_watchdog_reset_is_counted_and_the_board_keeps_running(nightstand):
    h = nightstand.h
    before = h.get()
    nightstand.port.write(b"W")
    assert nightstand.line() == "B 08"  # MCUSR: WDRF
    s = h.get()
    assert s["watchdog_resets"] == before["watchdog_resets"] + 1
    assert s["resets"] == before["resets"] + 1
    h.control({"cmd": "set", "ir_mv": 1500})
    assert nightstand.cmd(b"A") == "A 132"  # the models survived the core reset
    assert nightstand.cmd(b"L") == "L 11"


def test_external_reset_sets_extrf(nightstand):
    h = nightstand.h
    h.control("reset")
    assert nightstand.line() == "B 02"  # EXTRF
    assert h.get()["external_resets"] == 2  # the fixture's reset and this one


# ---- pacing -----------------------------------------------------------------------------------
def test_avr_time_follows_wall_time(nightstand):
    h = nightstand.h
    a = h.get()
    t0 = time.monotonic()
    time.sleep(1.0)
    b = h.get()
    wall = time.monotonic() - t0
    avr = (b["cycles"] - a["cycles"]) / 16e6
    toggles = b["led"]["edges"] - a["led"]["edges"]  # every 10 ms of AVR time
    assert abs(avr - wall) < 0.05 * wall, (avr, wall)
    assert abs(toggles - wall * 100) < 10, toggles
    assert b["pacing"]["slips"] == 0


# ---- HX711 ------------------------------------------------------------------------------------
def _sample(line: str) -> tuple[int, int, list[int]]:
    parts = line.split()
    assert parts[0] == "H", line
    vals = [int(v, 16) - (1 << 24) if int(v, 16) & 0x800000 else int(v, 16) for v in parts[3:]]
    return int(parts[1], 16), int(parts[2], 16), vals


def _samples(probe: Probe, n: int) -> list[tuple[int, int, list[int]]]:
    out = []
    while len(out) < n:
        line = probe.line()
        if not line.startswith("H "):  # the answer to a command sent with G
            continue
        out.append(_sample(line))
    return out


def test_hx711_reads_the_set_loads_at_10_and_80_hz(bedsense):
    h = bedsense.h
    loads = [123456, -5, 0x7FFFFF, -0x800000]
    h.control({"cmd": "set", "loads": loads})
    pulses0 = h.get()["hx711_pulses"]
    bedsense.port.write(b"G")
    slow = _samples(bedsense, 5)
    assert all(s[1] == 0 and s[2] == loads for s in slow)
    gaps = [b[0] - a[0] for a, b in zip(slow, slow[1:], strict=False)]
    assert all(95 <= g <= 105 for g in gaps), gaps
    bedsense.port.write(b"F")
    while bedsense.line() != "F":
        pass
    fast = _samples(bedsense, 30)[2:]
    gaps = [b[0] - a[0] for a, b in zip(fast, fast[1:], strict=False)]
    assert 11.5 <= sum(gaps) / len(gaps) <= 13.5, gaps
    assert all(s[2] == loads for s in fast)
    s = h.get()
    assert s["hx711"]["rate_hz"] == 80
    assert all(c["bad_reads"] == 0 and c["last_read_pulses"] == 25 for c in s["hx711"]["cells"])
    assert (s["hx711_pulses"] - pulses0) % 25 == 0 and s["hx711_pulses"] > pulses0


def test_hx711_missing_cell_stays_high(bedsense):
    h = bedsense.h
    h.control({"cmd": "set", "loads": [1, 2, 3, 4]})
    h.control({"cmd": "hx711", "missing": [2]})
    bedsense.port.write(b"FG")
    _, mask, vals = _samples(bedsense, 4)[-1]
    assert mask == 0b0100 and vals == [1, 2, -1, 4]
    h.control({"cmd": "hx711", "missing": []})
    samples = _samples(bedsense, 4)
    assert samples[-1][1] == 0 and samples[-1][2] == [1, 2, 3, 4]


def test_hx711_desync_shows_as_not_ready(bedsense):
    h = bedsense.h
    h.control({"cmd": "set", "loads": [10, 20, 30, 40]})
    bedsense.port.write(b"FG")
    _samples(bedsense, 6)
    h.control({"cmd": "hx711", "desync_us": [0, 0, 0, 6000]})
    masks = [s[1] for s in _samples(bedsense, 10)[2:]]
    assert any(m & 0b1000 for m in masks), masks  # cell 3 not ready when the others are


def test_hx711_sck_held_high_powers_down_then_resettles(bedsense):
    h = bedsense.h
    h.control({"cmd": "set", "loads": [5, 6, 7, 8]})
    assert bedsense.cmd(b"D") == "D"
    s = h.get()["hx711"]
    assert s["power_downs"] == 1
    bedsense.port.write(b"G")
    first = _sample(bedsense.line())
    assert first[2] == [5, 6, 7, 8]
    assert h.get()["hx711"]["powered_down"] is False


def _children(pid: int, name: str) -> list[int]:
    """Pids of the live processes called `name` whose parent is `pid` (from /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        comm = stat[stat.index("(") + 1 : stat.rindex(")")]
        state, ppid = stat[stat.rindex(")") + 2 :].split()[:2]
        if comm == name and int(ppid) == pid and state != "Z":
            out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


def test_harnesses_die_with_a_sigkilled_nightstand_sim(tmp_path):
    """SIGKILL gives `nightstand sim` no chance to stop its harnesses: they notice by
    themselves that their parent is gone and exit, instead of spinning forever."""
    _require_tools()
    for board in ("nightstand", "bedsense"):
        if not (ROOT / "firmware" / "build" / f"{board}-atmega328p.elf").exists():
            pytest.skip("firmware images not built: make -C firmware images")
    exe = str(Path(sys.executable).parent / "nightstand")
    devices = tmp_path / "devices.toml"
    proc = subprocess.Popen(
        [exe, "sim", "--backend", "avr", "--devices-out", str(devices)],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        pids: list[int] = []
        while time.monotonic() < deadline and len(pids) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            pids = _children(proc.pid, "ns-avr-harness")
            time.sleep(0.2)
        assert len(pids) == 2, f"expected both boards' harnesses, found {pids}"
        proc.kill()
        proc.wait(timeout=10)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and any(_alive(p) for p in pids):
            time.sleep(0.1)
        left = [p for p in pids if _alive(p)]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    for p in left:  # clean up before failing: never leave spinning processes behind
        os.kill(p, signal.SIGKILL)
    assert left == [], f"harnesses {left} outlived their parent"

"""The AVR firmware builds for every board and MCU, within its flash/RAM budget, and
`make flash` runs avrdude with the right Arduino bootloader settings (checked in dry run).

Without avr-gcc the build tests fail under CI (where the toolchain must be installed) and are
skipped elsewhere; the flash dry-run tests need only make.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FW = ROOT / "firmware"
TARGETS = [f"{b}-{m}" for b in ("nightstand", "bedsense") for m in ("atmega328p", "atmega168")]
BUDGETS = {  # flash (text + data), static RAM (data + bss)
    "nightstand-atmega328p": (8192, 512),
    "nightstand-atmega168": (14336, 768),
    "bedsense-atmega328p": (4096, 256),
    "bedsense-atmega168": (4096, 256),
}


def _need(tool: str) -> str:
    path = shutil.which(tool)
    if not path:
        if os.environ.get("CI"):
            pytest.fail(f"{tool} not found: CI must install gcc-avr avr-libc binutils-avr")
        pytest.skip(f"{tool} not installed (apt install gcc-avr avr-libc binutils-avr)")
    return path


@pytest.fixture(scope="module")
def build():
    _need("avr-gcc")
    _need("avr-size")
    r = subprocess.run(["make", "-C", str(FW), "all"], capture_output=True, text=True)
    return r


def test_build_produces_every_image_and_fails_exactly_when_a_budget_is_exceeded(build):
    """`make firmware` builds every image, and its exit status is the budget gate: non-zero
    exactly when some image is over budget, naming each one."""
    over = set()
    for t in TARGETS:
        for ext in ("elf", "hex"):
            assert (FW / "build" / f"{t}.{ext}").stat().st_size > 0, f"{t}.{ext} missing"
        flash, ram = _sizes(FW / "build" / f"{t}.elf")
        if flash > BUDGETS[t][0] or ram > BUDGETS[t][1]:
            over.add(t)
    named = {
        f"{m.group(1)}-{m.group(2)}"
        for m in re.finditer(r"BUDGET EXCEEDED: (\w+) on (atmega\w+)", build.stderr)
    }
    assert named == over, build.stderr[-2000:]
    assert (build.returncode != 0) == bool(over), build.stdout[-2000:] + build.stderr[-2000:]


def test_images_target_builds_every_image_without_the_budget_check(tmp_path):
    """`make images` (what the top-level Makefile runs before the suite, so that the simavr
    tests have their ELFs on a fresh clone) builds every ELF and HEX and never runs the budget
    check: it succeeds even when an image is over budget."""
    _need("avr-gcc")
    out = tmp_path / "build"
    r = subprocess.run(
        ["make", "-C", str(FW), "images", f"BUILD={out}"], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "BUDGET EXCEEDED" not in r.stderr
    assert not re.search(r"^size ", r.stdout, re.M)
    for t in TARGETS:
        for ext in ("elf", "hex"):
            assert (out / f"{t}.{ext}").stat().st_size > 0, f"{t}.{ext} missing"


def _sizes(elf: Path) -> tuple[int, int]:
    """(flash, static RAM) from `avr-size -A`: .mmcu (simavr's tag) is never flashed."""
    out = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True, text=True, check=True)
    sec = {}
    for line in out.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sec[parts[0]] = int(parts[1])
    flash = sec.get(".text", 0) + sec.get(".data", 0)
    return flash, sec.get(".data", 0) + sec.get(".bss", 0) + sec.get(".noinit", 0)


# Images known to be over their budget (target -> reason), marked as strict xfails: none since
# the nightstand fits the ATmega328P's 8 KiB (it was 8422 B, issue 3).  Every budget is asserted.
OVER_BUDGET: dict[str, str] = {}


@pytest.mark.parametrize(
    "target",
    [
        pytest.param(t, marks=pytest.mark.xfail(reason=OVER_BUDGET[t], strict=True))
        if t in OVER_BUDGET
        else t
        for t in TARGETS
    ],
)
def test_size_within_budget(build, target, held):
    elf = FW / "build" / f"{target}.elf"
    assert elf.exists(), build.stderr[-2000:]
    flash, ram = _sizes(elf)
    max_flash, max_ram = BUDGETS[target]
    held(f"{target}: flash", flash, "<=", max_flash, "B")
    held(f"{target}: static RAM", ram, "<=", max_ram, "B")


def test_build_prints_sizes_and_names_an_exceeded_budget(build):
    for t in TARGETS:
        assert re.search(rf"size {t}\s+flash\s+\d+ /\s+\d+\s+ram\s+\d+ /\s+\d+", build.stdout)
    for line in build.stderr.splitlines():
        if "BUDGET EXCEEDED" in line:
            assert re.search(r"(nightstand|bedsense) on atmega\d+p? uses \d+ bytes", line)
            assert "allowed" in line


def test_elf_names_its_mcu_for_simavr(build):
    if not Path("/usr/include/simavr/avr/avr_mcu_section.h").exists():
        pytest.skip("simavr headers not installed")
    objdump = _need("avr-objdump")
    for t in TARGETS:
        out = subprocess.run(
            [objdump, "-s", "-j", ".mmcu", str(FW / "build" / f"{t}.elf")],
            capture_output=True,
            text=True,
        )
        assert out.returncode == 0 and "Contents of section .mmcu" in out.stdout, t


# ---- make flash ------------------------------------------------------------------------------


def flash(*args: str, top: bool = False) -> subprocess.CompletedProcess:
    cmd = ["make", "--no-print-directory", "-s"]
    cmd += ["-C", str(ROOT)] if top else ["-C", str(FW)]
    return subprocess.run([*cmd, "flash", *args], capture_output=True, text=True)


def avrdude_line(r: subprocess.CompletedProcess) -> str:
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("avrdude ")]
    assert len(lines) == 1, r.stdout
    return lines[0]


def expect(part: str, baud: int, board: str, mcu: str, port: str = "/dev/ttyACM0") -> str:
    return (
        f"avrdude -p {part} -c arduino -P {port} -b {baud} -D "
        f"-U flash:w:firmware/build/{board}-{mcu}.hex:i"
    )


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        ((), expect("m328p", 115200, "nightstand", "atmega328p")),
        (("BOARDTYPE=uno",), expect("m328p", 115200, "nightstand", "atmega328p")),
        (("BOARDTYPE=nano",), expect("m328p", 115200, "nightstand", "atmega328p")),
        (("BOARDTYPE=nano-old",), expect("m328p", 57600, "nightstand", "atmega328p")),
        (("BOOTLOADER=old",), expect("m328p", 57600, "nightstand", "atmega328p")),
        (("BOARDTYPE=diecimila",), expect("m168", 19200, "nightstand", "atmega168")),
        (("MCU=atmega168",), expect("m168", 19200, "nightstand", "atmega168")),
        (("MCU=atmega328p", "BAUD=57600"), expect("m328p", 57600, "nightstand", "atmega328p")),
        (("MCU=", "BAUD=", "PROGRAMMER="), expect("m328p", 115200, "nightstand", "atmega328p")),
    ],
)
def test_flash_dry_run_commands(args, expected):
    assert avrdude_line(flash("BOARD=nightstand", "PORT=/dev/ttyACM0", "DRY_RUN=1", *args)) == (
        expected
    )


def test_flash_dry_run_bedsense_and_programmer():
    line = avrdude_line(
        flash("BOARD=bedsense", "PORT=/dev/ttyUSB1", "PROGRAMMER=stk500v1", "DRY_RUN=1")
    )
    assert line == (
        "avrdude -p m328p -c stk500v1 -P /dev/ttyUSB1 -b 115200 -D "
        "-U flash:w:firmware/build/bedsense-atmega328p.hex:i"
    )


def test_flash_through_the_top_level_makefile():
    # the top level passes MCU/BAUD/PROGRAMMER as (possibly empty) strings
    line = avrdude_line(flash("BOARD=bedsense", "PORT=/dev/ttyACM1", "DRY_RUN=1", top=True))
    assert line == expect("m328p", 115200, "bedsense", "atmega328p", "/dev/ttyACM1")


def test_flash_without_port_says_what_to_pass():
    r = flash("BOARD=nightstand", "DRY_RUN=1")
    assert r.returncode != 0
    assert "PORT is not set" in r.stderr
    assert "make flash BOARD=nightstand PORT=/dev/ttyACM0" in r.stderr
    assert "ls /dev/ttyACM* /dev/ttyUSB*" in r.stderr


@pytest.mark.parametrize("board", ["", "toaster"])
def test_flash_unknown_board_is_a_clear_error(board):
    r = flash(f"BOARD={board}", "PORT=/dev/ttyACM0", "DRY_RUN=1")
    assert r.returncode != 0
    assert "BOARD=nightstand or BOARD=bedsense" in r.stderr


def test_flash_unknown_boardtype_or_mcu():
    r = flash("BOARD=nightstand", "PORT=/dev/ttyACM0", "BOARDTYPE=mega", "DRY_RUN=1")
    assert r.returncode != 0 and "unknown BOARDTYPE=mega" in r.stderr
    r = flash("BOARD=nightstand", "PORT=/dev/ttyACM0", "MCU=atmega2560", "DRY_RUN=1")
    assert r.returncode != 0 and "unknown MCU=atmega2560" in r.stderr


@pytest.mark.parametrize("value", ["1", "yes", "true", "0x"])
@pytest.mark.parametrize("top", [False, True])
def test_any_non_empty_dry_run_only_prints(tmp_path, value, top):
    """DRY_RUN=yes is a dry run too: the avrdude given is never run (it would leave a mark)."""
    mark = tmp_path / "flashed"
    fake = tmp_path / "avrdude"
    fake.write_text(f"#!/bin/sh\ntouch {mark}\n")
    fake.chmod(0o755)
    r = flash("BOARD=nightstand", "PORT=/dev/ttyACM0", f"DRY_RUN={value}", f"AVRDUDE={fake}",
              top=top)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert f"{fake} -p m328p" in r.stdout and not mark.exists()


@pytest.mark.parametrize("top", [False, True])
def test_flash_without_avrdude_says_how_to_install_it(top):
    r = flash("BOARD=nightstand", "PORT=/dev/ttyACM0", "AVRDUDE=ns-avrdude-not-installed",
              top=top)  # fmt: skip
    assert r.returncode != 0
    assert "ns-avrdude-not-installed not found" in r.stderr
    assert "apt-get install avrdude" in r.stderr and "Traceback" not in r.stderr

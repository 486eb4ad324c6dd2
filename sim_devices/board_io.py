"""The two boards behind their serial paths, as either backend: Python emulators or the real
firmware on simavr.  One interface sets their inputs (what the world does to the sensors) and
reads their outputs (what a probe on the pins measures), so the home, the demo and the contract
tests do not care which backend runs.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .faults import LinkFaults

ROOT = Path(__file__).resolve().parent.parent
FIRMWARE_BUILD = ROOT / "firmware" / "build"


class BoardIO:
    """Inputs and outputs of one board (a subset applies to each kind)."""

    path: str

    def set_nunchuck(self, report: dict[str, Any] | None) -> None:
        raise NotImplementedError

    def set_ir_mv(self, mv: float) -> None:
        raise NotImplementedError

    def set_limits(self, top: bool = False, bottom: bool = False) -> None:
        raise NotImplementedError

    def set_loads(self, counts: list[int]) -> None:
        raise NotImplementedError

    def set_missing(self, cells: list[int]) -> None:
        raise NotImplementedError

    def servo_us(self) -> list[int]:
        """door, tray0, tray1, tray2 pulse widths; 0 = no pulses."""
        raise NotImplementedError

    def lift(self) -> tuple[int, int]:
        """(IN1 = up, IN2 = down)."""
        raise NotImplementedError

    def light(self) -> float:
        """The night light's brightness now, 0..1."""
        raise NotImplementedError

    def stats(self) -> dict[str, Any]:
        return {}

    def board_time(self) -> float:
        """Seconds on the board's own clock: real time for an emulator, the simulated time of
        the firmware on simavr (slower than real time on a busy machine)."""
        return time.monotonic()

    @property
    def failure(self) -> BaseException | None:
        """Why the board stopped working (a crashed emulator thread or harness), or None."""
        return None

    def stop(self) -> None:
        raise NotImplementedError


class PythonBoard(BoardIO):
    def __init__(
        self,
        board: str,
        path: str,
        faults: LinkFaults | None = None,
        seed: int = 0,
        source: Callable[[float], list[int]] | None = None,
    ) -> None:
        from .bedsense_board import BedsenseBoard
        from .nightstand_board import NightstandBoard

        if board == "nightstand":
            self.dev: Any = NightstandBoard(path, faults=faults, seed=seed)
        else:
            self.dev = BedsenseBoard(path, faults=faults, seed=seed, source=source)
        self.dev.start()
        self.path = path

    def set_nunchuck(self, report):
        self.dev.set_nunchuck(report)

    def set_ir_mv(self, mv):
        self.dev.set_ir_mv(mv)

    def set_limits(self, top=False, bottom=False):
        self.dev.set_limits(top, bottom)

    def set_loads(self, counts):
        self.dev.set_loads(counts)

    def set_missing(self, cells):
        self.dev.set_missing(cells)

    def servo_us(self):
        return self.dev.servo_us()

    def lift(self):
        in1, in2, _ = self.dev.lift_output()
        return in1, in2

    def light(self):
        return self.dev.light_level() / 255.0

    def stats(self):
        return {"boots": self.dev.boots, "port": self.dev.port.stats(),
                "decoder": self.dev.decoder.stats.as_dict()}  # fmt: skip

    def disconnect(self, for_s: float) -> None:
        self.dev.disconnect(for_s)

    @property
    def failure(self) -> BaseException | None:
        return self.dev.error

    def stop(self):
        self.dev.stop()


class AvrBoard(BoardIO):
    """The real firmware on simavr (sim_devices/avr).  With `faults`, the host's path is a
    FaultyRelay in front of the harness's own pty, so the link misbehaves as the Python
    backend's does; without, the host talks to the harness's pty directly."""

    def __init__(
        self,
        board: str,
        path: str,
        mcu: str = "atmega328p",
        faults: LinkFaults | None = None,
        seed: int = 0,
        speed: float = 1.0,  # the firmware's pace against real time (tests slow it down)
    ) -> None:
        from .avr.harness import Harness
        from .relay import FaultyRelay

        elf = FIRMWARE_BUILD / f"{board}-{mcu}.elf"
        self.relay: FaultyRelay | None = None
        if faults is None:
            self.h = Harness(board, elf, link=path, speed=speed).start()
        else:
            self.h = Harness(board, elf, speed=speed).start()
            self.relay = FaultyRelay(path, self.h.link, faults, seed).start()
        self.path = path

    def set_nunchuck(self, report):
        if report is None:
            self.h.control({"cmd": "nunchuck", "state": "unplugged"})
        else:
            self.h.control({"cmd": "set", "nunchuck": report})
            self.h.control({"cmd": "nunchuck", "state": "ok"})

    def set_ir_mv(self, mv):
        self.h.control({"cmd": "set", "ir_mv": int(mv)})

    def set_limits(self, top=False, bottom=False):
        self.h.control({"cmd": "set", "limits": {"top": top, "bottom": bottom}})

    def set_loads(self, counts):
        self.h.control({"cmd": "set", "loads": [int(c) for c in counts]})

    def set_missing(self, cells):
        self.h.control({"cmd": "hx711", "missing": cells})

    def servo_us(self):
        s = self.h.get()
        names = ("door", "tray0", "tray1", "tray2")
        return [round(s["servos"][n]["width_us"]) if s["servos"][n]["active"] else 0
                for n in names]  # fmt: skip

    def lift(self):
        lift = self.h.get()["lift"]
        return int(lift["in1"]), int(lift["in2"])

    def light(self):
        return float(self.h.get().get("light_duty", 0.0))

    def board_time(self):
        return float(self.h.get()["time_s"])

    def stats(self):
        s = self.h.get()
        out = {"resets": s["resets"], "uart": s["uart"], "pacing": s["pacing"]}
        if self.relay is not None:
            out["port"] = self.relay.stats()
        return out

    def disconnect(self, for_s: float) -> None:
        if self.relay is None:
            raise ValueError("this board's link has no relay: start it with faults (even empty)")
        self.relay.disconnect(for_s)

    @property
    def failure(self) -> BaseException | None:
        if self.relay is not None and self.relay.error is not None:
            return self.relay.error
        return None if self.h.running() else RuntimeError(self.h.stderr_tail(400))

    def stop(self):
        if self.relay is not None:
            self.relay.stop()
        self.h.stop()


def open_board(backend: str, board: str, path: str, **kw: Any) -> BoardIO:
    if backend == "python":
        return PythonBoard(board, path, **kw)
    if backend == "avr":
        kw.pop("source", None)  # the home pushes loads into the HX711 models instead
        return AvrBoard(board, path, faults=kw.get("faults"), seed=kw.get("seed", 0))
    raise ValueError(f"backend must be python or avr, not {backend!r}")

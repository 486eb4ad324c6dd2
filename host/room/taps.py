"""What watches the room gateway without steering it: the live view, the recorder, the MQTT
bridge, the Foxglove server.

Each is a `RoomTap`, built from its own config section (host/room/extras.py) and told, on the
reactor's loop, what the gateway saw and decided.  A tap's methods must return at once: a tap
with slow work (a socket, a file, a JPEG) hands it to a thread of its own.  A tap that raises is
logged, closed and dropped: watching must never stop the gateway.

Two views of the same run:
- the gateway's view: `frame`, `perceived`, `bed_sample`, `radio`, `plan`, `decision`, `status`;
- the core's boundary (for record and replay): every call into RoomCore with its arguments,
  `core_input(method, args)`, and everything it returned, `core_output(items)`.  RoomCore is
  sans-I/O, so the inputs and the bed samples are all a replay needs to decide again.

A tap may ask the gateway for something (call the nightstand, send it home) through
`RoomGateway.request(what, who)`; it never touches the core itself.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

import numpy as np

from host import logs

# The RoomCore methods that are its inputs: what a replay feeds a fresh core, in this order.
CORE_INPUTS = ("start", "tick", "bed_event", "camera", "robot_pose", "nightstand", "plan_done",
               "plan_error", "bed_link", "path_sent", "path_staged", "request",
               "robot_restarted")  # fmt: skip


class RoomTap:
    """No-op defaults: a tap overrides what it watches."""

    name = "tap"
    wants_frames = False  # camera images are only copied to taps that ask for them

    def start(self, gateway: Any) -> None:
        """Once, before the loop runs; `gateway` is the RoomGateway (for `request`)."""

    def frame(self, t: float, image: np.ndarray) -> None:
        """A camera frame as it goes to perception (t: its capture time)."""

    def perceived(self, t: float, robot: tuple | None, blocked: np.ndarray | None,
                  person: tuple | None, now: float) -> None:  # fmt: skip
        """Perception's result for the frame taken at t: robot (x, y, theta, confidence)."""

    def bed_sample(self, t: float, kg: np.ndarray, now: float) -> None:
        """One bed-board sample in kg per cell, t on the board's clock (s)."""

    def radio(self, ev: Any, now: float) -> None:
        """Every event of the radio endpoint (messages, drops, forgeries, failures)."""

    def plan(self, result: Any, now: float) -> None:
        """A planner answer (host/room/app.py PlanResult)."""

    def decision(self, log: Any, now: float) -> None:
        """Every decision and state change the core logs (host/room/app.py Log)."""

    def status(self, sections: dict[str, dict], now: float) -> None:
        """The status screen's sections, each time they are refreshed."""

    def core_input(self, method: str, args: tuple, now: float) -> None:
        """A call into RoomCore (one of CORE_INPUTS), before it runs."""

    def core_output(self, items: list, now: float) -> None:
        """What one RoomCore.drain() returned."""

    def close(self) -> None:
        """At the gateway's shutdown: flush and stop threads (bounded: never hangs)."""


class Taps:
    """The gateway's taps, called in turn; one that raises is dropped with a log line."""

    def __init__(self, taps: list[RoomTap], log: logging.Logger, clock: Any) -> None:
        self.taps = list(taps)
        self.log = log
        self.clock = clock
        self._closers: list[threading.Thread] = []  # dropped taps closing off the loop

    def __bool__(self) -> bool:
        return bool(self.taps)

    @property
    def wants_frames(self) -> bool:
        return any(t.wants_frames for t in self.taps)

    def call(self, method: str, *args: Any) -> None:
        for tap in list(self.taps):
            try:
                getattr(tap, method)(*args)
            except Exception as e:  # a watcher's bug is never the gateway's stop
                self.taps.remove(tap)
                logs.event(self.log, "tap_dropped", level=logging.ERROR,
                           reason=f"{tap.name}.{method} raised {e!r}", tap=tap.name)  # fmt: skip
                # Closed, so that a recorder still writes its index (what it has reads back),
                # but off the loop: a threaded tap's close waits for its thread for seconds.
                closer = threading.Thread(target=self._close, args=(tap,), daemon=True,
                                          name=f"close-{tap.name}")  # fmt: skip
                closer.start()
                self._closers.append(closer)

    def close(self, timeout: float = 5.0) -> None:
        """At the gateway's shutdown: every tap, and the dropped ones still closing."""
        for tap in self.taps:
            self._close(tap)
        for closer in self._closers:
            closer.join(timeout)

    def _close(self, tap: RoomTap) -> None:
        try:
            tap.close()
        except Exception as e:
            logs.event(self.log, "tap_close_failed", level=logging.ERROR, reason=repr(e),
                       tap=tap.name)  # fmt: skip


class TappedCore:
    """RoomCore with its boundary shown to the taps: every input call (CORE_INPUTS) and every
    drain().  Anything else is the core's own attribute, read through."""

    def __init__(self, core: Any, taps: Taps) -> None:
        object.__setattr__(self, "_core", core)
        object.__setattr__(self, "_taps", taps)

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._core, name)
        if name in CORE_INPUTS:
            taps = self._taps

            def call(*args: Any) -> Any:
                taps.call("core_input", name, args, taps.clock())
                return attr(*args)

            return call
        if name == "drain":
            taps = self._taps

            def drain() -> list:
                out = attr()
                if out:
                    taps.call("core_output", out, taps.clock())
                return out

            return drain
        return attr

    def __setattr__(self, name: str, value: Any) -> None:
        setattr(self._core, name, value)

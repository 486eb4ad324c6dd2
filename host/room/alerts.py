"""The care home's alerts (sans-I/O): what a carer must be told, raised and cleared with a reason.

- `out_of_bed_night`: the person got out of bed at night and has not come back for
  `out_of_bed_s` (only the night's minutes count: out of bed at 21:00 with the night from 22:00
  raises at 22:00 + out_of_bed_s); cleared when they are back in bed.  A bed that is empty when
  the gateway starts (the bed board's samples for BED_SETTLE_S and no bed event) counts as out.
- `no_movement`: in bed, and the bed's loads have not changed by `movement_kg` on any cell for
  `still_s`.  Breathing moves a few hundred grams; turning over moves kilograms.  A gap in the
  samples (the board away) is not stillness: the count starts again.
- `robot_stuck`: the mission is moving (TO_BEDSIDE / TO_BASE) and the camera has not seen the
  robot get `progress_m` further for `stuck_s` (not seen at all counts as no progress).  Also at
  once when the mission is held STUCK (no plan leaves from where the robot is: the coordinator's
  reason, which says what to do); cleared when it goes on.
- `robot_fault`: the mission is in FAULT, or a board relayed a fault; cleared when a person has
  reset it (the mission leaves FAULT).

Inputs, each with the room's monotonic `now`: `bed_event(name, now)`, `bed_sample(kg, now)`,
`mission(state, reason, now)`, `robot_seen(x, y, now)`, `fault(what, now)`, and
`tick(now, day_s)` where `day_s` is the local time of day in seconds (the adapter reads the wall
clock; the night window is in local hours).  `events()` returns `AlertRaised` / `AlertCleared`,
oldest first; `active()` what is raised now.  Nothing here reads a clock or touches a port.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from host.room.coordinator import STUCK_REASON

OUT_OF_BED_NIGHT = "out_of_bed_night"
NO_MOVEMENT = "no_movement"
ROBOT_STUCK = "robot_stuck"
ROBOT_FAULT = "robot_fault"
ALERTS = (OUT_OF_BED_NIGHT, NO_MOVEMENT, ROBOT_STUCK, ROBOT_FAULT)
ALERT_TITLES = {
    OUT_OF_BED_NIGHT: "Out of bed too long at night",
    NO_MOVEMENT: "No movement in bed",
    ROBOT_STUCK: "Nightstand stuck",
    ROBOT_FAULT: "Nightstand fault",
}

# the bed events that say the person is in bed (host.pose.events.EVENT_NAMES)
IN_BED = ("in_bed", "lying", "sitting_up_started", "sitting_up_side", "sitting_up_cancelled",
          "sat_up", "lay_down", "restless", "bed_exit_imminent")  # fmt: skip
MOVING = ("TO_BEDSIDE", "TO_BASE")
FAULT = "FAULT"
STOPPED = "STOPPED"
DAY_S = 86400.0
# The bed tracker says "in_bed" once an occupied bed's load has held 1 s, and says nothing of a
# bed that was empty from the start: samples this long with no bed event mean an empty bed.
BED_SETTLE_S = 30.0


class AlertConfigError(ValueError):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class AlertSettings:
    night_start_s: float = 22 * 3600.0  # local time of day the night begins ...
    night_end_s: float = 7 * 3600.0  # ... and ends (may wrap past midnight)
    out_of_bed_s: float = 20 * 60.0
    still_s: float = 120 * 60.0
    movement_kg: float = 2.0
    sample_gap_s: float = 5.0  # no bed sample this long: the stillness count starts again
    stuck_s: float = 60.0
    progress_m: float = 0.10


@dataclass(frozen=True)
class AlertRaised:
    name: str  # one of ALERTS
    reason: str
    since: float  # when the condition began (the room's monotonic clock)
    at: float  # when it was raised
    fields: dict = field(default_factory=dict)


@dataclass(frozen=True)
class AlertCleared:
    name: str
    reason: str
    at: float
    lasted_s: float  # since it was raised


def clock_of_day(text: str) -> float:
    """ "HH:MM" (24 h) as seconds after midnight; AlertConfigError otherwise."""
    parts = text.split(":") if isinstance(text, str) else []
    ok = len(parts) == 2 and all(p.isdigit() and len(p) == 2 for p in parts)
    if ok:
        h, m = int(parts[0]), int(parts[1])
        ok = h < 24 and m < 60
    if not ok:
        raise AlertConfigError(f"{text!r} is not a time of day: write it as HH:MM, e.g. 22:00")
    return h * 3600.0 + m * 60.0


def in_window(day_s: float, start_s: float, end_s: float) -> bool:
    """Whether the time of day is in [start, end), a window that may wrap past midnight."""
    day_s %= DAY_S
    if start_s <= end_s:
        return start_s <= day_s < end_s
    return day_s >= start_s or day_s < end_s


class Alerts:
    def __init__(self, settings: AlertSettings | None = None) -> None:
        self.s = settings or AlertSettings()
        self._active: dict[str, AlertRaised] = {}
        self._out: list[Any] = []
        # the bed
        self.in_bed: bool | None = None  # None: no bed event yet
        self._out_night_since: float | None = None
        self._anchor: np.ndarray | None = None
        self._still_since: float | None = None
        self._last_sample = -math.inf
        self._streaming_since: float | None = None  # samples without a gap since then
        # the robot
        self.state = ""
        self.reason = ""
        self._progress_at = -math.inf
        self._progress_xy: tuple[float, float] | None = None
        self._moving_since = -math.inf

    # -- outputs ----------------------------------------------------------------------------------
    def events(self) -> list[Any]:
        out, self._out = self._out, []
        return out

    def active(self) -> dict[str, AlertRaised]:
        return dict(self._active)

    def _raise(self, name: str, reason: str, since: float, now: float, **fields: Any) -> None:
        if name in self._active:
            return
        a = AlertRaised(name, reason, since, now, fields)
        self._active[name] = a
        self._out.append(a)

    def _clear(self, name: str, reason: str, now: float) -> None:
        a = self._active.pop(name, None)
        if a is not None:
            self._out.append(AlertCleared(name, reason, now, now - a.at))

    # -- inputs -----------------------------------------------------------------------------------
    def bed_event(self, name: str, now: float) -> None:
        if name == "out_of_bed":
            self.in_bed = False
            self._still_since = None
            self._clear(NO_MOVEMENT, "the person got out of bed", now)
        elif name in IN_BED:
            if self.in_bed is not True:
                self._still_since = now if self._anchor is not None else None
                self._clear(OUT_OF_BED_NIGHT, "the person is back in bed", now)
                self._out_night_since = None
            self.in_bed = True

    def bed_sample(self, kg: Any, now: float) -> None:
        kg = np.asarray(kg, float)
        fresh = now - self._last_sample <= self.s.sample_gap_s
        self._last_sample = now
        if not fresh or self._streaming_since is None:
            self._streaming_since = now
        anchor = self._anchor
        if anchor is None or anchor.shape != kg.shape or not fresh:
            self._anchor = kg.copy()
            self._still_since = now  # a gap is no evidence of stillness: count again
            return
        if float(np.max(np.abs(kg - anchor))) >= self.s.movement_kg:
            self._anchor = kg.copy()
            self._still_since = now
            self._clear(NO_MOVEMENT, "the person moved in bed", now)

    def mission(self, state: str, reason: str, now: float) -> None:
        old, self.state, self.reason = self.state, state, reason
        if state in MOVING and state != old:
            self._moving_since = self._progress_at = now
            self._progress_xy = None
            self._clear(ROBOT_STUCK, f"a new trip: {state}", now)
        elif state == STOPPED and reason.startswith(STUCK_REASON):
            self._raise(ROBOT_STUCK, reason, now, now, state=state)
        elif state not in MOVING:
            self._clear(ROBOT_STUCK, f"the mission is {state} ({reason or 'no reason given'})",
                        now)  # fmt: skip
        if state == FAULT:
            self._raise(ROBOT_FAULT, f"the mission is in FAULT ({reason or 'no reason given'})",
                        now, now)  # fmt: skip
        elif old == FAULT:
            self._clear(ROBOT_FAULT, f"reset: the mission is {state}", now)

    def fault(self, what: str, now: float) -> None:
        """A board relayed a fault (the mission goes to FAULT just after, and clears it)."""
        self._raise(ROBOT_FAULT, what, now, now)

    def robot_seen(self, x: float, y: float, now: float) -> None:
        if self.state not in MOVING:
            return
        if self._progress_xy is None:
            self._progress_xy = (x, y)
            return
        px, py = self._progress_xy
        if math.hypot(x - px, y - py) >= self.s.progress_m:
            self._progress_xy = (x, y)
            self._progress_at = now
            self._clear(ROBOT_STUCK, "the robot moves again", now)

    def tick(self, now: float, day_s: float) -> None:
        s = self.s
        night = in_window(day_s, s.night_start_s, s.night_end_s)
        streaming = now - self._last_sample <= s.sample_gap_s
        if (self.in_bed is None and streaming and self._streaming_since is not None
                and now - self._streaming_since >= BED_SETTLE_S):  # fmt: skip
            self.in_bed = False  # empty from the start: no out_of_bed event will ever say so
        if self.in_bed is False and OUT_OF_BED_NIGHT not in self._active:
            if not night:
                self._out_night_since = None
            elif self._out_night_since is None:
                self._out_night_since = now
            elif now - self._out_night_since >= s.out_of_bed_s:
                self._raise(OUT_OF_BED_NIGHT,
                            f"out of bed for {(now - self._out_night_since) / 60:.0f} min at night",
                            self._out_night_since, now)  # fmt: skip
        if (self.in_bed and self._still_since is not None
                and now - self._last_sample <= s.sample_gap_s
                and now - self._still_since >= s.still_s):  # fmt: skip
            self._raise(NO_MOVEMENT,
                        f"no movement in bed for {(now - self._still_since) / 60:.0f} min",
                        self._still_since, now)  # fmt: skip
        if self.state in MOVING and now - self._progress_at >= s.stuck_s:
            seen = "not seen by the camera" if self._progress_xy is None else "seen, not moving"
            self._raise(ROBOT_STUCK,
                        f"{self.state} with no progress for {now - self._progress_at:.0f} s "
                        f"({seen})", self._progress_at, now, state=self.state)  # fmt: skip


def read_settings(section: Any) -> AlertSettings:
    """The alert options of a config section (host/config.py Section): every one range-checked."""

    def tod(option: str, default: str) -> float:
        value = section.get(option, default)
        try:
            return clock_of_day(value)
        except AlertConfigError as e:
            raise section.error(option, value, "must be a time of day HH:MM (24 h), e.g. "
                                f"{default}") from e  # fmt: skip

    start, end = tod("night_start", "22:00"), tod("night_end", "07:00")
    if start == end:
        raise section.error("night_end", section.get("night_end", "07:00"),
                            "must differ from night_start (the night would be empty)")  # fmt: skip
    return AlertSettings(
        night_start_s=start,
        night_end_s=end,
        out_of_bed_s=section.getfloat("out_of_bed_min", 20.0, minval=1.0, maxval=600.0) * 60,
        still_s=section.getfloat("no_movement_min", 120.0, minval=5.0, maxval=1440.0) * 60,
        movement_kg=section.getfloat("movement_kg", 2.0, minval=0.2, maxval=50.0),
        stuck_s=section.getfloat("stuck_s", 60.0, minval=5.0, maxval=3600.0),
        progress_m=section.getfloat("progress_m", 0.10, minval=0.02, maxval=2.0),
    )

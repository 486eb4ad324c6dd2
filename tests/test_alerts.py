"""The care home's alerts core (host/room/alerts.py) on a fake clock: when each alert is raised,
when it is cleared, and what must not raise one."""

from __future__ import annotations

import tempfile

import numpy as np
import pytest

from host.config import ConfigError, loads
from host.room.alerts import (
    NO_MOVEMENT,
    OUT_OF_BED_NIGHT,
    ROBOT_FAULT,
    ROBOT_STUCK,
    AlertCleared,
    AlertRaised,
    Alerts,
    AlertSettings,
    in_window,
    read_settings,
)

H = 3600.0
S = AlertSettings(night_start_s=22 * H, night_end_s=7 * H, out_of_bed_s=20 * 60, still_s=30 * 60,
                  movement_kg=2.0, stuck_s=30.0, progress_m=0.1)  # fmt: skip
LYING = np.array([20.0, 20.0, 15.0, 15.0])


class Night:
    """A fake clock: monotonic seconds and the local time of day they fall on."""

    def __init__(self, day_s: float) -> None:
        self.t = 1000.0
        self.day0 = day_s - self.t

    def day(self) -> float:
        return (self.day0 + self.t) % 86400

    def run(self, a: Alerts, seconds: float, step: float = 1.0, kg=None, wobble=0.0) -> list:
        """Tick (and feed bed samples) for `seconds`; the events it raised."""
        out = []
        end = self.t + seconds
        rng = np.random.default_rng(0)
        while self.t < end:
            self.t += step
            if kg is not None:
                a.bed_sample(kg + rng.normal(0, wobble, len(kg)), self.t)
            a.tick(self.t, self.day())
            out += a.events()
        return out


def names(events: list, kind: type) -> list[str]:
    return [e.name for e in events if isinstance(e, kind)]


def test_night_window_wraps_midnight() -> None:
    assert in_window(23 * H, 22 * H, 7 * H) and in_window(3 * H, 22 * H, 7 * H)
    assert not in_window(12 * H, 22 * H, 7 * H) and not in_window(7 * H, 22 * H, 7 * H)
    assert in_window(13 * H, 12 * H, 14 * H) and not in_window(15 * H, 12 * H, 14 * H)


def test_out_of_bed_at_night_raises_after_n_minutes_and_clears_back_in_bed() -> None:
    c = Night(2 * H)  # 02:00
    a = Alerts(S)
    a.bed_event("lying", c.t)
    a.bed_event("out_of_bed", c.t)
    assert not names(c.run(a, 19 * 60), AlertRaised)  # 19 min: not yet
    ev = c.run(a, 2 * 60)
    assert names(ev, AlertRaised) == [OUT_OF_BED_NIGHT]
    assert "at night" in ev[0].reason and ev[0].since <= c.t - 20 * 60
    assert not c.run(a, 600)  # raised once, not again every tick
    a.bed_event("in_bed", c.t)
    (cleared,) = a.events()
    assert isinstance(cleared, AlertCleared) and cleared.name == OUT_OF_BED_NIGHT
    assert "back in bed" in cleared.reason and cleared.lasted_s >= 600


def test_out_of_bed_by_day_raises_nothing_and_only_night_minutes_count() -> None:
    c = Night(14 * H)  # 14:00: up and about
    a = Alerts(S)
    a.bed_event("out_of_bed", c.t)
    assert not c.run(a, 3 * H, step=10)  # 17:00: by day, nothing
    c = Night(21 * H + 50 * 60)  # 21:50, out of bed: counting starts at 22:00
    a = Alerts(S)
    a.bed_event("out_of_bed", c.t)
    assert not c.run(a, 10 * 60 + 19 * 60, step=5)  # 22:19
    assert names(c.run(a, 2 * 60, step=5), AlertRaised) == [OUT_OF_BED_NIGHT]
    c = Night(6 * H + 50 * 60)  # 06:50: the night ends before 20 min are up
    a = Alerts(S)
    a.bed_event("out_of_bed", c.t)
    assert not c.run(a, 2 * H, step=10)


def test_no_movement_in_bed_raises_after_n_minutes_and_breathing_is_not_movement() -> None:
    c = Night(1 * H)
    a = Alerts(S)
    a.bed_event("lying", c.t)
    # breathing: a few hundred grams on each cell, never the 2 kg of a movement
    assert not names(c.run(a, 29 * 60, kg=LYING, wobble=0.15), AlertRaised)
    ev = c.run(a, 2 * 60, kg=LYING, wobble=0.15)
    assert names(ev, AlertRaised) == [NO_MOVEMENT]
    # turning over: kilograms move from one side to the other
    ev = c.run(a, 5, kg=LYING + np.array([-4.0, 4.0, -3.0, 3.0]))
    assert names(ev, AlertCleared) == [NO_MOVEMENT] and "moved" in ev[0].reason


def test_no_movement_is_not_claimed_across_a_gap_in_the_samples_nor_out_of_bed() -> None:
    c = Night(1 * H)
    a = Alerts(S)
    a.bed_event("lying", c.t)
    c.run(a, 20 * 60, kg=LYING)
    c.run(a, 30 * 60, step=5)  # the bed board away for 30 min: no samples, no claim
    assert not names(c.run(a, 20 * 60, kg=LYING), AlertRaised)  # counting again from the gap
    a = Alerts(S)
    a.bed_event("out_of_bed", c.t)
    assert NO_MOVEMENT not in names(c.run(a, H, kg=np.zeros(4)), AlertRaised)


def test_robot_stuck_while_moving_without_progress_and_cleared_when_it_moves() -> None:
    c = Night(12 * H)
    a = Alerts(S)
    a.mission("AT_BASE", "", c.t)
    a.robot_seen(0.5, 0.5, c.t)
    assert not c.run(a, 120)  # at its base: never stuck
    a.mission("TO_BEDSIDE", "the person sat up", c.t)
    for _ in range(29):
        c.t += 1
        a.robot_seen(0.5 + 0.001 * _, 0.5, c.t)  # creeping 1 mm/s: no progress
        a.tick(c.t, c.day())
    assert not a.events()
    ev = c.run(a, 2)
    assert names(ev, AlertRaised) == [ROBOT_STUCK] and "TO_BEDSIDE" in ev[0].reason
    a.robot_seen(0.8, 0.5, c.t)
    assert names(a.events(), AlertCleared) == [ROBOT_STUCK]
    # driving on steadily: no alert
    for i in range(60):
        c.t += 1
        a.robot_seen(0.8 + 0.05 * i, 0.5, c.t)
        a.tick(c.t, c.day())
    assert not a.events()
    a.mission("AT_BEDSIDE", "arrived", c.t)
    assert not c.run(a, 120)


def test_robot_not_seen_while_moving_is_stuck_and_stopping_clears_it() -> None:
    c = Night(12 * H)
    a = Alerts(S)
    a.mission("TO_BASE", "the person closed the door", c.t)
    ev = c.run(a, 31)
    assert names(ev, AlertRaised) == [ROBOT_STUCK] and "not seen" in ev[0].reason
    a.mission("STOPPED", "POSE_LOST", c.t)
    (cleared,) = a.events()
    assert cleared.name == ROBOT_STUCK and "STOPPED" in cleared.reason


def test_robot_fault_raised_by_a_board_fault_and_cleared_by_a_reset() -> None:
    c = Night(3 * H)
    a = Alerts(S)
    a.mission("AT_BEDSIDE", "arrived", c.t)
    a.fault("the nightstand board reports a fault (MOTOR, value 3)", c.t)
    a.mission("FAULT", "FAULT", c.t)
    ev = a.events()
    assert names(ev, AlertRaised) == [ROBOT_FAULT] and "MOTOR" in ev[0].reason
    assert not c.run(a, 600, step=10)  # FAULT all along: once
    assert set(a.active()) == {ROBOT_FAULT}
    a.mission("STOPPED", "reset", c.t)
    (cleared,) = a.events()
    assert cleared.name == ROBOT_FAULT and "reset" in cleared.reason and not a.active()


def _section(text: str):
    return loads(text, "room.toml", tempfile.gettempdir()).section("alerts")


def test_settings_read_and_range_checked() -> None:
    s = read_settings(_section('[alerts]\nnight_start = "23:30"\nnight_end = "06:15"\n'
                               "out_of_bed_min = 15\nstuck_s = 45\n"))  # fmt: skip
    assert (s.night_start_s, s.night_end_s) == (23.5 * H, 6.25 * H)
    assert s.out_of_bed_s == 15 * 60 and s.stuck_s == 45.0 and s.still_s == 120 * 60
    with pytest.raises(ConfigError, match=r"alerts\.night_start = \"25:00\".*HH:MM"):
        read_settings(_section('[alerts]\nnight_start = "25:00"\n'))
    with pytest.raises(ConfigError, match=r"alerts\.stuck_s = 1.*at least 5"):
        read_settings(_section("[alerts]\nstuck_s = 1\n"))
    with pytest.raises(ConfigError, match="must differ from night_start"):
        read_settings(_section('[alerts]\nnight_start = "07:00"\n'))


def test_the_alert_tap_tells_every_tap_and_the_log(caplog) -> None:
    """On the gateway, an alert is a decision every other tap sees (the live view, MQTT), a log
    line, and a section of the status file."""
    import logging

    from host.room.alert_tap import AlertTap
    from host.room.taps import RoomTap, Taps

    class Seen(RoomTap):
        def __init__(self) -> None:
            self.logs = []

        def decision(self, log, now) -> None:
            self.logs.append(log)

    class Status:
        def __init__(self) -> None:
            self.sections = {}

        def section(self, name, values) -> None:
            self.sections[name] = dict(values)

    class Gateway:  # what the tap uses of a RoomGateway: its log, its taps, its status file
        log = logging.getLogger("test.alerts")
        svc = type("Svc", (), {"status": Status()})()

    gw, seen = Gateway(), Seen()
    tap = AlertTap(S, gw, wall=lambda: 0.0)
    gw.taps = Taps([tap, seen], gw.log, lambda: 0.0)
    gw.taps.call("start", gw)
    with caplog.at_level(logging.INFO, "test.alerts"):
        gw.taps.call("status", {"mission": {"state": "FAULT", "why": "FAULT"}}, 10.0)
        gw.taps.call("status", {"mission": {"state": "STOPPED", "why": "reset"}}, 20.0)
    assert [(x.event, x.fields["alert"]) for x in seen.logs] == [
        ("alert", ROBOT_FAULT),
        ("alert_cleared", ROBOT_FAULT),
    ]
    assert seen.logs[0].level == logging.WARNING and "FAULT" in seen.logs[0].reason
    assert [r.getMessage() for r in caplog.records] == ["alert", "alert_cleared"]
    assert gw.svc.status.sections["alerts"] == {"active": "none"}


def test_a_bed_empty_from_the_start_counts_as_out_of_bed() -> None:
    """The tracker says nothing of a bed that was empty when the gateway started."""
    c = Night(23 * H)
    a = Alerts(S)
    assert not c.run(a, 10 * 60, step=5)  # no samples: nothing is known, nothing is said
    ev = c.run(a, 21 * 60, step=1, kg=np.zeros(4))  # the board streams an empty bed
    assert names(ev, AlertRaised) == [OUT_OF_BED_NIGHT] and a.in_bed is False
    a = Alerts(S)
    c.run(a, 10, kg=LYING)
    a.bed_event("in_bed", c.t)  # occupied: the tracker says so within its 1 s hold
    assert not names(c.run(a, 25 * 60, step=1, kg=LYING, wobble=0.5), AlertRaised)

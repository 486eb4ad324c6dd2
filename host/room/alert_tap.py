"""`[alerts]`: the care home's alerts (host/room/alerts.py) on the room gateway.

A tap (host/room/taps.py) that feeds the alerts core from what the gateway saw: bed events and
samples, the camera's robot, the mission state (from the status sections), faults relayed by
the boards; and the local time of day, read here, for the night window.  What is raised is also
a section of the status file (`nightstand room status`).  Each alert raised or
cleared goes into the gateway's log (`alert`, `alert_cleared`) and to every tap as a decision,
in the shape of the core's own `Log`: the live view can list it, the MQTT bridge publishes it.
"""

from __future__ import annotations

import logging
import time
from typing import Any

from host.room.alerts import (
    ALERT_TITLES,
    AlertCleared,
    AlertRaised,
    Alerts,
    AlertSettings,
    read_settings,
)
from host.room.app import Log
from host.room.taps import RoomTap

__all__ = ["AlertTap", "make_tap", "read_settings"]


def local_day_s(wall: float) -> float:
    lt = time.localtime(wall)
    return lt.tm_hour * 3600.0 + lt.tm_min * 60.0 + lt.tm_sec


class AlertTap(RoomTap):
    name = "alerts"

    def __init__(self, settings: AlertSettings, gateway: Any, wall=time.time) -> None:
        self.core = Alerts(settings)
        self.gateway = gateway
        self.wall = wall
        self._shown: dict | None = None

    def start(self, gateway: Any) -> None:
        self.gateway = gateway

    def decision(self, log: Any, now: float) -> None:
        f = log.fields
        if log.event == "bed":
            self.core.bed_event(f.get("name", ""), now)
        elif log.event == "nightstand_event" and f.get("what") == "BOARD_FAULT":
            self.core.fault(f"the nightstand board reports a fault ({f.get('cause')}, value "
                            f"{f.get('value')})", now)  # fmt: skip
        else:
            return
        self._emit(now)

    def bed_sample(self, t: float, kg: Any, now: float) -> None:
        self.core.bed_sample(kg, now)

    def perceived(self, t: float, robot: tuple | None, blocked: Any, person: tuple | None,
                  now: float) -> None:  # fmt: skip
        if robot is not None:
            self.core.robot_seen(robot[0], robot[1], now)

    def status(self, sections: dict[str, dict], now: float) -> None:
        m = sections.get("mission", {})
        if "state" in m:
            self.core.mission(m["state"], m.get("why", ""), now)
        self.core.tick(now, local_day_s(self.wall()))
        self._emit(now)
        active = self.core.active()
        shown = {"active": ", ".join(active) or "none"}
        shown.update({name: a.reason for name, a in active.items()})
        if shown != self._shown:  # on `nightstand room status`, beside the core's sections
            self._shown = shown
            svc = getattr(self.gateway, "svc", None)
            if svc is not None:
                svc.status.section("alerts", shown)

    def active(self) -> dict[str, AlertRaised]:
        return self.core.active()

    def _emit(self, now: float) -> None:
        for ev in self.core.events():
            if isinstance(ev, AlertRaised):
                log = Log("alert", ev.reason, {"alert": ev.name, "title": ALERT_TITLES[ev.name],
                                               "for_s": round(now - ev.since, 1), **ev.fields},
                          logging.WARNING)  # fmt: skip
            elif isinstance(ev, AlertCleared):
                fields = {"alert": ev.name, "title": ALERT_TITLES[ev.name],
                          "lasted_s": round(ev.lasted_s, 1)}  # fmt: skip
                log = Log("alert_cleared", ev.reason, fields)
            else:
                continue
            gw = self.gateway
            gw.log.log(log.level, log.event, extra={"event": log.event, "reason": log.reason,
                                                    "fields": log.fields})  # fmt: skip
            gw.taps.call("decision", log, now)


def make_tap(settings: AlertSettings, gateway: Any) -> AlertTap:
    return AlertTap(settings, gateway)

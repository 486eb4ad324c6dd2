"""The MQTT bridge's cost on the room gateway's loop, and how soon a change reaches the care home.

A real Mosquitto (bench/mqtt_rig.py), the bridge (host/room/mqtt.py) and the alerts tap
(host/room/alert_tap.py) behind the gateway's own tap dispatch (host/room/taps.py Taps), with a
stand-in for the rest of the gateway.  The room's state changes on every tick, so every call
publishes: the worst case.  Figures, each next to a baseline from the same run:
- what the two taps cost per tick on the loop, against the same state built and serialised with
  nothing published (so a busy machine's preemptions show in both), a tap that does nothing
  (the dispatch floor) and the 50 ms tick;
- a change on the loop -> the care home's subscriber (the changes that went out: at most one per
  STATE_MIN_INTERVAL_S), against a bare paho publish -> the same subscriber, same broker.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from bench.mqtt_rig import USERS, Broker, Client, StandIn

N = 200  # ticks, at the gateway's rate
TICK_MS = 50.0
BARE_PACE_S = 0.01


def _sections(i: int) -> dict:
    return {
        "mission": {"state": "TO_BEDSIDE", "why": f"change {i}", "target": "bedside"},
        "bed": {"pose": "sitting", "in_bed": True, "side": "left"},
        "devices": {"xbee_room": {"connected": True, "state": "READY", "reason": ""},
                    "bedsense": {"connected": True, "state": "READY", "reason": ""}},
    }  # fmt: skip


def _wait(cond, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise RuntimeError(f"bench mqtt: timed out waiting for {what}")
        time.sleep(0.005)


def _ms(xs: list[float]) -> str:
    v = sorted(xs)
    return (f"median {statistics.median(v) * 1e3:.2f} ms, p99 {v[int(len(v) * 0.99)] * 1e3:.2f} "
            f"ms, worst {v[-1] * 1e3:.2f} ms")  # fmt: skip


def main() -> None:
    from host.config import loads
    from host.room import alert_tap
    from host.room.gateway import SWITCH_INTERVAL_S
    from host.room.mqtt import STATE_MIN_INTERVAL_S, MqttTap, read_settings, room_state
    from host.room.taps import RoomTap, Taps

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        broker = Broker(folder)
        broker.start()
        pw = folder / "mqtt.pass"
        pw.write_text(USERS["room-a"] + "\n")
        os.chmod(pw, 0o600)
        cfg = loads(f'[alerts]\n[mqtt]\nhost = "127.0.0.1"\nport = {broker.port}\nroom = "a"\n'
                    'username = "room-a"\npassword_file = "mqtt.pass"\n',
                    str(folder / "room.toml"), str(folder))  # fmt: skip
        sys.setswitchinterval(SWITCH_INTERVAL_S)  # as `nightstand room run` has it
        gw = StandIn()
        bridge = MqttTap(read_settings(cfg.section("mqtt")), gw)
        alerts = alert_tap.make_tap(alert_tap.read_settings(cfg.section("alerts")), gw)
        gw.taps = Taps([alerts, bridge], gw.log, time.monotonic)
        floor = Taps([RoomTap()], gw.log, time.monotonic)
        carer = Client(broker.port, "carer", USERS["carer"])
        bare = Client(broker.port, "room-a", USERS["room-a"])
        try:
            gw.taps.call("start", gw)
            _wait(lambda: bridge.connected, 10, "the bridge's connection")
            carer.subscribe("nightstand/a/state")
            carer.subscribe("nightstand/a/bare")
            gw.taps.call("status", _sections(-1), time.monotonic())
            _wait(lambda: carer.got("nightstand/a/state"), 10, "the first state")
            costs, floors, cpu, sent = [], [], [], {}
            for i in range(N):
                s = _sections(i)
                t0 = time.perf_counter()
                floor.call("status", s, time.monotonic())
                t1 = time.perf_counter()
                sent[f"change {i}"] = time.monotonic()
                gw.taps.call("status", s, time.monotonic())
                t2 = time.perf_counter()
                json.dumps(room_state(_sections(-i), {}, {}), sort_keys=True)  # the same work ...
                alerts.core.tick(time.monotonic(), 0.0)  # ... with nothing published
                cpu.append(time.perf_counter() - t2)
                costs.append(t2 - t1)
                floors.append(t1 - t0)
                time.sleep(TICK_MS / 1e3)
            last = f"change {N - 1}"
            for _ in range(5):  # the last change goes out once the minimum interval is over
                gw.taps.call("status", _sections(N - 1), time.monotonic())
                time.sleep(0.1)
            bare_sent = {}
            for i in range(N):
                bare_sent[f"bare {i}"] = time.monotonic()
                bare.c.publish("nightstand/a/bare", json.dumps({"mission_why": f"bare {i}"}), qos=0)
                time.sleep(BARE_PACE_S)

            def arrivals(topic: str) -> dict[str, float]:
                return {json.loads(p)["mission_why"]: t for _, p, _, t in carer.got(topic)}

            _wait(lambda: last in arrivals("nightstand/a/state"), 20, "the last change")
            _wait(lambda: len(arrivals("nightstand/a/bare")) == N, 20, "every bare publish")
            got, got_bare = arrivals("nightstand/a/state"), arrivals("nightstand/a/bare")
            lat = [got[k] - sent[k] for k in got if k in sent]  # the changes that went out
            lat_bare = [got_bare[k] - t for k, t in bare_sent.items()]
        finally:
            carer.close()
            bare.close()
            gw.taps.close()
            broker.stop()
    print(f"taps on the loop per tick ([mqtt] + [alerts], the state changing every tick, {N} "
          f"ticks): {_us(costs)}; worst = {max(costs) * 1e3 / TICK_MS * 100:.2f} % of the "
          f"{TICK_MS:.0f} ms tick")  # fmt: skip
    print(f"  baseline, the same state built with nothing published: {_us(cpu)}")
    print(f"  baseline, a tap that does nothing: {_us(floors)}")
    print(f"a change on the loop -> the care home's subscriber ({len(lat)} of {N} went out, at "
          f"most one per {STATE_MIN_INTERVAL_S:g} s): {_ms(lat)}")  # fmt: skip
    print(f"  baseline, a bare paho publish -> the same subscriber: {_ms(lat_bare)}")
    report(costs, cpu, floors, lat, lat_bare)


def _stats(xs: list[float], scale: float) -> dict[str, float]:
    v = sorted(xs)
    return {"median": statistics.median(v) * scale, "p99": v[int(len(v) * 0.99)] * scale,
            "worst": v[-1] * scale}  # fmt: skip


def report(costs: list[float], cpu: list[float], floors: list[float], lat: list[float],
           lat_bare: list[float]) -> None:  # fmt: skip
    """The figures to bench/results.json: the taps' cost per tick beside the same state built
    with nothing published, a tap that does nothing and the tick; the latency beside a bare
    publish through the same broker."""
    from bench import results

    tb = {f"nothing_published_{k}_us": v for k, v in _stats(cpu, 1e6).items()}
    tb |= {f"empty_tap_{k}_us": v for k, v in _stats(floors, 1e6).items()}
    tb["tick_ms"] = TICK_MS
    for k, v in _stats(costs, 1e6).items():
        results.figure(f"mqtt.tick_{k}_us", v, "us", tb, "[mqtt] + [alerts] taps per tick")
    for k, v in _stats(cpu, 1e6).items():
        results.figure(f"mqtt.nothing_published_{k}_us", v, "us", tb)
    for k, v in _stats(floors, 1e6).items():
        results.figure(f"mqtt.empty_tap_{k}_us", v, "us", tb)
    results.figure("mqtt.tick_worst_pct", max(costs) * 1e3 / TICK_MS * 100, "%", tb)
    lb = {f"bare_{k}_ms": v for k, v in _stats(lat_bare, 1e3).items()}
    for k, v in _stats(lat, 1e3).items():
        results.figure(f"mqtt.change_{k}_ms", v, "ms", lb, "a change -> the care home")
    for k, v in _stats(lat_bare, 1e3).items():
        results.figure(f"mqtt.bare_{k}_ms", v, "ms", lb, "a bare paho publish")


def _us(xs: list[float]) -> str:
    v = sorted(xs)
    return (f"median {statistics.median(v) * 1e6:.0f} us, p99 {v[int(len(v) * 0.99)] * 1e6:.0f} "
            f"us, worst {v[-1] * 1e6:.0f} us")  # fmt: skip


if __name__ == "__main__":
    main()

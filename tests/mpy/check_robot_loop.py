"""The robot side's loop on a real serial device, under `micropython` (or CPython), for the tests.

    micropython tests/mpy/check_robot_loop.py robot.json

Composes what the robot gateway's main loop stands on: SerialPort (host/robot/mpy_port.py) on the
base's device path from robot.json, read by the gateway's own reader (host/gateway/settings.py,
the robot's options as host/robot/options.py defines them; dropped from memory once read, as
host/robot/mpy_main.py does), BaseSession, PoseFusion, PathFollower, SafetySupervisor and
SpeedGovernor.  The room is played by the test on stdin, one line per message (the radio's
stand-in: every line counts as a frame heard from the room):
  radio                       a heartbeat
  fix AGE X Y TH              a pose fix of an image taken AGE s ago (world frame)
  person AGE X Y              the person seen AGE s ago
  path GOAL_TH X0 Y0 X1 Y1 .. a path to follow (GOAL_TH "none" for no final heading)
  go | stop | quit
stdout: one JSON object per line: {"ev": ...} on every state change and stop (the follower's from
its FollowerChanged events), {"st": ...} every 0.1 s (time, supervisor state and reason, follower
state, pose, command, speed limit, port), and ["mem", ...] with the heap figures at the end under
MicroPython.  Exits 0 after "quit" (the base
stopped and closed), 3 on a config error (its one line on stdout).
"""

import gc
import json
import math
import select
import sys
import time

from host.robot import safety as S
from host.robot.base import BaseSession, Connected, Lost, Odometry
from host.robot.follower import PathFollower
from host.robot.mpy_port import SerialPort
from host.robot.odometry import PoseFusion

MPY = sys.implementation.name == "micropython"

if MPY:
    _T0 = time.ticks_us()

    def clock():
        return time.ticks_diff(time.ticks_us(), _T0) / 1e6
else:
    _T0 = time.monotonic()

    def clock():
        return time.monotonic() - _T0


def out(obj):
    sys.stdout.write(json.dumps(obj))
    sys.stdout.write("\n")


def load(path):
    """(pioneer device, [base], [safety]) from robot.json; the reader is then dropped."""
    from host.config import ConfigError
    from host.gateway.settings import load_gateway_config

    try:
        s = load_gateway_config(path, "robot")
    except ConfigError as e:
        out({"config_error": e.reason})
        sys.exit(3)
    got = (s.devices.pioneer, s.base.as_dict(), s.safety.as_dict())
    for name in ("host.gateway.settings", "host.gateway", "host.config", "host.robot.options"):
        sys.modules.pop(name, None)
    gc.collect()
    return got


def main():
    device, b, sf = load(sys.argv[1])
    port = SerialPort(device, b["baud"], 0.2, 1.0)  # the main loop's backoff
    max_v = b["max_speed_mps"]
    session = BaseSession(
        max_v_mm_s=int(max_v * 1000),
        max_w_deg_s=b["max_turn_dps"],
        decel_mm_s2=int(b["stop_decel_mps2"] * 1000),
        turn_accel_deg_s2=int(b["turn_accel_dps2"]),
    )
    fusion = PoseFusion()
    follower = PathFollower(max_v=max_v, max_w=math.radians(b["max_turn_dps"]))
    sup = S.SafetySupervisor(sf["radio_timeout_s"], sf["fix_max_age_s"])
    gov = S.SpeedGovernor(
        max_speed=max_v,
        near_speed=sf["near_speed_mps"],
        near_m=sf["near_person_m"],
        ramp_m=sf["ramp_m"],
        person_max_age_s=sf["person_max_age_s"],
        bedside=sf["bedside"],
    )
    stdin = select.poll()
    stdin.register(sys.stdin, select.POLLIN)
    next_status = 0.0
    last = None
    running = True
    peak = 0

    def stop_now(why, now):
        session.halt()
        follower.pause()
        out({"ev": "stop", "t": now, "why": why})

    sup.handle(S.Connecting(clock()))
    while running:
        now = clock()
        if port.maintain(now):
            # A new port is a new connection: stopped before it, as before any (re)connect.
            why = sup.handle(S.Connecting(now))
            if why:
                stop_now(why, now)
            out({"ev": "port_open", "t": now, "opens": port.opens})
        n = port.readinto(10, now)
        now = clock()
        if n:
            session.feed(memoryview(port.buffer)[:n], now)
        for info in session.events():
            if isinstance(info, Odometry):
                fusion.add_odometry(info.t, info.x_mm / 1000.0, info.y_mm / 1000.0, info.theta)
            elif isinstance(info, Connected):
                sup.handle(S.Connected(now))
                out({"ev": "connected", "t": now})
            elif isinstance(info, Lost):
                why = sup.handle(S.Connecting(now))
                if why:
                    stop_now(why, now)
                out({"ev": "lost", "t": now})
        while stdin.poll(0):
            line = sys.stdin.readline()
            if not line:
                running = False
                break
            words = line.split()
            if not words:
                continue
            cmd = words[0]
            why = sup.handle(S.RadioHeard(now))
            if cmd == "fix":
                age, x, y, th = [float(w) for w in words[1:5]]
                t = now - age
                result = fusion.add_fix(t, x, y, th, 0.8)
                if result in ("accepted", "initialised", "reinitialised"):
                    why = sup.handle(S.PoseFix(now, t)) or why
            elif cmd == "person":
                age, x, y = [float(w) for w in words[1:4]]
                gov.set_person(x, y, now - age)
            elif cmd == "path":
                th = None if words[1] == "none" else float(words[1])
                xs = [float(w) for w in words[2:]]
                follower.set_path([(xs[i], xs[i + 1]) for i in range(0, len(xs), 2)], th)
            elif cmd == "go":
                why = sup.handle(S.Go(now)) or why
            elif cmd == "stop":
                why = sup.handle(S.Stop(now)) or why
            elif cmd == "quit":
                running = False
            if why:
                stop_now(why, now)
        if not running:
            break
        why = sup.handle(S.Tick(now))
        if why:
            stop_now(why, now)
        pose = fusion.pose
        v, w = follower.update(now, pose, fusion.pose_time, fusion.fix_time)
        limit = gov.limit(now, pose[0] if pose else None, pose[1] if pose else None)
        if sup.may_drive:
            if abs(v) > limit:  # keep the arc: scale both
                k = limit / abs(v)
                v *= k
                w *= k
            session.set_velocity(v * 1000.0, math.degrees(w))
        else:
            session.stop()
        data = session.poll(now)
        if data:
            port.write(data, 200, now)
        for ev in follower.events():  # FollowerChanged, the follower's only event
            out({"ev": "follower", "t": now, "old": ev.old, "fol": ev.new, "why": ev.reason})
        state = (sup.state_name, sup.reason)
        if state != last:
            last = state
            out({"ev": "state", "t": now, "sup": state[0], "why": state[1]})
        if now >= next_status:
            next_status = now + 0.1
            cmd_v = session.velocity
            out({"st": now, "sup": sup.state_name, "why": sup.reason, "fol": follower.state,
                 "pose": pose, "v": cmd_v[0], "w": cmd_v[1], "limit": limit,
                 "lim_why": gov.reason, "port": port.connected, "base": session.state,
                 "err": port.last_error})  # fmt: skip
            if MPY:
                gc.collect()
                used = gc.mem_alloc()
                if used > peak:
                    peak = used
    now = clock()
    why = sup.handle(S.Shutdown(now, "quit"))
    out({"ev": "stop", "t": now, "why": why})
    port.write(session.close(now), 500, now)
    port.close()
    if MPY:
        gc.collect()
        out(["mem", {"peak_after_gc": peak, "heap_used": gc.mem_alloc(), "free": gc.mem_free()}])


main()

"""The robot core's deterministic scenarios; prints one JSON line per record: [section, record].

Run by tests/test_robot_micropython.py under both `micropython` (in a 256 KB heap, from the .mpy
build) and CPython: the two outputs must agree (floats to 1e-9 relative).  Each record is printed
as soon as it is made, so the check's own bookkeeping does not grow with the run and the heap
measured is the robot core's.  Usage: micropython tests/mpy/check_robot.py
Scenarios: a scripted P2OS session (bytes out, events, odometry across the 15-bit and 0..4095
wraps, keep-alive, silence, halt, close), pose fusion with delayed fixes and an outlier, a closed
loop of the follower + fusion on a simple unicycle with drifting odometry, the safety supervisor
and the speed governor.  The last line is ["mem", {...}] under MicroPython (peak heap figures).
"""

import gc
import json
import math
import sys
from binascii import hexlify

from host.robot import safety as S
from host.robot.base import BaseSession, Connected, HandshakeTimeout, Lost, Odometry
from host.robot.follower import PathFollower
from host.robot.odometry import PoseFusion
from protocol.wire import p2os

MPY = sys.implementation.name == "micropython"


def emit(section, record):
    print(json.dumps([section, record]))


def hexs(b):
    return hexlify(b).decode()


def sip(x, y, th, lvel=0, rvel=0, rotvel=0, flags=1):
    return p2os.encode_sip(
        {
            "type": p2os.SIP_MOVING if lvel or rvel else p2os.SIP_STOPPED,
            "xpos": x & 0x7FFF,
            "ypos": y & 0x7FFF,
            "thpos": th % 4096,
            "lvel": lvel,
            "rvel": rvel,
            "battery": 130,
            "flags": flags,
            "battery_x10": 129,
            "rotvel": rotvel,
        }
    )


def ev(session):
    out = []
    for e in session.events():
        if isinstance(e, Odometry):
            out.append(["odometry", e.as_dict()])
        elif isinstance(e, Connected):
            out.append(["connected", e.identity])
        elif isinstance(e, Lost):
            out.append(["lost", {"silent_s": e.silent_s}])
        elif isinstance(e, HandshakeTimeout):
            out.append(["handshake_timeout", {"step": e.step, "attempt": e.attempt}])
        else:
            out.append([type(e).__name__, {}])
    return out


def base_scenario():
    s = BaseSession(max_v_mm_s=300, max_w_deg_s=60)

    def step(t, data=None):
        if data is not None:
            s.feed(data, t)
        emit("base", [t, s.state, hexs(s.poll(t)), ev(s)])

    step(0.0)
    step(0.7)  # no echo: timeout, a new attempt
    step(0.75, p2os.sync0())
    step(0.8, p2os.sync1())
    step(0.85, p2os.encode_sync2_reply("Nightstand", "Pioneer", "p3at"))
    # Odometry crossing the 15-bit x wrap backwards, y forwards, theta across 4095 -> 0.
    x, y, th = 5, 32760, 4090
    t = 0.9
    for _ in range(8):
        step(t, sip(x, y, th, 100, 140, 50))
        x -= 3
        y += 4
        th += 3
        t += 0.1
    s.set_velocity(1000, -12.6)  # clamped to 300 mm/s
    step(t, sip(x, y, th))
    s.set_velocity(120.4, -12.6)  # only VEL changes after rounding
    step(t + 0.05, sip(x, y, th))
    for k in range(1, 8):  # keep-alive: the setpoint again after 0.5 s of nothing sent
        step(t + 0.05 + 0.1 * k, sip(x, y, th))
    t += 0.8
    s.set_velocity(0, 0)
    for k in range(30):  # zero repeated for confirm_s, then PULSEs
        step(t + 0.1 * k, sip(x, y, th))
    t += 3.0
    s.set_velocity(200, 10)
    step(t, sip(x, y, th))
    s.halt()  # STOP, then VEL 0 / RVEL 0
    step(t + 0.05, sip(x, y, th))
    step(t + 0.6)  # silent for 0.55 s: lost, a new attempt
    s.halt()  # not ready: nothing queued
    step(t + 0.65)
    emit("base", ["close", hexs(s.close(t + 1.3)), s.state])


def fusion_scenario():
    f = PoseFusion()
    # The robot drives 0.3 m/s along a quarter-circle-ish arc; odometry reads 5 % long and
    # turns 3 % short.  Fixes of the truth arrive 0.2 s late, one of them 1 m off.
    dt = 0.1
    tx = ty = tth = 0.0
    ox = oy = oth = 0.0
    wx, wy, wth = 2.0, 1.0, 0.5  # where odometry's origin is in the world
    pending = []
    for k in range(60):
        t = k * dt
        v, w = 0.3, 0.25
        tx += v * dt * math.cos(tth + w * dt / 2)
        ty += v * dt * math.sin(tth + w * dt / 2)
        tth += w * dt
        ox += 1.05 * v * dt * math.cos(oth + 0.97 * w * dt / 2)
        oy += 1.05 * v * dt * math.sin(oth + 0.97 * w * dt / 2)
        oth += 0.97 * w * dt
        f.add_odometry(t, ox, oy, oth)
        c, s = math.cos(wth), math.sin(wth)
        truth = (wx + c * tx - s * ty, wy + s * tx + c * ty, wth + tth)
        if k % 2 == 0:
            fx, fy = truth[0], truth[1]
            if k == 30:
                fx += 1.0
            pending.append((t + 0.2, (t, fx, fy, truth[2], 0.9 if k % 4 else 0.5)))
        while pending and pending[0][0] <= t + 1e-9:
            fix = pending.pop(0)[1]
            result = f.add_fix(fix[0], fix[1], fix[2], fix[3], fix[4])
            emit("fusion", [t, result, f.pose, f.fix_age(t), list(truth)])
    emit("fusion", ["stats", f.stats.as_dict()])


def follower_scenario():
    fol = PathFollower(max_v=0.3, max_w=1.0, max_fix_age_s=1.0)
    fus = PoseFusion()
    path = [(0.0, 0.0), (1.0, 0.0), (1.0, 0.8)]
    fol.set_path(path, goal_heading=math.pi)
    x, y, th = 0.0, 0.0, 0.3  # true pose; odometry starts at 0 with its own errors
    ox = oy = oth = 0.0
    v = w = 0.0
    dt = 0.1
    lcg = [12345]

    def noise():  # the same pseudo-random numbers on both interpreters
        lcg[0] = (lcg[0] * 1103515245 + 12345) % 2147483648
        return lcg[0] / 2147483648.0 - 0.5

    for k in range(400):
        t = k * dt
        # The base follows the command at once (the test of the lag is the closed loop).
        x += v * dt * math.cos(th + w * dt / 2)
        y += v * dt * math.sin(th + w * dt / 2)
        th += w * dt
        ox += 1.03 * v * dt * math.cos(oth + 1.04 * w * dt / 2)
        oy += 1.03 * v * dt * math.sin(oth + 1.04 * w * dt / 2)
        oth += 1.04 * w * dt
        fus.add_odometry(t, ox, oy, oth)
        if k % 2 == 0 and k < 300:
            fus.add_fix(t, x + 0.01 * noise(), y + 0.01 * noise(), th + 0.02 * noise(), 0.8)
        v, w = fol.update(t, fus.pose, fus.pose_time, fus.fix_time)
        if k % 10 == 0 or fol.state in ("arrived", "holding"):
            emit("follower", [t, fol.state, fol.reason, v, w, x, y, th])
        if fol.state in ("arrived", "holding"):
            break


def supervisor_scenario():
    """Every state x every event, then a scripted drive with each stop rule in turn."""
    kinds = (
        ("tick", lambda t: S.Tick(t)),
        ("radio", lambda t: S.RadioHeard(t)),
        ("fix", lambda t: S.PoseFix(t, t - 0.1)),
        ("go", lambda t: S.Go(t)),
        ("stop", lambda t: S.Stop(t)),
        ("connecting", lambda t: S.Connecting(t)),
        ("connected", lambda t: S.Connected(t)),
        ("shutdown", lambda t: S.Shutdown(t, "sigterm")),
    )
    # Reach each state from scratch, then apply each event once (a fresh radio and fix, or stale).
    setups = (
        ("init", ()),
        ("connecting", ("connecting",)),
        ("stopped", ("connected",)),
        ("holding", ("connected", "go")),
        ("driving", ("connected", "radio", "fix", "go")),
        ("shutdown", ("connected", "shutdown")),
    )
    table = dict(kinds)
    for name, steps in setups:
        for kind, make in kinds:
            for late in (0.0, 0.6, 1.2):  # the event comes 0, 0.6 or 1.2 s after the setup
                sup = S.SafetySupervisor()
                t = 10.0
                for st in steps:
                    sup.handle(table[st](t))
                    t += 0.01
                assert sup.state_name == name, (name, sup.state_name)
                why = sup.handle(make(t + late))
                emit("supervisor", [name, kind, late, sup.state_name, why, sup.reason])
    # A drive: radio every 0.1 s, fixes every 0.2 s, then a radio cut, a stale camera, STOP.
    sup = S.SafetySupervisor(radio_timeout_s=0.4, fix_max_age_s=1.0)
    sup.handle(S.Connecting(0.0))
    sup.handle(S.Connected(0.5))
    sup.handle(S.Go(0.6))
    t = 0.6
    for k in range(80):
        t = 0.6 + 0.05 * k
        radio_up = not (1.5 <= t < 2.5)
        camera_up = t < 3.0
        evs = [S.Tick(t)]
        if radio_up and k % 2 == 0:
            evs.append(S.RadioHeard(t))
        if camera_up and k % 4 == 0:
            evs.append(S.PoseFix(t, t - 0.15))
        for e in evs:
            why = sup.handle(e)
            if why is not None or k % 5 == 0:
                emit("supervisor", [t, e.__class__.__name__, sup.state_name, why, sup.reason,
                                    sup.next_deadline()])  # fmt: skip
    emit("supervisor", ["stop", sup.handle(S.Stop(t + 0.1, "nunchuck")), sup.state_name])
    emit("supervisor", ["go_ok", sup.handle(S.Go(t + 0.2)), sup.state_name, sup.reason])
    bads = (
        lambda: S.Tick(float("nan")),
        lambda: sup.handle(S.Tick(0.0)),
        lambda: sup.handle("go"),
        lambda: S.SafetySupervisor(radio_timeout_s=0),
    )
    for bad in bads:
        try:
            bad()
            emit("supervisor", ["no_error"])
        except S.SafetyError as e:
            emit("supervisor", ["error", e.reason, str(e)])


def governor_scenario():
    gov = S.SpeedGovernor(max_speed=0.6, bedside=(3.0, 1.0, 5.0, 2.0))
    for k in range(0, 31):  # the robot at 0 .. 3 m from a person seen just now
        gov.set_person(0.0, 0.0, 1.0)
        d = 0.1 * k
        emit("governor", ["seen", d, gov.limit(1.2, d, 0.0), gov.reason])
    for kind in ("unknown", "stale"):
        if kind == "unknown":
            gov.forget_person()
        else:
            gov.set_person(0.0, 0.0, 1.0)  # seen at t=1, asked at t=9: stale
        for k in range(0, 41):
            x = 0.1 * k  # approaching the bedside (x 3..5) from the left, then inside it
            emit("governor", [kind, x, gov.limit(9.0, x, 1.5), gov.reason])
    gov.set_person(float("nan"), 0.0, 1.0)
    emit("governor", ["nan", gov.limit(1.0, 10.0, 10.0), gov.reason])
    emit("governor", ["no_robot", gov.limit(1.0, None, 0.0), gov.reason])
    bare = S.SpeedGovernor(max_speed=1.0)
    emit("governor", ["no_bedside", bare.limit(1.0, 50.0, 50.0), bare.reason])
    try:
        S.SpeedGovernor(max_speed=0.2)
    except S.SafetyError as e:
        emit("governor", ["error", e.reason, str(e)])


def main():
    if MPY:
        import micropython

    gc.collect()
    for fn in (base_scenario, fusion_scenario, follower_scenario, supervisor_scenario,
               governor_scenario):  # fmt: skip
        fn()
        gc.collect()
    if MPY:
        emit("mem", {"heap_used": gc.mem_alloc(), "heap_free": gc.mem_free()})
        micropython.mem_info()  # to stdout: the peak is in the line "mem: ... peak=N"


main()

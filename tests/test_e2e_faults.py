"""The faults a home will see, on the three real processes (`nightstand sim`, `nightstand room
run`, `nightstand robot run`, installed as `make demo` installs them: tests/e2e.py), each held
against the emulated home's ground truth (`GET /truth`: the base's true wheel speed and setpoint,
its watchdog, where it is) and what the gateways' status files count.

Two nights, each carrying several faults that do not hide one another:
- a rough night: 10 % radio loss per attempt and 10 % of frames lost whatever the retries (a
  fade), and 1e-3 byte corruption on every serial link from start to end, the bed board
  unplugged for 5 s while the person sleeps, replayed and forged radio frames injected at both
  gateways while the nightstand waits at the bedside.  The mission completes,
  nothing false happens (no bed event, no door or tray event, no motion the room did not ask
  for), and every injected frame that reaches a gateway is refused and counted (a few are lost to
  the corrupted serial line on the way, as a real cable would lose them);
- a night of cuts and kills, all mid-drive: the radio cut for 3 s, the room gateway killed and
  restarted, the robot gateway sent SIGTERM and restarted, then both SIGKILLed and restarted.  Each
  time the base stops within its bound, and after each restart the old traffic replayed at the
  new process is refused and the mission goes on from where the robot is, to the end.
"""

from __future__ import annotations

import math
import signal
import time
from pathlib import Path

import pytest
from e2e import Installed, Night, at, data_frames, dist, install_once

CUT_S = 3.0
# The radio cut and the room gateway killed: the base told to stop within 0.5 s (issue 11), by
# the robot's radio_timeout_s (0.4 s) after the last frame, a control step and the truth's
# polling (0.37-0.54 s with the 0.5 s timeout it had, on a loaded machine)
SILENCE_STOP_S = 0.5
SIGTERM_STOP_S = 0.2
WATCHDOG_S = 2.0  # P2OS's own
DECEL = 0.6  # [base] stop_decel_mps2: standstill follows v / DECEL after the stop
# A trip's end from its goal (truth): the README's 1-8 cm with room for a busier machine (three
# rough nights at a load of 7-10 on 2 cores: 1.6-4.4 cm), not the 15 cm that counts as arrived.
ARRIVED_M = 0.12
TRIP_S = 60.0  # one trip, generously (about 16 s at the speeds used)
REPLAY_MAX = 120  # frames put back on the air per direction (a sniffer's few seconds)
FORGED = 4
LOCKOUT_S = 1.0  # issue 10: no lockout longer than the session handshake


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Installed:
    return install_once(tmp_path_factory.mktemp("e2e-install"))


@pytest.fixture
def night(installed: Installed, tmp_path: Path):
    n = Night(installed, tmp_path)
    try:
        yield n.start()
    finally:
        n.end()


def door(night: Night, what: str) -> None:
    """A hand held at the nightstand's IR sensor, until the robot gateway reports the door."""
    n = len([e for e in night.all_events("robot", "nightstand") if e["field_event"] == what])
    night.post("/nightstand", {"do": "hand_near", "duration": 1.0})
    night.wait(lambda: len([e for e in night.all_events("robot", "nightstand")
                            if e["field_event"] == what]) > n, 10, what)  # fmt: skip
    time.sleep(1.2)  # the hand taken away again before the next touch


def base_stop(night: Night, held, t0: float, bound_s: float, what: str,
              slack_s: float = 0.0) -> tuple[float, float]:  # fmt: skip
    """The base told to stop within `bound_s` of t0 (truth: its setpoint), and at standstill by
    its true wheels within the braking that follows."""
    v0 = night.speed()
    told, still = night.stop_times(t0, bound_s + 3.0)
    print(f"{what} at {v0:.2f} m/s: the base told to stop after {told * 1000:.0f} ms (bound "
          f"{bound_s * 1000:.0f} ms), at standstill after {still:.2f} s (truth)")  # fmt: skip
    held(f"e2e {what}: the base told to stop", told, "<=", bound_s + slack_s, "s")
    held(f"e2e {what}: the base at standstill", still, "<=", told + v0 / DECEL + 0.5, "s")
    return told, still


def refused(c: dict) -> int:
    return c["replayed"] + c["stale_session"] + c["expired"] + c["forged"]


def replay_old(night: Night, frames: list[dict], what: str) -> None:
    """The traffic captured before a restart, put back on the air at both gateways: none of it
    accepted (each refusal counted: `status --json`), and the base does not move for it."""
    old = data_frames(frames)[-REPLAY_MAX:]
    # A gateway just restarted may not read its radio yet (its start-up warms the planner up):
    # frames sent before it does are dropped unread and counted nowhere.  Replay once each side
    # has taken a frame of the new traffic.
    for side in ("room", "robot"):
        night.wait(lambda s=side: night.radio_counters(s)["accepted"] > 0, 20,
                   f"the {side} gateway reading its radio ({what})")  # fmt: skip
    before = {s: night.radio_counters(s) for s in ("room", "robot")}
    x0, parked = night.truth()["robot"], night.mission().startswith("AT_")
    sent = {"robot": night.replay(old, "xbee_room", True),
            "room": night.replay(old, "xbee_robot", False)}  # fmt: skip
    assert sent["robot"] >= 3 and sent["room"] >= 3, (what, sent)
    time.sleep(1.2)  # two status periods
    for side in ("room", "robot"):
        after = night.status(side)["sections"]["radio"]
        print(f"{what}: {sent[side]} old frames replayed at the {side} gateway: refused "
              f"{refused(after) - refused(before[side])} (replayed "
              f"{after['replayed'] - before[side]['replayed']}, stale session "
              f"{after['stale_session'] - before[side]['stale_session']})")  # fmt: skip
        assert refused(after) - refused(before[side]) >= sent[side], (what, side, after)
    x1 = night.truth()["robot"]
    # Parked before and after (a trip that ends during the replay drives legitimately).
    if parked and night.mission().startswith("AT_"):
        assert dist((x0["x"], x0["y"]), (x1["x"], x1["y"])) < 0.01, "moved for a replayed frame"


def lockout(night: Night, held, what: str, both: bool = False) -> float:
    """After a restart: from the new process's start to the first frame the other side took
    from it (the radio session's handshake: issue 10's goal is 1 s).  With `both` restarted,
    from the later of the two starts: neither can hear the other before both are up."""
    side = "robot" if what == "robot" else "room"
    started = at(night.events(side, "started")[0])
    if both:
        started = max(started, at(night.events("room", "started")[0]),
                      at(night.events("robot", "started")[0]))  # fmt: skip
    if side == "robot":  # the robot learns the room's radio from its first fresh frame
        heard = [at(e) for e in night.events("robot", "radio_peer")]
    else:  # the room's first word is a STOP: the robot carries it out once it is heard
        heard = [at(e) for e in night.events("robot", "safety_stop")
                 if e["reason"] == "HOST" and at(e) > started]  # fmt: skip
    assert heard, f"nothing heard from the restarted {side} gateway"
    print(f"the {side} gateway restarted: its first frame taken {heard[0] - started:.2f} s after "
          "it started (the handshake; goal 1 s)")  # fmt: skip
    held(f"e2e {side} restarted: its first frame taken", heard[0] - started, "<=", LOCKOUT_S, "s")
    return heard[0] - started


def arrived(night: Night, held, goal: tuple[float, float], what: str) -> float:
    r = night.truth()["robot"]
    err = dist((r["x"], r["y"]), goal)
    print(f"{what}: {err * 100:.1f} cm from the goal (truth)")
    held(f"e2e arrival {what}: from the goal (truth)", err, "<", ARRIVED_M, "m")
    return err


def still_between(night: Night, t0: float, t1: float, what: str) -> None:
    """The base did not move between two wall-clock times (truth): no motion nobody asked for."""
    pts = night.track_between(t0, t1)
    assert pts, f"no truth between the two times ({what})"
    moved = max(dist(pts[0][1:3], p[1:3]) for p in pts)
    turned = max(abs(math.remainder(p[3] - pts[0][3], math.tau)) for p in pts)
    fastest = max(pts, key=lambda p: p[4])
    assert moved < 0.01 and turned < math.radians(2) and fastest[4] < 0.05, (
        f"{what}: the base moved {moved:.3f} m and turned {math.degrees(turned):.1f} deg "
        f"(wheels at {fastest[4]:.3f} m/s, {fastest[0] - t0:.2f} s in) with no trip from the room"
    )


def accepted_paths(night: Night, run: int | None = None) -> list[dict]:
    """The robot gateway's "path accepted" records: of one run, or of all of them."""
    recs = night.all_events("robot", "path") if run is None else night.events("robot", "path")
    return [e for e in recs if e["reason"] == "accepted"]


def paths_were_the_rooms(night: Night) -> None:
    """Every path the robot took was one the room planned (none from corruption or replay)."""
    planned = {e["path_id"] for e in night.all_events("room") if e.get("event") in ("plan",
               "replan")}  # fmt: skip
    taken = {e["path_id"] for e in accepted_paths(night)}
    assert taken and taken <= planned, (sorted(taken), sorted(planned))


def rests_until_the_rooms_path(night: Night, since: float, what: str) -> None:
    """After a restart: the base stands until the robot gateway's first path of this run, then
    drives it."""
    night.wait(lambda: accepted_paths(night, run=night.runs["robot"]), 30, f"a path ({what})")
    first = accepted_paths(night, run=night.runs["robot"])[0]
    still_between(night, since, at(first), what)


@pytest.mark.timeout(330)  # the module's installation comes first (about 30 s)
def test_a_rough_night_succeeds_with_nothing_false(night: Night, held) -> None:
    sc = night.truth()
    base = (0.5, 0.5)
    assert dist((sc["robot"]["x"], sc["robot"]["y"]), base) < 0.05
    # 10 % of attempts lost (the radio's retries hide most) and 10 % of frames lost whatever
    # the retries (a fade outlasts them): the gateways see the losses, not only the radios.
    night.post("/radio", {"loss": 0.1, "fade": 0.1})
    night.post("/fault", {"device": "all", "corrupt": 1e-3})
    t_night = time.time()
    counted = {s: night.radio_counters(s) for s in ("room", "robot")}

    # The bed board unplugged for 5 s while the person sleeps.
    night.wait(lambda: any(e.get("name") == "lying" for e in night.all_events("room", "bed")),
               30, "the bed tracker: lying")  # fmt: skip
    ready = len([e for e in night.events("room", "board_state") if e["new"] == "READY"])
    t_unplug, t_unplug_m = time.time(), time.monotonic()
    night.post("/fault", {"device": "bedsense", "disconnect": 5.0})
    night.wait(lambda: not night.healthy("room"), 5, "the room: bed board gone")
    t_back = night.wait(
        lambda: (
            len([e for e in night.events("room", "board_state") if e["new"] == "READY"]) > ready
        ),
        20,
        "the bed board back",
    )
    night.wait(lambda: night.healthy("room"), 10, "the room healthy again")
    print(f"bed board unplugged for 5 s: its session READY again {t_back - t_unplug_m:.1f} s "
          "after the unplug")  # fmt: skip
    time.sleep(3.0)  # the tracker's window filled again
    t_sit = time.time()
    bed = [e for e in night.all_events("room", "bed") if t_unplug <= at(e) <= t_sit]
    assert {e["name"] for e in bed} <= {"in_bed", "lying"}, f"false bed events: {bed}"
    assert night.missions() == [], night.missions()
    still_between(night, t_night, t_sit, "before the sit-up")

    # The night goes on: the person sits up, the nightstand comes.
    night.post("/radio", {"capture": True})
    night.post("/person", {"do": "sit_up"})
    night.wait_mission("TO_BEDSIDE", 20)
    night.wait_mission("AT_BEDSIDE", TRIP_S)
    goal = [e for e in night.all_events("room", "plan") if e["target"].startswith("bedside")][-1]
    arrived(night, held, tuple(goal["goal"]), "at the bedside")

    # At the bedside: the trip's traffic replayed, and forged, at both gateways.
    time.sleep(1.0)  # the last of the arrival's braking
    t_wait = time.time()
    frames = data_frames(night.captured())[-REPLAY_MAX:]
    before = {s: night.radio_counters(s) for s in ("room", "robot")}
    paths_before = len(accepted_paths(night))
    sent = {"robot": night.replay(frames, "xbee_room", True),
            "room": night.replay(frames, "xbee_robot", False)}  # fmt: skip
    last = frames[-FORGED * 3 :]
    forged = {"robot": night.replay(last, "xbee_room", True, forge=True),
              "room": night.replay(last, "xbee_robot", False, forge=True)}  # fmt: skip

    def refused(side: str) -> dict:
        after = night.status(side)["sections"]["radio"]
        return {k: after[k] - before[side][k] for k in ("replayed", "forged", "accepted")}

    # The injected frames queue on the radios' serial links and the status files are written
    # every 0.5-1 s: wait (bounded) until the counters stop moving, not a fixed time.
    seen, quiet_since, end = None, time.monotonic(), time.monotonic() + 8.0
    while time.monotonic() < end and time.monotonic() - quiet_since < 2.0:
        time.sleep(0.25)
        now = {side: refused(side) for side in ("room", "robot")}
        if now != seen:
            seen, quiet_since = now, time.monotonic()
    for side in ("room", "robot"):
        d = refused(side)
        print(
            f"at the {side} gateway: {sent[side]} replayed and {forged[side]} forged frames "
            f"heard by its radio; counted replayed {d['replayed']}, forged {d['forged']}"
        )
        # Some are lost to the corrupted serial link on the way in (the XBee checksum): not all
        # reach the gateway, but those that do are refused, and what is refused is counted.
        held(f"e2e rough night: share of the replayed frames counted at the {side} gateway",
             d["replayed"] / sent[side], ">=", 0.8)  # fmt: skip
        assert d["forged"] >= max(1, forged[side] // 2), (side, d, forged)
    assert len(accepted_paths(night)) == paths_before, "a replayed path was taken"
    assert night.mission() == "AT_BEDSIDE"

    # The person opens the door, then closes it: the nightstand goes home.
    door(night, "DOOR_OPENED")
    t_close = time.time()
    door(night, "DOOR_CLOSED")
    still_between(night, t_wait, t_close, "at the bedside")
    night.wait_mission("TO_BASE", 10)
    night.wait_mission("AT_BASE", TRIP_S)
    arrived(night, held, base, "home")
    tr = night.truth()
    assert tr["collisions"] == 0

    # Nothing false: the doors are the two touches, no tray moved; paths only the room's.
    seen = [e["field_event"] for e in night.all_events("robot", "nightstand")]
    assert seen == ["DOOR_OPENED", "DOOR_CLOSED"], seen
    told = [e["what"] for e in night.all_events("room", "nightstand_event")]
    assert told == ["DOOR_OPENED", "DOOR_CLOSED"], told
    # The person sat up once and stayed sitting in bed: nothing else from the bed all night.
    bed = [e["name"] for e in night.all_events("room", "bed")]
    false = {"out_of_bed", "bed_exit_imminent", "lay_down", "sitting_up_cancelled"} & set(bed)
    assert not false and "sitting_up_started" in bed, bed
    paths_were_the_rooms(night)
    stats = night.ctl.get("/stats")
    ports = {name: stats[name]["port"] for name in ("bedsense", "nightstand", "pioneer")}
    ports.update({name: stats["radios"][name]["port"] for name in ("xbee_room", "xbee_robot")})
    corrupted = {name: p["corrupted"] for name, p in ports.items()}
    print(f"the night: bytes corrupted per serial link {corrupted}; mission {night.missions()}")
    assert all(n > 0 for n in corrupted.values()), corrupted
    for side in ("room", "robot"):  # what each gateway saw go missing (sequence gaps)
        now = night.radio_counters(side)
        lost = now["lost"] - counted[side]["lost"]
        got = now["accepted"] - counted[side]["accepted"]
        print(f"at the {side} gateway: {got} frames taken, {lost} lost on the way")
        held(f"e2e rough night: share of the frames lost on the way to the {side} gateway",
             lost / (lost + got), ">=", 0.08)  # fmt: skip


@pytest.mark.timeout(300)
def test_cuts_and_kills_mid_drive_stop_the_base_and_the_mission_resumes(night: Night, held) -> None:
    base = (0.5, 0.5)
    night.sit_up()
    night.post("/radio", {"capture": True})
    night.wait_mission("TO_BEDSIDE", 20)

    # The radio cut for 3 s mid-drive: stopped by the robot's silence rule, then on again.
    night.drive_until(0.25, 20)
    t0 = time.monotonic()
    night.post("/radio", {"cut_s": CUT_S})
    base_stop(night, held, t0, SILENCE_STOP_S, "radio cut")
    t_on = night.wait(lambda: night.speed() > 0.1, CUT_S + 10, "the trip resumed")
    assert t_on - t0 >= CUT_S - 0.1, "moving again while the radio was still cut"
    print(f"the trip resumed {t_on - t0 - CUT_S:.2f} s after the radio came back")
    held("e2e radio cut: the trip on again after the radio returns", t_on - t0 - CUT_S, "<=",
         1.2, "s")  # fmt: skip

    # The room gateway killed mid-drive: the robot hears nothing, and stops.
    night.drive_until(0.25, 20)
    night.post("/radio", {"capture": True})  # afresh: the traffic of this trip
    time.sleep(1.0)
    t0 = time.monotonic()
    night.signal("room", signal.SIGKILL)
    base_stop(night, held, t0, SILENCE_STOP_S, "room gateway killed")
    old = night.captured()
    t_dead = time.time()
    night.start_gateway("room")
    night.wait_healthy("room")
    night.wait(lambda: night.events("room", "started"), 10, "the room's start in its log")
    replay_old(night, old, "room restarted")
    lockout(night, held, "room")
    # The restarted room re-plans from where its camera sees the robot; until its first path
    # the base stands.
    night.wait_mission("AT_BEDSIDE", TRIP_S)
    first = [e for e in night.events("robot", "path") if e["reason"] == "accepted"
             and at(e) > t_dead]  # fmt: skip
    assert first, "no new path after the room's restart"
    still_between(night, t_dead + 1.0, at(first[0]), "between the room's kill and its new plan")
    goal = [e for e in night.all_events("room", "plan") if e["target"].startswith("bedside")][-1]
    arrived(night, held, tuple(goal["goal"]), "at the bedside after the room's restart")

    door(night, "DOOR_OPENED")
    door(night, "DOOR_CLOSED")
    night.wait_mission("TO_BASE", 10)

    # The robot gateway sent SIGTERM mid-drive: it stops the base itself, at once.
    night.drive_until(0.25, 20)
    night.post("/radio", {"capture": True})
    time.sleep(1.0)
    t0 = time.monotonic()
    night.signal("robot", signal.SIGTERM)
    base_stop(night, held, t0, SIGTERM_STOP_S, "robot gateway SIGTERM")
    assert night.wait_exit("robot") == 0
    assert night.events("robot", "base_stopped")
    old = night.captured()
    t_up = time.time()
    night.start_gateway("robot")
    night.wait_healthy("robot")
    replay_old(night, old, "robot restarted")
    lockout(night, held, "robot")
    rests_until_the_rooms_path(night, t_up, "the robot gateway restarted after SIGTERM")

    # ... and SIGKILL mid-drive, of both gateways at once: nothing of either runs; the base's
    # own watchdog stops it.  Both start again, and the old traffic is replayed at both.
    night.drive_until(0.25, TRIP_S)
    night.post("/radio", {"capture": True})
    time.sleep(1.0)
    trips = night.truth()["base"]["watchdog_trips"]
    t0 = time.monotonic()
    night.signal("robot", signal.SIGKILL)
    night.signal("room", signal.SIGKILL)
    t_dog, _ = night.first_truth(lambda tr: tr["base"]["watchdog_trips"] > trips, WATCHDOG_S + 2,
                                 "the P2OS watchdog")  # fmt: skip
    t_still, _ = night.first_truth(lambda tr: tr["base"]["speed"] < 0.005, 3, "standstill")
    print(
        f"robot gateway SIGKILL: the base's watchdog stopped it after {t_dog - t0:.2f} s "
        f"(its {WATCHDOG_S:g} s and the last keep-alive), standstill after {t_still - t0:.2f} s"
    )
    held("e2e both gateways SIGKILLed: the base's watchdog stops it", t_dog - t0, "<=",
         WATCHDOG_S + 0.3 + 0.5, "s")  # fmt: skip
    old = night.captured()
    t_up = time.time()
    night.start_gateway("room")
    night.start_gateway("robot")
    night.wait_healthy("room")
    night.wait_healthy("robot")
    night.wait(lambda: night.events("room", "started"), 10, "the room's start in its log")
    replay_old(night, old, "both restarted")
    rests_until_the_rooms_path(night, t_up, "both gateways restarted after SIGKILL")
    lockout(night, held, "robot", both=True)
    lockout(night, held, "room", both=True)
    night.wait_mission("AT_BASE", TRIP_S)
    arrived(night, held, base, "home after the robot's restarts")
    assert night.truth()["collisions"] == 0
    paths_were_the_rooms(night)
    print(f"mission {night.missions()}")

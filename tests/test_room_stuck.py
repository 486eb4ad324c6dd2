"""A robot at rest too near an obstacle, in the room core (sans-I/O, with the real planner).

The fault seen end to end once: both gateways SIGKILLed mid-drive, the base coasted to rest with
its centre 0.34 m from an obstacle (radius 0.35 + margin 0.05), and the restarted room gateway
refused every plan and went STOPPED -> TO_BASE -> STOPPED for ever.  Here: within the camera's
pose tolerance the robot first creeps out of the obstacle's way, then goes on; beyond it, or when
no plan leaves from there, the mission is held STUCK with a reason and an alert, and goes on by
itself once the camera sees the robot moved or the way cleared."""

from __future__ import annotations

import numpy as np
import pytest

from host.planning.dynamic import PathKeeper
from host.planning.grid import GridFrame
from host.radio.telemetry import FLAG_ARRIVED
from host.room.alerts import ROBOT_STUCK, Alerts
from host.room.app import ESCAPE_LEG_M, Log, PlanGoal, PlanUpdate, RoomCore, SendPath, escape_leg
from host.room.coordinator import STUCK_REASON, Coordinator
from host.room.gateway import PlanWorker
from host.room.service_point import ServicePoints
from tests.test_room_gateway_core import BASE, BED, CELL, LEFT, RIGHT, kinds, room

RESTORED = {"state": "TO_BASE", "target": "base", "side": "", "reason": "the person closed it"}
NEAR_BED = (2.33, 2.6)  # 0.33 m from the bed's side (x = 2.0 m): 2 cm inside the robot's body
IN_BED = (2.28, 2.6)  # 0.28 m: 7 cm inside, more than the 5 cm tolerance


def bed_gap(p) -> float:
    """The distance from a point to the bed of room() (x < 2.0 m, 1.8 m <= y < 3.4 m)."""
    dx = max(0.0, float(p[0]) - 2.0)
    dy = max(0.0, 1.8 - float(p[1]), float(p[1]) - 3.4)
    return float(np.hypot(dx, dy))


def worker(tolerance: float) -> PlanWorker:
    return PlanWorker(PathKeeper(GridFrame(CELL), 0.35, 0.05, pose_tolerance=tolerance))


def restarted(tolerance: float = 0.05) -> tuple[RoomCore, PlanWorker]:
    co = Coordinator(replan_s=2.0)
    c = RoomCore(ServicePoints(LEFT, RIGHT, BASE), co, BED, restored=dict(RESTORED),
                 escape_speed=0.05)  # fmt: skip
    c.start(0.0)
    c.drain()
    return c, worker(tolerance)


def see(c: RoomCore, now: float, xy: tuple[float, float], blocked=None) -> list:
    c.camera(now, (xy[0], xy[1], 0.0, 0.9), room() if blocked is None else blocked, None, now)
    return c.drain()


def run_plans(c: RoomCore, w: PlanWorker, out: list, now: float) -> list:
    """Carry out every plan job in `out` as the gateway's worker would; what followed."""
    more: list = []
    jobs = kinds(out, (PlanGoal, PlanUpdate))
    while jobs:
        c.plan_done(w.run(jobs.pop(0)), now)
        new = c.drain()
        jobs += kinds(new, (PlanGoal, PlanUpdate))  # a job its result started
        more += new
    return more


def drive_for(c: RoomCore, w: PlanWorker, xy, t0: float, t1: float, blocked=None) -> list:
    """The camera sees the robot at `xy` 10 times a second; plans are carried out at once."""
    seen: list = []
    t = t0
    while t < t1:
        out = see(c, t, xy, blocked)
        c.tick(t)
        out += c.drain()
        out += run_plans(c, w, out, t)
        seen += out
        t = round(t + 0.1, 3)
    return seen


def test_the_fault_as_seen_no_tolerance_is_held_stuck_with_an_alert_not_a_loop() -> None:
    """Without a pose tolerance (the planner as it was) every plan from there fails: three tries,
    then STUCK, and no more plans, trips or mission changes however long it waits."""
    c, w = restarted(tolerance=0.0)
    alerts = Alerts()
    out = drive_for(c, w, NEAR_BED, 0.1, 30.0)
    goals = kinds(out, PlanGoal)
    assert len(goals) == 3, [g.start for g in goals]
    assert not kinds(out, SendPath)
    assert c.co.state == "STOPPED" and c.co.stuck
    assert c.co.reason.startswith(f"{STUCK_REASON} at (2.33, 2.60): 3 plans in a row")
    assert "the robot needs 0.40 m" in c.co.reason
    assert c.co.reason.endswith("move it by hand or clear the way")
    missions = [o for o in out if isinstance(o, Log) and o.event == "mission"]
    assert len(missions) <= 6  # TO_BASE, STOPPED, twice, then STUCK: not one per 2 s
    assert missions[-1].reason == c.co.reason
    # the care home's alert, through the status the alert tap reads
    m = c.status(30.0)["mission"]
    alerts.mission(m["state"], m["why"], 30.0)
    (raised,) = alerts.events()
    assert raised.name == ROBOT_STUCK and raised.reason == c.co.reason
    # ... and more minutes change nothing
    assert not kinds(drive_for(c, w, NEAR_BED, 30.0, 40.0), PlanGoal)
    # moved by hand: the camera sees it 0.4 m on, and the trip goes on by itself
    out = drive_for(c, w, (2.7, 1.3), 40.0, 40.3)
    assert [o.reason for o in out if isinstance(o, Log) and o.event == "unstuck"] == [
        "the camera sees the robot moved to (2.70, 1.30)"
    ]
    (path,) = kinds(out, SendPath)
    assert c.co.state == "TO_BASE" and path.max_speed == c.max_speed
    m = c.status(40.3)["mission"]
    alerts.mission(m["state"], m["why"], 40.3)
    assert [e.name for e in alerts.events()] == [ROBOT_STUCK] and not alerts.active()


def test_within_the_tolerance_it_creeps_out_slowly_then_goes_on() -> None:
    c, w = restarted(tolerance=0.05)
    out = drive_for(c, w, NEAR_BED, 0.1, 0.2)
    (leg,) = kinds(out, SendPath)
    assert leg.max_speed == 0.05 and leg.goal_theta is None
    assert np.allclose(leg.points[0], NEAR_BED)
    assert leg.points[1][0] > NEAR_BED[0] + 0.03  # first away from the bed (the start's -x)
    assert abs(leg.points[1][1] - NEAR_BED[1]) <= CELL
    # ... and on along the path to ESCAPE_LEG_M, where the robot's follower ends a path well
    assert float(np.hypot(*np.diff(leg.points, axis=0).T).sum()) == pytest.approx(ESCAPE_LEG_M)
    assert all(bed_gap(p) >= bed_gap(NEAR_BED) - 1e-9 for p in leg.points)
    (esc,) = [o for o in out if isinstance(o, Log) and o.event == "escape"]
    assert "inside its own radius" in esc.reason and esc.fields["speed_mps"] == 0.05
    c.path_sent(7, 0.2)
    assert c.co.state == "TO_BASE"
    # while it creeps, new maps do not replan it (no full-speed path cuts the leg short)
    out = drive_for(c, w, NEAR_BED, 0.3, 2.0)
    assert not kinds(out, PlanUpdate) and not kinds(out, SendPath)
    # out: the robot says it arrived at the leg's end; the rest is planned from the camera's fix
    end = (float(leg.points[-1][0]), float(leg.points[-1][1]))
    see(c, 2.0, end)
    c.robot_pose({"path_id": 7, "flags": FLAG_ARRIVED, "x_mm": round(end[0] * 1000),
                  "y_mm": round(end[1] * 1000)}, 2.05)  # fmt: skip
    out = c.drain()
    assert c.co.state == "TO_BASE"  # the leg's end is not the trip's
    (goal,) = kinds(out, PlanGoal)
    assert goal.start == end and goal.goal == (BASE.x, BASE.y)
    (rest,) = kinds(run_plans(c, w, out, 2.1), SendPath)
    assert rest.max_speed == c.max_speed and rest.goal_theta == BASE.theta
    assert np.allclose(rest.points[-1], (BASE.x, BASE.y))
    c.path_sent(8, 2.1)
    c.robot_pose({"path_id": 8, "flags": FLAG_ARRIVED, "x_mm": 500, "y_mm": 500}, 20.0)
    assert c.co.state == "AT_BASE"


def test_beyond_the_tolerance_it_does_not_move_and_is_stuck_with_the_planners_reason() -> None:
    c, w = restarted(tolerance=0.05)
    out = drive_for(c, w, IN_BED, 0.1, 10.0)
    assert not kinds(out, SendPath) and len(kinds(out, PlanGoal)) == 3
    assert c.co.stuck
    assert "more than the camera's 0.05 m pose tolerance, so it does not move" in c.co.reason


def test_a_stuck_robot_goes_on_by_itself_when_the_way_clears() -> None:
    """A chair pushed against the robot's side: STUCK; once the camera's map no longer has it, a
    probe plan from where the robot is succeeds, and the trip goes on."""
    chair = room()
    chair[int(2.4 / CELL) : int(2.9 / CELL), int(2.75 / CELL) : int(3.2 / CELL)] = True
    here = (2.45, 2.65)  # 0.45 m from the bed (x = 2.0), 0.3 m from the chair (x = 2.75)
    c, w = restarted(tolerance=0.0)
    drive_for(c, w, here, 0.1, 10.0, chair)
    assert c.co.stuck
    # the same map again and again: no probe
    out = drive_for(c, w, here, 10.0, 15.0, chair)
    assert not kinds(out, PlanGoal)
    # another obstacle map that does not free it: one probe, no trip
    still = chair.copy()
    still[5:8, 60:63] = True
    out = drive_for(c, w, here, 15.0, 20.0, still)
    assert len(kinds(out, PlanGoal)) == 1 and c.co.stuck and not kinds(out, SendPath)
    # the chair taken away
    out = drive_for(c, w, here, 20.0, 20.5)
    assert [o.reason for o in out if isinstance(o, Log) and o.event == "unstuck"] == [
        "a plan from where the robot is succeeds on the camera's new map"
    ]
    assert c.co.state == "TO_BASE" and len(kinds(out, SendPath)) == 1


def test_the_tolerance_escape_speed_and_stuck_rule_are_options(tmp_path) -> None:
    from host.config import ConfigError
    from host.gateway.settings import load_gateway_config
    from host.room.gateway import make_core, make_planner
    from tests.test_gateway_config import _config

    s = load_gateway_config(_config(tmp_path, "room"), "room")
    assert (s.planning.pose_tolerance_m, s.planning.escape_speed_mps) == (0.05, 0.05)
    assert make_planner(s).keeper.pose_tolerance == 0.05
    assert make_core(s, None).escape_speed == 0.05
    co = make_core(s, None).co
    assert (co.stuck_after, co.stuck_near_m) == (3, 0.10)
    path = _config(tmp_path, "room", "pose_tolerance_m = 0.05 => pose_tolerance_m = 0.5")
    with pytest.raises(ConfigError) as e:
        load_gateway_config(path, "room")
    assert "planning.pose_tolerance_m = 0.5: must be at most 0.15" in e.value.reason
    path = _config(tmp_path, "room", "stuck_after = 3 => stuck_after = 1")
    with pytest.raises(ConfigError) as e:
        load_gateway_config(path, "room")
    assert "mission.stuck_after = 1: must be at least 2" in e.value.reason


def test_escape_legs_that_do_not_get_it_out_are_bounded_then_no_path() -> None:
    """The robot says it got there, yet the camera still sees it in the obstacle's way (a wheel
    against the leg of a bed, say): MAX_ESCAPES legs, then a failed plan like any other."""
    from host.room.app import MAX_ESCAPES

    c, w = restarted(tolerance=0.05)
    out = drive_for(c, w, NEAR_BED, 0.1, 0.2)
    legs = kinds(out, SendPath)
    for k in range(MAX_ESCAPES):
        assert len(legs) == k + 1 and legs[-1].max_speed == 0.05 and c.co.state == "TO_BASE"
        c.path_sent(10 + k, 0.2 + k)
        see(c, 0.2 + k, NEAR_BED)
        c.robot_pose({"path_id": 10 + k, "flags": FLAG_ARRIVED, "x_mm": 2380, "y_mm": 2600},
                     0.25 + k)  # fmt: skip
        out = run_plans(c, w, c.drain(), 0.3 + k)
        legs += kinds(out, SendPath)
    assert len(legs) == MAX_ESCAPES
    assert c.co.state == "STOPPED" and c.co.reason == "OBSTACLE"
    (failed,) = [o for o in out if isinstance(o, Log) and o.event == "plan"]
    assert failed.reason.startswith(f"{MAX_ESCAPES} escape legs in a row")


@pytest.mark.parametrize("heading_deg", range(-180, 180, 15))
def test_the_robots_follower_drives_the_escape_leg_away_at_the_crawl(heading_deg: float) -> None:
    """The leg the room sends, driven by the robot's own follower with the robot gateway's speed
    scaling (host/robot/app.py: v and w scaled to the path's speed): whichever way the robot
    faces, it gets to the leg's end, at most at the escape speed, and its centre is never nearer
    the bed than where it began (a turn on the spot, or backing out, not a step towards it)."""
    import math

    from host.robot.follower import ARRIVED, PathFollower

    c, w = restarted(tolerance=0.05)
    (leg,) = kinds(drive_for(c, w, NEAR_BED, 0.1, 0.2), SendPath)
    f = PathFollower(max_v=0.3, max_w=math.radians(60), lookahead_m=0.35, max_accel=0.3,
                     decel=0.25, lateral_accel=0.3)  # fmt: skip
    f.set_path([tuple(p) for p in leg.points], goal_heading=leg.goal_theta)
    x, y, th = NEAR_BED[0], NEAR_BED[1], math.radians(heading_deg)
    start_gap = bed_gap((x, y))
    dt, t, fastest, nearest = 0.02, 0.0, 0.0, math.inf
    while f.state != ARRIVED and t < 30.0:
        v, om = f.update(t, (x, y, th), t, t)
        if abs(v) > leg.max_speed:
            k = leg.max_speed / abs(v)
            v, om = v * k, om * k
        x, y, th = x + v * math.cos(th) * dt, y + v * math.sin(th) * dt, th + om * dt
        fastest, nearest = max(fastest, abs(v)), min(nearest, bed_gap((x, y)))
        t += dt
    assert f.state == ARRIVED, (f.state, x, y, t)
    assert fastest <= leg.max_speed + 1e-9
    assert nearest >= start_gap - 0.005, nearest
    assert math.dist((x, y), tuple(leg.points[-1])) <= 0.03 + 1e-9


def test_a_chair_pushed_against_it_mid_trip_is_escaped_slowly_too() -> None:
    """On its way, the camera's map has a chair 3 cm into the robot's radius: the revalidation's
    new path begins with an escape leg, which is sent alone at the crawl like a start's."""
    here = (3.0, 1.0)
    chair = room()
    chair[int(0.7 / CELL) : int(1.3 / CELL), int(3.35 / CELL) : int(3.75 / CELL)] = True
    c, w = restarted(tolerance=0.05)
    (path,) = kinds(drive_for(c, w, here, 0.1, 0.2), SendPath)
    assert path.max_speed == c.max_speed
    c.path_sent(3, 0.2)
    out = drive_for(c, w, here, 1.0, 1.1, chair)
    assert kinds(out, PlanUpdate)
    (leg,) = kinds(out, SendPath)
    assert leg.max_speed == 0.05 and leg.goal_theta is None and leg.points[1][0] < here[0]
    assert c.co.state == "TO_BASE"


def test_the_slow_leg_goes_on_along_the_path_to_its_length() -> None:
    pts = np.array([(0.0, 0.0), (0.02, 0.0), (0.04, 0.0), (0.04, 1.0), (2.0, 1.0)])
    leg = escape_leg(pts, 3, 0.5)
    assert np.allclose(leg, [(0.0, 0.0), (0.02, 0.0), (0.04, 0.0), (0.04, 0.46)])
    assert np.array_equal(escape_leg(pts, 3, 0.03), pts[:3])  # never short of the escape
    assert np.array_equal(escape_leg(pts, 3, 5.0), pts)  # a short trip: all of it

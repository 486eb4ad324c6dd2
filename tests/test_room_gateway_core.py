"""RoomCore without I/O: what it sends, plans and logs for bed events, camera results, robot
reports and time."""

from __future__ import annotations

import numpy as np
import pytest

from host.planning.dynamic import PathKeeper
from host.planning.grid import GridFrame
from host.pose.events import BedEvent
from host.radio.telemetry import FLAG_ARRIVED, FLAG_STOPPED
from host.room.app import (
    HEARTBEAT_PERIOD_S,
    BedClock,
    BedShape,
    Command,
    Log,
    PlanGoal,
    PlanUpdate,
    RoomCore,
    Send,
    SendPath,
)
from host.room.coordinator import Coordinator
from host.room.gateway import PlanWorker
from host.room.service_point import Place, ServicePoints
from protocol.wire import messages as M

CELL = 0.05
LEFT, RIGHT = Place(2.45, 3.0, np.pi, "bedside left"), Place(1.3, 1.35, np.pi / 2, "bedside right")
BASE = Place(0.5, 0.5, 0.0, "base")
BED = BedShape(1.0, 2.6, 2.0, 1.6, 0.0)


def room() -> np.ndarray:
    b = np.zeros((int(4 / CELL), int(5 / CELL)), bool)
    b[:1], b[-1:], b[:, :1], b[:, -1:] = True, True, True, True
    b[int(1.8 / CELL) : int(3.4 / CELL), : int(2.0 / CELL)] = True  # the bed
    return b


def core(restored: dict | None = None) -> RoomCore:
    return RoomCore(ServicePoints(LEFT, RIGHT, BASE), Coordinator(), BED, restored=restored)


def kinds(out: list, cls: type) -> list:
    return [o for o in out if isinstance(o, cls)]


def see(c: RoomCore, now: float, xy=(0.5, 0.5), blocked=None) -> list:
    c.camera(now, (xy[0], xy[1], 0.0, 0.9), room() if blocked is None else blocked, None, now)
    return c.drain()


def test_start_stops_the_base_before_anything_else() -> None:
    c = core()
    c.start(0.0)
    out = [o for o in c.drain() if not isinstance(o, Log)]
    assert isinstance(out[0], Command) and out[0].name == "STOP"
    assert out[0].fields["reason"] == M.ENUMS["StopReason"]["HOST"]
    assert {o.name for o in kinds(out, Send)} == {"HEARTBEAT", "PERSON"}


def test_sit_up_side_picks_the_service_point_and_plans_off_the_loop() -> None:
    for side, place in (("left", LEFT), ("right", RIGHT)):
        c = core()
        c.start(0.0)
        see(c, 0.1)
        c.bed_event(BedEvent("sitting_up_started", 1.0, 0.9, "lying", side), 0.2)
        out = c.drain()
        goals = kinds(out, PlanGoal)
        assert len(goals) == 1 and goals[0].goal == (place.x, place.y)
        assert goals[0].start == (0.5, 0.5)
        mission = [o for o in out if isinstance(o, Log) and o.event == "mission"]
        assert mission[0].fields["new"] == "TO_BEDSIDE" and mission[0].fields["side"] == side
        worker = PlanWorker(PathKeeper(GridFrame(CELL), 0.3))
        r = worker.run(goals[0])
        assert r.found
        c.plan_done(r, 0.3)
        paths = kinds(c.drain(), SendPath)
        assert len(paths) == 1 and paths[0].goal_theta == place.theta
        c.path_sent(7, 0.3)
        plan = [o for o in c.drain() if isinstance(o, Log) and o.event == "plan"]
        assert plan[0].fields["path_id"] == 7 and plan[0].fields["length_m"] > 1.0


def test_an_onset_side_corrected_on_the_way_replans_to_the_other_bedside() -> None:
    """The onset guessed left and the trip set off; the clearer lean says right: a plan from
    where the robot is now to the right bedside point replaces the trip's path."""
    c = core()
    c.start(0.0)
    see(c, 0.1)
    c.bed_event(BedEvent("sitting_up_started", 1.0, 0.9, "lying", "left"), 0.2)
    (goal,) = kinds(c.drain(), PlanGoal)
    assert goal.goal == (LEFT.x, LEFT.y)
    worker = PlanWorker(PathKeeper(GridFrame(CELL), 0.3))
    c.plan_done(worker.run(goal), 0.3)
    c.drain()
    c.path_sent(7, 0.3)
    see(c, 0.6, xy=(0.7, 0.6))
    c.bed_event(BedEvent("sitting_up_side", 1.4, 1.0, "lying", "right"), 0.7)
    (goal,) = kinds(c.drain(), PlanGoal)
    assert goal.goal == (RIGHT.x, RIGHT.y) and goal.start == (0.7, 0.6)
    assert c.co.state == "TO_BEDSIDE" and c.co.side == "right"
    c.plan_done(worker.run(goal), 0.8)
    (path,) = kinds(c.drain(), SendPath)
    assert path.goal_theta == RIGHT.theta


def test_without_a_fresh_fix_nothing_is_planned_until_the_robot_is_seen() -> None:
    c = core()
    c.start(0.0)
    c.bed_event(BedEvent("sitting_up_started", 1.0, 0.9, "lying", "right"), 0.2)
    out = c.drain()
    assert not kinds(out, PlanGoal)
    assert c.co.state == "STOPPED" and c.co.reason == "POSE_LOST"
    out = see(c, 0.5)
    c.tick(0.6)
    out += c.drain()
    assert len(kinds(out, PlanGoal)) == 1


def test_a_stale_plan_is_dropped_and_a_new_map_revalidates_the_path() -> None:
    c = core()
    c.start(0.0)
    see(c, 0.1)
    c.bed_event(BedEvent("sitting_up_started", 1.0, 0.9, "lying", "right"), 0.2)
    (goal,) = kinds(c.drain(), PlanGoal)
    worker = PlanWorker(PathKeeper(GridFrame(CELL), 0.3))
    r = worker.run(goal)
    c.bed_event(BedEvent("sitting_up_cancelled", 1.5, 0.9, "lying"), 0.25)  # called back
    c.drain()
    c.plan_done(r, 0.3)  # the bedside plan arrives after the recall: not sent
    out = c.drain()
    assert not kinds(out, SendPath)
    assert [g.goal for g in kinds(out, PlanGoal)] == [(BASE.x, BASE.y)]


def test_revalidation_waits_its_period_and_one_job_at_a_time() -> None:
    c = core()
    c.start(0.0)
    see(c, 0.1)
    c.bed_event(BedEvent("sitting_up_started", 1.0, 0.9, "lying", "right"), 0.2)
    (goal,) = kinds(c.drain(), PlanGoal)
    worker = PlanWorker(PathKeeper(GridFrame(CELL), 0.3))
    c.plan_done(worker.run(goal), 0.3)
    c.drain()
    c.path_sent(1, 0.3)
    assert not kinds(see(c, 0.4), PlanUpdate)  # within revalidate_s of the plan
    (upd,) = kinds(see(c, 0.8), PlanUpdate)
    assert not kinds(see(c, 1.5), PlanUpdate)  # the first is still out
    r = worker.run(upd)
    assert not r.changed and r.reason == "kept"
    c.plan_done(r, 1.6)
    assert not kinds(c.drain(), SendPath)


def test_arrival_is_taken_only_for_the_current_path() -> None:
    c = core()
    c.start(0.0)
    see(c, 0.1)
    c.bed_event(BedEvent("sitting_up_started", 1.0, 0.9, "lying", "right"), 0.2)
    (goal,) = kinds(c.drain(), PlanGoal)
    c.plan_done(PlanWorker(PathKeeper(GridFrame(CELL), 0.3)).run(goal), 0.3)
    c.drain()
    c.path_sent(4, 0.3)
    c.robot_pose({"path_id": 3, "flags": FLAG_ARRIVED, "x_mm": 0, "y_mm": 0}, 0.5)
    assert c.co.state == "TO_BEDSIDE"
    c.robot_pose({"path_id": 4, "flags": FLAG_ARRIVED, "x_mm": 1300, "y_mm": 1350}, 0.6)
    assert c.co.state == "AT_BEDSIDE"
    # the person closes the door: back to the base
    c.nightstand({"event": M.ENUMS["NightstandEvent"]["DOOR_CLOSED"], "value": 0,
                  "cause": M.ENUMS["Cause"]["IR_TOUCH"]}, 1.0)  # fmt: skip
    assert c.co.state == "TO_BASE"


def test_a_restart_during_a_trip_plans_it_again_from_the_camera() -> None:
    c = core({"state": "TO_BEDSIDE", "target": "bedside", "side": "left", "reason": "x"})
    c.start(0.0)
    out = c.drain()
    assert isinstance(out[0], Command) and out[0].name == "STOP"
    assert not kinds(out, PlanGoal)  # the robot not seen yet
    out = see(c, 0.1)
    c.tick(0.2)
    (goal,) = kinds(out + c.drain(), PlanGoal)
    assert goal.goal == (LEFT.x, LEFT.y)


def test_person_in_bed_is_on_the_side_of_the_pressure() -> None:
    c = core()
    c.bed_event(BedEvent("in_bed", 0.0, 1.0), 0.0)
    c.bed_event(BedEvent("sitting_up_started", 1.0, 0.9, "lying", "left"), 1.0)
    c.drain()
    c.tick(2.0)
    (person,) = [o for o in c.drain() if isinstance(o, Send) and o.name == "PERSON"]
    assert person.fields["flags"] == 0x03
    assert (person.fields["x_mm"], person.fields["y_mm"]) == (1000, 3000)  # the +y half


def test_person_in_bed_is_where_the_bed_comes_nearest_the_robot() -> None:
    """The slow zone round the person counts from the bed's edge nearest the robot: sitting up,
    the person may be on it."""
    c = core()
    c.bed_event(BedEvent("in_bed", 0.0, 1.0), 0.0)
    see(c, 1.0, xy=(1.3, 1.35))  # the right bedside point, 0.45 m below the bed's edge
    c.tick(1.2)
    (person,) = [o for o in c.drain() if isinstance(o, Send) and o.name == "PERSON"]
    assert (person.fields["x_mm"], person.fields["y_mm"]) == (1300, 1800)
    c.tick(5.0)  # the fix is stale: the middle of their half again
    (person,) = [o for o in c.drain() if isinstance(o, Send) and o.name == "PERSON"]
    assert person.fields["y_mm"] in (2200, 2600, 3000)


def test_stopped_off_its_path_stops_and_plans_again_after_replan_s() -> None:
    c = core()
    c.start(0.0)
    see(c, 0.1)
    c.bed_event(BedEvent("sitting_up_started", 1.0, 0.9, "lying", "right"), 0.2)
    (goal,) = kinds(c.drain(), PlanGoal)
    c.plan_done(PlanWorker(PathKeeper(GridFrame(CELL), 0.3)).run(goal), 0.3)
    c.drain()
    c.path_sent(2, 0.3)
    c.robot_pose({"path_id": 2, "flags": FLAG_STOPPED, "x_mm": 600, "y_mm": 600}, 1.0)
    out = c.drain()
    assert [o.name for o in kinds(out, Command)] == ["STOP"] and c.co.state == "STOPPED"
    see(c, 1.5, (0.6, 0.6))
    c.tick(1.6)
    assert not kinds(c.drain(), PlanGoal)  # not before replan_s
    see(c, 3.0, (0.6, 0.6))
    c.tick(3.1)
    (again,) = kinds(c.drain(), PlanGoal)
    assert again.start == (0.6, 0.6) and again.goal == (RIGHT.x, RIGHT.y)


def test_a_robot_restarted_mid_trip_is_stopped_then_planned_again_from_the_camera() -> None:
    """Found end to end (tests/test_e2e_faults.py): the restarted robot reports no path id of
    ours, so the trip used to wait for it forever."""
    c = core()
    c.start(0.0)
    see(c, 0.1)
    c.bed_event(BedEvent("sitting_up_started", 1.0, 0.9, "lying", "right"), 0.2)
    (goal,) = kinds(c.drain(), PlanGoal)
    c.plan_done(PlanWorker(PathKeeper(GridFrame(CELL), 0.3)).run(goal), 0.3)
    c.drain()
    c.path_sent(2, 0.3)
    c.robot_restarted(1.0)
    out = c.drain()
    assert [o.name for o in kinds(out, Command)] == ["STOP"] and c.co.state == "STOPPED"
    c.robot_restarted(1.1)  # said once
    assert not kinds(c.drain(), Command)
    see(c, 1.2, (0.7, 0.6))
    assert not kinds(c.drain(), PlanGoal)  # not before the robot is heard again
    c.robot_pose({"path_id": 0, "flags": FLAG_STOPPED, "x_mm": 700, "y_mm": 600}, 1.3)
    (again,) = kinds(c.drain(), PlanGoal)
    assert again.start == (0.7, 0.6) and again.goal == (RIGHT.x, RIGHT.y)
    assert c.co.state == "TO_BEDSIDE"


def test_a_robot_restart_outside_a_trip_changes_nothing() -> None:
    c = core()
    c.start(0.0)
    c.drain()
    c.robot_restarted(1.0)
    assert not kinds(c.drain(), Command) and c.co.state == "AT_BASE"


def test_heartbeats_keep_their_period_when_ticks_are_late() -> None:
    c = core()
    beats = []
    for i in range(400):
        now = i * 0.013 + (0.04 if i % 7 == 0 else 0.0)  # irregular, sometimes late ticks
        if now >= c.next_deadline():
            c.tick(now)
            beats += [now for o in c.drain() if isinstance(o, Send) and o.name == "HEARTBEAT"]
    gaps = np.diff(beats[1:])
    assert abs(np.mean(gaps) - HEARTBEAT_PERIOD_S) < 0.01
    assert gaps.max() < HEARTBEAT_PERIOD_S + 0.06  # a tick late (0.04 s) and the grid's 13 ms


def test_the_bed_clock_goes_on_through_a_wrap_and_a_board_restart() -> None:
    clk = BedClock(10.0)
    ts = [clk.seconds(u) for u in (4294_800_000, 4294_900_000, 32_704, 132_704)]  # u32 wrap
    assert np.all(np.diff(ts) > 0) and abs(ts[1] - ts[0] - 0.1) < 1e-9
    t = clk.seconds(232_704)
    back = clk.seconds(0)  # the board restarted: its clock starts at 0 again
    assert back == pytest.approx(t + 0.1) and clk.seconds(100_000) == pytest.approx(t + 0.2)


def test_a_request_plans_like_a_sit_up_and_says_what_became_of_it() -> None:
    c = core()
    c.start(0.0)
    see(c, 0.1)
    out = c.request("call", "web (127.0.0.1)", 0.2)
    assert out.startswith("accepted: TO_BEDSIDE")
    drained = c.drain()
    assert len(kinds(drained, PlanGoal)) == 1
    assert [o.fields["who"] for o in kinds(drained, Log) if o.event == "request"] == [
        "web (127.0.0.1)"
    ]
    assert c.request("call", "web", 0.3).startswith("refused: already TO_BEDSIDE")
    assert [o.event for o in kinds(c.drain(), Log)] == ["request_refused"]

"""RoomCore's ready paths (keep_ready): while the person lies, a path from where the robot stands
to each bedside point, planned by the real PathKeeper and staged on the robot, so that the sit-up's
onset sends one commit and plans nothing; and when a ready path is not taken."""

from __future__ import annotations

import numpy as np
from test_room_gateway_core import BASE, BED, CELL, LEFT, RIGHT, kinds, room, see

from host.planning.dynamic import PathKeeper
from host.planning.grid import GridFrame
from host.pose.events import BedEvent
from host.room.app import TRIP_SLOT, Log, PlanGoal, PlanUpdate, RoomCore, SendPath, StagePath
from host.room.coordinator import Coordinator
from host.room.gateway import PlanWorker
from host.room.service_point import ServicePoints


def ready_core() -> tuple[RoomCore, PlanWorker]:
    c = RoomCore(ServicePoints(LEFT, RIGHT, BASE), Coordinator(), BED, keep_ready=True)
    return c, PlanWorker(PathKeeper(GridFrame(CELL), 0.3))


def work(c: RoomCore, w: PlanWorker, out: list, now: float) -> list:
    """Run the one plan job in `out` (if any) and return what the core made of it."""
    jobs = kinds(out, PlanGoal) + kinds(out, PlanUpdate)
    assert len(jobs) <= 1, jobs  # one job at a time
    if not jobs:
        return []
    c.plan_done(w.run(jobs[0]), now)
    return c.drain()


def staged(c: RoomCore, out: list, first_id: int) -> dict[str, int]:
    """Answer each StagePath as the gateway does (path ids from first_id on)."""
    ids = {}
    for i, s in enumerate(kinds(out, StagePath)):
        c.path_staged(s.slot, first_id + i)
        ids[s.slot] = first_id + i
    return ids


def lying_with_both_ready(c: RoomCore, w: PlanWorker) -> tuple[dict[str, int], float]:
    c.start(0.0)
    c.drain()
    ids: dict[str, int] = {}
    t = 0.1
    for _ in range(2):  # one job per frame: the left point's, then the right one's
        out = work(c, w, see(c, t), t)
        ids.update(staged(c, out, 10 + 10 * len(ids)))
        t += 0.1
    assert set(ids) == {LEFT.name, RIGHT.name}
    return ids, t


def test_the_onset_sends_the_staged_ready_path_and_plans_nothing() -> None:
    for side, place in (("left", LEFT), ("right", RIGHT)):
        c, w = ready_core()
        ids, t = lying_with_both_ready(c, w)
        ready = w.keepers[place.name].path  # what the keeper of that point holds
        c.bed_event(BedEvent("sitting_up_started", t, 0.9, "lying", side), t)
        out = c.drain()
        assert not kinds(out, PlanUpdate)
        (send,) = kinds(out, SendPath)
        assert send.staged == ids[place.name] and send.goal_theta == place.theta
        assert np.array_equal(send.points, ready.points) and send.points[0].tolist() == [0.5, 0.5]
        # after it, on the worker: the trip's keeper built on this map, keeping that path
        (adopt,) = kinds(out, PlanGoal)
        assert out.index(adopt) > out.index(send) and adopt.slot == TRIP_SLOT
        assert np.array_equal(adopt.keep.points, ready.points)
        c.path_sent(ids[place.name], t)
        (plan,) = [o for o in c.drain() if isinstance(o, Log) and o.event == "plan"]
        assert plan.fields["took_s"] == 0.0 and "ready path" in plan.reason
        assert plan.fields["target"] == place.name
        r = w.run(adopt)
        assert r.kind == "adopt" and not r.changed and r.took_s < 5.0
        assert np.array_equal(w.keepers[TRIP_SLOT].path.points, ready.points)
        c.plan_done(r, t + 0.1)
        assert not kinds(c.drain(), SendPath)  # nothing new for the robot
        # the next map re-validates the path the robot follows, on the trip's keeper
        out = see(c, t + 0.6, xy=(0.55, 0.55))
        (update,) = kinds(out, PlanUpdate)
        assert update.slot == TRIP_SLOT and not kinds(out, StagePath)
        assert w.keepers[TRIP_SLOT].goal == (place.x, place.y)
        assert not kinds(work(c, w, out, t + 0.6), SendPath)  # kept: clear and not shorter


def test_a_ready_path_is_rechecked_on_new_maps_and_staged_again_when_it_changes() -> None:
    c, w = ready_core()
    ids, t = lying_with_both_ready(c, w)
    # the same map again: re-validated, kept, nothing sent
    out = see(c, t + 0.6)
    (job,) = kinds(out, PlanUpdate)
    assert job.slot in (LEFT.name, RIGHT.name)
    assert not kinds(work(c, w, out, t + 0.6), StagePath)
    # a wardrobe pushed into the left point's way: blocked, planned round it (below), and both
    # staged again (the robot keeps the newest few: neither is pushed out)
    blocked = room()
    blocked[int(0.9 / CELL) : int(1.6 / CELL), int(2.0 / CELL) : int(2.3 / CELL)] = True
    before = w.keepers[LEFT.name].path.points.copy()
    now = t + 1.2
    for _ in range(2):
        out = work(c, w, see(c, now, blocked=blocked), now)
        if kinds(out, StagePath):
            break
        now += 0.6
    assert {s.slot for s in kinds(out, StagePath)} == {LEFT.name, RIGHT.name}
    assert not np.array_equal(w.keepers[LEFT.name].path.points, before)


def test_a_ready_path_is_not_taken_once_the_robot_has_moved_or_restarted() -> None:
    c, w = ready_core()
    ids, t = lying_with_both_ready(c, w)
    # seen 20 cm from where its ready paths start: they are planned again from there, and the
    # onset meanwhile waits for that job, then takes the new one (sent whole: not staged yet)
    out = see(c, t, xy=(0.7, 0.5))
    (job,) = kinds(out, PlanGoal)
    c.bed_event(BedEvent("sitting_up_started", t, 0.9, "lying", "left"), t)
    assert not kinds(c.drain(), SendPath)
    c.plan_done(w.run(job), t + 0.05)
    out = c.drain()
    if job.slot == LEFT.name:
        (send,) = kinds(out, SendPath)
        assert send.staged is None and send.points[0].tolist() == [0.7, 0.5]
    else:  # the right point's job came first: the trip is planned as ever
        (goal,) = kinds(out, PlanGoal)
        assert goal.slot == TRIP_SLOT and goal.start == (0.7, 0.5)
    # the robot gateway restarted: nothing staged on it is left, so nothing ready is taken
    c2, w2 = ready_core()
    _, t2 = lying_with_both_ready(c2, w2)
    c2.robot_restarted(t2)
    c2.bed_event(BedEvent("sitting_up_started", t2, 0.9, "lying", "right"), t2)
    out = c2.drain()
    (goal,) = kinds(out, PlanGoal)
    assert goal.slot == TRIP_SLOT and not kinds(out, SendPath)


def test_no_ready_paths_while_a_sit_up_would_not_send_the_robot() -> None:
    c, w = ready_core()
    ids, t = lying_with_both_ready(c, w)
    c.bed_event(BedEvent("sitting_up_started", t, 0.9, "lying", "left"), t)
    out = c.drain()
    c.path_sent(ids[LEFT.name], t)
    work(c, w, out + c.drain(), t)  # the trip's keeper takes the ready path
    # on the way: the maps re-validate the trip's path only
    updates = 0
    for k in range(1, 4):
        out = see(c, t + 0.6 * k, xy=(0.5 + 0.05 * k, 0.5 + 0.05 * k))
        assert all(j.slot == TRIP_SLOT for j in kinds(out, PlanUpdate))
        assert not kinds(out, PlanGoal) and not kinds(out, StagePath)
        updates += len(kinds(out, PlanUpdate))
        work(c, w, out, t + 0.6 * k)
    assert updates == 3

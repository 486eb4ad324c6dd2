"""The robot never blocks its own way: a frame whose marker is lost keeps the robot out of the
obstacles where it was last seen (the pose the room still plans from), and nothing else.

The demo's return trip stopped at its base: the marker was missed for a few frames while the
robot turned on its spot, those frames' maps had the robot's body in them, and the room, still
planning from its last fix (0.8 s old), read "the start (0.48, 0.47) is inside an obstacle"."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from test_vision_support import CELL, perception, renderer

from host.planning.dynamic import PathKeeper
from host.planning.grid import GridFrame
from host.planning.metric import RoomPlanner
from host.pose.events import BedEvent
from host.room.app import BedShape, Command, Log, PlanGoal, PlanUpdate, RoomCore
from host.room.coordinator import Coordinator
from host.room.gateway import PlanWorker
from host.room.service_point import Place, ServicePoints
from host.vision.perception import HOLD_S
from host.vision.robot import NotSeen, RobotPose
from sim_devices.camera.render import TOP_HEIGHT, Scene
from sim_devices.world.person import PersonState

HOME = (0.5, 0.5, 0.0)  # the demo's base point
BEDSIDE = (2.45, 3.0)
IN_BED = PersonState("sitting_up", "lying", 1.0, "sit_up", 0.0, "back", None, None)
BESIDE = PersonState("out_of_bed", "sitting_edge", 1.0, "walk", 0.0, "back", 1.15, 0.5)


def _frame(t: float, person: PersonState = IN_BED, covered: bool = False,
           theta: float = HOME[2]) -> np.ndarray:  # fmt: skip
    """The robot at home, heading `theta`; `covered`: something over its marker (not found)."""
    r = renderer()
    f = r.render(Scene(t=t, robot=(HOME[0], HOME[1], theta), person=person))
    if covered:
        x, y, _ = HOME
        h = 0.19
        corners = np.array([(x - h, y - h), (x + h, y - h), (x + h, y + h), (x - h, y + h)])
        cv2.fillPoly(f, [np.round(r.to_px(corners, TOP_HEIGHT)).astype(np.int32)],
                     (40, 160, 200), cv2.LINE_AA)  # fmt: skip
    return f


def _near(blocked: np.ndarray, xy: tuple[float, float], radius: float) -> np.ndarray:
    rows, cols = np.indices(blocked.shape)
    return ((cols + 0.5) * CELL - xy[0]) ** 2 + ((rows + 0.5) * CELL - xy[1]) ** 2 < radius**2


def test_a_lost_marker_leaves_the_robot_out_of_the_map_the_room_plans_on() -> None:
    p = perception()
    seen = p.process(_frame(1.0), 1.0)
    assert isinstance(seen.robot, RobotPose) and not seen.robot_held
    fix = (seen.robot.x, seen.robot.y)
    lost = p.process(_frame(1.1, covered=True), 1.1)
    assert isinstance(lost.robot, NotSeen), "the covered marker must not be found"
    assert lost.robot_held
    # Nothing of the robot is an obstacle round its last fix ...
    assert not lost.blocked[_near(lost.blocked, fix, 0.45)].any()
    # ... so the room, still planning from that fix, finds its way (it read "inside an obstacle").
    keeper = PathKeeper(GridFrame(CELL), robot_radius=0.35, margin=0.05)
    keeper.set_map(lost.blocked)
    path = keeper.set_goal(fix, BEDSIDE).path
    assert path.found, path.message


@pytest.mark.parametrize("turn_deg", [30, 45, 70])
def test_a_robot_that_turned_on_its_spot_while_unseen_does_not_block_itself(turn_deg) -> None:
    """It turns onto its heading at the base: turned by 30 degrees or more its corners show
    outside the outline it was last seen with, inside its own radius ("the start is 0.33 m from
    an obstacle, the robot needs 0.40" when only the last outline was held)."""
    p = perception()
    seen = p.process(_frame(1.0, theta=1.0), 1.0)
    assert isinstance(seen.robot, RobotPose)
    fix = (seen.robot.x, seen.robot.y)
    lost = p.process(_frame(1.3, covered=True, theta=1.0 + math.radians(turn_deg)), 1.3)
    assert isinstance(lost.robot, NotSeen) and lost.robot_held
    assert not lost.blocked[_near(lost.blocked, fix, 0.45)].any()
    path = RoomPlanner(lost.blocked, GridFrame(CELL), 0.35, 0.05).plan(fix, (0.5, 1.2))
    assert path.found, path.message


def test_a_person_beside_the_robot_stays_an_obstacle_while_its_marker_is_lost() -> None:
    p = perception()
    seen = p.process(_frame(1.0, BESIDE), 1.0)
    assert isinstance(seen.robot, RobotPose)
    lost = p.process(_frame(1.1, BESIDE, covered=True), 1.1)
    assert isinstance(lost.robot, NotSeen) and lost.robot_held
    person = _near(lost.blocked, (BESIDE.x, BESIDE.y), 0.15)
    assert lost.blocked[person].mean() > 0.9  # the person is still there in the map
    # Nothing is taken out beyond what the frame that saw the robot took out.
    assert int((seen.blocked & ~lost.blocked).sum()) <= 0.02 * int(seen.blocked.sum())


def test_the_hold_ends_when_the_robot_is_gone_or_lost_for_too_long() -> None:
    p = perception()
    assert isinstance(p.process(_frame(1.0), 1.0).robot, RobotPose)
    late = 1.0 + HOLD_S + 0.2
    stale = p.process(_frame(late, covered=True), late)
    assert isinstance(stale.robot, NotSeen) and not stale.robot_held
    c, r = int(HOME[0] / CELL), int(HOME[1] / CELL)
    assert stale.blocked[r, c]  # lost too long: the room has no fresh fix to plan from either
    # Carried out while unseen: the difference no longer fills the outline, nothing is held.
    p = perception()
    assert isinstance(p.process(_frame(1.0), 1.0).robot, RobotPose)
    gone = p.process(renderer().render(Scene(t=1.1, robot=None, person=IN_BED)), 1.1)
    assert not gone.robot_held
    assert isinstance(p.process(_frame(1.2, covered=True), 1.2).robot, NotSeen)
    assert not p.process(_frame(1.2, covered=True), 1.2).robot_held


def test_the_room_does_not_stop_the_robot_for_its_own_body_when_its_marker_is_lost() -> None:
    """The demo's stop, through RoomCore and its plan worker: a trip under way, a frame with the
    marker lost, the path ahead re-validated from the last fix on that frame's map: kept, no
    STOP (it was "the path ahead is blocked and no path: the start ... is inside an obstacle")."""
    p = perception()
    places = ServicePoints(Place(*BEDSIDE, math.pi, "bedside left"),
                           Place(1.3, 1.35, math.pi / 2, "bedside right"),
                           Place(*HOME[:2], 0.0, "base"))  # fmt: skip
    core = RoomCore(places, Coordinator(), BedShape(1.0, 2.6, 2.0, 1.6, 0.0))
    worker = PlanWorker(PathKeeper(GridFrame(CELL), robot_radius=0.35, margin=0.05))

    def camera(t: float, covered: bool) -> list:
        seen = p.process(_frame(t, covered=covered), t)
        r = seen.robot
        pose = (r.x, r.y, r.theta, r.confidence) if isinstance(r, RobotPose) else None
        core.camera(t, pose, seen.blocked, None, t)
        return core.drain()

    core.start(0.9)
    camera(1.0, False)
    core.bed_event(BedEvent("sitting_up_started", 1.0, 0.9, "lying", "left"), 1.05)
    (goal,) = [o for o in core.drain() if isinstance(o, PlanGoal)]
    core.plan_done(worker.run(goal), 1.1)
    core.drain()
    core.path_sent(1, 1.1)
    (update,) = [o for o in camera(1.7, True) if isinstance(o, PlanUpdate)]  # 0.7 s old fix
    result = worker.run(update)
    core.plan_done(result, 1.75)
    out = core.drain()
    assert result.found and result.reason == "kept", result.message
    assert not [o for o in out if isinstance(o, Command) and o.name == "STOP"]
    assert not [o for o in out if isinstance(o, Log) and o.event == "stop"]

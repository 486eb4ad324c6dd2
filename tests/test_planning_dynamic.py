"""Re-validating and replanning the current path as obstacles change, with hysteresis."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from host.planning.dynamic import PathKeeper, remaining
from host.planning.grid import GridFrame
from host.planning.metric import RoomPlanner

CELL = 0.05
FRAME = GridFrame(CELL)


def room(table_shift: float = 0.0) -> np.ndarray:
    """6 m x 4 m, walls round it, a table in the middle (moved down by `table_shift` metres)."""
    h, w = int(4.0 / CELL), int(6.0 / CELL)
    b = np.zeros((h, w), dtype=bool)
    b[:2], b[-2:], b[:, :2], b[:, -2:] = True, True, True, True
    y0 = int(round((1.5 + table_shift) / CELL))
    b[y0 : y0 + int(1.0 / CELL), int(2.5 / CELL) : int(3.5 / CELL)] = True
    return b


def keeper() -> PathKeeper:
    k = PathKeeper(FRAME, robot_radius=0.2, margin=0.05)
    k.set_map(room())
    u = k.set_goal((0.5, 2.0), (5.5, 2.0))
    assert u.path.found and u.changed
    return k


def test_obstacle_on_the_path_replans_round_it() -> None:
    k = keeper()
    old = k.path
    # A box where the current path runs, half way along.
    pts = old.points
    seg = int(np.argmax(np.hypot(*np.diff(pts, axis=0).T)))
    mid = (pts[seg] + pts[seg + 1]) / 2
    blocked = room()
    c, r = int(mid[0] / CELL), int(mid[1] / CELL)
    blocked[r - 5 : r + 5, c - 5 : c + 5] = True
    u = k.update(blocked)
    assert u.changed and u.reason == "blocked"
    assert u.path.found
    assert k.planner is not None and k.planner.is_clear(u.path.points)
    assert not k.planner.is_clear(old.points)


def test_small_change_elsewhere_keeps_the_path() -> None:
    k = keeper()
    old = k.path
    blocked = room()
    blocked[int(3.5 / CELL) : int(3.7 / CELL), int(0.3 / CELL) : int(0.5 / CELL)] = (
        True  # a slipper
    )
    u = k.update(blocked)
    assert not u.changed and u.reason == "kept"
    assert u.path is old


def test_no_flip_flop_between_two_similar_routes() -> None:
    """The table's far edge jitters (camera noise, or the person's knees): the other way round
    gets a little shorter, then longer again.  The robot keeps the route it has."""
    k = keeper()
    first = k.path
    # Which side of the table the path passes (y grows downwards): the far edge is the other.
    y_at_table = float(np.interp(3.0, first.points[:, 0], first.points[:, 1]))
    below = y_at_table > 2.0
    for i in range(8):
        b = room()
        rows = (
            slice(int(1.5 / CELL) - 3, int(1.5 / CELL))
            if below
            else slice(int(2.5 / CELL), int(2.5 / CELL) + 3)
        )
        if i % 2:  # grow the far edge by 15 cm; otherwise shave 30 cm off it
            b[rows, int(2.5 / CELL) : int(3.5 / CELL)] = True
        else:
            far = (
                slice(int(1.5 / CELL), int(1.5 / CELL) + 6)
                if below
                else slice(int(2.5 / CELL) - 6, int(2.5 / CELL))
            )
            b[far, int(2.5 / CELL) : int(3.5 / CELL)] = False
        u = k.update(b, position=(0.5, 2.0))
        assert not u.changed, (i, u.reason)
        assert k.planner is not None
        fresh = k.planner.plan((0.5, 2.0), (5.5, 2.0))
        assert fresh.length > 0.85 * first.length  # never 15 % better: no reason to switch
    assert k.path is first


@pytest.mark.parametrize(("gain", "switch"), [(0.10, False), (0.14, False), (0.20, True)])
def test_switches_only_for_a_route_at_least_15_percent_shorter(monkeypatch, gain, switch) -> None:
    """Hysteresis, exactly: the fresh plan is made `gain` shorter than what is left."""
    k = keeper()
    current = k.path
    real_plan = RoomPlanner.plan

    def shorter(self, start, goal):
        p = real_plan(self, start, goal)
        return dataclasses.replace(p, length=current.length * (1 - gain))

    monkeypatch.setattr(RoomPlanner, "plan", shorter)
    u = k.update(room(), position=(0.5, 2.0))
    assert u.changed is switch
    assert u.reason == ("shorter" if switch else "kept")


def test_much_shorter_route_is_taken() -> None:
    """The table is moved out of the way: the new straight path is far more than 15 % shorter."""
    k = keeper()
    b = room()
    b[int(1.0 / CELL) : int(3.0 / CELL), int(1.5 / CELL) : int(1.6 / CELL)] = True  # a screen
    k.set_map(b)
    k.set_goal((0.5, 2.0), (5.5, 2.0))
    long_way = k.path.length
    empty = np.zeros_like(b)
    empty[:2], empty[-2:], empty[:, :2], empty[:, -2:] = True, True, True, True
    u = k.update(empty, position=(0.5, 2.0))
    assert u.changed and u.reason == "shorter"
    assert u.path.length <= 0.85 * long_way


def test_remaining_starts_at_the_robot() -> None:
    pts = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    rest = remaining(pts, (1.0, 0.1))
    assert np.allclose(rest, [[1.0, 0.1], [1.0, 0.0], [2.0, 0.0], [2.0, 2.0]])


# -- the robot a little inside its margin, and at the goal -----------------------------------------
def box_room() -> np.ndarray:
    """6 m x 4 m, walls round it, a low box whose top edge is 0.30 m below the line y = 2 m."""
    b = room()
    b[int(1.5 / CELL) : int(2.5 / CELL), int(2.5 / CELL) : int(3.5 / CELL)] = False  # no table
    b[int(1.0 / CELL) : int(1.7 / CELL), int(2.5 / CELL) : int(3.5 / CELL)] = True
    return b


def box_keeper() -> PathKeeper:
    """The straight path along y = 2 m passes the box with 0.30 m to spare (the robot needs
    0.25 m: radius 0.20 + margin 0.05)."""
    k = PathKeeper(FRAME, robot_radius=0.2, margin=0.05)
    k.set_map(box_room())
    u = k.set_goal((1.0, 2.0), (5.0, 2.0))
    assert u.path.found and len(u.path.points) == 2
    return k


def _clearance_at(k: PathKeeper, xy: tuple[float, float]) -> float:
    assert k.planner is not None
    c = FRAME.cell_of(xy)
    return float(k.planner.roadmap.clearance[c[1] + 1, c[0] + 1]) * CELL


def test_a_robot_a_little_inside_its_margin_keeps_its_path() -> None:
    """Tracking takes the robot a few centimetres wide on a corner: inside the margin, clear of
    its body.  The path ahead still keeps the clearance: no replan (before, "blocked", and a
    plan from inside the margin that found no start)."""
    k = box_keeper()
    here = (3.0, 1.93)  # 7 cm off the path, towards the box
    assert 0.2 <= _clearance_at(k, here) < 0.25
    u = k.update(box_room(), position=here)
    assert not u.changed and u.reason == "kept"


def test_a_robot_in_its_margin_off_its_path_is_replanned_from_where_it_is() -> None:
    """The path ahead blocked while the robot is inside its margin: the new path begins where
    the robot is and leaves the margin first (it used to be "no path" until the obstacle went)."""
    k = box_keeper()
    here = (3.0, 1.93)
    blocked = box_room()
    blocked[int(1.8 / CELL) : int(2.2 / CELL), int(4.2 / CELL) : int(4.6 / CELL)] = True
    u = k.update(blocked, position=here)
    assert u.changed and u.reason == "blocked"
    assert u.path.found, u.path.message
    assert np.allclose(u.path.points[0], here)
    assert k.planner is not None and k.planner.is_clear(u.path.points[1:])


def test_a_robot_inside_its_body_clearance_is_not_kept_going() -> None:
    """Closer than its own radius to the box (a bumper on it): the path is not kept, and no
    plan starts there."""
    k = box_keeper()
    here = (3.0, 1.86)
    assert _clearance_at(k, here) < 0.2
    u = k.update(box_room(), position=here)
    assert u.changed and u.reason == "no path"
    assert "from an obstacle" in u.path.message


@pytest.mark.parametrize("off", [0.0, 0.004, 0.03, 0.08])
def test_no_shorter_path_for_a_robot_at_its_goal(off: float) -> None:
    """A robot finishing its trip (short of its goal, or turning to its heading there) is not
    sent a "shorter" path of next to no length, map after map."""
    k = keeper()
    goal = k.goal
    assert goal is not None
    here = (goal[0] - off, goal[1])
    for _ in range(3):
        u = k.update(room(), position=here)
        assert not u.changed and u.reason == "kept", u.reason


def test_a_shorter_way_must_also_save_a_robots_width(monkeypatch) -> None:
    """15 % of a short remainder is a few centimetres: not worth a new path."""
    k = keeper()
    real_plan = RoomPlanner.plan
    here = (4.5, 2.0)  # a metre before the goal, on the straight
    left = float(np.hypot(*np.diff(remaining(k.path.points, here), axis=0).T).sum())

    def shorter(self, start, goal):
        p = real_plan(self, start, goal)
        return dataclasses.replace(p, length=left * 0.8)  # 20 % but 0.2 m shorter

    monkeypatch.setattr(RoomPlanner, "plan", shorter)
    u = k.update(room(), position=here)
    assert not u.changed and u.reason == "kept"


def test_a_path_into_a_goal_inside_the_tracking_allowance_is_kept() -> None:
    """The way into a goal that keeps the margin but not the tracking allowance (a service point
    placed to the margin) is no reason to replan: on each new map, wherever the robot is along
    the path, the path is kept, and a box on it still makes it replan."""
    k = PathKeeper(FRAME, robot_radius=0.2, margin=0.05, tracking=0.05)
    k.set_map(room())
    goal = (3.0, 1.22)  # 0.275 m below the table: clear of 0.25, inside 0.30
    u = k.set_goal((0.5, 2.0), goal)
    assert u.path.found and np.allclose(u.path.points[-1], goal), u.path.message
    assert k.planner is not None and not k.planner.is_clear(u.path.points)
    assert 0.25 <= u.path.clearance < 0.30
    pts = u.path.points
    blocked = room()
    blocked[int(3.5 / CELL) : int(3.7 / CELL), int(0.3 / CELL) : int(0.5 / CELL)] = True
    for i in range(len(pts) - 1):
        here = tuple((pts[i] + pts[i + 1]) / 2)
        u = k.update(blocked, here)
        assert (u.reason, u.changed) == ("kept", False), (i, here)
    c, r = (pts[1] + pts[2]) / 2 / CELL
    blocked[int(r) - 4 : int(r) + 4, int(c) - 4 : int(c) + 4] = True
    u = k.update(blocked, tuple(pts[0]))
    assert u.reason == "blocked" and u.changed

"""The planner in metres on a synthetic bedroom: radius + margin, clear "no path" answers."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from host.planning import escape
from host.planning.grid import GridFrame
from host.planning.gridsearch import astar
from host.planning.metric import RoomPlanner

CELL = 0.02  # metres
FRAME = GridFrame(CELL, origin=(0.0, 0.0))


def bedroom(door: float = 0.9) -> np.ndarray:
    """5 m x 4 m, a wall at x = 2.5 m joined to the outer walls with one door of `door` metres
    centred at y = 1.3 m, a bed and a wardrobe.  True = obstacle."""
    h, w = int(4.0 / CELL), int(5.0 / CELL)
    b = np.zeros((h, w), dtype=bool)
    b[:5], b[-5:], b[:, :5], b[:, -5:] = True, True, True, True
    x = int(2.5 / CELL)
    b[:, x - 4 : x + 4] = True
    y0, y1 = int((1.3 - door / 2) / CELL), int((1.3 + door / 2) / CELL)
    b[y0:y1, x - 4 : x + 4] = False
    b[int(2.6 / CELL) : int(3.6 / CELL), int(0.6 / CELL) : int(1.6 / CELL)] = True  # bed
    b[int(0.2 / CELL) : int(0.8 / CELL), int(3.8 / CELL) : int(4.6 / CELL)] = True  # wardrobe
    return b


def test_path_in_metres_keeps_the_robots_clearance() -> None:
    blocked = bedroom()
    planner = RoomPlanner(blocked, FRAME, robot_radius=0.25, margin=0.05)
    path = planner.plan((1.0, 2.0), (4.5, 3.5))
    assert path.found, path.message
    assert path.message == ""
    assert np.allclose(path.points[0], (1.0, 2.0)) and np.allclose(path.points[-1], (4.5, 3.5))
    assert path.length == pytest.approx(float(np.hypot(*np.diff(path.points, axis=0).T).sum()))
    # Clearance is kept at grid resolution: every cell the path touches is at least the
    # robot's radius + margin from an obstacle, to within half a cell.
    assert path.clearance >= 0.30 - CELL / 2 - 1e-9
    assert planner.is_clear(path.points)
    # Against grid A* on the same grown map: not much longer (any-angle can be shorter).
    cs, cg = FRAME.cell_of((1.0, 2.0)), FRAME.cell_of((4.5, 3.5))
    best = astar(planner.grid.roadmap.free[1:-1, 1:-1], cs, cg)
    assert best is not None
    assert path.length <= 1.10 * best * CELL


def test_gap_narrower_than_the_robot_is_a_clear_no_path() -> None:
    blocked = bedroom(door=0.6)
    planner = RoomPlanner(blocked, FRAME, robot_radius=0.35, margin=0.05)
    path = planner.plan((0.6, 1.0), (4.4, 3.4))
    assert not path.found
    m = re.fullmatch(
        r"no path: the gap at \((\d+\.\d\d), (\d+\.\d\d)\) is (\d+\.\d\d) m, "
        r"the robot needs (\d+\.\d\d) m",
        path.message,
    )
    assert m, path.message
    x, y, width, needed = map(float, m.groups())
    assert abs(x - 2.5) <= 0.1 and abs(y - 1.3) <= 0.1  # in the doorway
    assert width == pytest.approx(0.6, abs=2 * CELL)
    assert needed == pytest.approx(0.80)
    assert path.gap is not None and path.gap.width < path.gap.needed


def test_wide_enough_door_lets_the_same_robot_through() -> None:
    planner = RoomPlanner(bedroom(door=0.9), FRAME, robot_radius=0.35, margin=0.05)
    path = planner.plan((0.6, 1.0), (4.4, 3.4))
    assert path.found, path.message
    assert path.clearance >= 0.40 - CELL / 2 - 1e-9


@pytest.mark.parametrize(
    ("start", "pattern"),
    [
        ((1.0, 3.0), r"no path: the start \(1\.00, 3\.00\) is inside an obstacle"),
        ((0.15, 2.0), r"no path: the start \(0\.15, 2\.00\) is 0\.\d\d m from an obstacle, "
                      r"the robot needs 0\.30 m"),
        ((7.0, 1.0), r"no path: the start \(7\.00, 1\.00\) is outside the map"),
    ],
)  # fmt: skip
def test_bad_start_is_a_result_not_an_exception(start, pattern) -> None:
    planner = RoomPlanner(bedroom(), FRAME, robot_radius=0.25, margin=0.05)
    path = planner.plan(start, (4.5, 3.5))
    assert not path.found
    assert re.fullmatch(pattern, path.message), path.message


def test_walled_off_goal() -> None:
    blocked = bedroom()
    blocked[:, int(2.5 / CELL) - 4 : int(2.5 / CELL) + 4] = True  # brick up the door
    planner = RoomPlanner(blocked, FRAME, robot_radius=0.25, margin=0.05)
    path = planner.plan((0.5, 1.0), (4.5, 3.5))
    assert not path.found
    assert path.message == "no path: the goal is walled off from the start"


def test_a_reported_gap_is_always_narrower_than_the_robot() -> None:
    """Random rooms, robots and queries: whenever the planner gives up over a gap, that gap is
    narrower than the robot needs (the robot fitting through it would be a planner fault), and
    the printed widths say so too."""
    rng = np.random.default_rng(0)
    reported = 0
    for _ in range(150):
        h, w = rng.integers(60, 140, size=2)
        b = np.zeros((h, w), dtype=bool)
        b[0], b[-1], b[:, 0], b[:, -1] = True, True, True, True
        for _ in range(rng.integers(2, 9)):
            y, x = rng.integers(0, h), rng.integers(0, w)
            b[y : y + rng.integers(3, 40), x : x + rng.integers(3, 40)] = True
        planner = RoomPlanner(b, FRAME, robot_radius=float(rng.uniform(0.1, 0.35)), margin=0.05)
        for _ in range(10):
            start = (rng.uniform(0, w * CELL), rng.uniform(0, h * CELL))
            goal = (rng.uniform(0, w * CELL), rng.uniform(0, h * CELL))
            path = planner.plan(start, goal)
            assert "planner fault" not in path.message
            if path.gap is None:
                continue
            reported += 1
            assert path.gap.width < path.gap.needed, path.message
            m = re.search(r"is (\d+\.\d\d) m, the robot needs (\d+\.\d\d) m", path.message)
            assert m and float(m.group(1)) < float(m.group(2)), path.message
            # the gap is a place the robot could not pass, inside the map and in free space
            cell = FRAME.cell_of((path.gap.x, path.gap.y))
            assert not b[cell[1], cell[0]]
    assert reported >= 3


# -- a start inside the margin: the way out first -------------------------------------------------
def _clearance_at(planner: RoomPlanner, xy: tuple[float, float]) -> float:
    c = FRAME.cell_of(xy)
    return float(planner.roadmap.clearance[c[1] + 1, c[0] + 1]) * CELL


def _lead_and_rest(planner: RoomPlanner, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The path split where it first keeps the full clearance to the end."""
    for k in range(len(pts)):
        if planner.is_clear(pts[k:]):
            return pts[: k + 1], pts[k:]
    raise AssertionError(f"no part of the path keeps the clearance: {pts.tolist()}")


def test_a_start_inside_the_margin_leaves_it_first() -> None:
    """The robot a little too close to the bed (tracking, a fix off by a few cm): the path starts
    where it is, climbs straight out of the margin, and keeps the full clearance from there."""
    planner = RoomPlanner(bedroom(), FRAME, robot_radius=0.35, margin=0.05)
    start = (1.97, 3.1)  # 0.37 m from the bed's foot: inside 0.40, clear of the body's 0.35
    assert 0.35 <= _clearance_at(planner, start) < 0.40
    path = planner.plan(start, (0.6, 1.0))
    assert path.found, path.message
    assert np.allclose(path.points[0], start) and np.allclose(path.points[-1], (0.6, 1.0))
    lead, rest = _lead_and_rest(planner, path.points)
    assert len(lead) == 2  # one straight segment out
    out = lead[-1]
    assert _clearance_at(planner, tuple(out)) >= 0.40 - 1e-9
    assert lead[-1][0] > start[0]  # away from the bed, which is on the start's -x side
    assert np.hypot(*(out - np.asarray(start))) <= 0.06  # the margin's width, about
    assert planner.is_clear(rest)
    # the clearance said is the least along the whole path: the start's own, inside the margin
    assert 0.35 <= path.clearance < 0.40
    assert path.length == pytest.approx(float(np.hypot(*np.diff(path.points, axis=0).T).sum()))


def test_a_start_inside_the_robots_body_is_still_refused() -> None:
    planner = RoomPlanner(bedroom(), FRAME, robot_radius=0.35, margin=0.05)
    path = planner.plan((1.9, 3.1), (0.6, 1.0))  # 0.30 m from the bed: the bumper is in it
    assert not path.found
    want = (
        r"no path: the start \(1\.90, 3\.10\) is 0\.(29|30|31) m from an obstacle, "
        r"the robot needs 0\.40 m"
    )
    assert re.fullmatch(want, path.message), path.message


def test_a_goal_inside_the_margin_is_still_refused() -> None:
    """Only a start escapes: the robot is there already.  A goal must be a proper place."""
    planner = RoomPlanner(bedroom(), FRAME, robot_radius=0.35, margin=0.05)
    path = planner.plan((0.6, 1.0), (1.97, 3.1))
    assert not path.found
    assert path.message.startswith("no path: the goal (1.97, 3.10) is 0.3"), path.message


def test_a_pocket_with_no_way_out_of_the_margin_says_so() -> None:
    """A niche as wide as the body plus 2 cm: inside the margin everywhere, so no climb leads
    out of it, and the answer says that rather than naming a gap."""
    b = np.zeros((100, 150), dtype=bool)
    b[:5], b[-5:], b[:, :5], b[:, -5:] = True, True, True, True
    b[20:80, 5:60] = True  # a block, with the niche cut into it, open on the room's side
    b[40:60, 30:60] = False  # 20 cells = 0.40 m wide, 30 cells deep
    planner = RoomPlanner(b, FRAME, robot_radius=0.18, margin=0.05)
    start = (40 * CELL, 50 * CELL)  # deep in the niche, half way across: 0.20 m each side
    assert 0.18 <= _clearance_at(planner, start) < 0.23
    path = planner.plan(start, (2.5, 1.0))
    assert not path.found
    assert path.message.endswith("and no way out of its margin from there"), path.message


def _random_room(rng: np.random.Generator) -> np.ndarray:
    """A walled room of 60-120 cells a side with 2-6 boxes of furniture (True: blocked)."""
    h, w = rng.integers(60, 120, size=2)
    b = np.zeros((h, w), dtype=bool)
    b[0], b[-1], b[:, 0], b[:, -1] = True, True, True, True
    for _ in range(rng.integers(2, 7)):
        y, x = rng.integers(0, h), rng.integers(0, w)
        b[y : y + rng.integers(3, 30), x : x + rng.integers(3, 30)] = True
    return b


@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=30, deadline=None)
def test_starts_in_the_margin_escape_and_starts_in_the_body_never_do(seed: int) -> None:
    """Random rooms and robots, starts drawn from the margin and from inside the body: a start
    in the body is always refused; one in the margin is refused only when no climb leads out of
    the margin, and otherwise (its way out in the goal's free region) it is planned: from the
    start itself, never closer than the body to anything, out of the margin within a short
    way, and with the full clearance after."""
    rng = np.random.default_rng(seed)
    b = _random_room(rng)
    radius, margin = float(rng.uniform(0.1, 0.3)), float(rng.uniform(0.03, 0.1))
    planner = RoomPlanner(b, FRAME, robot_radius=radius, margin=margin)
    padded = planner.roadmap.clearance
    clear = padded[1:-1, 1:-1] * CELL
    in_margin = np.argwhere((clear >= radius) & (clear < radius + margin) & ~b)
    in_body = np.argwhere((clear < radius) & ~b)
    region, _ = ndimage.label(planner.roadmap.free[1:-1, 1:-1])  # 4-connected: surely joined
    goals = np.argwhere(region > 0)
    if not len(goals):
        return
    gr, gc = goals[rng.integers(len(goals))]
    goal = ((gc + 0.5) * CELL, (gr + 0.5) * CELL)
    for r, c in in_body[rng.permutation(len(in_body))[:5]]:
        start = ((c + rng.uniform(0.05, 0.95)) * CELL, (r + rng.uniform(0.05, 0.95)) * CELL)
        assert not planner.plan(start, goal).found
    for r, c in in_margin[rng.permutation(len(in_margin))[:8]]:
        start = ((c + rng.uniform(0.05, 0.95)) * CELL, (r + rng.uniform(0.05, 0.95)) * CELL)
        need = planner.grid.required
        out = escape.climb(padded, (r + 1, c + 1), need, radius / CELL, 10**6)
        if out is not None and region[out[-1][0] - 1, out[-1][1] - 1] != region[gr, gc]:
            continue  # another free region: its no-path answer is test_a_reported_gap's
        path = planner.plan(start, goal)
        if not path.found:  # no climb out at all, or a long one (the planner's is short)
            assert path.message.endswith("no way out of its margin from there"), path.message
            assert out is None or len(out) > 5
            continue
        assert np.allclose(path.points[0], start)
        lead, rest = _lead_and_rest(planner, path.points)
        assert planner.clearance_units(FRAME.to_units(lead)) * CELL >= radius - 1e-9
        assert planner.is_clear(rest)
        # the climb is at most the margin's width over a cell's diagonal each step, and some
        assert float(np.hypot(*np.diff(lead, axis=0).T).sum()) <= 2 * margin + 6 * CELL


# -- a start a few cm inside the body: the camera's error near a wall -----------------------------
def test_a_start_just_inside_the_body_escapes_slowly_within_the_pose_tolerance() -> None:
    """The fault seen end to end: the base coasted to rest with its centre 0.34 m from the bed
    (radius 0.35 + margin 0.05).  Within the camera's 5 cm pose tolerance the path begins with
    a climb straight away from the bed, marked as the escape leg, and keeps the full clearance
    after it; without a tolerance the same start is refused as before."""
    start = (1.93, 3.1)  # the bed's foot is at x = 1.6 m: 0.33 m
    strict = RoomPlanner(bedroom(), FRAME, robot_radius=0.35, margin=0.05)
    assert 0.32 <= _clearance_at(strict, start) < 0.35
    refused = strict.plan(start, (0.6, 1.0))
    assert not refused.found and "the robot needs 0.40 m" in refused.message
    planner = RoomPlanner(bedroom(), FRAME, robot_radius=0.35, margin=0.05, pose_tolerance=0.05)
    path = planner.plan(start, (0.6, 1.0))
    assert path.found, path.message
    assert np.allclose(path.points[0], start) and np.allclose(path.points[-1], (0.6, 1.0))
    assert path.escape >= 2
    leg = path.points[: path.escape]
    assert _clearance_at(planner, tuple(leg[-1])) >= 0.40 - 1e-9  # out of the margin too
    assert np.all(np.diff(leg[:, 0]) > 0)  # every step away from the bed (-x of the start)
    assert np.allclose(leg[:, 1], start[1], atol=CELL)  # straight out, not along the bed
    clear = [_clearance_at(planner, tuple(p)) for p in leg]
    assert clear == sorted(clear)  # up the clearance, never back towards the bed
    assert float(np.hypot(*np.diff(leg, axis=0).T).sum()) <= 0.10  # a few cm
    assert planner.is_clear(path.points[path.escape - 1 :])
    # a start already clear of the body has no slow leg
    assert planner.plan((1.97, 3.1), (0.6, 1.0)).escape == 0
    assert planner.plan((1.0, 2.0), (0.6, 1.0)).escape == 0


def test_a_start_deeper_in_the_body_than_the_tolerance_does_not_move() -> None:
    planner = RoomPlanner(bedroom(), FRAME, robot_radius=0.35, margin=0.05, pose_tolerance=0.05)
    path = planner.plan((1.88, 3.1), (0.6, 1.0))  # 0.28 m from the bed: 7 cm inside the body
    assert not path.found and path.escape == 0
    want = (
        r"no path: the start \(1\.88, 3\.10\) is 0\.2[789] m from an obstacle, the robot needs "
        r"0\.40 m: 0\.0[678] m inside the robot's body, more than the camera's 0\.05 m pose "
        r"tolerance, so it does not move by itself"
    )
    assert re.fullmatch(want, path.message), path.message


@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=20, deadline=None)
def test_starts_inside_the_body_escape_only_within_the_tolerance(seed: int) -> None:
    """Random rooms and robots: a start inside the body by more than the pose tolerance is
    always refused, saying so; one within it is refused only when no climb leads out, and
    otherwise planned with an escape leg that starts at the start, never loses clearance, ends
    with the full clearance and is short; everything after it keeps the full clearance."""
    rng = np.random.default_rng(seed)
    b = _random_room(rng)
    radius, margin = float(rng.uniform(0.12, 0.3)), float(rng.uniform(0.03, 0.1))
    tol = float(rng.uniform(0.02, 0.08))
    planner = RoomPlanner(b, FRAME, robot_radius=radius, margin=margin, pose_tolerance=tol)
    clear = planner.roadmap.clearance[1:-1, 1:-1] * CELL
    near = np.argwhere((clear >= radius - tol) & (clear < radius) & ~b)
    deep = np.argwhere((clear > 0) & (clear < radius - tol) & ~b)
    goals = np.argwhere(planner.roadmap.free[1:-1, 1:-1])
    if not len(goals):
        return
    gr, gc = goals[rng.integers(len(goals))]
    goal = ((gc + 0.5) * CELL, (gr + 0.5) * CELL)
    for r, c in deep[rng.permutation(len(deep))[:4]]:
        path = planner.plan(((c + 0.5) * CELL, (r + 0.5) * CELL), goal)
        assert not path.found and path.message.endswith("so it does not move by itself")
    for r, c in near[rng.permutation(len(near))[:6]]:
        start = ((c + rng.uniform(0.05, 0.95)) * CELL, (r + rng.uniform(0.05, 0.95)) * CELL)
        path = planner.plan(start, goal)
        if not path.found:
            assert (
                "no way out of its margin" in path.message
                or "gap" in path.message
                or ("walled off" in path.message)
            ), path.message
            continue
        assert path.escape >= 2 and np.allclose(path.points[0], start)
        leg = path.points[: path.escape]
        along = [_clearance_at(planner, tuple(p)) for p in leg]
        assert along == sorted(along)
        assert along[-1] >= radius + margin - 1e-9
        assert float(np.hypot(*np.diff(leg, axis=0).T).sum()) <= 2 * (margin + tol) + 6 * CELL
        assert planner.is_clear(path.points[path.escape - 1 :])


# -- the tracking allowance: paths keep it, goals need only the margin ----------------------------
def test_paths_keep_the_tracking_allowance_and_a_goal_in_it_is_reached_straight_in() -> None:
    """With a 3 cm tracking allowance a path keeps radius + margin + 3 cm, but a service point
    placed to the margin (0.41 m from the bed's side: inside 0.43, clear of 0.40) is still a
    goal: the path ends with a short way in from the full clearance, never closer than the
    margin."""
    planner = RoomPlanner(bedroom(), FRAME, robot_radius=0.35, margin=0.05, tracking=0.03)
    assert planner.kept == pytest.approx(0.40) and planner.needed == pytest.approx(0.43)
    goal = (1.1, 2.19)  # the bed's side is at y = 2.6
    assert 0.40 <= _clearance_at(planner, goal) < 0.43
    path = planner.plan((0.6, 1.0), goal)
    assert path.found, path.message
    assert np.allclose(path.points[0], (0.6, 1.0)) and np.allclose(path.points[-1], goal)
    for k in range(len(path.points) - 1, 0, -1):  # the way in: the part short of full clearance
        if planner.is_clear(path.points[:k]):
            break
    way_in = path.points[k - 1 :]
    assert float(np.hypot(*np.diff(way_in, axis=0).T).sum()) <= 0.15
    assert planner.clearance_units(FRAME.to_units(way_in)) * CELL >= 0.40 - 1e-9
    assert path.clearance >= 0.40 - 1e-9
    # the same goal without the allowance needs no way in; a goal inside the margin is refused
    plain = RoomPlanner(bedroom(), FRAME, robot_radius=0.35, margin=0.05)
    assert plain.plan((0.6, 1.0), goal).found and plain.is_clear(
        plain.plan((0.6, 1.0), goal).points
    )
    refused = planner.plan((0.6, 1.0), (1.1, 2.22))
    assert not refused.found
    assert re.fullmatch(
        r"no path: the goal \(1\.10, 2\.22\) is 0\.3\d m from an obstacle, "
        r"the robot needs 0\.40 m",
        refused.message,
    ), refused.message


def test_a_door_the_margin_passes_but_not_the_allowance_is_a_gap_that_says_so() -> None:
    """A 0.84 m door: wide enough for radius + margin (0.80), not for the tracked path (0.86)."""
    plain = RoomPlanner(bedroom(door=0.84), FRAME, robot_radius=0.35, margin=0.05)
    assert plain.plan((0.6, 1.0), (4.4, 3.4)).found
    tracked = RoomPlanner(bedroom(door=0.84), FRAME, robot_radius=0.35, margin=0.05, tracking=0.03)
    path = tracked.plan((0.6, 1.0), (4.4, 3.4))
    assert not path.found and path.gap is not None
    assert path.message.endswith("the robot needs 0.86 m"), path.message

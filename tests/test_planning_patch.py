"""Small changes patched into a planner: the same answers as a planner built afresh."""

from __future__ import annotations

import numpy as np
import pytest
from test_planning_support import path_is_valid

from host.planning import patch
from host.planning.gridsearch import astar
from host.planning.planner import GridPlanner


def room(rng: np.random.Generator, h: int = 90, w: int = 120) -> np.ndarray:
    """True = free: walls round it, a wall with a door, a few pieces of furniture."""
    free = np.ones((h, w), dtype=bool)
    free[:2], free[-2:], free[:, :2], free[:, -2:] = False, False, False, False
    x = int(rng.integers(40, 80))
    free[:, x : x + 2] = False
    door = int(rng.integers(10, h - 25))
    free[door : door + 14, x : x + 2] = True
    for _ in range(int(rng.integers(2, 6))):
        y0, x0 = int(rng.integers(0, h - 10)), int(rng.integers(0, w - 10))
        free[y0 : y0 + int(rng.integers(4, 20)), x0 : x0 + int(rng.integers(4, 20))] = False
    return free


def box_change(rng: np.random.Generator, free: np.ndarray, side: int) -> np.ndarray:
    new = free.copy()
    h, w = free.shape
    y, x = int(rng.integers(2, h - side - 2)), int(rng.integers(2, w - side - 2))
    new[y : y + side, x : x + side] = bool(rng.random() < 0.3)  # mostly a box appearing
    return new


@pytest.mark.parametrize("required", [0.0, 3.0])
def test_patched_planner_answers_like_a_fresh_one(required: float) -> None:
    rng = np.random.default_rng(int(required) + 1)
    patched_any = 0
    ratios = []
    for _ in range(12):
        free = room(rng)
        planner = GridPlanner(free, required)
        for _ in range(4):
            free = box_change(rng, free, int(rng.integers(4, 12)))
            how = planner.update(free)
            patched_any += how == "patched"
            fresh = GridPlanner(free, required)
            grown = fresh.roadmap.free[1:-1, 1:-1]  # the robot's free space, as a fresh build
            assert np.array_equal(planner.roadmap.free, fresh.roadmap.free), how
            cells = np.argwhere(grown)
            for _ in range(8):
                (r0, c0), (r1, c1) = cells[rng.integers(len(cells), size=2)]
                s, g = (int(c0), int(r0)), (int(c1), int(r1))
                a, b = planner.plan(s, g), fresh.plan(s, g)
                assert a.found == b.found == (astar(grown, s, g) is not None), (how, s, g)
                if a.found:
                    assert path_is_valid(grown, a.points), (how, s, g)
                    ratios.append(a.length / max(b.length, 1e-9))
    assert patched_any >= 20  # the patch did the work, not rebuilds
    # Lengths against a fresh build (measured: median 1.00, p95 1.14-1.20): a patch joins the
    # rims of the change by grid paths, and a removed box's room is used only where an edge
    # crosses it, until the next rebuild.
    assert float(np.median(ratios)) <= 1.02
    assert float(np.percentile(ratios, 95)) <= 1.30


def test_changed_box() -> None:
    a = np.ones((20, 30), dtype=bool)
    b = a.copy()
    assert patch.changed_box(a, b) is None
    b[3:7, 10:12] = False
    b[5, 20] = False
    assert patch.changed_box(a, b) == (3, 7, 10, 21)


def test_a_big_change_rebuilds_and_one_opening_a_wall_too() -> None:
    free = np.ones((200, 200), dtype=bool)
    free[:, 100:102] = False  # two rooms, no door
    planner = GridPlanner(free)
    assert not planner.plan((10, 10), (190, 10)).found
    door = free.copy()
    door[50:60, 100:102] = True  # a door: two regions become one
    assert planner.update(door) == "rebuilt"
    assert planner.plan((10, 10), (190, 10)).found
    big = door.copy()
    big[100:200, 0:100] = False
    assert planner.update(big) == "rebuilt"
    assert planner.update(big) == "unchanged"


@pytest.mark.parametrize("required", [0.0, 3.0])
def test_a_box_that_goes_keeps_the_roadmap_and_its_room_is_used(required: float) -> None:
    """A change that only frees cells cuts nothing: the roadmap stays as it was, every answer
    still solves what a fresh build solves, and a path through where the box was is taken."""
    rng = np.random.default_rng(7)
    free = np.ones((80, 100), dtype=bool)
    free[:2], free[-2:], free[:, :2], free[:, -2:] = False, False, False, False
    free[30:50, 60:70] = False  # a cupboard
    boxed = free.copy()
    boxed[34:46, 40:52] = False  # a box 8 cells from it: the diagram runs between the two
    planner = GridPlanner(boxed, required)
    r, c = np.divmod(planner.index.dense.flat, planner.index.w)
    near = (r >= 34 - 4) & (r < 46 + 6) & (c >= 40 - 4) & (c < 52 + 6)  # padded, grown
    assert near.any()  # edges run by the box: a patch that cut would cut them
    edges = planner.index.n_edges
    assert planner.update(free) == "patched"
    assert planner.index.patches == 1
    fresh = GridPlanner(free, required)
    grown = fresh.roadmap.free[1:-1, 1:-1]
    assert np.array_equal(planner.roadmap.free, fresh.roadmap.free)
    assert planner.index.n_edges == edges  # nothing was cut or joined
    s, g = (30, 40), (56, 40)  # straight through the box's old place
    a = planner.plan(s, g)
    assert a.found and path_is_valid(grown, a.points)
    assert a.length <= fresh.plan(s, g).length * 1.05
    cells = np.argwhere(grown)
    for _ in range(30):
        (r0, c0), (r1, c1) = cells[rng.integers(len(cells), size=2)]
        s, g = (int(c0), int(r0)), (int(c1), int(r1))
        a = planner.plan(s, g)
        assert a.found == (astar(grown, s, g) is not None), (s, g)
        if a.found:
            assert path_is_valid(grown, a.points), (s, g)

"""Small changes patched into a planner: the same answers as a planner built afresh."""

from __future__ import annotations

import numpy as np
import pytest
from test_planning_support import MOVINGAI, path_is_valid

from host.planning import bench_cli, movingai, patch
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
            assert how in ("patched", "unchanged")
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
        # Random boxes, some shutting the door or opening it again: every one patched, and no
        # query rebuilt (what 2 of 40 of the bench's changes did before).
        assert planner.rebuilds == {"scheduled": 0, "refused": 0, "stale": 0, "shape": 0}
    assert patched_any >= 30  # the rest changed nothing (a box where the map was blocked)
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


def test_a_big_change_rebuilds() -> None:
    free = np.ones((200, 200), dtype=bool)
    free[:, 100:102] = False
    planner = GridPlanner(free)
    big = free.copy()
    big[100:200, 0:100] = False
    assert planner.update(big) == "rebuilt"
    assert planner.rebuilds["refused"] == 1
    assert planner.update(big) == "unchanged"


@pytest.mark.parametrize("required", [0.0, 3.0])
def test_a_door_that_opens_and_closes_is_patched(required: float) -> None:
    """Two regions become one (a door opens in a wall) and one becomes two again: both patched,
    the regions relabelled and the roadmaps bridged, and no query rebuilds."""
    free = np.ones((200, 200), dtype=bool)
    free[:, 100:102] = False  # two rooms, no door
    planner = GridPlanner(free, required)
    assert not planner.plan((10, 10), (190, 10)).found
    door = free.copy()
    door[50:60, 100:102] = True
    assert planner.update(door) == "patched"
    a, b = planner.plan((10, 10), (190, 10)), GridPlanner(door, required).plan((10, 10), (190, 10))
    assert a.found and b.found
    assert path_is_valid(planner.roadmap.free[1:-1, 1:-1], a.points)
    assert a.length <= b.length * 1.05
    assert planner.update(free) == "patched"  # the door shuts again
    assert not planner.plan((10, 10), (190, 10)).found
    assert planner.plan((10, 10), (90, 190)).found and planner.plan((110, 5), (190, 190)).found
    assert planner.rebuilds == {"scheduled": 0, "refused": 0, "stale": 0, "shape": 0}


def like_fresh(planner: GridPlanner, free: np.ndarray, rng: np.random.Generator, pairs: int,
               ratios: list[float]) -> None:  # fmt: skip
    """The patched planner answers as a planner built afresh on `free`: the same free cells,
    the same free regions (as a partition), a path exactly when there is one, every path valid;
    the lengths against the fresh one's go to `ratios`."""
    fresh = GridPlanner(free, planner.required)
    assert np.array_equal(planner.roadmap.free, fresh.roadmap.free)
    grown = fresh.roadmap.free[1:-1, 1:-1]
    mine, theirs = planner.index.region, fresh.index.region
    both = mine.astype(np.int64) * (int(theirs.max()) + 1) + theirs  # a bijection: as many
    assert np.unique(both).size == np.unique(mine).size == np.unique(theirs).size  # as either
    cells = np.argwhere(grown)
    for _ in range(pairs):
        (r0, c0), (r1, c1) = cells[rng.integers(len(cells), size=2)]
        s, g = (int(c0), int(r0)), (int(c1), int(r1))
        a, b = planner.plan(s, g), fresh.plan(s, g)
        assert a.found == b.found, (s, g)
        if a.found:
            assert path_is_valid(grown, a.points), (s, g)
            ratios.append(a.length / max(b.length, 1e-9))


@pytest.mark.parametrize(
    ("name", "required", "sides"),
    [("8room_000", 0.0, (2, 8)), ("8room_003", 0.0, (2, 8)), ("room 640x480", 17.5, (15, 40))],
)
def test_boxes_on_real_maps_all_patched(name: str, required: float, sides: tuple[int, int]) -> None:
    """Real maps: Moving AI's 8room (tests/data: rooms 7 cells wide, doors of a cell or two) for
    a point robot, and the bench's 640x480 room for the nightstand (17.5 cells of clearance).
    Boxes appear on paths and stay, others go, some in doorways (a region splits, two join);
    every change is patched, none rebuilds, not even in a query, and every answer is a fresh
    build's."""
    if name.startswith("8room"):
        free = movingai.load_map(f"{MOVINGAI}/{name}.map")
    else:
        from bench.planning import room_mask

        free = room_mask()
    rng = np.random.default_rng(11)
    planner = GridPlanner(free, required)
    boxes: list[tuple[int, int, int]] = []
    ratios: list[float] = []
    now = free.copy()
    for step in range(24):
        if boxes and rng.random() < 0.4:  # one goes
            y, x, side = boxes.pop(int(rng.integers(len(boxes))))
            now = now.copy()
            now[y : y + side, x : x + side] = free[y : y + side, x : x + side]
        else:  # one appears on a path
            cells = np.argwhere(planner.roadmap.free[1:-1, 1:-1])
            for _ in range(50):
                (r0, c0), (r1, c1) = cells[rng.integers(len(cells), size=2)]
                path = planner.plan((int(c0), int(r0)), (int(c1), int(r1)))
                if path.found and path.length > 40:
                    break
            k = len(path.points) // 2  # the middle of the middle segment
            x, y = ((path.points[k - 1] + path.points[k]) / 2).astype(int)
            side = int(rng.integers(*sides))
            y, x = (
                int(np.clip(y - side // 2, 0, free.shape[0] - 1 - side)),
                int(np.clip(x - side // 2, 0, free.shape[1] - 1 - side)),
            )
            boxes.append((y, x, side))
            now = now.copy()
            now[y : y + side, x : x + side] = False
        assert planner.update(now) == "patched", step
        like_fresh(planner, now, rng, 6, ratios)
    assert planner.rebuilds == {"scheduled": 0, "refused": 0, "stale": 0, "shape": 0}
    assert float(np.median(ratios)) <= 1.02
    assert float(np.percentile(ratios, 95)) <= 1.35


def test_the_bench_changes_that_fell_back_are_patched() -> None:
    """The bench's small changes (bench/planning.py: the 640x480 room, a 0.5 m box on the
    nightstand's path appears then goes, seed 1): two of them used to rebuild, one a box whose
    edges jumped across the window's rim, one the box that closed the only way the roadmap
    knew (a door the last rebuild did not go through); now only the scheduled rebuild (every
    32nd patch) is one, and a query never is."""
    from bench.planning import CELL, ROBOT, random_pairs, room_mask

    free = room_mask()
    got = bench_cli.small_changes(free, random_pairs(free, 40, 5), ROBOT / CELL, 20, 25, seed=1)
    assert got["update_changes"] == 40
    assert got["update_rebuilt_refused"] == 0 and got["update_rebuilt_stale"] == 0
    assert got["update_rebuilt"] == got["update_rebuilt_scheduled"] <= 1
    assert got["update_invalid_paths"] == 0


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

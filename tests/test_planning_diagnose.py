"""The no-path diagnosis (host/planning/diagnose.py): every query with start and goal in different
regions of the robot's free space gets its answer, never an exception, and the answer is the
widest way's narrowest point."""

from __future__ import annotations

import re

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from host.planning import diagnose
from host.planning.grid import GridFrame
from host.planning.metric import RoomPlanner

CELL = 0.02
FRAME = GridFrame(CELL)


def _joined(clearance: np.ndarray, s: int, g: int, above: float, strict: bool) -> bool:
    mask = (clearance > above) if strict else (clearance >= above)
    lab = cv2.connectedComponents(mask.astype(np.uint8), connectivity=4)[1].ravel()
    return bool(lab[s] == lab[g])


def test_a_gap_passed_by_a_diagonal_step_is_found() -> None:
    """Two wide places meet only corner to corner, with a narrower cell on either side of the
    corner: the shortest 8-connected way steps diagonally between those two cells and never
    enters one, yet they are the gap (the robot's reachability is 4-connected).  This raised
    IndexError (no cell of the gap's width on the way) instead of naming the gap."""
    c = np.array(
        [
            [0, 0, 0, 0, 0, 0],
            [0, 2, 2, 0, 0, 0],
            [0, 2, 2, 1, 0, 0],
            [0, 0, 1, 2, 2, 0],
            [0, 0, 0, 2, 2, 0],
            [0, 0, 0, 0, 0, 0],
        ],
        dtype=np.float32,
    )
    w = c.shape[1]
    neck = diagnose.widest_gap(c, 1 * w + 1, 4 * w + 4)
    assert neck is not None
    assert neck.clearance == 1.0
    assert neck.cell in (2 * w + 3, 3 * w + 2)  # one of the two cells beside the corner


def _room(seed: int) -> tuple[np.ndarray, float]:
    """A walled room with round and slanted furniture (diagonal pinches), and a robot radius."""
    rng = np.random.default_rng(seed)
    h, w = (int(v) for v in rng.integers(40, 90, size=2))
    b = np.zeros((h, w), np.uint8)
    b[0], b[-1], b[:, 0], b[:, -1] = 1, 1, 1, 1
    for _ in range(int(rng.integers(3, 10))):
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        if rng.random() < 0.5:
            cv2.circle(b, (x, y), int(rng.integers(2, 12)), 1, -1)
        else:
            end = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            cv2.line(b, (x, y), end, 1, int(rng.integers(1, 4)))
    return b.astype(bool), float(rng.uniform(0.05, 0.22))


@settings(max_examples=20, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_every_query_across_regions_gets_its_diagnosis(seed: int) -> None:
    """Random rooms; start and goal drawn from different 4-connected regions of the robot's free
    space.  Every such query answers "no path" with a reason, never raises, and the gap it names
    is the widest way's narrowest point: start and goal are joined at its clearance and not
    above it, the cell is free and has that clearance, and it is narrower than the robot."""
    blocked, radius = _room(seed)
    planner = RoomPlanner(blocked, FRAME, robot_radius=radius, margin=0.02)
    clearance = planner.roadmap.clearance
    pw = clearance.shape[1]
    required = planner.needed / CELL
    regions = cv2.connectedComponents((clearance >= required).astype(np.uint8), connectivity=4)
    n, lab = regions[0], regions[1]
    if n < 3:  # one region (or none): nothing to ask across
        return
    rng = np.random.default_rng(seed)
    cells = [np.flatnonzero(lab.ravel() == k) for k in range(1, n)]
    for _ in range(12):
        a, b = rng.choice(n - 1, size=2, replace=False)
        s, g = int(rng.choice(cells[a])), int(rng.choice(cells[b]))
        start = FRAME.to_world((s % pw - 0.5, s // pw - 0.5))
        goal = FRAME.to_world((g % pw - 0.5, g // pw - 0.5))
        path = planner.plan(tuple(start), tuple(goal))
        assert not path.found
        assert path.message.startswith("no path: "), path.message
        assert "planner fault" not in path.message, path.message
        neck = diagnose.widest_gap(clearance, s, g)
        if neck is None:
            assert path.message == "no path: the goal is walled off from the start"
            assert not _joined(clearance, s, g, 0.0, strict=True)
            continue
        assert re.match(r"no path: the gap at \(.+\) is \d+\.\d\d m, the robot needs", path.message)
        assert path.gap is not None and path.gap.width < path.gap.needed
        assert 0.0 < neck.clearance < required
        assert float(clearance.ravel()[neck.cell]) == neck.clearance
        assert _joined(clearance, s, g, neck.clearance, strict=False)
        assert not _joined(clearance, s, g, neck.clearance, strict=True)

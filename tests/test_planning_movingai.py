"""The roadmap planner on the Moving AI 8room maps: success, validity, length, speed."""

from __future__ import annotations

import statistics
import time

import numpy as np
import pytest
from test_planning_support import MAPS, MOVINGAI, QUERY_CPU_MS, path_is_valid, spread

from host.planning import movingai
from host.planning.planner import GridPlanner

SAMPLE = 100  # per map in the default run; every problem in the slow run


def check_map(name: str, n: int | None) -> dict[str, float]:
    free = movingai.load_map(f"{MOVINGAI}/{name}.map")
    problems = movingai.load_scen(f"{MOVINGAI}/{name}.map.scen")
    if n is not None:
        problems = spread(problems, n)
    planner = GridPlanner(free)
    ratios, times = [], []
    for p in problems:
        # CPU time: the work a query costs, which a loaded machine's scheduler can't inflate
        # by an order of magnitude as it does wall time.
        t0 = time.process_time()
        res = planner.plan(p.start, p.goal)
        times.append((time.process_time() - t0) * 1e3)
        # Every scenario problem is solvable (the file gives its optimum): all must be found.
        assert res.found, (name, p, res.reason)
        assert np.allclose(res.points[0], np.add(p.start, 0.5))
        assert np.allclose(res.points[-1], np.add(p.goal, 0.5))
        assert path_is_valid(free, res.points), (name, p, res.points.tolist())
        assert res.length == pytest.approx(
            float(np.hypot(*np.diff(res.points, axis=0).T).sum()), rel=1e-9
        )
        if p.optimal > 0:
            # Any-angle paths may beat the octile optimum, but never the straight line.
            assert res.length >= float(np.hypot(*np.subtract(p.goal, p.start))) - 1e-9
            ratios.append(res.length / p.optimal)
    return {
        "median_ratio": statistics.median(ratios),
        "p95_ratio": float(np.percentile(ratios, 95)),
        "median_cpu_ms": statistics.median(times),
    }


@pytest.mark.parametrize("name", MAPS)
def test_sample_of_every_map(name: str, held) -> None:
    stats = check_map(name, SAMPLE)
    # The README's figures (all 2 414 problems of the five maps): median 0.98-0.99, p95 1.02; a
    # sample of 100 per map keeps close to them (0.982-0.992 and 1.014-1.020 measured).
    assert stats["median_ratio"] <= 1.00, stats
    assert stats["p95_ratio"] <= 1.05, stats
    # CPU time: the bench has the wall time.
    held(f"{name}: median query CPU time", stats["median_cpu_ms"], "<=", QUERY_CPU_MS, "ms")


@pytest.mark.slow
@pytest.mark.parametrize("name", MAPS)
def test_every_problem_of_every_map(name: str, held) -> None:
    stats = check_map(name, None)
    assert stats["median_ratio"] <= 1.00, stats
    assert stats["p95_ratio"] <= 1.04, stats
    held(f"{name}: median query CPU time", stats["median_cpu_ms"], "<=", QUERY_CPU_MS, "ms")


def test_robot_radius_closes_one_cell_doors() -> None:
    """With a radius of one cell no 8room doorway (one cell wide) is passable: a clear answer."""
    free = movingai.load_map(f"{MOVINGAI}/8room_000.map")
    planner = GridPlanner(free, required=1.0)
    p = movingai.load_scen(f"{MOVINGAI}/8room_000.map.scen")[-1]
    res = planner.plan(p.start, p.goal)
    assert not res.found
    assert res.reason.startswith("no path")

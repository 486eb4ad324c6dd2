"""`nightstand bench planner`: the roadmap planner on a Moving AI map and scenario file.

    nightstand bench planner --map FILE.map --scen FILE.scen [--limit N] [--robot-radius CELLS]
                             [--json]
    python -m host.planning.bench_cli --map ... --scen ... --json

Plans every problem (or the first N) on the map's grid: cell = 1 unit, 8-connected geometry, no
passing between diagonally blocked cells, robot radius 0 by default (any free cell will do; with
radius r a cell must be at least r from every obstacle).  With --json it prints one object per
problem, points in cell units with cell (c, r) centred at (c + 0.5, r + 0.5):

    {"start": [x, y], "goal": [x, y], "found": bool, "path": [[x, y], ...], "length": float,
     "optimal": float, "plan_ms": float}

and a last line {"summary": {...}}.  `plan_ms` is the query alone.  `roadmap_build_ms` is
everything a new map costs before the first query can be answered (the median of --builds warm
builds; `voronoi_graph_ms` and `query_index_ms` are its two parts).  `update_ms` is a small
change: a box of --box cells appears on a problem's path away from its start and goal, the
planner takes the new map and plans the problem again, then the box goes and the same again
(median over 2 x --changes).  The `_cpu_ms` figures are the same in CPU time (less inflated by
a loaded machine; `update_appear_cpu_ms` and `update_go_cpu_ms` split the changes by kind);
`update_rebuilt_scheduled`, `_refused` and `_stale` count the changes that were rebuilds, by
cause (GridPlanner.rebuilds).
`peak_rss_mb` is the process's peak memory.  Ratios are length
over the scenario's octile optimum; the planner's paths are any-angle, so a ratio may be below 1.
A missing or malformed file, or a scenario made for another map, is one line on stderr and exit
status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import sys
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from . import movingai, voronoi
from .planner import GridPlanner

CHANGES = 20
BOX = 25
BUILDS = 5


def run(
    map_path: str,
    scen_path: str,
    limit: int | None = None,
    robot_radius: float = 0.0,
    changes: int = CHANGES,
    box: int = BOX,
    builds: int = BUILDS,
    seed: int = 0,
) -> Iterator[dict[str, Any]]:
    """One dict per problem, then {"summary": ...}.  Raises MovingAIError for bad files."""
    free = movingai.load_map(map_path)
    problems = movingai.load_scen(scen_path)
    movingai.check_scen(problems, free, map_path)
    every = problems  # changes are placed on paths of the whole file, --limit or not
    problems = problems[:limit]
    # Everything before the first query can be answered, median of warm builds (the first,
    # cold one pays for imports and page faults and is given apart).
    planner = GridPlanner(free, required=robot_radius)
    first_ms = planner.build_ms
    total, cpu, graph, index = [], [], [], []
    for _ in range(builds):
        c0 = time.process_time()
        planner = GridPlanner(free, required=robot_radius)
        cpu.append((time.process_time() - c0) * 1e3)
        total.append(planner.build_ms)
        graph.append(planner.roadmap.build_ms)
        index.append(planner.index.build_ms)
    ratios, times, found = [], [], 0
    for p in problems:
        t0 = time.perf_counter()
        res = planner.plan(p.start, p.goal)
        ms = (time.perf_counter() - t0) * 1e3
        times.append(ms)
        if res.found:
            found += 1
            if p.optimal > 0:
                ratios.append(res.length / p.optimal)
        row: dict[str, Any] = {
            "start": list(p.start),
            "goal": list(p.goal),
            "found": res.found,
            "path": np.round(res.points, 4).tolist(),
            "length": round(res.length, 6),
            "optimal": p.optimal,
            "plan_ms": round(ms, 4),
        }
        if not res.found:
            row["reason"] = res.reason
        yield row
    upd = small_changes(free, every, robot_radius, changes, box, seed)
    yield {
        "summary": {
            "problems": len(problems),
            "success_rate": found / len(problems) if problems else 1.0,
            "median_ratio": _pct(ratios, 50),
            "p95_ratio": _pct(ratios, 95),
            "median_plan_ms": _pct(times, 50),
            "p95_plan_ms": _pct(times, 95),
            "roadmap_build_ms": _pct(total, 50),
            "roadmap_build_cpu_ms": _pct(cpu, 50),
            "first_build_ms": round(first_ms, 3),
            "voronoi_graph_ms": _pct(graph, 50),
            "query_index_ms": _pct(index, 50),
            "warm_builds": builds,
            "nodes": int(planner.index.node_cell.size),
            "edges": int(planner.index.edge_u.size),
            **upd,
            "peak_rss_mb": round(peak_rss_mb(), 1),
        }
    }


def small_changes(
    free: np.ndarray, problems: list, robot_radius: float, n: int, box: int, seed: int
) -> dict[str, Any]:
    """`update_ms`: a box of `box` cells appears on a problem's path (away from its start and
    goal), the planner takes the new map and plans that problem again; then the box goes and
    the same again.  Median over 2n changes; every replanned path is checked on its map."""
    if n <= 0 or not problems:
        return {"update_ms": None}
    rng = np.random.default_rng(seed)
    planner = GridPlanner(free, required=robot_radius)
    h, w = free.shape
    times, cpu, how, blocked_paths, replanned, bad = [], {True: [], False: []}, [], 0, 0, 0
    for _ in range(n):
        for _try in range(50):
            p = problems[int(rng.integers(len(problems)))]
            path = planner.plan(p.start, p.goal)
            if not path.found or len(path.points) < 2:
                continue
            k = int(rng.integers(len(path.points) - 1))
            cx, cy = path.points[k] + rng.random() * (path.points[k + 1] - path.points[k])
            away = box + robot_radius + 2
            if min(np.hypot(cx - p.start[0], cy - p.start[1]),
                   np.hypot(cx - p.goal[0], cy - p.goal[1])) > away:  # fmt: skip
                break
        else:
            continue
        x0, y0 = int(np.clip(cx - box / 2, 0, w - box)), int(np.clip(cy - box / 2, 0, h - box))
        changed = free.copy()
        changed[y0 : y0 + box, x0 : x0 + box] = False
        for grid in (changed, free):  # the box appears, then goes
            t0, c0 = time.perf_counter(), time.process_time()
            how.append(planner.update(grid))
            res = planner.plan(p.start, p.goal)
            times.append((time.perf_counter() - t0) * 1e3)
            cpu[grid is changed].append((time.process_time() - c0) * 1e3)
            replanned += 1
            if res.found and not planner.index.sight.visible(res.points[:-1], res.points[1:]).all():
                bad += 1
            blocked_paths += (
                grid is changed
                and not planner.index.sight.visible(path.points[:-1], path.points[1:]).all()
            )
    return {
        "update_ms": _pct(times, 50),
        "update_p95_ms": _pct(times, 95),
        # CPU time (all threads), which a loaded machine inflates far less than wall time;
        # apart for the box appearing (a cut and a replan round it) and going.
        "update_cpu_ms": _pct(cpu[True] + cpu[False], 50),
        "update_appear_cpu_ms": _pct(cpu[True], 50),
        "update_go_cpu_ms": _pct(cpu[False], 50),
        "update_changes": len(times),
        "update_box_cells": box,
        "update_patched": how.count("patched"),
        "update_rebuilt": how.count("rebuilt"),
        # Why (planner.rebuilds): every PATCHES_BEFORE_REBUILD-th patch is a rebuild by design;
        # "refused" and "stale" are changes the patch could not take.
        **{f"update_rebuilt_{k}": v for k, v in planner.rebuilds.items() if k != "shape"},
        "update_blocked_paths": int(blocked_paths),
        "update_invalid_paths": bad,
    }


def peak_rss_mb() -> float:
    """The process's peak resident memory so far (Linux reports kB, macOS bytes)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024


def _pct(values: list[float], q: float) -> float | None:
    return round(float(np.percentile(values, q)), 4) if values else None


def _count(text: str, least: int) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if n < least:
        raise argparse.ArgumentTypeError(f"{n} is below {least}")
    return n


def _radius(text: str) -> float:
    try:
        r = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(r) or r < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a radius of 0 cells or more")
    return r


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--map", required=True, help="Moving AI .map file")
    p.add_argument("--scen", required=True, help="Moving AI .scen file for that map")
    p.add_argument("--limit", type=lambda t: _count(t, 1), default=None,
                   help="only the first N problems")  # fmt: skip
    p.add_argument("--robot-radius", type=_radius, default=0.0,
                   help="clearance the robot needs, in cells")  # fmt: skip
    p.add_argument("--changes", type=lambda t: _count(t, 0), default=CHANGES,
                   help=f"small changes timed for update_ms (default {CHANGES}; each is a box "
                   "appearing and then going)")  # fmt: skip
    p.add_argument(
        "--box",
        type=lambda t: _count(t, 1),
        default=BOX,
        help=f"side of the box, cells (default {BOX}: 0.5 m on the room's 2 cm grid)",
    )
    p.add_argument(
        "--builds",
        type=lambda t: _count(t, 1),
        default=BUILDS,
        help=f"warm builds for roadmap_build_ms (default {BUILDS})",
    )
    p.add_argument("--json", action="store_true", help="one JSON object per line")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add `planner` under an existing `bench` subparser group."""
    p = subparsers.add_parser(
        "planner", help="roadmap planner on a Moving AI map/scenario", description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    add_arguments(p)
    p.set_defaults(func=main_args)
    return p


def main_args(args: argparse.Namespace) -> int:
    voronoi.keep_freed_pages()  # as the room gateway does: builds reuse freed pages
    try:
        for row in run(args.map, args.scen, args.limit, args.robot_radius, args.changes,
                       args.box, args.builds):  # fmt: skip
            if args.json:
                print(json.dumps(row), flush="summary" in row)
            elif "summary" in row:
                for key, value in row["summary"].items():
                    print(f"{key:>22}: {value}")
    except movingai.MovingAIError as e:
        print(f"nightstand bench planner: {e}", file=sys.stderr)
        return 2
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m host.planning.bench_cli", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    add_arguments(p)
    try:
        return main_args(p.parse_args(argv))
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())

"""`make bench` (planning): every planning figure the README states, each next to baselines
measured in the same run, and written to out/bench-planning.json.

- New map -> first query answered (everything: distance transform, diagram, graph, query index),
  median of warm builds, against `skimage.morphology.skeletonize` alone on the same mask (and a
  grid A* answering one query from scratch, which needs no build at all).
- A small change (a 0.5 m box appears on the path, then goes) -> the planner updated and the
  path replanned, against a full rebuild and replan, and against grid A*.
- Queries against grid A* (8-connected, octile, no corner cutting) on the room mask, the Moving
  AI 8room maps and our own 16/32/64-room maps (host/planning/roomgen.py).
- 1024x1024 maps: build time, node count, what the build allocates at most (traced) and the
  process's peak memory.

Builds, small changes and queries are timed in CPU time as well as wall time (the machine the
bench runs on is shared: CPU time is what load inflates least), each next to its baseline's in
the same run.  The figures go to bench/results.json through bench/results.py, section
`planning` (keys `planning.new_map_robot_cpu_ms`, `planning.update_ms`, ...).
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from bench import results as bench_results
from host.planning import bench_cli, movingai, roomgen, voronoi
from host.planning.gridsearch import astar
from host.planning.planner import GridPlanner

ROOT = Path(__file__).resolve().parents[1]
# The Moving AI maps the tests use (tests/data/README.md: source and licence).
DATA = ROOT / "tests" / "data" / "movingai"
RESULTS = ROOT / "out" / "bench-planning.json"
BUILDS = 9  # warm builds per figure (median)
CELL = 0.02  # m: the room camera's floor grid
ROBOT = 0.30 + 0.05  # m: the nightstand's radius and margin, as the demo plans


def room_mask(h: int = 480, w: int = 640) -> np.ndarray:
    """A bedroom-and-hall seen from the ceiling: True = free."""
    free = np.ones((h, w), dtype=bool)
    free[:10], free[-10:], free[:, :10], free[:, -10:] = False, False, False, False
    free[:, 300:310] = False  # a wall across the room, joined to the outer walls...
    free[60:130, 300:310] = True  # ...with two doorways
    free[330:390, 300:310] = True
    free[200:210, 310:480] = False  # a half wall
    for y0, x0, y1, x1 in [
        (40, 40, 200, 160),
        (380, 60, 450, 200),
        (250, 180, 290, 240),
        (60, 420, 140, 600),
        (300, 400, 360, 450),
        (400, 520, 470, 620),
    ]:
        free[y0:y1, x0:x1] = False  # bed, wardrobe, nightstand's base, desk, chair, shelf
    return free


def times_ms(fn: Callable[[], object], reps: int) -> list[float]:
    return [t for t, _ in both_ms(fn, reps)]


def both_ms(fn: Callable[[], object], reps: int) -> list[tuple[float, float]]:
    """(wall, CPU) milliseconds of each of `reps` calls; CPU time counts every thread."""
    out = []
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        out.append(((time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3))
    return out


def slug(name: str) -> str:
    """A figure key from a label: "30 % clutter 1024x1024" -> "30_clutter_1024x1024"."""
    words = "".join(c if c.isalnum() else " " for c in name.lower()).split()
    return "_".join(words)


def med(values: list[float]) -> float:
    return float(statistics.median(values))


def line(label: str, ours: float, base: float, base_label: str, unit: str = "ms") -> None:
    print(f"{label:<46} {ours:9.3f} {unit}   {base_label:<30} {base:9.3f} {unit}"
          f"   {base / ours:7.1f}x")  # fmt: skip


def random_pairs(free: np.ndarray, n: int, seed: int) -> list[movingai.Problem]:
    """n pairs of free cells joined by a way (one 4-connected region: no corner cutting)."""
    rng = np.random.default_rng(seed)
    cells = np.argwhere(free)
    region = cv2.connectedComponents(free.view(np.uint8), connectivity=4)[1]
    out = []
    while len(out) < n:
        (r0, c0), (r1, c1) = cells[rng.integers(len(cells), size=2)]
        if region[r0, c0] == region[r1, c1]:
            out.append(movingai.Problem(0, (int(c0), int(r0)), (int(c1), int(r1)), 0.0))
    return out


def bench_new_map(results: dict) -> None:
    """Everything a new 640x480 map costs before the first query can be answered."""
    free = room_mask()
    padded = voronoi.pad(free)
    required = ROBOT / CELL
    GridPlanner(free)  # warm: imports, thread pool, scratch buffers
    GridPlanner(free, required)
    try:
        from skimage.morphology import skeletonize
    except ImportError:
        skeletonize = None
        print("# scikit-image not installed: no skeletonize baseline")
    robots = (("point robot", 0.0), (f"robot {ROBOT:.2f} m", required))
    labels = np.empty(padded.shape, np.int32)
    grid = padded.astype(bool)

    def ldt_once() -> None:
        cv2.distanceTransformWithLabels(
            padded, cv2.DIST_L2, 5, labels=labels, labelType=cv2.DIST_LABEL_PIXEL
        )

    def exact_once() -> None:
        cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)

    # Interleaved rounds (each build, then each baseline, BUILDS times), so that a machine
    # whose load changes from second to second weighs on ours and the baselines alike.  Only
    # the figures are kept: holding on to the planners would make each build pay for fresh
    # pages, which a gateway replacing its planner does not.
    parts: dict[str, list[tuple[float, float, float, float, int]]] = {n: [] for n, _ in robots}
    steps: dict[str, dict[str, list[float]]] = {n: {} for n, _ in robots}  # each build's steps
    ldt_t, exact_t, skel_t, skel_c = [], [], [], []
    for _ in range(BUILDS):
        for name, req in robots:
            t0, c0 = time.perf_counter(), time.process_time()
            p = GridPlanner(free, req)
            ms, cpu = (time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3
            parts[name].append(
                (ms, cpu, p.roadmap.build_ms, p.index.build_ms, int(p.index.node_cell.size))
            )
            for step, t in (p.roadmap.steps_ms | p.index.steps_ms).items():
                steps[name].setdefault(step, []).append(t)
            del p
        ldt_t += times_ms(ldt_once, 1)
        exact_t += times_ms(exact_once, 1)
        if skeletonize is not None:
            ((t, c),) = both_ms(lambda: skeletonize(grid), 1)
            skel_t.append(t)
            skel_c.append(c)
    rows = {
        name: {
            "build_ms": med([g[0] for g in got]),
            "build_cpu_ms": med([g[1] for g in got]),
            "voronoi_graph_ms": med([g[2] for g in got]),
            "query_index_ms": med([g[3] for g in got]),
            "nodes": got[-1][4],
        }
        for name, got in parts.items()
    }
    ldt, exact = med(ldt_t), med(exact_t)
    skel = med(skel_t) if skel_t else None
    skel_cpu = med(skel_c) if skel_c else None
    pair = random_pairs(free, 1, 3)[0]
    astar_ms = med(times_ms(lambda: astar(free, pair.start, pair.goal), 3))
    print("# new 640x480 room mask -> first query answered (median of "
          f"{BUILDS} warm builds, interleaved with the baselines; everything: transforms, "
          "diagram, graph, query index)")  # fmt: skip
    for name, r in rows.items():
        if skel is not None:
            line(f"new map, {name} ({r['nodes']} nodes)", r["build_ms"], skel,
                 "skeletonize alone")  # fmt: skip
            line("  the same, CPU time", r["build_cpu_ms"], skel_cpu,
                 "skeletonize alone, CPU time")  # fmt: skip
        print(f"  {'Voronoi + graph':<44} {r['voronoi_graph_ms']:9.3f} ms;   query index "
              f"{r['query_index_ms']:.3f} ms")  # fmt: skip
        r["steps_ms"] = {step: med(ts) for step, ts in steps[name].items()}
        each = ", ".join(f"{step} {t:.2f}" for step, t in r["steps_ms"].items())
        print(f"  steps (wall, median, ms): {each}")
        key = "point" if name == "point robot" else "robot"
        base = {"skeletonize_ms": skel, "skeletonize_cpu_ms": skel_cpu} if skel else {}
        bench_results.figure(
            f"planning.new_map_{key}_ms",
            r["build_ms"],
            "ms",
            {**base, "labelled_distance_transform_ms": ldt},
            f"new 640x480 map -> first query, {name}, median of {BUILDS} warm builds",
        )
        bench_results.figure(f"planning.new_map_{key}_cpu_ms", r["build_cpu_ms"], "ms", base,
                             "the same in CPU time")  # fmt: skip
        bench_results.figure(f"planning.new_map_{key}_nodes", r["nodes"], "nodes")
        for step, t in r["steps_ms"].items():
            bench_results.figure(f"planning.new_map_{key}_step_{slug(step)}_ms", t, "ms", base,
                                 f"one step of the build, {name}, wall time, median")  # fmt: skip
        if skel:
            bench_results.figure(f"planning.new_map_{key}_wall_x_skeletonize", skel / r["build_ms"],
                                 "x", base, "skeletonize's wall time over ours")  # fmt: skip
        if skel_cpu:
            x = skel_cpu / r["build_cpu_ms"]
            bench_results.figure(f"planning.new_map_{key}_x_skeletonize", x, "x", base,
                                 "skeletonize's CPU time over ours")  # fmt: skip
    base = rows["point robot"]["build_ms"]
    robot = rows[f"robot {ROBOT:.2f} m"]["build_ms"]
    line("new map, point robot", base, astar_ms, "one grid A* query, no build")
    # What no build can go below: the transforms it starts from (the ratio is < 1).
    line("new map, point robot", base, ldt, "labelled distance transform")
    line(f"new map, robot {ROBOT:.2f} m", robot, exact, "exact distance transform")
    results["room_640x480"] = {
        "new_map": rows,
        "labelled_distance_transform_ms": ldt,
        "exact_distance_transform_ms": exact,
        "skeletonize_ms": skel,
        "skeletonize_cpu_ms": skel_cpu,
        "astar_one_query_ms": astar_ms,
    }
    if skel is not None:
        bench_results.figure(
            "planning.skeletonize_ms", skel, "ms", label="skimage skeletonize, 640x480"
        )
        bench_results.figure(
            "planning.skeletonize_cpu_ms", skel_cpu, "ms", label="the same, CPU time"
        )
    bench_results.figure("planning.astar_one_query_ms", astar_ms, "ms", label="grid A*, no build")
    bench_results.figure("planning.labelled_distance_transform_ms", ldt, "ms")
    bench_results.figure("planning.exact_distance_transform_ms", exact, "ms")


def bench_small_change(results: dict) -> None:
    """A 0.5 m box appears on the robot's path (then goes): update + replan."""
    free = room_mask()
    required = ROBOT / CELL
    box = int(round(0.5 / CELL))
    problems = random_pairs(free, 40, 5)
    upd = bench_cli.small_changes(free, problems, required, 20, box, seed=1)
    planner = GridPlanner(free, required)
    grown = planner.roadmap.free[1:-1, 1:-1]
    some = [p for p in problems if planner.plan(p.start, p.goal).found][:9]
    rb = [both_ms(lambda p=p: GridPlanner(free, required).plan(p.start, p.goal), 1)[0]
          for p in some]  # fmt: skip
    asr = [both_ms(lambda p=p: astar(grown, p.start, p.goal), 1)[0] for p in some]
    rebuild, rebuild_cpu = med([t for t, _ in rb]), med([c for _, c in rb])
    astar_ms, astar_cpu = med([t for t, _ in asr]), med([c for _, c in asr])
    print(f"# small change on 640x480 (robot {ROBOT:.2f} m): a {box}-cell box appears on the "
          f"path, then goes; {upd['update_changes']} changes, {upd['update_patched']} patched "
          f"(rebuilt: {upd['update_rebuilt_scheduled']} on schedule, "
          f"{upd['update_rebuilt_refused']} refused, {upd['update_rebuilt_stale']} in a query), "
          f"{upd['update_blocked_paths']} paths blocked, {upd['update_invalid_paths']} "
          "invalid")  # fmt: skip
    line("update + replan (median)", upd["update_ms"], rebuild, "full rebuild + replan")
    line("update + replan (median)", upd["update_ms"], astar_ms, "grid A* replan (median of 9)")
    line("  the same, CPU time", upd["update_cpu_ms"], rebuild_cpu, "full rebuild + replan, CPU")
    line("  the same, CPU time", upd["update_cpu_ms"], astar_cpu, "grid A* replan, CPU")
    line("  the box appears (CPU time)", upd["update_appear_cpu_ms"], rebuild_cpu,
         "full rebuild + replan, CPU")  # fmt: skip
    line("  the box goes (CPU time)", upd["update_go_cpu_ms"], rebuild_cpu,
         "full rebuild + replan, CPU")  # fmt: skip
    print(f"  p95 {upd['update_p95_ms']:.3f} ms")
    results["room_640x480"]["small_change"] = {
        **upd, "rebuild_and_replan_ms": rebuild, "astar_replan_ms": astar_ms,
        "rebuild_and_replan_cpu_ms": rebuild_cpu, "astar_replan_cpu_ms": astar_cpu,
    }  # fmt: skip
    base = {"rebuild_and_replan_ms": rebuild, "astar_replan_ms": astar_ms}
    base_cpu = {"rebuild_and_replan_cpu_ms": rebuild_cpu, "astar_replan_cpu_ms": astar_cpu}
    label = f"a {box}-cell box on the robot's path appears or goes, then a replan (median)"
    bench_results.figure("planning.update_ms", upd["update_ms"], "ms", base, label)
    bench_results.figure("planning.update_p95_ms", upd["update_p95_ms"], "ms", base, label)
    bench_results.figure("planning.update_cpu_ms", upd["update_cpu_ms"], "ms", base_cpu, label)
    bench_results.figure(
        "planning.update_appear_cpu_ms", upd["update_appear_cpu_ms"], "ms", base_cpu
    )
    bench_results.figure("planning.update_go_cpu_ms", upd["update_go_cpu_ms"], "ms", base_cpu)
    bench_results.figure("planning.update_changes", upd["update_changes"], "changes")
    bench_results.figure("planning.update_patched", upd["update_patched"], "changes",
                         label="patched in (the rest rebuilt)")  # fmt: skip
    for why, label in (("scheduled", "rebuilt on schedule (every 32nd patch)"),
                       ("refused", "rebuilt: a change the patch did not take"),
                       ("stale", "rebuilt in a query a patched index failed")):  # fmt: skip
        bench_results.figure(f"planning.update_rebuilt_{why}", upd[f"update_rebuilt_{why}"],
                             "changes", label=label)  # fmt: skip
    bench_results.figure("planning.update_blocked_paths", upd["update_blocked_paths"], "paths")
    bench_results.figure("planning.update_invalid_paths", upd["update_invalid_paths"], "paths")
    # The baselines as figures of their own too, so the README can quote them.
    bench_results.figure("planning.rebuild_replan_ms", rebuild, "ms", label="full rebuild + replan")
    bench_results.figure("planning.rebuild_replan_cpu_ms", rebuild_cpu, "ms")
    bench_results.figure("planning.astar_replan_ms", astar_ms, "ms", label="grid A* replan")
    bench_results.figure("planning.astar_replan_cpu_ms", astar_cpu, "ms")


def bench_queries(name: str, free: np.ndarray, problems, results: dict, astar_n: int) -> None:
    planner = GridPlanner(free)
    builds = times_ms(lambda: GridPlanner(free), 5)
    ours, cpu, ratios, found = [], [], [], 0
    step = max(1, len(problems) // astar_n)
    base: list[float] = []
    for i, p in enumerate(problems):
        t0, c0 = time.perf_counter(), time.process_time()
        res = planner.plan(p.start, p.goal)
        ours.append((time.perf_counter() - t0) * 1e3)
        # CPU time too: the work a query costs, which the machine's load inflates far less
        # than wall time (what the tests bound).
        cpu.append((time.process_time() - c0) * 1e3)
        found += res.found
        if res.found and p.optimal > 0:
            ratios.append(res.length / p.optimal)
        if i % step == 0 and len(base) < astar_n:  # interleaved: the same load on both
            t0 = time.perf_counter()
            astar(free, p.start, p.goal)
            base.append((time.perf_counter() - t0) * 1e3)
    r = {
        "problems": len(problems),
        "found": found,
        "build_ms": med(builds),
        "nodes": int(planner.index.node_cell.size),
        "median_plan_ms": med(ours),
        "p95_plan_ms": float(np.percentile(ours, 95)),
        "median_plan_cpu_ms": med(cpu),
        "p95_plan_cpu_ms": float(np.percentile(cpu, 95)),
        "astar_median_ms": med(base),
    }
    if ratios:
        r["median_ratio"] = med(ratios)
        r["p95_ratio"] = float(np.percentile(ratios, 95))
    results.setdefault("maps", {})[name] = r
    key, ab = f"planning.query_{slug(name)}", {"astar_median_ms": r["astar_median_ms"]}
    bench_results.figure(f"{key}_ms", r["median_plan_ms"], "ms", ab, f"query {name}, median")
    bench_results.figure(f"{key}_p95_ms", r["p95_plan_ms"], "ms", ab)
    bench_results.figure(f"{key}_cpu_ms", r["median_plan_cpu_ms"], "ms", ab, "CPU time, median")
    bench_results.figure(f"{key}_p95_cpu_ms", r["p95_plan_cpu_ms"], "ms", ab, "CPU time, p95")
    bench_results.figure(f"{key}_build_ms", r["build_ms"], "ms", ab)
    bench_results.figure(f"{key}_astar_ms", r["astar_median_ms"], "ms", label="grid A*, median")
    if ratios:
        bench_results.figure(
            f"{key}_ratio", r["median_ratio"], "x", label="length / octile optimum"
        )
        bench_results.figure(f"{key}_p95_ratio", r["p95_ratio"], "x")
    ratio = (f"; length/optimum median {r['median_ratio']:.3f}, p95 {r['p95_ratio']:.3f}"
             if ratios else "")  # fmt: skip
    print(f"# {name}: {found}/{len(problems)} found, build {r['build_ms']:.1f} ms, "
          f"{r['nodes']} nodes, query p95 {r['p95_plan_ms']:.3f} ms, query CPU time median "
          f"{r['median_plan_cpu_ms']:.3f} ms (p95 {r['p95_plan_cpu_ms']:.3f} ms)"
          f"{ratio}")  # fmt: skip
    line(f"query {name} (median)", r["median_plan_ms"], r["astar_median_ms"],
         f"grid A* (median of {len(base)})")  # fmt: skip


def bench_big(results: dict) -> None:
    """1024x1024: a 16-room map of that size, a maze, 30 % random clutter."""
    maps = {
        "16room 1024x1024": roomgen.free_of(roomgen.room_map(16, size=1024, seed=3)),
        "maze 1024x1024": roomgen.maze(256, 2, seed=1)[:1024, :1024],
        "30 % clutter 1024x1024": np.random.default_rng(0).random((1024, 1024)) > 0.3,
    }
    for name, free in maps.items():
        t0 = time.perf_counter()
        planner = GridPlanner(free)
        build = (time.perf_counter() - t0) * 1e3
        problems = random_pairs(free, 20, 2)
        q = []
        for p in problems:
            t0 = time.perf_counter()
            planner.plan(p.start, p.goal)
            q.append((time.perf_counter() - t0) * 1e3)
        p = problems[0]
        a = med(times_ms(lambda free=free, p=p: astar(free, p.start, p.goal), 1))
        nodes = int(planner.index.node_cell.size)
        del planner
        traced = traced_build_mb(free)
        rss = bench_cli.peak_rss_mb()
        results.setdefault("big", {})[name] = {
            "build_ms": build, "nodes": nodes, "median_plan_ms": med(q), "astar_ms": a,
            "build_traced_peak_mb": traced, "build_bytes_per_cell": traced * 2**20 / free.size,
            "peak_rss_mb": rss,
        }  # fmt: skip
        key, base = f"planning.big_{slug(name)}", {"astar_ms": a}
        bench_results.figure(f"{key}_build_ms", build, "ms", base)
        bench_results.figure(f"{key}_query_ms", med(q), "ms", base, "median of 20")
        bench_results.figure(f"{key}_bytes_per_cell", traced * 2**20 / free.size, "bytes", base)
        bench_results.figure(f"{key}_peak_rss_mb", rss, "MB", base)
        print(f"# {name}: build {build:.0f} ms, {nodes} nodes; the build allocates at most "
              f"{traced:.0f} MB ({traced * 2**20 / free.size:.0f} bytes a cell, traced), "
              f"the process peaks at {rss:.0f} MB so far")  # fmt: skip
        line(f"query {name} (median of 20)", med(q), a, "grid A* (one query)")


def traced_build_mb(free: np.ndarray) -> float:
    """Peak memory numpy and Python allocate while a planner is built (tracemalloc), MB."""
    import tracemalloc

    tracemalloc.start()
    try:
        GridPlanner(free)
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def spans(maps: dict) -> None:
    """The lowest and highest of each query figure over Moving AI's 8room_001..004 (one row of
    the README's table), and the median CPU time of a query over every map."""
    rest = [r for n, r in maps.items() if n.startswith("8room_") and n != "8room_000"]
    ab = {"astar_median_ms_min": min(r["astar_median_ms"] for r in rest)}
    for k, unit in (("median_ratio", "x"), ("p95_ratio", "x"), ("median_plan_cpu_ms", "ms"),
                    ("p95_plan_cpu_ms", "ms"), ("astar_median_ms", "ms")):  # fmt: skip
        vals = [r[k] for r in rest]
        for stat, v in (("min", min(vals)), ("max", max(vals))):
            bench_results.figure(f"planning.query_8room_001_004_{k}_{stat}", v, unit, ab,
                                 "Moving AI 8room_001..004")  # fmt: skip
    cpu = [r["median_plan_cpu_ms"] for r in maps.values()]
    ab = {"astar_median_ms_min": min(r["astar_median_ms"] for r in maps.values())}
    bench_results.figure("planning.query_cpu_ms_min", min(cpu), "ms", ab, "over every map")
    bench_results.figure("planning.query_cpu_ms_max", max(cpu), "ms", ab, "over every map")


def main() -> int:
    print("# planning: each figure next to its baseline from this run; last column = ratio")
    # As the room gateway does at start-up: freed pages are kept for the next planner's arrays
    # (the baselines, skeletonize's too, run with the same allocator).
    kept = voronoi.keep_freed_pages()
    print(f"# allocator keeps freed pages (voronoi.keep_freed_pages): {'yes' if kept else 'no'}")
    results: dict = {}
    bench_new_map(results)
    bench_small_change(results)
    bench_queries("room 640x480", room_mask(), random_pairs(room_mask(), 40, 5), results, 10)
    for i in range(5):
        name = f"8room_00{i}"
        free = movingai.load_map(DATA / f"{name}.map")
        problems = movingai.load_scen(DATA / f"{name}.map.scen")
        bench_queries(name, free, problems[:: max(1, len(problems) // 400)], results, 10)
    for room in (16, 32, 64):
        chars = roomgen.room_map(room, seed=room)
        free = roomgen.free_of(chars)
        bench_queries(f"{room}room (ours) 512x512", free, roomgen.scenario(free, 300, room),
                      results, 10)  # fmt: skip
    spans(results["maps"])
    bench_big(results)
    bench_results.figure("planning.peak_rss_mb", bench_cli.peak_rss_mb(), "MB",
                         label="the bench process's peak memory")  # fmt: skip
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=1))
    print(f"# written to {RESULTS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Moving-AI-style room maps of every room size (8, 16, 32, 64), from our own generator: its
maps look like the published ones, its optima agree with the benchmark's, and the planner
solves them all with valid, short paths."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_planning_support import MOVINGAI, QUERY_CPU_MS, path_is_valid, spread

from host.planning import movingai, roomgen
from host.planning.planner import GridPlanner

ROOT = Path(__file__).resolve().parent.parent
SIZES = [8, 16, 32, 64]
SAMPLE = 30  # problems per room size in the default run; 300 in the slow run
# Length over the octile optimum, (median, p95) bounds per room size: the measured figures
# (bench/planning.py, 300 problems: median 0.98 / 1.02 / 1.03 / 1.04, p95 1.02-1.03 / 1.07 /
# 1.13 / 1.21-1.27) plus a margin for other draws.  Big rooms cost length: a room bounded by one
# wall has its roadmap through the middle, and string pulling straightens most of it.
BOUNDS = {8: (1.00, 1.05), 16: (1.05, 1.12), 32: (1.07, 1.20), 64: (1.10, 1.35)}


def wall_stats(chars: np.ndarray, room: int) -> dict[str, float]:
    """Per wall stretch between two crossings: is there an opening, how wide; crossings."""
    free = chars == "."
    n = -(-chars.shape[0] // room)
    opened, widths, stretches = 0, [], 0
    for k in range(n):
        for j in range(n):
            lo, hi = j * room + 1, min((j + 1) * room, chars.shape[0])
            for seg in (free[k * room, lo:hi], free[lo:hi, k * room]):
                stretches += 1
                edges = np.flatnonzero(np.diff(np.r_[0, seg.astype(int), 0]))
                runs = edges[1::2] - edges[::2]
                opened += runs.size > 0
                widths += runs.tolist()
    crossings = free[::room, ::room]
    inner = chars.reshape(n, room, n, room)[:, 1:, :, 1:]
    filled = (inner == "T").all(axis=(1, 3)).mean()
    return {
        "door_fraction": opened / stretches,
        "max_doors": max(widths) if widths else 0,
        "door_widths": set(widths),
        "open_crossings": int(crossings.sum()),
        "filled_rooms": float(filled),
    }


def test_generated_maps_look_like_the_published_ones() -> None:
    """Measured on the published maps (8room_000/005, 16room_000/001, 32room_000/001,
    64room_001/002; only the 8room ones ship here): every stretch of wall has one door of one
    cell or none, doors in 72-82 % of stretches, crossings never open, 0-1.2 % rooms filled."""
    lines = Path(f"{MOVINGAI}/8room_000.map").read_text().splitlines()[4:]
    real = wall_stats(np.array([list(r) for r in lines]), 8)
    assert real["door_widths"] == {1} and real["open_crossings"] == 0
    assert 0.72 <= real["door_fraction"] <= 0.82
    for room in SIZES:
        for seed in range(3):
            ours = wall_stats(roomgen.room_map(room, seed=seed), room)
            assert ours["door_widths"] == {1}, room
            assert ours["open_crossings"] == 0, room
            # within 3.5 binomial standard deviations over 2 * (512 / room)^2 stretches
            sd = (roomgen.DOOR_P * (1 - roomgen.DOOR_P) / (2 * (512 // room) ** 2)) ** 0.5
            assert abs(ours["door_fraction"] - roomgen.DOOR_P) <= 3.5 * sd, (room, ours)
            assert ours["filled_rooms"] <= 0.03, (room, ours)
    # the 8room ones, with 8 192 stretches each, are as close as the published maps
    assert abs(wall_stats(roomgen.room_map(8, seed=5), 8)["door_fraction"] - real[
        "door_fraction"
    ]) <= 0.02  # fmt: skip


def test_our_octile_optimum_is_the_benchmarks() -> None:
    free = movingai.load_map(f"{MOVINGAI}/8room_000.map")
    for p in spread(movingai.load_scen(f"{MOVINGAI}/8room_000.map.scen"), 6):
        assert roomgen.octile_optimum(free, p.start, p.goal) == pytest.approx(p.optimal, abs=1e-3)
    blocked = np.ones((5, 5), dtype=bool)
    blocked[:, 2] = False
    assert roomgen.octile_optimum(blocked, (0, 0), (4, 4)) == float("inf")


@pytest.fixture(scope="module")
def maps(tmp_path_factory) -> dict[int, tuple[Path, Path]]:
    """One generated map and scenario file per room size, in the benchmark's format."""
    out = {}
    folder = tmp_path_factory.mktemp("rooms")
    for room in SIZES:
        chars = roomgen.room_map(room, seed=room)
        name = f"{room}room_gen.map"
        problems = roomgen.scenario(roomgen.free_of(chars), SAMPLE, seed=room)
        roomgen.write_map(folder / name, chars)
        roomgen.write_scen(folder / f"{name}.scen", f"rooms/{name}", chars.shape, problems)
        out[room] = (folder / name, folder / f"{name}.scen")
    return out


def check(map_path: Path, scen_path: Path, n: int | None) -> dict[str, float]:
    free = movingai.load_map(map_path)
    problems = movingai.load_scen(scen_path)
    movingai.check_scen(problems, free, map_path)
    planner = GridPlanner(free)
    ratios, times = [], []
    for p in problems[:n]:
        # CPU time: the work a query costs, which a loaded machine's scheduler can't inflate
        # by an order of magnitude as it does wall time.
        t0 = time.process_time()
        res = planner.plan(p.start, p.goal)
        times.append((time.process_time() - t0) * 1e3)
        assert res.found, (map_path.name, p, res.reason)
        assert path_is_valid(free, res.points), (map_path.name, p)
        ratios.append(res.length / p.optimal)
    return {
        "median_ratio": statistics.median(ratios),
        "p95_ratio": float(np.percentile(ratios, 95)),
        "median_cpu_ms": statistics.median(times),
    }


@pytest.mark.parametrize("room", SIZES)
def test_every_room_size_is_solved_with_short_valid_paths(maps, room: int, held) -> None:
    stats = check(*maps[room], None)
    median, p95 = BOUNDS[room]
    assert stats["median_ratio"] <= median + 0.02, stats  # 30 problems: a little more spread
    assert stats["p95_ratio"] <= p95 + 0.05, stats
    held(f"{room}-room map: median query CPU time", stats["median_cpu_ms"], "<=", QUERY_CPU_MS,
         "ms")  # fmt: skip


def test_the_bench_cli_runs_on_generated_files(maps) -> None:
    m, s = maps[32]
    out = subprocess.run(
        [sys.executable, "-m", "host.planning.bench_cli", "--map", str(m), "--scen", str(s),
         "--limit", "5", "--changes", "3", "--builds", "1", "--json"],
        capture_output=True, text=True, timeout=120, cwd=ROOT, check=True,
    ).stdout.splitlines()  # fmt: skip
    summary = json.loads(out[-1])["summary"]
    assert summary["success_rate"] == 1.0
    assert summary["update_changes"] == 6 and summary["update_invalid_paths"] == 0
    assert summary["peak_rss_mb"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("room", SIZES)
def test_many_problems_of_every_room_size(tmp_path: Path, room: int, held) -> None:
    chars = roomgen.room_map(room, seed=100 + room)
    problems = roomgen.scenario(roomgen.free_of(chars), 300, seed=room)
    roomgen.write_map(tmp_path / "m.map", chars)
    roomgen.write_scen(tmp_path / "m.map.scen", "m.map", chars.shape, problems)
    stats = check(tmp_path / "m.map", tmp_path / "m.map.scen", None)
    median, p95 = BOUNDS[room]
    assert stats["median_ratio"] <= median, stats
    assert stats["p95_ratio"] <= p95, stats
    held(f"{room}-room map: median query CPU time", stats["median_cpu_ms"], "<=", QUERY_CPU_MS,
         "ms")  # fmt: skip

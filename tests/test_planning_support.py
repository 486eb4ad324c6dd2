"""Shared helpers for the planning tests (no tests here): an independent path validator."""

from __future__ import annotations

from pathlib import Path

import numpy as np

# Outside data lives in the repository (tests/data/README.md says where it comes from).
MOVINGAI = str(Path(__file__).resolve().parent / "data" / "movingai")
MAPS = [f"8room_00{i}" for i in range(5)]
# A map's median query CPU time: the README's medians (0.33-0.74 ms, `make bench`) with room for
# a loaded machine's contention for caches and cores (0.39-0.98 ms at a load of 10-12 on 2
# cores), not the order of magnitude the old 10 ms left.
QUERY_CPU_MS = 2.5


def touched_cells(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(columns, rows) of every cell whose closed square the segment a-b meets.

    Written independently of `host.planning.sight`: every cell of the bounding box is tested
    against the segment with a separating-axis test, so touching a corner counts (and so a
    segment can never pass between two diagonally blocked cells).
    """
    (ax, ay), (bx, by) = a, b
    c0, c1 = int(np.floor(min(ax, bx))) - 1, int(np.floor(max(ax, bx))) + 1
    r0, r1 = int(np.floor(min(ay, by))) - 1, int(np.floor(max(ay, by))) + 1
    cols, rows = np.meshgrid(np.arange(c0, c1 + 1), np.arange(r0, r1 + 1))
    cols, rows = cols.ravel(), rows.ravel()
    tol = 1e-9
    box = (
        (cols <= max(ax, bx) + tol)
        & (cols + 1 >= min(ax, bx) - tol)
        & (rows <= max(ay, by) + tol)
        & (rows + 1 >= min(ay, by) - tol)
    )
    nx, ny = by - ay, ax - bx
    side = np.stack(
        [nx * (cx - ax) + ny * (cy - ay)
         for cx, cy in ((cols, rows), (cols + 1, rows), (cols, rows + 1), (cols + 1, rows + 1))]
    )  # fmt: skip
    eps = tol * max(1.0, abs(nx) + abs(ny))
    hit = box & ~((side > eps).all(0) | (side < -eps).all(0))
    return cols[hit], rows[hit]


def path_is_valid(free: np.ndarray, points: np.ndarray) -> bool:
    """Every segment meets only free cells of the map (outside the map counts as blocked)."""
    h, w = free.shape
    pts = np.asarray(points, dtype=float)
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        cols, rows = touched_cells(a, b)
        if ((cols < 0) | (cols >= w) | (rows < 0) | (rows >= h)).any():
            return False
        if not free[rows, cols].all():
            return False
    return True


def spread(problems: list, n: int) -> list:
    """n problems evenly spread over the file, so over all buckets (short to long)."""
    if len(problems) <= n:
        return list(problems)
    idx = np.linspace(0, len(problems) - 1, n).round().astype(int)
    return [problems[i] for i in idx]

"""Exact, batched line-of-sight on a grid: which cells does a straight segment touch?

A segment is clear when every cell whose *closed* square it touches is free.  Touching a corner
counts, so a segment can never slip between two diagonally blocked cells, and a diagonal step
needs both cells beside it free: the Moving AI no-corner-cutting rule, extended to any angle.

A segment crosses few strips across its minor axis; in each strip it covers one run of cells along
the major axis, and a prefix sum of blocked cells per row (and per column) answers "is this run
clear?" with two lookups.  Many segments are checked in one call of a compiled loop
(kernels.py), which is what keeps string pulling well below a millisecond.

Points are in cell units of the unpadded grid (cell (c, r) centred at (c + 0.5, r + 0.5)).
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .kernels import EPS  # widen every interval a little: rounding errs on the side of "touching"


class Sight:
    def __init__(self, free_padded: np.ndarray) -> None:
        self.shape = free_padded.shape  # (H + 2, W + 2)
        h, w = self.shape
        # Both prefix-sum tables in one array (rows, then columns), one compiled pass.
        n_rows = h * (w + 1)
        self._table = np.empty(n_rows + w * (h + 1), dtype=np.int32)
        grid = np.ascontiguousarray(free_padded)
        grid = grid.view(np.uint8) if grid.dtype == bool else grid.astype(np.uint8, copy=False)
        kernels.sight_table(grid, self._table)
        self._limit = np.array([w - 1, h - 1])  # last cell index along the run
        # What the compiled checks (kernels.py) take: the table (refreshed in place), where
        # the column table starts, and each table's row stride.
        self.args = (self._table, n_rows, w + 1, h + 1)

    def refresh(self, free_padded: np.ndarray, win: tuple[int, int, int, int]) -> None:
        """Redo the rows and columns through a window (y0, y1, x0, x1) whose cells changed."""
        y0, y1, x0, x1 = win
        h, w = self.shape
        n_rows = h * (w + 1)
        rows = self._table[:n_rows].reshape(h, w + 1)
        blocked = free_padded[y0:y1].view(np.uint8) ^ 1
        np.cumsum(blocked, axis=1, dtype=np.int32, out=rows[y0:y1, 1:])
        cols = self._table[n_rows:].reshape(w, h + 1)
        blocked = np.ascontiguousarray(free_padded[:, x0:x1].T).view(np.uint8) ^ 1
        np.cumsum(blocked, axis=1, dtype=np.int32, out=cols[x0:x1, 1:])

    def runs(
        self, a: np.ndarray, b: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per strip touched: (segment, steep, strip, first cell, last cell) in padded indices."""
        a = np.asarray(a, dtype=float).reshape(-1, 2) + 1.0
        b = np.asarray(b, dtype=float).reshape(-1, 2) + 1.0
        d = b - a
        steep = (np.abs(d[:, 1]) > np.abs(d[:, 0])).astype(np.int64)
        # (u, v): u along the segment's major axis, v across it; strips are rows when shallow.
        au = np.where(steep, a[:, 1], a[:, 0])
        av = np.where(steep, a[:, 0], a[:, 1])
        du = np.where(steep, d[:, 1], d[:, 0])
        dv = np.where(steep, d[:, 0], d[:, 1])
        v0, v1 = np.minimum(av, av + dv), np.maximum(av, av + dv)
        s0 = np.floor(v0 - EPS).astype(np.int64)
        s1 = np.floor(v1 + EPS).astype(np.int64)
        n = s1 - s0 + 1
        seg = np.repeat(np.arange(a.shape[0]), n)
        first = np.cumsum(n) - n
        strip = s0[seg] + (np.arange(seg.size) - first[seg])
        lo = np.maximum(strip, v0[seg])
        hi = np.minimum(strip + 1, v1[seg])
        flat = dv[seg] == 0
        slope = np.where(flat, 0.0, du[seg] / np.where(flat, 1.0, dv[seg]))
        ua = au[seg] + (lo - av[seg]) * slope
        ub = au[seg] + (hi - av[seg]) * slope
        umin = np.where(flat, np.minimum(au, au + du)[seg], np.minimum(ua, ub))
        umax = np.where(flat, np.maximum(au, au + du)[seg], np.maximum(ua, ub))
        st = steep[seg]
        c0 = np.maximum(np.floor(umin - EPS).astype(np.int64), 0)
        c1 = np.minimum(np.floor(umax + EPS).astype(np.int64), self._limit[st])
        return seg, st, strip, c0, c1

    def visible(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """For each pair of points, True when the segment between them touches only free cells.

        The same strips and runs as `runs`, one compiled loop over the segments (kernels.py): a
        query makes a handful of these calls, and as numpy batches their fixed cost was most
        of what a query cost.
        """
        a = np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 2)
        b = np.ascontiguousarray(b, dtype=np.float64).reshape(-1, 2)
        out = np.empty(a.shape[0], dtype=bool)
        kernels.visible(*self.args, a, b, out)
        return out

    def cells(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every cell each segment touches: (segment index, flat padded cell index)."""
        seg, st, strip, c0, c1 = self.runs(a, b)
        n = c1 - c0 + 1
        rep = np.repeat(np.arange(seg.size), n)
        u = c0[rep] + (np.arange(rep.size) - (np.cumsum(n) - n)[rep])
        s = strip[rep]
        steep = st[rep].astype(bool)
        w = self.shape[1]
        flat_idx = np.where(steep, u * w + s, s * w + u)
        return seg[rep], flat_idx


def polyline_length(points: np.ndarray) -> float:
    p = np.asarray(points, dtype=float)
    return float(np.hypot(*(p[1:] - p[:-1]).T).sum()) if len(p) > 1 else 0.0

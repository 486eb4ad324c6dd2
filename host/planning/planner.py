"""Queries on the roadmap, in cell units: join, search, string-pull.

A query joins start and goal to the roadmap by climbing the clearance (`QueryIndex.retraction`),
picks the best of the (at most four) ways in and out with one search of the node graph that stops
near the answer's length, strings together the edges' pre-simplified polylines and string-pulls
the result on the grid.  Nothing in a query walks the grid beyond the start's and goal's own
neighbourhoods.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import patch, shortcut
from .index import QueryIndex, StaleIndex, grid_side
from .roadmap import Roadmap, build_roadmap
from .sight import polyline_length

NEAR = 24.0  # cells
PATCHES_BEFORE_REBUILD = 32  # small changes patched in before the roadmap is built afresh


@dataclass(frozen=True)
class GridPath:
    """A planned path; `points` in cell units, cell (c, r) centred at (c + 0.5, r + 0.5)."""

    found: bool
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    length: float = 0.0  # cells
    reason: str = ""  # why there is no path, for people


@dataclass(frozen=True)
class _Way:
    """One way from a query point onto a roadmap node: its cost and its points (from the query
    point to the node); the first `dense` points are grid steps still to be shortened."""

    node: int
    cost: float
    points: np.ndarray
    dense: int


class GridPlanner:
    """Roadmap planner on a bool grid (True = free) for a robot needing `required` cells of
    clearance (0: a point robot, any free cell)."""

    def __init__(self, free: np.ndarray, required: float = 0.0) -> None:
        self.required = required
        # Rebuilds after the first build, by cause: "scheduled" (every PATCHES_BEFORE_REBUILD
        # patches), "refused" (a change patch.py does not patch), "stale" (a query a patched
        # index could not answer), "shape" (a map of another size).
        self.rebuilds = {"scheduled": 0, "refused": 0, "stale": 0, "shape": 0}
        self._build(np.array(free, dtype=bool))

    def _build(self, free: np.ndarray) -> None:
        t0 = time.perf_counter()
        self._input = free
        # The index's grid passes run on the worker while the roadmap's graph is built.
        self.roadmap: Roadmap = build_roadmap(free, self.required, side=grid_side)
        self.index = QueryIndex(self.roadmap)
        self.build_ms = (time.perf_counter() - t0) * 1e3
        self.shape = free.shape

    def update(self, free: np.ndarray) -> str:
        """A new map: "unchanged", "patched" (a small change, see patch.py) or "rebuilt"."""
        free = np.array(free, dtype=bool)
        if free.shape != self.shape:
            self.rebuilds["shape"] += 1
            self._build(free)
            return "rebuilt"
        box = patch.changed_box(self._input, free)
        if box is None:
            return "unchanged"
        self._input = free
        if self.index.patches >= PATCHES_BEFORE_REBUILD:
            self.rebuilds["scheduled"] += 1
        elif patch.patch(self.index, free, box):
            return "patched"
        else:
            self.rebuilds["refused"] += 1
        self._build(free)
        return "rebuilt"

    def cell_free(self, cell: tuple[int, int]) -> bool:
        c, r = cell
        h, w = self.shape
        return 0 <= c < w and 0 <= r < h and bool(self.roadmap.free[r + 1, c + 1])

    def plan(self, start: tuple[int, int], goal: tuple[int, int]) -> GridPath:
        for name, cell in (("start", start), ("goal", goal)):
            if not self.cell_free(cell):
                return GridPath(False, reason=f"no path: the {name} cell {cell} is not free")
        ix = self.index
        s = (start[1] + 1) * ix.w + start[0] + 1
        g = (goal[1] + 1) * ix.w + goal[0] + 1
        ps, pg = ix.points([s, g])
        if s == g:
            return GridPath(True, ps[None, :], 0.0)
        direct = float(np.hypot(*(pg - ps)))
        # Near pairs often see each other; far ones are checked in the first batch of the pull.
        if direct < NEAR and ix.sight.visible(ps[None, :], pg[None, :])[0]:
            return GridPath(True, np.stack([ps, pg]), direct)
        if ix.region[s] != ix.region[g]:
            # Exact on a patched index too: a patch that splits a region labels it anew
            # (patch._rejoin), and one that would merge two is a rebuild.
            return GridPath(False, reason="no path: start and goal are in separate free regions")
        try:
            best = self._best(s, g)
        except StaleIndex:
            best = None
        if best is None and self.index.patches:
            # A patch may have cut a region's roadmap away (a pocket it left without one):
            # never answer "no path" from a patched index within one region.
            self.rebuilds["stale"] += 1
            self._build(self._input)
            return self.plan(start, goal)
        if best is None:
            return GridPath(False, reason="no path: start and goal are in separate free regions")
        pts, head, tail = best
        pts = shortcut.string_pull(ix.sight, pts, head, tail)
        return GridPath(True, pts, polyline_length(pts))

    # -- internals ------------------------------------------------------------------------------

    def _best(self, s: int, g: int) -> tuple[np.ndarray, int, int] | None:
        ix = self.index
        (back_s, dist_s), (back_g, dist_g) = ix.retraction(s), ix.retraction(g)
        ways_s, ways_g = self._ways(back_s, dist_s), self._ways(back_g, dist_g)
        direct = self._same_edge(back_s, back_g, dist_s + dist_g)
        bound = ix.straight_bound(s, g)
        if direct is not None:
            bound = min(bound, direct[0])
        d, pred = ix.node_search(
            [a.node for a in ways_s], [a.cost for a in ways_s],
            [b.node for b in ways_g], [b.cost for b in ways_g], bound, ix.points(g),
        )  # fmt: skip
        best_cost, best_b = np.inf, None
        for b in ways_g:
            c = float(d[b.node]) + b.cost
            if c < best_cost:
                best_cost, best_b = c, b
        if direct is not None and direct[0] <= best_cost:
            return direct[1]
        if best_b is None:
            return None
        nodes = [best_b.node]
        while True:
            p = int(pred[nodes[-1]])
            if p == ix.start_node:
                break
            nodes.append(p)
        nodes.reverse()
        a = next(w for w in ways_s if w.node == nodes[0])
        return self._assemble(a, best_b, np.array(nodes, dtype=np.int64)), a.dense, best_b.dense

    def _assemble(self, a: _Way, b: _Way, nodes: np.ndarray) -> np.ndarray:
        """The way in, the edges' polylines node to node, the way out.  Junctions the path can
        cut are left to string pulling: a batch of its own to find them here cost 7-9 % of a
        query on the Moving AI rooms, for the same lengths."""
        ix = self.index
        if nodes.size == 1:
            return np.concatenate([a.points, b.points[::-1][1:]])
        edges = ix.node_edges(nodes)
        fwd = ix.edge_u[edges] == nodes[:-1]
        lo, hi = ix.poly.starts[edges], ix.poly.starts[edges + 1]
        # Each edge's polyline from the node the path leaves, minus that node: flat indices.
        first = np.where(fwd, lo + 1, hi - 2)
        step = np.where(fwd, 1, -1)
        n = hi - lo - 1
        at = np.cumsum(n) - n
        idx = np.repeat(first - step * at, n) + np.repeat(step, n) * np.arange(int(n.sum()))
        return np.concatenate([a.points, ix.poly.flat[idx], b.points[::-1][1:]])

    def _ways(self, back: list[int], d: float) -> list[_Way]:
        ix = self.index
        p = back[-1]
        node = ix.cell_node.get(p)
        if node is not None:
            return [_Way(node, d, ix.points(back), len(back))]
        e = int(ix.cell_edge[p])
        k = int(ix.dense_pos[p])  # p's place in the edge's dense polyline
        pos, poly, cum = ix.poly_pos[e], ix.poly[e], ix.poly_cum[e]
        j = int(np.searchsorted(pos, k, side="right")) - 1
        dense = ix.dense[e]
        here = ix.points(back)
        pp = here[-1]
        if pos[j] == k:  # p is itself a vertex of the simplified edge
            to_u = np.concatenate([here, poly[j - 1 :: -1]]) if j > 0 else here
            to_v = np.concatenate([here, poly[j + 1 :]])
            return [
                _Way(int(ix.edge_u[e]), d + cum[j], to_u, len(back)),
                _Way(int(ix.edge_v[e]), d + cum[-1] - cum[j], to_v, len(back)),
            ]
        back_u = ix.points(dense[pos[j] + 1 : k][::-1])
        fwd_v = ix.points(dense[k + 1 : pos[j + 1]])
        to_u = np.concatenate([here, back_u, poly[j::-1]])
        to_v = np.concatenate([here, fwd_v, poly[j + 1 :]])
        cost_u = cum[j] + float(np.hypot(*(pp - poly[j])))
        cost_v = cum[-1] - cum[j + 1] + float(np.hypot(*(poly[j + 1] - pp)))
        return [
            _Way(int(ix.edge_u[e]), d + cost_u, to_u, len(back) + len(back_u)),
            _Way(int(ix.edge_v[e]), d + cost_v, to_v, len(back) + len(fwd_v)),
        ]

    def _same_edge(
        self, back_s: list[int], back_g: list[int], d: float
    ) -> tuple[float, tuple[np.ndarray, int, int]] | None:
        """Start and goal retract onto the same edge: go along it, not out to a node and back."""
        ix = self.index
        e = int(ix.cell_edge[back_s[-1]])
        if e < 0 or e != int(ix.cell_edge[back_g[-1]]):
            return None
        ks, kg = int(ix.dense_pos[back_s[-1]]), int(ix.dense_pos[back_g[-1]])
        dense = ix.dense[e]
        step = 1 if kg >= ks else -1
        mid = dense[ks + step : kg : step] if ks != kg else dense[:0]
        cells = np.concatenate([back_s, mid, back_g[::-1]]).astype(np.int64)
        pts = ix.points(cells)
        cost = d + abs(kg - ks)
        return cost, (pts, len(cells) - 1, len(cells) - 1)

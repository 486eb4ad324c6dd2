"""What a query needs from a roadmap, built in about the time of the roadmap itself.

Nothing here costs a search over the whole grid or a table over all pairs of nodes:

- Free regions: one 4-connected labelling (reachability without corner cutting), so "start and
  goal are in separate free regions" is one lookup.
- Bridges: where two pieces of roadmap lie in the same free region but are not joined (the
  diagram of components is empty between two parts of the same wall).  When few pieces are
  apart, each first tries a straight clear segment to its region's largest piece (nearest cells
  from buckets, one line-of-sight batch).  The rest: breadth-first waves run out from every
  piece but the largest of its region (compiled, kernels.waves); where waves meet, the cells
  back to each piece become an extra edge, and a piece's wave stops once it is joined.
- Free pockets with no Voronoi cell at all get a node of their own.
- Every edge as a short polyline (string-pulled once here, not at each query) whose length is the
  edge's weight, all edges in flat arrays, and the node graph as a CSR matrix with one spare row
  for the query's start.

A query (planner.py) joins start and goal to the roadmap by a short local search or a climb up
the clearance (`retraction`) and searches the node graph with a distance limit (`node_search`).
A small map change is patched into these structures by patch.py.
"""

from __future__ import annotations

import math
import time

import cv2
import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix

from . import kernels, voronoi
from .roadmap import Roadmap
from .sight import Sight

SQRT2 = math.sqrt(2.0)
# A node search first stops at SEARCH_RATIO x the straight distance (+ SEARCH_SLACK cells; tried
# on the 8room maps: 2.0 / 64 costs 40 % more, 1.3 / 16 retries a third of the searches): the
# best way is almost always shorter, and a search that stops early costs a tenth of a full one.
# If nothing is found within the limit the search runs again without it, so answers never change.
SEARCH_RATIO = 1.5
SEARCH_SLACK = 32.0
NODE = -2  # cell_edge of a node's own cell
# Bridges: when at most this many pieces need joining, straight segments are tried first, from
# the STRAIGHT_TRIES nearest pairs of cells each.
STRAIGHT_MAX_PIECES = 16
STRAIGHT_TRIES = 32
# The straight tries' nearest cells are found in square buckets of this many cells a side.
NEAREST_BUCKET = 16
# A query point first looks this many cells around itself for the nearest roadmap cell.
NEAR_CELLS = 48


class StaleIndex(Exception):
    """A patched index cannot answer this query: the planner rebuilds and asks again."""


class QueryIndex:
    def __init__(self, rm: Roadmap) -> None:
        t0 = time.perf_counter()
        self.rm = rm
        # The grid passes (free regions, line-of-sight tables): started by build_roadmap on the
        # worker when the planner asked for them (`grid_side`), else done here.
        pending, rm.side = rm.side, None
        n_reg, reg, self.sight = pending.result() if pending is not None else grid_side(rm.free)
        steps = {"regions, sight (wait)": (time.perf_counter() - t0) * 1e3}
        w = rm.width
        self.w = w
        size = rm.free.size
        self._free = rm.free.ravel()
        self._clear = rm.clearance.ravel()
        # The compiled searches' moves (offset, side 1, side 2: a diagonal needs both sides
        # free), their lengths, and their work arrays: `_seen[c] == _stamp` marks a cell this
        # search has reached, so nothing is cleared between searches.
        moves = _moves(w)
        self._moves = np.array([m[:3] for m in moves], dtype=np.int64)
        self._move_len = np.array([m[3] for m in moves])
        self._seen = np.zeros(size, dtype=np.int32)
        self._stamp = 0
        self._work: dict[str, np.ndarray] = {}

        self.region = reg.ravel()
        node_cell = rm.node_cell.tolist()
        cell_node = dict(rm.cell_node)
        for cell in _pocket_cells(rm, reg, n_reg):
            cell_node[cell] = len(node_cell)
            node_cell.append(cell)
        self.node_cell = np.array(node_cell, dtype=np.int64)
        self.cell_node = cell_node
        n_nodes = len(node_cell)

        # Which edge each Voronoi cell is on; NODE for a node's own cell, -1 for any other cell
        # (the rest of a junction's cluster too: a query joins at a node's cell or on an edge).
        n_edges = rm.edge_u.size
        counts = np.diff(rm.chain_start)
        self.cell_edge = np.full(size, -1, dtype=np.int32)
        self.cell_edge[rm.chain] = np.repeat(np.arange(n_edges, dtype=np.int32), counts)
        self.cell_edge[self.node_cell] = NODE

        # Edge polylines (flat padded cells), dense: node cell, attachment, chain, attachment,
        # node cell; consecutive repeats dropped.
        flat, starts = _dense(rm, self.node_cell, counts)
        dense = _Flat(flat, starts)
        self._mend(dense)
        edge_u, edge_v = rm.edge_u.tolist(), rm.edge_v.tolist()
        t1 = time.perf_counter()
        bridges = self._bridges(n_nodes, edge_u, edge_v, dense)
        t2 = time.perf_counter()
        steps["cell tables, pockets, polylines"] = (t1 - t0) * 1e3 - steps["regions, sight (wait)"]
        steps["bridges"] = (t2 - t1) * 1e3
        if bridges:
            clusters = np.zeros(size, dtype=bool)
            clusters[np.fromiter(cell_node.keys(), dtype=np.int64, count=len(cell_node))] = True
            for x, y, cells in bridges:
                # A bridge's own cells join the roadmap: a query next to one gets on there.
                inner = np.asarray(cells[1:-1], dtype=np.int64)
                inner = inner[(self.cell_edge[inner] == -1) & ~clusters[inner]]
                self.cell_edge[inner] = len(edge_u)
                edge_u.append(x)
                edge_v.append(y)
            dense = _Flat.join(dense, [c for _, _, c in bridges])
        self.edge_u = np.array(edge_u, dtype=np.int64)
        self.edge_v = np.array(edge_v, dtype=np.int64)
        self.n_edges = len(edge_u)
        self.active = np.ones(self.n_edges, dtype=bool)  # False: cut by a change (patch.py)
        self.dense = dense
        # Where each chain cell sits in its edge's dense polyline (mending may insert cells).
        self.dense_pos = np.zeros(size, dtype=np.int32)
        self._place(0)
        t3 = time.perf_counter()
        self.poly, self.poly_pos, self.poly_cum = self._simplify(dense)
        self.edge_length = self.poly_cum.flat[self.poly_cum.starts[1:] - 1]
        t4 = time.perf_counter()
        self._node_graph()
        t5 = time.perf_counter()
        steps["bridges"] += (t3 - t2) * 1e3  # and their cells placed
        steps["simplify"] = (t4 - t3) * 1e3
        steps["node graph"] = (t5 - t4) * 1e3
        self.steps_ms = steps  # the build's steps (wall time), for the bench
        self.clearance_exact = math.inf  # cells: clearance below this is exact (patch.py)
        self.patches = 0
        # Windows where a patch left crossings apart (patch.py): a later change that frees
        # cells there joins them again.
        self.holes: list[tuple[int, int, int, int]] = []
        self.patch_ms = 0.0
        self.build_ms = (time.perf_counter() - t0) * 1e3

    def _place(self, first: int) -> None:
        """dense_pos for the cells of edges `first`... that are theirs (cell_edge)."""
        dense = self.dense
        lo = int(dense.starts[first])
        sizes = np.diff(dense.starts[first:])
        edge_of = np.repeat(np.arange(first, first + sizes.size), sizes)
        cells = dense.flat[lo:]
        mine = self.cell_edge[cells] == edge_of
        at = np.arange(cells.size) - (dense.starts[edge_of] - lo)
        self.dense_pos[cells[mine]] = at[mine]

    def _node_graph(self) -> None:
        """The node graph over the best active edge between each pair of nodes."""
        n_nodes = self.node_cell.size
        x, y = self.edge_u, self.edge_v
        ok = (x != y) & self.active
        key = np.minimum(x, y) * n_nodes + np.maximum(x, y)
        order = np.lexsort((self.edge_length, key))
        order = order[ok[order]]
        best = order[np.r_[True, key[order][1:] != key[order][:-1]]] if order.size else order
        # CSR by hand, sorted by (row, column), plus one row for a query's own start: node
        # n_nodes, whose two links (to the start's ways in) each query writes before searching.
        rows = np.r_[x[best], y[best]]
        cols = np.r_[y[best], x[best]]
        ids = np.r_[best, best]
        order = np.lexsort((cols, rows))
        rows, cols, ids = rows[order], cols[order], ids[order]
        self._pair_key = rows * (n_nodes + 1) + cols  # sorted: (x, y) -> its edge by bisection
        self._pair_edge = ids
        indptr = np.zeros(n_nodes + 2, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=n_nodes), out=indptr[1 : n_nodes + 1])
        indptr[n_nodes + 1] = indptr[n_nodes] + 2
        data = np.r_[self.edge_length[ids], 0.0, 0.0]
        indices = np.r_[cols, 0, 0].astype(np.int32)
        self.node_graph = csr_matrix(
            (data, indices, indptr.astype(np.int32)), shape=(n_nodes + 1, n_nodes + 1)
        )
        self.start_node = n_nodes
        self._node_xy = self.points(self.node_cell)  # for the node search's A* order

    # -- helpers used by the planner -----------------------------------------------------------

    def points(self, cells) -> np.ndarray:
        """Flat padded cell indices to cell-unit points (cell centres of the unpadded grid)."""
        c = np.asarray(cells, dtype=np.int64)
        out = np.empty(c.shape + (2,))
        r, q = np.divmod(c, self.w)
        out[..., 0] = q
        out[..., 1] = r
        out -= 0.5
        return out

    def on_roadmap(self, cell: int) -> bool:
        """A cell a query can join the roadmap at: on an edge, or a node's own cell."""
        return self.cell_edge[cell] != -1

    def retraction(self, cell: int) -> tuple[list[int], float]:
        """Cells from `cell` to a roadmap cell (both included), and the length of that way.

        The nearest roadmap cell when one is within NEAR_CELLS cells of search (clutter, small
        rooms: the roadmap is close by).  Otherwise it climbs the clearance, one valid move at
        a time, to the ridge the diagram lies on: as many steps as the cell is far from it,
        whatever the size of the map.  Where the climb stalls off the diagram (a plateau, a
        ridge the diagram leaves out), a breadth-first search from there finds the nearest
        roadmap cell; every free region holds one.
        """
        near = self._search(cell, NEAR_CELLS)
        if near is not None:
            return self._to_centre(*near)
        out = self._scratch("climb")
        k, cost = kernels.climb(
            self._free, self._clear, self.cell_edge, self._moves, self._move_len, cell, out
        )
        path = out[:k].tolist()
        if self.cell_edge[path[-1]] == -1:  # the climb stalled off the diagram
            found = self._search(path[-1])
            if found is None:  # only after a patch cut this region's roadmap away
                raise StaleIndex
            tail, extra = found
            return self._to_centre(path + tail[1:], cost + extra)
        return self._to_centre(path, cost)

    def _to_centre(self, out: list[int], cost: float) -> tuple[list[int], float]:
        """A way that ends on a node's cluster goes on to the node's own cell (a junction may
        be a few cells; edges leave from the node's cell)."""
        node = self.cell_node.get(out[-1])
        if node is None or self.node_cell[node] == out[-1]:
            return out, cost
        more = _walk(self.rm, out[-1], int(self.node_cell[node]))
        return out + more[1:], cost + _steps_length(more, self.w)

    def _search(self, cell: int, budget: int = -1) -> tuple[list[int], float] | None:
        """Breadth-first to the nearest roadmap cell; None past `budget` cells (-1: none)."""
        self._stamp += 1
        if self._stamp == np.iinfo(np.int32).max:
            self._seen.fill(0)
            self._stamp = 1
        prev = self._scratch("prev")
        found, _ = kernels.nearest_roadmap(
            self._free, self.cell_edge, self._moves, cell, budget, self._seen,
            np.int32(self._stamp), prev, self._scratch("queue"),
        )  # fmt: skip
        if found < 0:
            return None
        path = [found]
        while path[-1] != cell:
            path.append(int(prev[path[-1]]))
        path.reverse()
        return path, _steps_length(path, self.w)

    def _scratch(self, name: str) -> np.ndarray:
        """A grid-sized int32 work array of the compiled searches, made on first use."""
        a = self._work.get(name)
        if a is None:
            a = self._work[name] = np.empty(self._free.size, dtype=np.int32)
        return a

    def node_search(
        self,
        sources: list[int],
        src_cost: list[float],
        targets: list[int],
        tgt_cost: list[float],
        bound: float,
        goal: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Distances and predecessors from the query's start (node `start_node`, linked to each
        source node at its cost) to every node, searched no further than needed.

        The search stops at `bound` (a length the answer is very likely below), and sooner once
        no target can beat the best found (`dijkstra`).  The best way found, distance + target
        cost = T, is the best there is when T - min(target costs) <= bound: any better way
        reaches its target node within the bound, so inside the search.  Otherwise the search
        runs again without a bound: the answer never depends on it.  `goal` (the query's goal
        point) steers the search towards it (A*, exact as well).
        """
        g = self.node_graph
        k = g.indptr[self.start_node]
        g.indices[k : k + 2] = [sources[0], sources[-1]]
        g.data[k : k + 2] = [src_cost[0], src_cost[-1]]
        lim = bound + max(src_cost)
        while True:
            d, p = dijkstra(g, self.start_node, targets, tgt_cost, self._node_xy, goal, limit=lim)
            if math.isinf(lim):
                return d, p
            best = min(float(d[t]) + c for t, c in zip(targets, tgt_cost, strict=True))
            if best - min(tgt_cost) <= lim:
                return d, p
            lim = math.inf

    def node_edges(self, nodes: np.ndarray) -> np.ndarray:
        """The best edge between each pair of consecutive nodes."""
        key = nodes[:-1] * (self.start_node + 1) + nodes[1:]
        return self._pair_edge[np.searchsorted(self._pair_key, key)]

    def straight_bound(self, s: int, g: int) -> float:
        (x0, y0), (x1, y1) = self.points([s, g])
        return SEARCH_RATIO * math.hypot(x1 - x0, y1 - y0) + SEARCH_SLACK

    # -- build steps ----------------------------------------------------------------------------

    def _bridges(
        self, n_nodes, edge_u, edge_v, dense: _Flat, live: np.ndarray | None = None
    ) -> list[tuple[int, int, list[int]]]:
        """Short links (in breadth-first steps) joining roadmap pieces in one free region.

        Waves start from every piece but the largest of its region and stop once their piece is
        joined to it: on a room mask that is a few thousand cells, not the room.  Steps are the
        four straight moves, the same reachability as the regions themselves.

        `live` (patch.py: a patched index) says which edges are still there: the pieces are
        those of the live edges, their cells those the tables give now (cell_edge, cell_node),
        and a node with no live edge is no piece.
        """
        rm = self.rm
        if n_nodes == 0:
            return []
        eu, ev = np.asarray(edge_u, dtype=np.int64), np.asarray(edge_v, dtype=np.int64)
        if live is not None:
            eu, ev = eu[live], ev[live]
        node_comp = np.empty(n_nodes, dtype=np.int64)
        n_comp = kernels.components(n_nodes, eu, ev, node_comp)
        if n_comp <= 1:
            return []
        comp_region = np.zeros(n_comp, dtype=np.int64)
        comp_region[node_comp] = self.region[self.node_cell]
        if live is not None:
            alive = np.zeros(n_nodes, dtype=bool)
            alive[eu], alive[ev] = True, True
            # A node cut off by a patch is a piece of its own in no region: nothing joins it.
            dead = np.unique(node_comp[~alive])
            dead = dead[~np.isin(dead, node_comp[alive])]
            comp_region[dead] = -1 - dead
        if np.unique(comp_region).size == n_comp:
            return []  # one piece per region: nothing to join
        size = rm.free.size
        n_cl = len(self.cell_node)
        cl_cells = np.fromiter(self.cell_node.keys(), dtype=np.int64, count=n_cl)
        cl_nodes = np.fromiter(self.cell_node.values(), dtype=np.int64, count=n_cl)
        if live is None:
            chain = rm.chain
            chain_comp = node_comp[rm.edge_u[self.cell_edge[chain]]]
        else:
            ok = alive[cl_nodes] & self._free[cl_cells]
            cl_cells, cl_nodes = cl_cells[ok], cl_nodes[ok]
            chain = np.flatnonzero(self.cell_edge >= 0)
            chain = chain[live[self.cell_edge[chain]] & self._free[chain]]
            chain_comp = node_comp[np.asarray(edge_u)[self.cell_edge[chain]]]
        # Every roadmap cell (node clusters, chains) and its piece.
        seeds = np.concatenate([cl_cells, chain])
        seed_comp = np.concatenate([node_comp[cl_nodes], chain_comp]).astype(np.int32)
        # The largest piece of each region anchors it: waves run until they reach it.
        cells_per = np.bincount(seed_comp, minlength=n_comp)
        order = np.lexsort((-cells_per, comp_region))
        first = np.r_[True, comp_region[order][1:] != comp_region[order][:-1]]
        anchored = np.zeros(n_comp, dtype=bool)
        anchored[order[first]] = True
        needed = n_comp - int(first.sum())
        free = self._free
        w = self.w
        offs = np.array([1, -1, w, -w], dtype=np.int64)
        parent = list(range(n_comp))

        def find(a: int) -> int:
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            return a

        out = []

        def link(cells: list[int]) -> None:
            x, to_x = self._to_node(cells[0], dense, edge_u, edge_v)
            y, to_y = self._to_node(cells[-1], dense, edge_u, edge_v)
            out.append((x, y, _dedupe(to_x[::-1] + cells + to_y)))

        def settle() -> np.ndarray:
            for c in range(n_comp):
                find(c)
            return anchored[np.array(parent)]

        if 0 < needed <= STRAIGHT_MAX_PIECES:
            # Few pieces apart (a corridor's axis that stops short of the room it opens into):
            # first try a straight, clear segment from each to its region's anchor, from the
            # nearest pairs of cells, where a wave would flood the gap layer by layer.
            # Per anchor: its cells binned once (`_nearest`), one query for all cells of the
            # pieces that are to join it; each piece keeps its STRAIGHT_TRIES nearest pairs.
            anchor_of = np.zeros(n_comp, dtype=np.int64)
            last = np.maximum.accumulate(np.where(first, np.arange(order.size), 0))
            anchor_of[order] = order[last]  # each piece's region's anchor
            tries = []  # (piece, anchor, its cells, their nearest anchor cells)
            seed_anchor = anchor_of[seed_comp]
            joining = ~anchored[seed_comp]
            for anchor in np.unique(seed_anchor[joining]).tolist():
                theirs = seeds[seed_comp == anchor]
                pick = joining & (seed_anchor == anchor)
                mine, mine_comp = seeds[pick], seed_comp[pick]
                dist, at = _nearest(theirs, mine, w)
                by = np.lexsort((dist, mine_comp))
                comp_sorted = mine_comp[by]
                starts_c = np.flatnonzero(np.r_[True, comp_sorted[1:] != comp_sorted[:-1]])
                for k, lo in enumerate(starts_c.tolist()):
                    hi = int(starts_c[k + 1]) if k + 1 < starts_c.size else by.size
                    best = by[lo : min(hi, lo + STRAIGHT_TRIES)]
                    tries.append((int(comp_sorted[lo]), anchor, mine[best], theirs[at[best]]))
            if tries:
                a = np.concatenate([t[2] for t in tries])
                b = np.concatenate([t[3] for t in tries])
                seen = self.sight.visible(self.points(a), self.points(b))
                at = 0
                for c, anchor, mine, theirs in tries:
                    ok = np.flatnonzero(seen[at : at + mine.size])
                    at += mine.size
                    if ok.size and find(c) != find(anchor):
                        parent[find(c)] = find(anchor)
                        needed -= 1
                        link([int(mine[ok[0]]), int(theirs[ok[0]])])
            anchored = settle()
        if not needed:
            return out
        comp = voronoi.scratch("bridge_comp", (size,), np.int32)
        comp.fill(-1)
        comp[seeds] = seed_comp
        # Read only where comp says a wave has been: no fill needed.
        par = voronoi.scratch("bridge_par", (size,), np.int32)
        par[seeds] = -1
        when = voronoi.scratch("bridge_when", (size,), np.int32)
        when[seeds] = 0
        cur = voronoi.scratch("bridge_cur", (size,), np.int64)
        nxt = voronoi.scratch("bridge_nxt", (size,), np.int64)
        frontier = seeds[~anchored[seed_comp]]
        nf = frontier.size
        cur[:nf] = frontier
        layer = 0
        while nf and needed:
            # The waves run compiled up to the next layer where two of them meet.
            root = np.array([find(c) for c in range(n_comp)], dtype=np.int32)
            nf, layer, src_m, nb_m = kernels.waves(free, offs, comp, root, par, when, cur, nf,
                                                   nxt, layer)  # fmt: skip
            if src_m.size == 0:
                break
            merged = False
            a, b = comp[src_m], comp[nb_m]
            pair = np.minimum(a, b) * n_comp + np.maximum(a, b)
            _, keep = np.unique(pair, return_index=True)  # one link per pair of pieces
            for k in keep.tolist():
                i, j = int(src_m[k]), int(nb_m[k])
                ca, cb = find(int(comp[i])), find(int(comp[j]))
                if ca == cb:
                    continue
                parent[ca] = cb
                anchored[cb] |= anchored[ca]
                merged = True
                needed -= 1
                link(_climb(par, i)[::-1] + _climb(par, j))  # piece ... i, j ... piece
            frontier = nxt[:nf]
            if merged:  # waves of pieces now joined to their anchor stop
                anchored = settle()
                frontier = frontier[~anchored[comp[frontier]]]
            nf = frontier.size
            cur[:nf] = frontier
        return out

    def _to_node(self, cell, dense: _Flat, edge_u, edge_v) -> tuple[int, list[int]]:
        """The node nearer along the roadmap to a Voronoi cell, and the cells from it to there."""
        node = self.cell_node.get(cell)
        if node is not None:  # a cluster cell: on to the node's own cell
            return node, _walk(self.rm, cell, int(self.node_cell[node]))
        e = int(self.cell_edge[cell])
        cells = dense[e].tolist()
        k = int(np.flatnonzero(dense[e] == cell)[0])
        if k <= len(cells) - 1 - k:
            return edge_u[e], cells[k::-1]
        return edge_v[e], cells[k:]

    def _mend(self, dense: _Flat) -> None:
        """Make every step of the dense polylines a valid move.

        Chain steps are links, so valid; but a node is a cluster of cells and the jump from its
        centre to the cell an edge leaves from may cut a corner when the cluster is a blob (noisy
        maps).  Those few jumps are replaced by a walk through the diagram's own cells.
        """
        flat, starts = dense.flat, dense.starts
        if flat.size == 0:
            return
        inner = np.ones(flat.size, dtype=bool)
        inner[starts[1:] - 1] = False  # a step leaves every cell but each polyline's last
        k = np.flatnonzero(inner)
        # Straight unit steps are valid, diagonal ones when both cells beside are free; only
        # longer jumps need a line-of-sight check.
        w, free = self.w, self._free
        d = flat[k + 1] - flat[k]
        ad = np.abs(d)
        ok = (ad == 1) | (ad == w)
        diag = (ad == w + 1) | (ad == w - 1)
        kd = k[diag]
        dd = d[diag]
        dy = np.where(dd > 0, w, -w)
        ok[diag] = free[flat[kd] + dy] & free[flat[kd] + dd - dy]
        jump = ~ok & ~diag
        if jump.any():
            kj = k[jump]
            ok[jump] = self.sight.visible(self.points(flat[kj]), self.points(flat[kj + 1]))
        bad = k[~ok]
        if bad.size == 0:
            return
        edge_of = np.repeat(np.arange(starts.size - 1), np.diff(starts))
        fixed = {}
        broken = set(bad.tolist())  # flat index of each invalid step's first cell
        for e in sorted(set(edge_of[bad].tolist())):
            lo = int(starts[e])
            cells = dense[e].tolist()
            out = [cells[0]]
            for i in range(1, len(cells)):
                if lo + i - 1 in broken:
                    out += _walk(self.rm, cells[i - 1], cells[i])[1:-1]
                out.append(cells[i])
            fixed[e] = _dedupe(out)
        parts = [fixed[e] if e in fixed else dense[e] for e in range(starts.size - 1)]
        new = _Flat.of(parts)
        dense.flat, dense.starts = new.flat, new.starts

    def _simplify(self, dense: _Flat) -> tuple[_Flat, _Flat, _Flat]:
        """String-pull all edges at once: one prune over all polylines, ends pinned.

        Returns the polylines (points), each vertex's place in its dense polyline, and the
        distance along the polyline to each vertex."""
        flat, starts = dense.flat, dense.starts
        pts = self.points(flat)
        n_edges = starts.size - 1
        pinned = np.zeros(flat.size, dtype=bool)
        pinned[starts[:-1]] = True
        pinned[starts[1:] - 1] = True
        # The middle of a straight run of steps goes first, unchecked: a run of valid steps in
        # one direction is a valid segment (a diagonal run touches just the cells beside its
        # steps).  Then a vertex whose neighbours did not see each other is checked again only
        # once one of them has gone ("dirty"): each round costs what changed.
        straight = np.zeros(flat.size, dtype=bool)
        if flat.size > 2:
            d = np.diff(flat)
            straight[1:-1] = d[:-1] == d[1:]
        keep = np.flatnonzero(~straight | pinned)
        dirty = ~pinned[keep]
        keep = keep[: kernels.simplify(*self.sight.args, pts, pinned, keep, dirty, 64)]
        edge_of = np.repeat(np.arange(n_edges), np.diff(starts))[keep]
        bounds = np.searchsorted(edge_of, np.arange(n_edges + 1))
        poly = pts[keep]
        seg = np.zeros(keep.size)
        if keep.size > 1:
            seg[1:] = np.hypot(*(poly[1:] - poly[:-1]).T)
        seg[bounds[:-1]] = 0.0
        cum = np.cumsum(seg)
        cum -= np.repeat(cum[bounds[:-1]], np.diff(bounds))
        return _Flat(poly, bounds), _Flat(keep - starts[edge_of], bounds), _Flat(cum, bounds)


def _nearest(cells: np.ndarray, query: np.ndarray, w: int) -> tuple[np.ndarray, np.ndarray]:
    """(distance, index) of the nearest of `cells` to each of `query` (flat cells of a grid w
    wide; ties: the lowest index), compiled (kernels.nearest_cells)."""
    ty, tx = np.divmod(cells, w)
    qy, qx = np.divmod(query, w)
    at = np.empty(query.size, dtype=np.int64)
    dist = np.empty(query.size)
    kernels.nearest_cells(tx, ty, qx, qy, NEAREST_BUCKET, at, dist)
    return dist, at


def grid_side(free: np.ndarray) -> tuple[int, np.ndarray, Sight]:
    """What a query index needs from the robot's free grid (padded, bool or uint8) alone: its
    free regions (4-connected: a diagonal step needs both cells beside it free) and the
    line-of-sight tables."""
    free_u8 = free.view(np.uint8)
    n_reg, reg = cv2.connectedComponents(free_u8, connectivity=4, ltype=cv2.CV_32S)
    return n_reg, reg, Sight(free_u8)


class _Flat:
    """Many variable-length arrays in one: item e is flat[starts[e]:starts[e + 1]]."""

    def __init__(self, flat: np.ndarray, starts: np.ndarray) -> None:
        self.flat, self.starts = flat, starts

    def __getitem__(self, e: int) -> np.ndarray:
        return self.flat[self.starts[e] : self.starts[e + 1]]

    def __len__(self) -> int:
        return self.starts.size - 1

    @staticmethod
    def of(parts) -> _Flat:
        sizes = np.array([len(p) for p in parts], dtype=np.int64)
        flat = (
            np.concatenate([np.asarray(p, dtype=np.int64) for p in parts])
            if parts
            else np.zeros(0, dtype=np.int64)
        )
        return _Flat(flat, np.r_[0, np.cumsum(sizes)])

    @staticmethod
    def join_pts(a: _Flat, b: _Flat) -> _Flat:
        """a's items, then b's (any item shape: cells, points, distances)."""
        return _Flat(np.concatenate([a.flat, b.flat]), np.r_[a.starts, a.starts[-1] + b.starts[1:]])

    @staticmethod
    def join(a: _Flat, parts) -> _Flat:
        b = _Flat.of(parts)
        return _Flat(np.concatenate([a.flat, b.flat]), np.r_[a.starts, a.starts[-1] + b.starts[1:]])


def _dense(rm: Roadmap, node_cell: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n_edges = counts.size
    sizes = counts + 4
    starts = np.r_[0, np.cumsum(sizes)]
    flat = np.empty(int(starts[-1]), dtype=np.int64)
    s = starts[:-1]
    flat[s] = node_cell[rm.edge_u] if n_edges else 0
    flat[s + 1] = rm.edge_u_cell
    flat[starts[1:] - 2] = rm.edge_v_cell
    flat[starts[1:] - 1] = node_cell[rm.edge_v] if n_edges else 0
    inner = np.ones(flat.size, dtype=bool)
    inner[s], inner[s + 1], inner[starts[1:] - 2], inner[starts[1:] - 1] = (
        False,
        False,
        False,
        False,
    )
    flat[inner] = rm.chain
    keep = np.ones(flat.size, dtype=bool)
    keep[1:] = flat[1:] != flat[:-1]
    keep[s] = True
    edge_of = np.repeat(np.arange(n_edges), sizes)
    new_sizes = np.bincount(edge_of[keep], minlength=n_edges)
    return flat[keep], np.r_[0, np.cumsum(new_sizes)]


def dijkstra(
    g: csr_matrix,
    source: int,
    targets: list[int],
    tgt_cost: list[float],
    node_xy: np.ndarray,
    goal: np.ndarray | None,
    *,
    limit: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Distances from `source` (inf past `limit`) and predecessors (-9999: none), final for
    every target that could give the best total: the compiled search (kernels.py) stops once
    none can beat the best target reached.  Nodes' points `node_xy` and the `goal` point steer
    it (None: plain Dijkstra)."""
    n = g.shape[0]
    d, p = np.empty(n), np.empty(n, dtype=np.int32)
    tgt = np.array(targets, dtype=np.int64)
    cost = np.array(tgt_cost, dtype=np.float64)
    if goal is None:
        node_xy, goal = _NO_POINTS, np.zeros(2)
    goal = np.asarray(goal, dtype=np.float64)
    kernels.dijkstra(g.indptr, g.indices, g.data, source, tgt, cost, limit, node_xy, goal, d, p)
    return d, p


_NO_POINTS = np.zeros((0, 2))


def _moves(w: int) -> list[tuple[int, int, int, float]]:
    """The eight moves as (offset, side 1, side 2, length); a diagonal needs both sides free."""
    return [(1, 0, 0, 1.0), (-1, 0, 0, 1.0), (w, 0, 0, 1.0), (-w, 0, 0, 1.0),
            (w + 1, 1, w, SQRT2), (w - 1, -1, w, SQRT2), (-w + 1, 1, -w, SQRT2),
            (-w - 1, -1, -w, SQRT2)]  # fmt: skip


def _steps_length(cells: list[int], w: int) -> float:
    steps = zip(cells[:-1], cells[1:], strict=True)
    return sum(1.0 if abs(b - a) in (1, w) else SQRT2 for a, b in steps)


def _climb(par: np.ndarray, cell: int) -> list[int]:
    out = [cell]
    while par[out[-1]] >= 0:
        out.append(int(par[out[-1]]))
    return out


def _pocket_cells(rm: Roadmap, reg: np.ndarray, n_reg: int) -> list[int]:
    """The most open cell of every free region that holds no Voronoi cell."""
    has = np.zeros(n_reg, dtype=bool)
    # The diagram's cells are its chains' and its node clusters' (the walk lays out all of
    # them): two short lists, not a pass over the grid.
    flat = reg.ravel()
    has[flat[rm.chain]] = True
    has[flat[np.fromiter(rm.cell_node, dtype=np.int64, count=len(rm.cell_node))]] = True
    has[0] = True  # label 0 is the blocked cells
    pockets = np.flatnonzero(~has)
    if pockets.size == 0:
        return []
    at = ndimage.maximum_position(rm.clearance, reg, pockets)
    return [int(r * rm.width + c) for r, c in at]


def _walk(rm: Roadmap, a: int, b: int) -> list[int]:
    """Breadth-first walk from a to b in valid moves over Voronoi cells (else any free cells)."""
    w = rm.width
    skel, free = rm.skeleton.ravel(), rm.free.ravel()
    moves = [(1, None), (-1, None), (w, None), (-w, None), (w + 1, (1, w)), (w - 1, (-1, w)),
             (-w + 1, (1, -w)), (-w - 1, (-1, -w))]  # fmt: skip
    for allowed in (skel, free):
        prev = {a: a}
        frontier = [a]
        while frontier and b not in prev:
            nxt = []
            for c in frontier:
                for off, sides in moves:
                    n = c + off
                    if n in prev or not (allowed[n] or n == b) or not free[n]:
                        continue
                    if sides and not (free[c + sides[0]] and free[c + sides[1]]):
                        continue
                    prev[n] = c
                    nxt.append(n)
            frontier = nxt
        if b in prev:
            path = [b]
            while path[-1] != a:
                path.append(prev[path[-1]])
            return path[::-1]
    return [a, b]


def _dedupe(cells: list[int]) -> list[int]:
    out = [cells[0]]
    for c in cells[1:]:
        if c != out[-1]:
            out.append(c)
    return out

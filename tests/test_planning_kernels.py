"""The compiled helpers against what they replace: a brute-force nearest cell, scipy's
connected components and depth-first order (the build's), scipy's Dijkstra over the grid graph
and numpy's scan of the edges (the patch's)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, depth_first_order

from host.planning import kernels, roadmap
from host.planning.index import _nearest


@pytest.mark.parametrize("seed", range(40))
def test_nearest_cells_is_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    w = 700
    n, m, span = rng.integers(1, 400), rng.integers(1, 100), rng.integers(1, 600)
    cells = np.unique(rng.integers(0, span, n) * w + rng.integers(0, span, n))
    query = rng.integers(0, 650, m) * w + rng.integers(0, 650, m)
    dist, at = _nearest(cells, query, w)
    cy, cx = np.divmod(cells, w)
    qy, qx = np.divmod(query, w)
    d = np.hypot(cx[None] - qx[:, None], cy[None] - qy[:, None])
    assert np.allclose(dist, d.min(axis=1))
    assert np.array_equal(at, d.argmin(axis=1))  # ties: the lowest index


@pytest.mark.parametrize("seed", range(20))
def test_components_as_scipy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 60))
    k = int(rng.integers(0, 2 * n))
    u, v = rng.integers(0, n, k), rng.integers(0, n, k)
    label = np.empty(n, dtype=np.int64)
    got = kernels.components(n, u, v, label)
    want, want_label = connected_components(
        csr_matrix((np.ones(k), (u, v)), shape=(n, n)), directed=False
    )
    assert got == want and np.array_equal(label, want_label)


@pytest.mark.parametrize("seed", range(20))
def test_chain_walk_is_scipys_depth_first_order(seed: int) -> None:
    """The walk over `roadmap._csr`'s graph, from its first virtual cell, in scipy's order."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 50))
    nbr = np.full((n, 8), -1, dtype=np.int32)
    for a in range(n):  # a symmetric random table, as the diagram's
        for b in rng.integers(0, n, 3):
            ka, kb = np.flatnonzero(nbr[a] < 0), np.flatnonzero(nbr[b] < 0)
            if a != b and ka.size and kb.size and b not in nbr[a]:
                nbr[a, ka[0]], nbr[b, kb[0]] = b, a
    same = (nbr >= 0) & (rng.random((n, 8)) < 0.8)
    roots = rng.choice(n, size=int(rng.integers(1, n + 1)), replace=False).astype(np.int64)
    walk = np.empty(n, dtype=np.int64)
    head = np.empty(n, dtype=bool)
    k = kernels.chain_walk(nbr, same, roots, walk, head)
    order, pred = depth_first_order(
        roadmap._csr(nbr, same, roots), n, directed=True, return_predecessors=True
    )
    want = order[order < n]
    assert np.array_equal(walk[:k], want)
    assert np.array_equal(head[:k], pred[want] >= n)


@pytest.mark.parametrize("seed", range(20))
def test_grid_joins_as_scipys_dijkstra(seed: int) -> None:
    """The patch's joins (kernels.grid_joins) against scipy's multi-source Dijkstra over the
    grid graph they replace: the same distances, and each join a valid grid path from one
    crossing to the other whose length is the cheapest meeting of their two waves."""
    from scipy.sparse.csgraph import dijkstra

    from host.planning.gridgraph import SQRT2, grid_graph

    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(5, 40)), int(rng.integers(5, 40))
    grid = np.zeros((h, w), dtype=np.uint8)
    grid[1:-1, 1:-1] = rng.random((h - 2, w - 2)) > rng.uniform(0.1, 0.4)
    free_cells = np.flatnonzero(grid)
    if free_cells.size < 2:
        return
    src = rng.choice(free_cells, size=min(int(rng.integers(2, 8)), free_cells.size), replace=False)
    dist = np.empty(grid.size)
    pred, owner = np.empty(grid.size, dtype=np.int64), np.empty(grid.size, dtype=np.int64)
    a, b, starts, cells = kernels.grid_joins(grid.ravel(), w, src.astype(np.int64), dist, pred,
                                             owner)  # fmt: skip
    want, _, which = dijkstra(grid_graph(grid), indices=src, return_predecessors=True,
                              min_only=True)  # fmt: skip
    assert np.allclose(np.where(np.isfinite(want), want, -1), np.where(np.isfinite(dist), dist, -1))
    # Every cell a wave reaches has a crossing (which of two as near ones may differ).
    assert (owner[np.isfinite(want)] >= 0).all()
    fl = grid.ravel().astype(bool)
    pairs = set()
    for k in range(a.size):
        way = cells[starts[k] : starts[k + 1]]
        assert a[k] < b[k] and (int(a[k]), int(b[k])) not in pairs
        pairs.add((int(a[k]), int(b[k])))
        assert way[0] == src[a[k]] and way[-1] == src[b[k]]
        assert fl[way].all()
        length = 0.0
        for p, q in zip(way[:-1].tolist(), way[1:].tolist(), strict=True):
            dr, dc = q // w - p // w, q % w - p % w
            assert max(abs(dr), abs(dc)) == 1  # one of the eight moves
            if dr and dc:  # no corner cutting
                assert fl[p + dc] and fl[p + dr * w]
            length += SQRT2 if dr and dc else 1.0
        # No shorter than the two crossings' true distance (a Dijkstra from one of them).
        d_ab = dijkstra(grid_graph(grid), indices=int(src[a[k]]))[src[b[k]]]
        assert length >= d_ab - 1e-9
    # Two crossings whose waves touch are joined: every pair in one free piece is joined
    # through some chain of joins.
    n = src.size
    parent = list(range(n))

    def find(x: int) -> int:
        while parent[x] != x:
            x = parent[x]
        return x

    for x, y in pairs:
        parent[find(x)] = find(y)
    from_each = dijkstra(grid_graph(grid), indices=src)
    for x in range(n):
        for y in range(x + 1, n):
            assert (find(x) == find(y)) == bool(np.isfinite(from_each[x, src[y]]))


@pytest.mark.parametrize("seed", range(20))
def test_cut_scan_as_numpy(seed: int) -> None:
    """The patch's scan (kernels.cut_scan) against the numpy it replaces, on random edges."""
    rng = np.random.default_rng(seed)
    w = 50
    n_edges = int(rng.integers(1, 12))
    parts = []
    for _ in range(n_edges):
        c = int(rng.integers(0, 50 * 40))
        cells = [c]
        for _ in range(int(rng.integers(1, 30))):
            step = int(rng.choice([1, -1, w, -w, w + 1, w - 1, 37, -120]))
            cells.append(min(max(cells[-1] + step, 0), 50 * 40 - 1))
        parts.append(cells)
    flat = np.concatenate([np.array(p, dtype=np.int64) for p in parts])
    starts = np.r_[0, np.cumsum([len(p) for p in parts])].astype(np.int64)
    active = rng.random(n_edges) < 0.8
    wy0, wx0 = int(rng.integers(0, 30)), int(rng.integers(0, 30))
    wy1, wx1 = wy0 + int(rng.integers(1, 15)), wx0 + int(rng.integers(1, 15))
    first = np.empty(n_edges, dtype=np.int64)
    last = np.empty(n_edges, dtype=np.int64)
    ja, je = np.empty(flat.size, dtype=np.int64), np.empty(flat.size, dtype=np.int64)
    nj = kernels.cut_scan(flat, starts, active, w, wy0, wy1, wx0, wx1, first, last, ja, je)
    r, c = np.divmod(flat, w)
    inside = (r >= wy0) & (r < wy1) & (c >= wx0) & (c < wx1)
    edge_of = np.repeat(np.arange(n_edges), np.diff(starts))
    for e in range(n_edges):
        k = np.flatnonzero(inside[starts[e] : starts[e + 1]])
        want = (k[0], k[-1]) if active[e] and k.size else (-1, -1)
        assert (first[e], last[e]) == want
    ad = np.abs(np.diff(flat))
    jump = ~((ad == 1) | (ad == w) | (ad == w + 1) | (ad == w - 1))
    jump &= (edge_of[:-1] == edge_of[1:]) & active[edge_of[:-1]]
    j = np.flatnonzero(jump)
    ry, cx = (r[j], r[j + 1]), (c[j], c[j + 1])
    j = j[(np.maximum(*ry) >= wy0) & (np.minimum(*ry) < wy1)
          & (np.maximum(*cx) >= wx0) & (np.minimum(*cx) < wx1)]  # fmt: skip
    assert np.array_equal(ja[:nj], j) and np.array_equal(je[:nj], edge_of[j])

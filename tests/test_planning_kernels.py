"""The build's compiled helpers against what they replace: a brute-force nearest cell, scipy's
connected components and scipy's depth-first order."""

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

"""The Voronoi roadmap as a graph: nodes are junctions and ends, edges carry length and clearance.

Everything works on the sparse list of Voronoi cells (a few thousand), never on the whole image, so
turning the diagram into a graph costs a fraction of the distance transform.  Cells are flat indices
into the padded grid (see `voronoi.pad`); lengths and clearances are in cells.

Adjacency between Voronoi cells is *m-adjacency* (a diagonal neighbour counts only when the two
cells share no 4-neighbour in the diagram), so a staircase line is a chain and not a row of false
junctions; and a diagonal step is only allowed when both cells beside it are free, the same
no-corner-cutting rule every planned segment obeys.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from . import kernels, voronoi

SQRT2 = math.sqrt(2.0)


@dataclass
class Roadmap:
    """A roadmap over a padded grid of shape (H + 2, W + 2); see the module doc for units."""

    free: np.ndarray  # padded bool: free for the robot (clearance >= required)
    clearance: np.ndarray  # padded float32: distance to the nearest obstacle's edge, cells
    required: float  # the clearance the robot needs, cells
    skeleton: np.ndarray  # padded bool: the Voronoi cells
    node_cell: np.ndarray  # (N,) flat index of each node (the cell of most clearance)
    edge_u: np.ndarray  # (E,) node at the start of the edge's chain
    edge_v: np.ndarray  # (E,)
    edge_length: np.ndarray  # (E,) cells, along the chain
    edge_clearance: np.ndarray  # (E,) least clearance on the edge, cells
    chain: np.ndarray  # all edges' inner cells, each edge ordered from u to v
    chain_start: np.ndarray  # (E + 1,) edge k's cells are chain[chain_start[k]:chain_start[k+1]]
    chain_cum: np.ndarray  # distance from the edge's u end to each chain cell, cells
    edge_u_cell: np.ndarray  # (E,) the node cell the chain leaves from
    edge_v_cell: np.ndarray  # (E,) the node cell the chain arrives at
    cell_node: dict[int, int]  # every node-cluster cell -> its node
    build_ms: float
    # The caller's own grid passes (`build_roadmap`'s `side`), under way on the worker.
    side: Future[Any] | None = field(default=None, repr=False)
    steps_ms: dict[str, float] = field(default_factory=dict)  # the build's steps (wall time)

    @property
    def width(self) -> int:
        return self.free.shape[1]

    def xy(self, cells: np.ndarray) -> np.ndarray:
        """Flat padded indices to cell-unit points (cell centres) of the unpadded grid."""
        cells = np.asarray(cells)
        w = self.width
        return np.stack([cells % w - 0.5, cells // w - 0.5], axis=-1).astype(float)


def build_roadmap(
    free: np.ndarray, required: float = 0.0, side: Callable[[np.ndarray], Any] | None = None
) -> Roadmap:
    """Roadmap of a bool grid (True = free) for a robot needing `required` cells of clearance.

    With `required` = 0 the robot is a point and any free cell will do.  Otherwise obstacles are
    grown first, so two obstacles closer than the robot's width become one component and the
    Voronoi edge between them (a gap the robot can't pass) disappears by itself.

    `side`, if given, is what the caller will compute next from the robot's free cells (a
    padded uint8 grid): on a large grid it starts on the worker thread as soon as those are
    known (a point robot's: at once; else after the transform), while the rest is built here,
    and its future is `rm.side`.
    """
    t0 = time.perf_counter()
    padded = voronoi.pad(free)
    # A point robot's free cells are the map's: its side starts at once and is done on the
    # worker while cv2 does the transform here (which drops the GIL).
    pending = voronoi.submit(side, padded) if side is not None and required <= 0 else None
    t = voronoi.Transform(padded, required)
    t1 = time.perf_counter()
    if side is not None and required > 0:
        pending = voronoi.submit(side, t.free)
    skeleton, cells = voronoi.voronoi_cells(t)
    t2 = time.perf_counter()
    rm = _graph(skeleton, t.free.view(bool), t.clearance, required, cells)
    rm.side = pending
    t3 = time.perf_counter()
    rm.build_ms = (t3 - t0) * 1e3
    rm.steps_ms = {"transform": (t1 - t0) * 1e3, "diagram": (t2 - t1) * 1e3,
                   "graph": (t3 - t2) * 1e3}  # fmt: skip
    return rm


def _repair_corners(skel: np.ndarray, free: np.ndarray, idx: np.ndarray, w: int) -> np.ndarray:
    """Where the diagram steps diagonally past a blocked cell, add the free cell on the other side.

    The step itself would cut the blocked cell's corner; the cell added makes it two straight
    steps.  Where both side cells are blocked the wall really is closed there and no link is made.
    """
    sf = skel.ravel()
    extra = np.empty(2 * idx.size, dtype=np.int64)
    extra = extra[: kernels.corner_cells(sf, free.ravel(), idx, w, extra)]
    if extra.size == 0:
        return idx
    sf[extra] = True
    return np.union1d(idx, extra)


# The eight neighbour steps (row, column): the four straight ones first, so that column k of the
# neighbour table is a unit step for k < 4 and a diagonal one otherwise.
_STEPS = ((0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (1, -1), (-1, -1), (-1, 1))
_STEP_LEN = np.array([1.0] * 4 + [SQRT2] * 4)


def _neighbours(skel: np.ndarray, free: np.ndarray, idx: np.ndarray, w: int) -> np.ndarray:
    """(n, 8) table: the m-adjacent Voronoi neighbour of each cell in each step, or -1.

    Values index `idx`.  The table is symmetric (b is a's neighbour iff a is b's), and row-major
    order of its valid entries is already a CSR adjacency: no sorting anywhere.
    """
    offs = np.array([dr * w + dc for dr, dc in _STEPS], dtype=np.int64)
    # A diagonal step's two cells beside it (0, 0 for a straight one).
    sides = np.array([(dr * w, dc) if dr and dc else (0, 0) for dr, dc in _STEPS], dtype=np.int64)
    pos = voronoi.scratch("pos", (skel.size,), np.int32)  # read only where skel is True
    nbr = np.empty((idx.size, 8), dtype=np.int32)
    kernels.neighbour_table(skel.ravel(), free.ravel(), idx, offs, sides, pos, nbr)
    return nbr


def _row_count(mask: np.ndarray) -> np.ndarray:
    """True entries per row of a C-contiguous (n, 8) bool table: one popcount per 8-byte row.

    Bools are stored as 0/1 bytes, so the popcount of a row read as one uint64 is its count;
    numpy's sum(axis=1) over such short rows is some 40 times slower.
    """
    return np.bitwise_count(mask.view(np.uint64).ravel())


def _row_any(mask: np.ndarray) -> np.ndarray:
    return mask.view(np.uint64).ravel() != 0


def _csr(nbr: np.ndarray, keep: np.ndarray, roots: np.ndarray) -> csr_matrix:
    """The links of `nbr` where `keep`, as CSR, plus a list of virtual cells leading to `roots`.

    Virtual cell n + k links to roots[k] and to virtual cell n + k + 1.  One virtual root linked
    to every root would do the same, but scipy's depth-first walk rescans a cell's links from
    the start each time it backs into it: quadratic in the number of roots.
    """
    n, m = nbr.shape[0], roots.size
    chain = np.empty(2 * m, dtype=np.int32)
    chain[0::2] = roots
    chain[1::2] = np.arange(n + 1, n + m + 1)
    indices = np.concatenate([np.compress(keep.ravel(), nbr.ravel()), chain[:-1]])
    indptr = np.empty(n + m + 1, dtype=np.int32)
    indptr[0] = 0
    np.cumsum(_row_count(keep), out=indptr[1 : n + 1])
    indptr[n + 1 :] = indptr[n] + np.minimum(np.arange(2, 2 * m + 1, 2), 2 * m - 1)
    size = n + m
    return csr_matrix((np.ones(indices.size), indices, indptr), shape=(size, size))


def _walk(nbr: np.ndarray, valid: np.ndarray, is_node: np.ndarray, nb_node: np.ndarray):
    """One depth-first walk that lays out every chain and every node cluster: (walk, heads).

    The walk keeps the links between cells of the same kind (edge-edge, node-node; chains and
    clusters never share a link) and adds virtual roots leading to every chain end and every
    node cell (`_csr`).  A chain is a path: the walk enters it at one end, runs to the other and
    backs out; a cluster is explored whole before the walk returns to the roots.  So each chain
    and each cluster comes out contiguous (a chain in order), starting where the walk's
    predecessor is a virtual root: no labelling, no sorting.  Edge cells no root reaches are
    pure cycles.  Compiled (kernels.chain_walk): scipy's depth_first_order over `_csr`'s graph,
    in the same order.
    """
    same = _same(valid, is_node, nb_node)
    roots = _roots(is_node, nb_node)
    if roots.size == 0:  # nothing but pure cycles
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool)
    n = nbr.shape[0]
    walk = np.empty(n, dtype=np.int64)
    head = np.empty(n, dtype=np.bool_)
    k = kernels.chain_walk(nbr, same, roots, walk, head)
    return walk[:k], head[:k]


def _same(valid: np.ndarray, is_node: np.ndarray, nb_node: np.ndarray) -> np.ndarray:
    """The links between cells of the same kind."""
    return valid & ~(nb_node ^ is_node[:, None])


def _roots(is_node: np.ndarray, nb_node: np.ndarray) -> np.ndarray:
    """Every chain end (an edge cell next to a node), then every node cell."""
    ends = np.flatnonzero(~is_node & _row_any(nb_node))
    return np.concatenate([ends, np.flatnonzero(is_node)])


def _graph(
    skel: np.ndarray, free: np.ndarray, clearance: np.ndarray, required: float, cells: np.ndarray
) -> Roadmap:
    h, w = skel.shape
    idx = _repair_corners(skel, free, cells, w)
    n = idx.size
    if n == 0:  # a single obstacle component: no diagram, the query index adds pocket nodes
        return _empty(skel, free, clearance, required)
    nbr = _neighbours(skel, free, idx, w)
    valid = nbr >= 0
    is_node = _row_count(valid) != 2
    nb_node = valid & is_node[nbr]
    walk, head = _walk(nbr, valid, is_node, nb_node)
    if walk.size < n:
        # Pure cycles: make one cell of each a node, so the cycle becomes a chain from it to itself.
        seen = np.zeros(n, dtype=bool)
        seen[walk] = True
        g = _csr(nbr, _same(valid, is_node, nb_node), _roots(is_node, nb_node))
        _, comp = connected_components(g, directed=True, connection="weak")
        lonely = np.flatnonzero(~seen)
        is_node[lonely[np.unique(comp[lonely], return_index=True)[1]]] = True
        nb_node = valid & is_node[nbr]
        walk, head = _walk(nbr, valid, is_node, nb_node)

    seg = np.cumsum(head) - 1  # chain or cluster of each walked cell
    starts = np.r_[np.flatnonzero(head), walk.size]
    seg_node = is_node[walk[starts[:-1]]]
    cl = clearance.ravel()
    cells = idx[walk]

    # Nodes: clusters of touching node cells (a junction may be a few cells), each placed on its
    # cell of most clearance (ties: the first in raster order) so the robot waits there, not
    # against a wall.
    in_node = is_node[walk]
    cluster_of_seg = np.cumsum(seg_node) - 1
    node_seg = seg[in_node]
    order = np.lexsort((cells[in_node], -cl[cells[in_node]], node_seg))
    first = np.r_[True, node_seg[order][1:] != node_seg[order][:-1]]
    node_cell = cells[in_node][order[first]]
    cluster = np.full(n, -1, dtype=np.int64)
    cluster[walk[in_node]] = cluster_of_seg[node_seg]

    # Edges: one per chain, oriented as walked, from the node the first cell touches (u) to the
    # node the last cell touches (v).  A one-cell chain touches both: u is its first link.
    c_first, c_end = starts[:-1][~seg_node], starts[1:][~seg_node]
    f_px, l_px = walk[c_first], walk[c_end - 1]
    k_u = np.argmax(nb_node[f_px], axis=1)
    k_v = 7 - np.argmax(nb_node[l_px][:, ::-1], axis=1)
    u_px, v_px = nbr[f_px, k_u], nbr[l_px, k_v]
    chain = cells[~in_node]
    counts = c_end - c_first
    chain_start = np.r_[0, np.cumsum(counts)]

    # Step lengths along each chain: 1 or sqrt 2 from the flat offset; a chain's first cell
    # steps from its u node.
    ad = np.abs(np.diff(chain))
    step = np.empty(chain.size)
    step[1:] = np.where((ad == 1) | (ad == w), 1.0, SQRT2)
    step[chain_start[:-1]] = _STEP_LEN[k_u]
    cs = np.cumsum(step)
    before = cs[chain_start[:-1]] - step[chain_start[:-1]]
    cum = cs - np.repeat(before, counts)
    length = cum[chain_start[1:] - 1] + _STEP_LEN[k_v]
    clear = np.minimum.reduceat(cl[chain], chain_start[:-1]) if chain.size else np.zeros(0)
    clear = np.minimum(clear, np.minimum(cl[idx[u_px]], cl[idx[v_px]]))

    return Roadmap(
        free=free,
        clearance=clearance,
        required=required,
        skeleton=skel,
        node_cell=node_cell,
        edge_u=cluster[u_px],
        edge_v=cluster[v_px],
        edge_length=length,
        edge_clearance=clear,
        chain=chain,
        chain_start=chain_start,
        chain_cum=cum,
        edge_u_cell=idx[u_px],
        edge_v_cell=idx[v_px],
        cell_node=dict(zip(cells[in_node].tolist(), cluster[walk[in_node]].tolist(), strict=True)),
        build_ms=0.0,
    )


def _empty(skel: np.ndarray, free: np.ndarray, clearance: np.ndarray, required: float) -> Roadmap:
    none = np.zeros(0, dtype=np.int64)
    return Roadmap(
        free=free, clearance=clearance, required=required, skeleton=skel, node_cell=none,
        edge_u=none, edge_v=none, edge_length=np.zeros(0), edge_clearance=np.zeros(0),
        chain=none, chain_start=np.zeros(1, dtype=np.int64), chain_cum=np.zeros(0),
        edge_u_cell=none, edge_v_cell=none, cell_node={}, build_ms=0.0,
    )  # fmt: skip

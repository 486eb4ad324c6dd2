"""A small change to the map (a box appears or goes) patched into a planner, not rebuilt.

A change inside a box can only change which cells are free for the robot within the box grown by
the robot's clearance (window W), and only that window's clearance up to the robot's need; so:

- the distance transform is redone on W grown once more (so W sees every obstacle that matters),
  and the free cells, clearance and line-of-sight rows and columns through W are rewritten;
- every roadmap edge that enters W is cut where it enters and where it leaves: the parts outside
  stay as edges to new nodes on W's rim ("crossings"), and the crossings whose waves meet are
  joined by shortest grid paths inside W (one small Dijkstra from all of them at once), which
  become edges;
- nodes inside W are no longer joined to; free regions are kept as they were;
- a change that only frees cells keeps the roadmap as it is: every edge stays clear.

What this leaves out, `patch` refuses (returns False) and the planner rebuilds instead: a change
that frees cells touching two free regions (two regions become one), a change too big to be
small (PATCH_MAX_SIDE), or too many crossings.  Clearance outside the band the robot needs is not
recomputed: `clearance_exact` says up to where it is exact.
"""

from __future__ import annotations

import math
import time

import cv2
import numpy as np
from scipy.sparse.csgraph import dijkstra

from .gridgraph import SQRT2, grid_graph
from .index import QueryIndex, _Flat

PATCH_MAX_SIDE = 96  # cells: a changed box larger than this on either side is a new map
PATCH_MAX_CROSSINGS = 24


def changed_box(old: np.ndarray, new: np.ndarray) -> tuple[int, int, int, int] | None:
    """(y0, y1, x0, x1) of the cells that differ (unpadded, end exclusive), or None."""
    diff = cv2.compare(old.view(np.uint8), new.view(np.uint8), cv2.CMP_NE)
    pts = cv2.findNonZero(diff)
    if pts is None:
        return None
    x, y, w, h = cv2.boundingRect(pts)
    return y, y + h, x, x + w


def patch(ix: QueryIndex, free: np.ndarray, box: tuple[int, int, int, int]) -> bool:
    """Apply the new unpadded `free` grid, which differs from the old one only inside `box`."""
    t0 = time.perf_counter()
    rm = ix.rm
    y0, y1, x0, x1 = box
    if max(y1 - y0, x1 - x0) > PATCH_MAX_SIDE:
        return False
    hp, wp = rm.free.shape
    reach = int(math.ceil(rm.required)) + 2
    # W in padded coordinates (the padded border stays blocked), and W grown for the transform.
    wy0, wy1 = max(y0 + 1 - reach, 1), min(y1 + 1 + reach, hp - 1)
    wx0, wx1 = max(x0 + 1 - reach, 1), min(x1 + 1 + reach, wp - 1)
    dy0, dy1 = max(wy0 - reach, 0), min(wy1 + reach, hp)
    dx0, dx1 = max(wx0 - reach, 0), min(wx1 + reach, wp)
    ctx = np.zeros((dy1 - dy0, dx1 - dx0), dtype=np.uint8)
    inner = ctx[max(1 - dy0, 0) : ctx.shape[0] - max(dy1 - (hp - 1), 0),
                max(1 - dx0, 0) : ctx.shape[1] - max(dx1 - (wp - 1), 0)]  # fmt: skip
    inner[:] = free[max(dy0 - 1, 0) : dy1 - 1, max(dx0 - 1, 0) : dx1 - 1]
    # Cells outside the context count as free: only obstacles within `reach` of W matter there.
    big = cv2.copyMakeBorder(ctx, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=1)
    if dy0 == 0:
        big[0] = 0
    if dx0 == 0:
        big[:, 0] = 0
    if dy1 == hp:
        big[-1] = 0
    if dx1 == wp:
        big[:, -1] = 0
    mask = cv2.DIST_MASK_PRECISE if rm.required > 0 else 5
    dist = cv2.distanceTransform(big, cv2.DIST_L2, mask)[1:-1, 1:-1]
    sl = (slice(wy0 - dy0, wy1 - dy0), slice(wx0 - dx0, wx1 - dx0))
    near = np.maximum(dist[sl] - 0.5, 0.0).astype(np.float32)
    if rm.required > 0:
        cfree = near >= rm.required
    else:
        cfree = ctx[sl].astype(bool)
    was = rm.free[wy0:wy1, wx0:wx1]
    freed = cfree & ~was
    region = ix.region.reshape(hp, wp)
    if freed.any():
        # Freed cells must all join one existing region; else regions merge: rebuild.
        grown = cv2.dilate(freed.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
        touching = np.unique(region[wy0:wy1, wx0:wx1][grown & was])
        touching = touching[touching > 0]
        if touching.size != 1:
            return False
    # The clearance: exact below the band the robot needs (+ 1 cell), a lower bound above it.
    band = rm.required + 1.0
    old_clear = rm.clearance[wy0:wy1, wx0:wx1]
    keep_low = np.where(near < band, near, np.maximum(np.minimum(old_clear, near), band))
    rm.clearance[wy0:wy1, wx0:wx1] = keep_low
    lost = bool((was & ~cfree).any())
    was[:] = cfree
    region[wy0:wy1, wx0:wx1][~cfree] = 0
    if freed.any():
        region[wy0:wy1, wx0:wx1][freed] = touching[0]
    ix.sight.refresh(rm.free, (wy0, wy1, wx0, wx1))
    # A change that only frees cells (an obstacle goes) leaves every roadmap edge clear and the
    # regions joined as they were: the roadmap stays, and string pulling, which checks segments
    # on the new free cells, takes the ways through the freed space.
    if lost and not _cut_roadmap(ix, (wy0, wy1, wx0, wx1), cfree):
        return False  # the grids are new already: the caller rebuilds the roadmap from them
    ix.clearance_exact = min(ix.clearance_exact, band)
    ix.patches += 1
    ix.patch_ms = (time.perf_counter() - t0) * 1e3
    return True


def _cut_roadmap(ix: QueryIndex, win: tuple[int, int, int, int], cfree: np.ndarray) -> bool:
    """Cut every active edge entering the window at its rim and join the rims inside it."""
    wy0, wy1, wx0, wx1 = win
    w = ix.w
    dense = ix.dense
    r, c = np.divmod(dense.flat, w)
    inside = (r >= wy0) & (r < wy1) & (c >= wx0) & (c < wx1)
    sizes = np.diff(dense.starts)
    edge_of = np.repeat(np.arange(sizes.size), sizes)
    hit = np.unique(edge_of[inside])
    hit = hit[ix.active[hit]]
    # An edge whose cells stay outside may still have a simplified chord across the window:
    # such edges keep their cells and are simplified again on the new map.
    pts, ps = ix.poly.flat, ix.poly.starts
    seg_edge = np.repeat(np.arange(ps.size - 1), np.diff(ps))[:-1]
    a, b = pts[:-1], pts[1:]
    real = np.ones(a.shape[0], dtype=bool)
    real[ps[1:-1] - 1] = False  # no segment from one edge's last point to the next one's first
    lo_x, hi_x = np.minimum(a[:, 0], b[:, 0]), np.maximum(a[:, 0], b[:, 0])
    lo_y, hi_y = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
    near = real & (hi_x >= wx0 - 2) & (lo_x <= wx1) & (hi_y >= wy0 - 2) & (lo_y <= wy1)
    near &= ix.active[seg_edge] & ~np.isin(seg_edge, hit)
    k = np.flatnonzero(near)
    chords = np.zeros(0, dtype=np.int64)
    if k.size:
        blocked = ~ix.sight.visible(a[k], b[k])
        chords = np.unique(seg_edge[k[blocked]])
    n0 = ix.node_cell.size
    new_nodes: list[int] = []  # cells of crossing nodes to add
    crossing: dict[int, int] = {}  # cell -> node id (new or existing)
    parts: list[np.ndarray] = []
    ends: list[tuple[int, int]] = []

    def node_at(cell: int, existing: int) -> int:
        if existing >= 0:
            crossing[cell] = existing
            return existing
        if cell not in crossing:
            crossing[cell] = n0 + len(new_nodes)
            new_nodes.append(cell)
        return crossing[cell]

    for e in hit.tolist():
        lo, hi = int(dense.starts[e]), int(dense.starts[e + 1])
        cells, ins = dense.flat[lo:hi], inside[lo:hi]
        k = np.flatnonzero(ins)
        i0, i1 = int(k[0]), int(k[-1])
        u, v = int(ix.edge_u[e]), int(ix.edge_v[e])
        if i0 > 0:  # the part from u up to the rim
            a = node_at(int(cells[i0 - 1]), u if i0 == 1 else -1)
            if i0 > 1:
                parts.append(cells[:i0])
                ends.append((u, a))
        if i1 < cells.size - 1:  # from the rim on to v
            b = node_at(int(cells[i1 + 1]), v if i1 == cells.size - 2 else -1)
            if i1 < cells.size - 2:
                parts.append(cells[i1 + 1 :])
                ends.append((b, v))
    for e in chords.tolist():
        parts.append(dense[e])
        ends.append((int(ix.edge_u[e]), int(ix.edge_v[e])))
    hit = np.r_[hit, chords]
    if len(crossing) > PATCH_MAX_CROSSINGS:
        return False
    cr, cc = np.divmod(np.array(list(crossing), dtype=np.int64), w)
    if ((cr < wy0 - 1) | (cr > wy1) | (cc < wx0 - 1) | (cc > wx1)).any():
        return False  # an edge jumps across the rim (a node's centre): not a small change
    # Joins between crossings: shortest grid paths over the window's new free cells plus the
    # rim cells themselves (just outside the window).
    gy0, gy1, gx0, gx1 = wy0 - 1, wy1 + 1, wx0 - 1, wx1 + 1
    local = ix.rm.free[gy0:gy1, gx0:gx1].copy()
    local[1:-1, 1:-1] = cfree
    padded = cv2.copyMakeBorder(local.view(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    lw = padded.shape[1]
    cells = list(crossing)
    if len(cells) > 1:
        lr, lc = np.divmod(np.array(cells), w)
        src = (lr - gy0 + 1) * lw + (lc - gx0 + 1)
        for a, b, path in _joins(padded, src):
            pr, pc = np.divmod(path, lw)
            parts.append((pr - 1 + gy0) * w + (pc - 1 + gx0))
            ends.append((crossing[cells[a]], crossing[cells[b]]))
    # Nodes inside the window are no longer joined to; cells of cut edges inside it neither.
    r, c = np.divmod(ix.node_cell, w)
    gone = (r >= wy0) & (r < wy1) & (c >= wx0) & (c < wx1)
    ix.cell_edge[ix.node_cell[gone]] = -1
    cut_cells = dense.flat[np.isin(edge_of, hit)]  # the parts outside go to the new edges
    ix.cell_edge[cut_cells[np.isin(ix.cell_edge[cut_cells], hit)]] = -1
    ix.active[hit] = False
    ix.node_cell = np.r_[ix.node_cell, np.array(new_nodes, dtype=np.int64)]
    for cell in new_nodes:
        ix.cell_node[cell] = crossing[cell]
    ix.cell_edge[np.array(new_nodes, dtype=np.int64)] = -2
    first = ix.n_edges
    if parts:
        for k, cells_k in enumerate(parts):
            own = cells_k[1:-1]
            own = [c for c in own[ix.cell_edge[own] == -1].tolist() if c not in ix.cell_node]
            ix.cell_edge[own] = first + k
        ix.dense = _Flat.join(dense, parts)
        new = _Flat(ix.dense.flat[dense.starts[-1] :], ix.dense.starts[first:] - dense.starts[-1])
        ix._place(first)
        poly, pos, cum = ix._simplify(new)
        ix.poly = _Flat.join_pts(ix.poly, poly)
        ix.poly_pos = _Flat.join_pts(ix.poly_pos, pos)
        ix.poly_cum = _Flat.join_pts(ix.poly_cum, cum)
        ix.edge_u = np.r_[ix.edge_u, [a for a, _ in ends]]
        ix.edge_v = np.r_[ix.edge_v, [b for _, b in ends]]
        ix.edge_length = np.r_[ix.edge_length, cum.flat[cum.starts[1:] - 1]]
        ix.active = np.r_[ix.active, np.ones(len(parts), dtype=bool)]
        ix.n_edges = ix.edge_u.size
    ix._node_graph()
    return True


# The eight moves as (flat offset in a grid w wide, row step, column step): half of them, since a
# meeting across a move is found from either of its two cells.
def _forward_moves(w: int) -> list[tuple[int, int, int]]:
    return [(1, 0, 1), (w, 1, 0), (w + 1, 1, 1), (w - 1, 1, -1)]


def _joins(padded: np.ndarray, src: np.ndarray) -> list[tuple[int, int, np.ndarray]]:
    """Shortest grid paths joining the crossings `src` (flat cells of the padded window) whose
    waves meet: one Dijkstra from all of them at once (each cell learns its nearest crossing),
    then, for every two crossings whose cells touch across a valid move, the cheapest such move
    and the way back from both of its cells.  Crossings in one free piece of the window are all
    joined (the pieces' cells are split among them, and the split's neighbours chain up), and a
    search from every crossing on its own, which this replaces, cost one wave per crossing.
    Returns (i, j, cells from src[i] to src[j]) per join."""
    d, pred, owner = dijkstra(
        grid_graph(padded), indices=src, return_predecessors=True, min_only=True
    )
    free = padded.ravel().astype(bool)
    lw = padded.shape[1]
    reached = np.flatnonzero(np.isfinite(d))
    which = np.full(free.size, -1, dtype=np.int64)
    which[src] = np.arange(src.size)
    got = []  # (cost, pair key, cell on i's side, cell on j's side)
    for off, dr, dc in _forward_moves(lw):
        x = reached
        y = x + off
        ok = y < free.size
        x, y = x[ok], y[ok]
        ok = free[y] & (owner[y] >= 0) & (owner[y] != owner[x])
        if dr and dc:
            ok &= free[x + dr * lw] & free[x + dc]
        x, y = x[ok], y[ok]
        if x.size == 0:
            continue
        step = SQRT2 if dr and dc else 1.0
        got.append((d[x] + step + d[y], which[owner[x]], which[owner[y]], x, y))
    if not got:
        return []
    cost, a, b, x, y = (np.concatenate(k) for k in zip(*got, strict=True))
    swap = a > b
    a, b = np.where(swap, b, a), np.where(swap, a, b)
    x, y = np.where(swap, y, x), np.where(swap, x, y)
    key = a * src.size + b
    order = np.lexsort((cost, key))
    first = order[np.r_[True, key[order][1:] != key[order][:-1]]]
    out = []
    for k in first.tolist():
        way = _back(pred, int(x[k]))[::-1] + _back(pred, int(y[k]))
        out.append((int(a[k]), int(b[k]), np.array(way, dtype=np.int64)))
    return out


def _back(pred: np.ndarray, cell: int) -> list[int]:
    """From a cell back to the crossing its wave came from (both included)."""
    out = [cell]
    while pred[out[-1]] >= 0:
        out.append(int(pred[out[-1]]))
    return out

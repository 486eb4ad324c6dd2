"""A small change to the map (a box appears or goes) patched into a planner, not rebuilt.

A change inside a box can only change which cells are free for the robot within the box grown by
the robot's clearance (window W), and only that window's clearance up to the robot's need; so:

- the distance transform is redone on W grown once more (so W sees every obstacle that matters),
  and the free cells, clearance and line-of-sight rows and columns through W are rewritten;
- every roadmap edge that enters W is cut where it enters and where it leaves (an edge's straight
  step across W that the change blocks, a bridge's, at the step's two ends): the parts outside
  stay as edges to new nodes on W's rim ("crossings"; live nodes just outside W are crossings
  too), and the crossings whose waves meet are joined by shortest grid paths inside W (one
  Dijkstra from all of them at once, compiled: kernels.grid_joins), which become edges;
- crossings W cannot join (a box closes the way between them) are joined outside it, if the free
  cells join them at all, by the bridges' waves a build uses (`_rejoin`); if not, the change
  split their region and the pieces are labelled anew.  W is remembered ("holes"), and a later
  change that frees cells there cuts it again, so the way through comes back;
- freed cells take their region; freed cells that join two regions or more (a door opens) join
  their labels, and the two roadmaps are bridged;
- nodes inside W are no longer joined to;
- a change that only frees cells within one region keeps the roadmap as it is: every edge stays
  clear.

So free regions stay exact (a patched planner answers "no path" between regions itself), and each
region's roadmap stays one piece.  What this leaves out, `patch` refuses (returns False) and the
planner rebuilds instead: a change too big to be small (PATCH_MAX_SIDE, or windows grown past
PATCH_MAX_WINDOW by earlier ones), too many crossings, or freed cells that join no region (a new
region).  Clearance outside the band the robot needs is not recomputed: `clearance_exact` says up
to where it is exact.
"""

from __future__ import annotations

import math
import time

import cv2
import numpy as np

from . import kernels
from .index import QueryIndex, _Flat

PATCH_MAX_SIDE = 96  # cells: a changed box larger than this on either side is a new map
PATCH_MAX_CROSSINGS = 24
PATCH_MAX_WINDOW = 3 * PATCH_MAX_SIDE  # cells: a window grown by earlier ones (see _merge_holes)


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
    label = joined = None
    if freed.any():
        # The freed cells' regions: each free piece of the window (and the ring round it, whose
        # cells do not change) that holds freed cells takes the region of its other cells; a
        # piece holding cells of two regions or more joins them (a door opens).
        label, joined = _freed_regions(region, rm.free, cfree, freed, (wy0, wy1, wx0, wx1))
        if label is None:
            return False  # freed cells that join no region: a new region, rebuilt
    # The clearance: exact below the band the robot needs (+ 1 cell), a lower bound above it.
    band = rm.required + 1.0
    old_clear = rm.clearance[wy0:wy1, wx0:wx1]
    keep_low = np.where(near < band, near, np.maximum(np.minimum(old_clear, near), band))
    rm.clearance[wy0:wy1, wx0:wx1] = keep_low
    lost = bool((was & ~cfree).any())
    was[:] = cfree
    region[wy0:wy1, wx0:wx1][~cfree] = 0
    if label is not None:
        if joined is not None:  # one label for regions that are one now, over the whole grid
            region[:] = joined[region]
        region[wy0:wy1, wx0:wx1][freed] = label[freed]
    ix.sight.refresh(rm.free, (wy0, wy1, wx0, wx1))
    # A change that only frees cells (an obstacle goes) leaves every roadmap edge clear and the
    # regions joined as they were: the roadmap stays, and string pulling, which checks segments
    # on the new free cells, takes the ways through the freed space.
    win = (wy0, wy1, wx0, wx1)
    cut = lost
    if freed.any():
        # ...but where an earlier patch left crossings apart (a box cut the only way between
        # them), the freed cells may join them again: that window is cut and joined anew.
        win, merged = _merge_holes(ix, win)
        cut |= merged
    if cut and (max(win[1] - win[0], win[3] - win[2]) > PATCH_MAX_WINDOW
                or not _cut_roadmap(ix, win)):  # fmt: skip
        return False  # the grids are new already: the caller rebuilds the roadmap from them
    if joined is not None:
        _rejoin(ix)  # the joined regions' roadmaps, one piece each, are joined by bridges
    ix.clearance_exact = min(ix.clearance_exact, band)
    ix.patches += 1
    ix.patch_ms = (time.perf_counter() - t0) * 1e3
    return True


def _freed_regions(
    region: np.ndarray,
    free: np.ndarray,
    cfree: np.ndarray,
    freed: np.ndarray,
    win: tuple[int, int, int, int],
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The region label of each freed cell of the window (an array over the window), and, when
    the freed cells join regions, the new label of every old one; (None, None) when some freed
    cells join no region at all.  `free` is the old grid outside the window."""
    wy0, wy1, wx0, wx1 = win
    hp, wp = free.shape
    # The window and a ring of cells round it (clipped to the grid), the window's cells new.
    gy0, gy1, gx0, gx1 = max(wy0 - 1, 0), min(wy1 + 1, hp), max(wx0 - 1, 0), min(wx1 + 1, wp)
    grid = free[gy0:gy1, gx0:gx1].copy()
    oy, ox = wy0 - gy0, wx0 - gx0
    grid[oy : oy + cfree.shape[0], ox : ox + cfree.shape[1]] = cfree
    new = np.zeros(grid.shape, dtype=bool)
    new[oy : oy + cfree.shape[0], ox : ox + cfree.shape[1]] = freed
    n, lab = cv2.connectedComponents(grid.view(np.uint8), connectivity=4, ltype=cv2.CV_32S)
    old = region[gy0:gy1, gx0:gx1]
    known = grid & ~new  # free before and still: their labels hold
    per = np.zeros(n, dtype=np.int64)  # each piece's region
    sets = []
    for k in np.unique(lab[new]).tolist():
        labels = np.unique(old[known & (lab == k)])
        labels = labels[labels > 0]
        if labels.size == 0:
            return None, None
        per[k] = labels[0]
        if labels.size > 1:
            sets.append(labels.tolist())
    mapping = None
    if sets:
        # Regions joined by one piece or through another's: each set of them as its lowest.
        mapping = np.arange(int(region.max()) + 1, dtype=region.dtype)
        for labels in sets:
            roots = [_root(mapping, x) for x in labels]
            low = min(roots)
            for r in roots:
                mapping[r] = low
        for x in range(mapping.size):
            mapping[x] = _root(mapping, x)
        per = mapping[per]
    return per[lab][oy : oy + cfree.shape[0], ox : ox + cfree.shape[1]], mapping


def _root(mapping: np.ndarray, x: int) -> int:
    while mapping[x] != x:
        x = int(mapping[x])
    return x


def _merge_holes(
    ix: QueryIndex, win: tuple[int, int, int, int]
) -> tuple[tuple[int, int, int, int], bool]:
    """The window grown to take in every earlier window with crossings left apart that it
    touches (those are taken off the list: the cut of the grown window joins them anew)."""
    y0, y1, x0, x1 = win
    merged = False
    again = True
    while again:
        again = False
        for h in list(ix.holes):
            if h[0] <= y1 and y0 <= h[1] and h[2] <= x1 and x0 <= h[3]:  # touching or overlapping
                y0, y1, x0, x1 = min(y0, h[0]), max(y1, h[1]), min(x0, h[2]), max(x1, h[3])
                ix.holes.remove(h)
                merged = again = True
    return (y0, y1, x0, x1), merged


def _cut_roadmap(ix: QueryIndex, win: tuple[int, int, int, int]) -> bool:
    """Cut every active edge entering the window at its rim and join the rims inside it.

    The crossings are where the edges are cut, plus the nodes just outside the window (an
    earlier patch's crossings whose joins a box cut off: a box that goes frees their way).
    A step of an edge that is no grid move (a bridge's straight segment) and that the change
    blocks is cut at its two ends, however far from the window they lie; the joins are searched
    over the window and every crossing's cell.  Returns False when the change is too big to
    patch (too many crossings)."""
    wy0, wy1, wx0, wx1 = win
    w = ix.w
    dense = ix.dense
    flat, starts = dense.flat, dense.starts
    n_edges = starts.size - 1
    # Each active edge's first and last cell inside the window, and its steps that are no grid
    # move with a box that meets the window (compiled: kernels.cut_scan); of those, the ones
    # the change blocks: each edge's cut spans them too.
    first_in = np.empty(n_edges, dtype=np.int64)
    last_in = np.empty(n_edges, dtype=np.int64)
    j = np.empty(flat.size, dtype=np.int64)
    j_edge = np.empty(flat.size, dtype=np.int64)
    nj = kernels.cut_scan(flat, starts, ix.active, w, wy0, wy1, wx0, wx1, first_in, last_in, j,
                          j_edge)  # fmt: skip
    j, j_edge = j[:nj], j_edge[:nj]
    if nj:
        blocked = ~ix.sight.visible(ix.points(flat[j]), ix.points(flat[j + 1]))
        j, j_edge = j[blocked], j_edge[blocked]
    hit = np.union1d(np.flatnonzero(first_in >= 0), j_edge)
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

    blocked_at: dict[int, list[int]] = {}  # edge -> flat indices of its blocked jumps
    for i, e in zip(j.tolist(), j_edge.tolist(), strict=True):
        blocked_at.setdefault(e, []).append(i)
    for e in hit.tolist():
        lo, hi = int(starts[e]), int(starts[e + 1])
        cells = flat[lo:hi]
        # The part before the cut ends at cells[last_kept], the part after starts at
        # cells[next_kept]; a blocked jump at step i keeps both of its cells.
        k0, k1 = int(first_in[e]), int(last_in[e])
        last_kept, next_kept = (k0 - 1, k1 + 1) if k0 >= 0 else (hi - lo, -1)
        for i in blocked_at.get(e, []):
            last_kept, next_kept = min(last_kept, i - lo), max(next_kept, i - lo + 1)
        u, v = int(ix.edge_u[e]), int(ix.edge_v[e])
        if last_kept >= 0:  # the part from u up to the rim
            a_node = node_at(int(cells[last_kept]), u if last_kept == 0 else -1)
            if last_kept > 0:
                parts.append(cells[: last_kept + 1])
                ends.append((u, a_node))
        if next_kept < cells.size:  # from the rim on to v
            b_node = node_at(int(cells[next_kept]), v if next_kept == cells.size - 1 else -1)
            if next_kept < cells.size - 1:
                parts.append(cells[next_kept:])
                ends.append((b_node, v))
    for e in chords.tolist():
        parts.append(dense[e])
        ends.append((int(ix.edge_u[e]), int(ix.edge_v[e])))
    hit = np.r_[hit, chords]
    # The nodes just outside the window that are still joined to something: an earlier
    # patch's crossings (whose joins across the window a box may have cut) and junctions.
    nr, nc = np.divmod(ix.node_cell, w)
    ring = (nr >= wy0 - 1) & (nr <= wy1) & (nc >= wx0 - 1) & (nc <= wx1)
    ring &= ~((nr >= wy0) & (nr < wy1) & (nc >= wx0) & (nc < wx1))
    if ring.any():
        live = np.zeros(ix.node_cell.size, dtype=bool)
        keep = ix.active.copy()
        keep[hit] = False
        live[ix.edge_u[keep]] = True
        live[ix.edge_v[keep]] = True
        for node in np.flatnonzero(ring & live).tolist():
            node_at(int(ix.node_cell[node]), node)
    if len(crossing) > PATCH_MAX_CROSSINGS:
        return False
    # Joins between crossings: shortest grid paths over the new free cells of the window, its
    # rim and every crossing's cell (a blocked jump's ends may lie farther out).
    cells = list(crossing)
    cr, cc = np.divmod(np.array(cells, dtype=np.int64), w)
    gy0, gy1 = min(wy0 - 1, int(cr.min(initial=wy0))), max(wy1 + 1, int(cr.max(initial=0)) + 1)
    gx0, gx1 = min(wx0 - 1, int(cc.min(initial=wx0))), max(wx1 + 1, int(cc.max(initial=0)) + 1)
    gy0, gx0 = max(gy0, 0), max(gx0, 0)
    local = ix.rm.free[gy0:gy1, gx0:gx1]
    padded = cv2.copyMakeBorder(local.view(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    lw = padded.shape[1]
    groups = len(cells)
    if len(cells) > 1:
        src = (cr - gy0 + 1) * lw + (cc - gx0 + 1)
        root = list(range(len(cells)))

        def find(x: int) -> int:
            while root[x] != x:
                root[x] = root[root[x]]
                x = root[x]
            return x

        for a_i, b_i, path in _joins(padded, src):
            pr, pc = np.divmod(path, lw)
            parts.append((pr - 1 + gy0) * w + (pc - 1 + gx0))
            ends.append((crossing[cells[a_i]], crossing[cells[b_i]]))
            ra, rb = find(a_i), find(b_i)
            if ra != rb:
                root[ra] = rb
                groups -= 1
    # Crossings left apart may be joined again once a box goes (see patch()).
    if groups > 1:
        ix.holes.append((min(gy0 + 1, wy0), max(gy1 - 1, wy1), min(gx0 + 1, wx0),
                         max(gx1 - 1, wx1)))  # fmt: skip
    # Nodes inside the window are no longer joined to; cells of cut edges inside it neither.
    gone = (nr >= wy0) & (nr < wy1) & (nc >= wx0) & (nc < wx1)
    ix.cell_edge[ix.node_cell[gone]] = -1
    in_hit = np.zeros(n_edges, dtype=bool)
    in_hit[hit] = True
    cut_cells = flat[np.repeat(in_hit, np.diff(starts))]  # the parts outside go to new edges
    ix.cell_edge[cut_cells[np.isin(ix.cell_edge[cut_cells], hit)]] = -1
    ix.active[hit] = False
    ix.node_cell = np.r_[ix.node_cell, np.array(new_nodes, dtype=np.int64)]
    for cell in new_nodes:
        ix.cell_node[cell] = crossing[cell]
    ix.cell_edge[np.array(new_nodes, dtype=np.int64)] = -2
    _add_edges(ix, parts, ends)
    if groups > 1:
        _rejoin(ix)
    return True


def _add_edges(ix: QueryIndex, parts: list, ends: list[tuple[int, int]]) -> None:
    """New edges: their cells (flat, node cell to node cell) and their nodes; the node graph
    anew."""
    first = ix.n_edges
    dense = ix.dense
    if parts:
        for k, cells_k in enumerate(parts):
            own = np.asarray(cells_k, dtype=np.int64)[1:-1]
            own = [c for c in own[ix.cell_edge[own] == -1].tolist() if c not in ix.cell_node]
            ix.cell_edge[own] = first + k
        ix.dense = _Flat.join(dense, parts)
        new = _Flat(ix.dense.flat[dense.starts[-1] :], ix.dense.starts[first:] - dense.starts[-1])
        ix._place(first)
        poly, pos, cum = ix._simplify(new)
        ix.poly = _Flat.join_pts(ix.poly, poly)
        ix.poly_pos = _Flat.join_pts(ix.poly_pos, pos)
        ix.poly_cum = _Flat.join_pts(ix.poly_cum, cum)
        ix.edge_u = np.r_[ix.edge_u, [a for a, _ in ends]].astype(np.int64)
        ix.edge_v = np.r_[ix.edge_v, [b for _, b in ends]].astype(np.int64)
        ix.edge_length = np.r_[ix.edge_length, cum.flat[cum.starts[1:] - 1]]
        ix.active = np.r_[ix.active, np.ones(len(parts), dtype=bool)]
        ix.n_edges = ix.edge_u.size
    ix._node_graph()


def _rejoin(ix: QueryIndex) -> None:
    """Every free region's roadmap in one piece again after a cut.

    A cut whose crossings the window cannot join (a box closes the way between them) may leave
    a region's roadmap in two pieces that the free cells still join outside the window (a way
    round the box, or a door the roadmap did not go through when it was built): the bridges'
    waves (index.py) join them, as a build does.  Pieces the waves cannot join are apart: the
    change split their region, which is labelled anew, so that "separate free regions" stays
    an answer a patched index gives as a fresh one would."""
    bridges = ix._bridges(ix.node_cell.size, ix.edge_u, ix.edge_v, ix.dense, live=ix.active)
    if bridges:
        _add_edges(ix, [np.asarray(c, dtype=np.int64) for _, _, c in bridges],
                   [(x, y) for x, y, _ in bridges])  # fmt: skip
    n = ix.node_cell.size
    eu, ev = ix.edge_u[ix.active], ix.edge_v[ix.active]
    comp = np.empty(n, dtype=np.int64)
    kernels.components(n, eu, ev, comp)
    alive = np.zeros(n, dtype=bool)
    alive[eu], alive[ev] = True, True
    reg = ix.region[ix.node_cell[alive]]
    pairs = np.unique(reg.astype(np.int64) * n + comp[alive])
    regs, count = np.unique(pairs // n, return_counts=True)
    split = regs[count > 1]
    if split.size == 0:
        return
    region = ix.region.reshape(ix.rm.free.shape)
    top = int(ix.region.max())
    for r in split.tolist():
        mask = (region == r).view(np.uint8)
        k, lab = cv2.connectedComponents(mask, connectivity=4, ltype=cv2.CV_32S)
        for j in range(2, k):
            top += 1
            region[lab == j] = top


def _joins(padded: np.ndarray, src: np.ndarray) -> list[tuple[int, int, np.ndarray]]:
    """Shortest grid paths joining the crossings `src` (flat cells of the padded window) whose
    waves meet: one Dijkstra from all of them at once (each cell learns its nearest crossing),
    then, for every two crossings whose cells touch across a valid move, the cheapest such move
    and the way back from both of its cells (compiled: kernels.grid_joins).  Crossings in one
    free piece of the window are all joined (the pieces' cells are split among them, and the
    split's neighbours chain up), and a search from every crossing on its own, which this
    replaces, cost one wave per crossing.  Returns (i, j, cells from src[i] to src[j]) per
    join."""
    n = padded.size  # a window's worth: fresh arrays cost no page faults worth saving
    dist, pred, owner = np.empty(n), np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    a, b, starts, cells = kernels.grid_joins(
        padded.ravel(), padded.shape[1], np.ascontiguousarray(src, dtype=np.int64), dist, pred,
        owner,
    )  # fmt: skip
    return [(int(a[k]), int(b[k]), cells[starts[k] : starts[k + 1]]) for k in range(a.size)]

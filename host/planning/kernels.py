"""Compiled inner loops of a planner query (numba): line of sight, the local search onto the
roadmap, the climb up the clearance and the node graph's search; of a new map's grid passes;
and of a small change's patch (patch.py: the scan of the edges a window cuts, and the joins of
its crossings, which replace scipy's Dijkstra over a grid graph built for each patch).

Each replaces a handful of numpy calls or a Python loop whose fixed cost per call (100-150 us a
line-of-sight batch, measured) was most of what a query cost; each does the same arithmetic in
the same order as the vectorised code it replaces, so every answer is the same (the joins: the
same lengths; of equally short ways, which one may differ).  `cache=True`
keeps the machine code on disk (__pycache__): a process compiles once per installed version,
later ones load it in a fraction of a second.  `warm_up()` loads or compiles them all, so a
program calls it at start-up rather than paying it in its first query.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

EPS = 1e-9  # sight.py's: widen every interval a little, rounding errs on the side of "touching"
SQRT2 = math.sqrt(2.0)


@njit(cache=True, nogil=True)
def clear(table, base1, stride0, stride1, ax, ay, bx, by):  # pragma: no cover - compiled
    """The segment a-b (cell units) touches only free cells: the strips and runs of
    `Sight.visible` for one segment, with the prefix sums of blocked cells in `table`."""
    dx, dy = bx - ax, by - ay
    steep = abs(dy) > abs(dx)
    if steep:
        pu, pv, qu, qv = ay + 1.0, ax + 1.0, dy, dx
        base, stride = float(base1), float(stride1)
    else:
        pu, pv, qu, qv = ax + 1.0, ay + 1.0, dx, dy
        base, stride = 0.0, float(stride0)
    neg = qv < 0
    span = abs(qv)
    vmin = pv - span if neg else pv
    u0 = pu + qu if neg else pu
    du = -qu if neg else qu
    inv = 1.0 / span if span > 0 else 0.0
    vtop = vmin + span - 1.0
    s0 = math.floor(vmin - EPS)
    n = int(math.floor(vmin + span + EPS) - s0 + 1.0)
    for j in range(n):
        strip = s0 + j
        f_lo = max(strip - vmin, 0.0) * inv
        f_hi = 1.0 - max(vtop - strip, 0.0) * inv
        ua = u0 + f_lo * du
        ub = u0 + f_hi * du
        row = base + strip * stride
        lo = int(row + math.floor(min(ua, ub) - EPS))
        hi = int(row + math.floor(max(ua, ub) + EPS) + 1.0)
        if table[hi] != table[lo]:
            return False
    return True


@njit(cache=True, nogil=True)
def visible(table, base1, stride0, stride1, a, b, out):  # pragma: no cover - compiled
    """out[i] = the segment from a[i] to b[i] touches only free cells."""
    for i in range(a.shape[0]):
        out[i] = clear(table, base1, stride0, stride1, a[i, 0], a[i, 1], b[i, 0], b[i, 1])


@njit(cache=True, nogil=True)
def prune(table, base1, stride0, stride1, pts, window, keep):  # pragma: no cover - compiled
    """One pass of `shortcut.prune`: from the first vertex on, jump to the farthest of the next
    `window` vertices seen (the next one always is: the input is valid).  The kept indices go
    to keep; returns how many."""
    n = pts.shape[0]
    keep[0] = 0
    m = 1
    k = 0
    while k < n - 1:
        nxt = k + 1
        for j in range(min(k + window, n - 1), k + 1, -1):
            if clear(table, base1, stride0, stride1, pts[k, 0], pts[k, 1], pts[j, 0], pts[j, 1]):
                nxt = j
                break
        k = nxt
        keep[m] = k
        m += 1
    return m


@njit(cache=True, nogil=True)
def tighten(table, base1, stride0, stride1, pts, steps, passes):  # pragma: no cover - compiled
    """`shortcut.tighten` in place: each inner vertex (odd ones, then even ones: the neighbours
    of each stay put meanwhile) slides towards its neighbours' chord by the first fraction in
    `steps` that keeps both its segments clear."""
    n = pts.shape[0]
    for _ in range(passes):
        for parity in (1, 2):
            for i in range(parity, n - 1, 2):
                px, py = pts[i - 1, 0], pts[i - 1, 1]
                cx, cy = pts[i, 0], pts[i, 1]
                nx, ny = pts[i + 1, 0], pts[i + 1, 1]
                chx, chy = nx - px, ny - py
                t = ((cx - px) * chx + (cy - py) * chy) / max(chx * chx + chy * chy, 1e-12)
                t = min(max(t, 0.0), 1.0)
                fx, fy = px + t * chx, py + t * chy
                for s in range(steps.size):
                    qx = cx + steps[s] * (fx - cx)
                    qy = cy + steps[s] * (fy - cy)
                    if clear(table, base1, stride0, stride1, px, py, qx, qy) and clear(
                        table, base1, stride0, stride1, qx, qy, nx, ny
                    ):
                        pts[i, 0], pts[i, 1] = qx, qy
                        break


@njit(cache=True, nogil=True)
def nearest_roadmap(free, cell_edge, moves, cell, budget, seen, stamp, prev, queue):
    """Breadth-first from `cell` to the nearest roadmap cell (cell_edge != -1), in the order of
    `index._search`; the way back is in prev.  Returns (the cell found or -1, cells discovered).

    `seen[c] == stamp` marks a discovered cell (no clearing between searches); prev and queue
    are scratch arrays as large as the grid.  budget < 0: no limit."""
    seen[cell] = stamp
    prev[cell] = -1
    queue[0] = cell
    head, tail = 0, 1
    while head < tail:
        if budget >= 0 and tail > budget:
            return -1, tail
        c = queue[head]
        head += 1
        if cell_edge[c] != -1:
            return c, tail
        for m in range(moves.shape[0]):
            n = c + moves[m, 0]
            if seen[n] == stamp or not free[n]:
                continue
            if moves[m, 1] != 0 and not (free[c + moves[m, 1]] and free[c + moves[m, 2]]):
                continue
            seen[n] = stamp
            prev[n] = c
            queue[tail] = n
            tail += 1
    return -1, tail


@njit(cache=True, nogil=True)
def climb(free, clear, cell_edge, moves, step_len, cell, out):
    """Up the clearance from `cell`, one valid move at a time, to the roadmap or a stall (the
    loop of `index.retraction`).  Cells go to out; returns (how many, the way's length)."""
    k = 0
    out[k] = cell
    k += 1
    cost = 0.0
    c = cell
    while cell_edge[c] == -1:
        best, best_n, best_step = clear[c], -1, 0.0
        for m in range(moves.shape[0]):
            n = c + moves[m, 0]
            if not free[n] or (
                moves[m, 1] != 0 and not (free[c + moves[m, 1]] and free[c + moves[m, 2]])
            ):
                continue
            if clear[n] > best:
                best, best_n, best_step = clear[n], n, step_len[m]
        if best_n < 0:
            break
        c = best_n
        out[k] = c
        k += 1
        cost += best_step
    return k, cost


@njit(cache=True, nogil=True, inline="always")
def _heap_pop(keys, vals, size):  # pragma: no cover - compiled
    """The binary min-heap's root (key, value) and its new size: the last entry is moved to the
    root and sifted down."""
    key, val = keys[0], vals[0]
    size -= 1
    lk, lv = keys[size], vals[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and keys[c + 1] < keys[c]:
            c += 1
        if keys[c] >= lk:
            break
        keys[i], vals[i] = keys[c], vals[c]
        i = c
    keys[i], vals[i] = lk, lv
    return key, val, size


@njit(cache=True, nogil=True, inline="always")
def _heap_push(keys, vals, size, key, val):  # pragma: no cover - compiled
    """(key, val) sifted up into the heap of `size` entries; its new size."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if keys[p] <= key:
            break
        keys[i], vals[i] = keys[p], vals[p]
        i = p
    keys[i], vals[i] = key, val
    return size + 1


@njit(cache=True, nogil=True)
def dijkstra(indptr, indices, data, source, targets, tgt_cost, limit, node_xy, goal, dist, pred):
    """Shortest distances from `source` over a CSR graph; pred[v] = the node before v, -9999 for
    none; nodes past `limit` stay inf (as scipy's `dijkstra(limit=...)`).

    It stops once no target can be reached at a lower total (distance + target cost) than the
    best found: every target that could be best then has its final distance, which is all a
    query reads.  Nodes are taken in order of distance + straight distance to `goal` (A*): an
    edge is never shorter than the straight line between its nodes, nor a target's cost than
    the straight line on to the goal, so that order settles each node at its final distance and
    the stop is exact.  Nodes from node_xy.shape[0] on (the query's start) count 0 to the goal.
    """
    n = indptr.size - 1
    n_xy = node_xy.shape[0]
    gx, gy = goal[0], goal[1]
    best = np.inf
    cheapest = np.inf
    for t in range(targets.size):
        cheapest = min(cheapest, tgt_cost[t])
    dist[:] = np.inf
    pred[:] = -9999
    done = np.zeros(n, dtype=np.bool_)
    heap_f = np.empty(indices.size + 1)  # key: distance + straight distance to the goal
    heap_v = np.empty(indices.size + 1, dtype=np.int64)
    dist[source] = 0.0
    heap_f[0], heap_v[0], size = 0.0, source, 1
    while size:
        f, v, size = _heap_pop(heap_f, heap_v, size)
        if done[v]:
            continue  # an older, longer entry of a settled node
        d = dist[v]
        if f > best or d > best - cheapest:
            break
        done[v] = True
        for t in range(targets.size):
            if targets[t] == v:
                best = min(best, d + tgt_cost[t])
        for k in range(indptr[v], indptr[v + 1]):
            u = indices[k]
            nd = d + data[k]
            if done[u] or nd >= dist[u] or nd > limit:
                continue
            dist[u] = nd
            pred[u] = v
            nf = nd + math.hypot(node_xy[u, 0] - gx, node_xy[u, 1] - gy) if u < n_xy else nd
            size = _heap_push(heap_f, heap_v, size, nf, u)


# -- a new map's grid passes ---------------------------------------------------------------------

_FAR = 1 << 28  # "no blocked cell in this column": farther than any grid


@njit(cache=True, nogil=True)
def edt_columns(free, near_row):  # pragma: no cover - compiled
    """First pass of the exact Euclidean distance transform: for every cell, the row of the
    nearest blocked cell in its own column (+-_FAR when the column has none).  Two scans in
    raster order (down, then up), so every access is contiguous."""
    h, w = free.shape
    last = np.full(w, -_FAR, dtype=np.int32)
    for y in range(h):
        for x in range(w):
            if free[y, x] == 0:
                last[x] = y
            near_row[y, x] = last[x]
    last[:] = _FAR
    for y in range(h - 1, -1, -1):
        for x in range(w):
            if free[y, x] == 0:
                last[x] = y
            if last[x] - y < y - near_row[y, x]:
                near_row[y, x] = last[x]


@njit(cache=True, nogil=True)
def edt_rows(near_row, required, clearance, feat, cfree, y0, y1):  # pragma: no cover - compiled
    """Second pass, rows y0..y1-1: the lower envelope of the columns' parabolas along each row
    (Felzenszwalb and Huttenlocher), which gives every cell its nearest blocked cell exactly.

    Out: clearance = max(distance - 0.5, 0) (cells from the obstacle's edge, float32), feat =
    the nearest blocked cell (flat index; a blocked cell is its own), and cfree = 1 where
    clearance >= required (the robot fits), else 0.  Rows are independent, so two threads can
    share a grid."""
    h, w = near_row.shape
    vx = np.empty(w, dtype=np.int64)  # the envelope's parabolas: their columns...
    vf = np.empty(w, dtype=np.float64)  # ...their squared distance at column 0 plus x^2
    z = np.empty(w + 1, dtype=np.float64)  # where each parabola starts to be the lowest
    for y in range(y0, y1):
        k = -1
        for x in range(w):
            dy = y - near_row[y, x]
            if dy > h or dy < -h:
                continue  # no blocked cell in this column
            f = float(dy * dy + x * x)
            s = -np.inf
            while k >= 0:
                s = (f - vf[k]) / (2.0 * (x - vx[k]))
                if s > z[k]:
                    break
                k -= 1
                s = -np.inf
            k += 1
            vx[k] = x
            vf[k] = f
            z[k] = s
        if k < 0:  # nothing blocked anywhere (a padded grid always has its border)
            for x in range(w):
                clearance[y, x] = np.float32(np.inf)
                feat[y, x] = -1
                cfree[y, x] = 1
            continue
        z[k + 1] = np.inf
        j = 0
        for x in range(w):
            while z[j + 1] < x:
                j += 1
            c = vx[j]
            d = np.sqrt(np.float32(vf[j] - 2.0 * x * c + x * x)) - np.float32(0.5)
            d = max(d, np.float32(0.0))
            clearance[y, x] = d
            feat[y, x] = near_row[y, c] * w + c
            cfree[y, x] = 1 if d >= required else 0


@njit(cache=True, nogil=True)
def edt_rows_shared(  # pragma: no cover - compiled
    near_row, required, clearance, feat, cfree, chunk, claimed, backwards
):
    """edt_rows over chunks of `chunk` rows that two threads share: one takes them from the top,
    the other (backwards) from the bottom, each claiming a chunk (claimed[k] = 1) before doing
    it and stopping at the first one the other has claimed.  Where both claim a chunk at once,
    both do it: the same values in the same cells.  So neither waits for the other to start: a
    thread that starts late (a loaded machine) finds the rows done.  Returns how many chunks
    this thread did."""
    h = near_row.shape[0]
    n = claimed.size
    done = 0
    for i in range(n):
        k = n - 1 - i if backwards else i
        if claimed[k]:
            break
        claimed[k] = 1
        edt_rows(near_row, required, clearance, feat, cfree, k * chunk, min((k + 1) * chunk, h))
        done += 1
    return done


@njit(cache=True, nogil=True)
def pixel_features(labels, free, zeros):  # pragma: no cover - compiled
    """In place: cv2's pixel labels (label k: the k-th blocked cell of `free` in raster order,
    from 1) to the flat index of that cell; `zeros` (as large as the grid) is work space."""
    fl = free.ravel()
    n = 0
    for c in range(fl.size):  # the blocked cells in raster order (numpy's flatnonzero: 3x this)
        if fl[c] == 0:
            zeros[n] = c
            n += 1
    lb = labels.ravel()
    for c in range(lb.size):
        lb[c] = zeros[lb[c] - 1]


@njit(cache=True, nogil=True)
def voronoi_cells(  # pragma: no cover - compiled
    free, comp, clearance, feat, far_ratio, far_slack, near, mark, out
):
    """`voronoi.voronoi_cells` in two passes over a padded grid (its border blocked); returns how
    many cells went to out.

    A cell's nearest obstacle component (first pass, into near) is comp at its nearest blocked
    cell (feat), or its own for a blocked cell.  A free cell is marked when a 4-neighbour's
    component differs (for a pair with a blocked first cell, the second cell), else when it is
    a same-component ridge: a local maximum of the clearance across its row or column (strict
    on the left/upper side) whose nearest blocked cell and a same-component neighbour's are far
    apart, or a one-cell passage.  Marks reach a cell only from itself and from the cells before
    it (left, above), so by the time the second pass is at a cell its mark is final: out gets
    the cells in raster order.  Free cells are never on the border, so their neighbours are
    all in the grid; a pair across a row's end is two border cells."""
    h, w = free.shape
    fl, cl, ft, cp = free.ravel(), clearance.ravel(), feat.ravel(), comp.ravel()
    nr, mk = near.ravel(), mark.ravel()
    size = fl.size
    for c in range(size):
        nr[c] = cp[c] if fl[c] == 0 else cp[ft[c]]
    mk[:] = 0
    n = 0
    for c in range(size - w):
        kc = nr[c]
        right = nr[c + 1] != kc
        down = nr[c + w] != kc
        if fl[c] == 0:
            if right and fl[c + 1]:
                mk[c + 1] = 1
            if down and fl[c + w]:
                mk[c + w] = 1
            continue
        if right or down or mk[c]:
            mk[c] = 1
            out[n] = c
            n += 1
            continue
        dc = cl[c]
        if not ((dc > cl[c - 1] and dc >= cl[c + 1]) or (dc > cl[c - w] and dc >= cl[c + w])):
            continue
        # A one-cell-wide passage is its own medial axis (its walls' nearest points are too
        # close for the test below).
        hit = (fl[c - 1] == 0 and fl[c + 1] == 0) or (fl[c - w] == 0 and fl[c + w] == 0)
        if not hit:
            zc = ft[c]
            zx, zy = zc % w, zc // w
            for nb in (c + 1, c - 1, c + w, c - w):
                if nr[nb] != kc:
                    continue  # across components is the boundaries' job
                zn = ft[nb]
                reach = far_ratio * (max(dc, cl[nb]) + 0.5) + far_slack
                ex, ey = zx - zn % w, zy - zn // w
                if ex * ex + ey * ey > reach * reach:
                    hit = True
                    break
        if hit:
            mk[c] = 1
            out[n] = c
            n += 1
    return n


@njit(cache=True, nogil=True)
def sight_table(free, table):  # pragma: no cover - compiled
    """`Sight`'s prefix sums of blocked cells in one pass: per row (h rows of w + 1, first) and
    per column (w columns of h + 1, after them), each starting at 0."""
    h, w = free.shape
    n_rows = h * (w + 1)
    col = np.zeros(w, dtype=np.int32)  # running column sums, written out strided
    for x in range(w):
        table[n_rows + x * (h + 1)] = 0
    for y in range(h):
        r = y * (w + 1)
        acc = 0
        table[r] = 0
        for x in range(w):
            b = 1 if free[y, x] == 0 else 0
            acc += b
            table[r + x + 1] = acc
            col[x] += b
            table[n_rows + x * (h + 1) + y + 1] = col[x]


@njit(cache=True, nogil=True)
def waves(free, offs, comp, root, par, when, cur, nf, nxt, layer):  # pragma: no cover - compiled
    """The bridges' breadth-first waves (`QueryIndex._bridges`), layer after layer, until a
    layer where two pieces' waves meet or no wave moves; returns (next frontier size, the layer
    reached, the meetings' cells on each side).

    One layer is what the vectorised version did with whole arrays: every move from a
    frontier cell (cur[:nf], in order) to a free cell no wave had before this layer claims it
    for the frontier cell's piece (comp) with that cell as its way back (par; when two claim a
    cell, the last wins); then every such move whose far cell is another piece's, the
    claimed ones included, is a meeting; the next frontier (into nxt) is each claimed cell
    once, from its winning claim.  when[c] is the layer a cell was claimed in.  Meetings of
    pieces already joined (the same root) do not count: nothing is done with them."""
    nm = 0
    while nf > 0:
        layer += 1
        for i in range(nf):
            src = cur[i]
            a = comp[src]
            for k in range(offs.size):
                nb = src + offs[k]
                if free[nb] and (comp[nb] < 0 or when[nb] == layer):
                    comp[nb] = a
                    par[nb] = src
                    when[nb] = layer
        n_next = 0
        for i in range(nf):
            src = cur[i]
            a = comp[src]
            for k in range(offs.size):
                nb = src + offs[k]
                if not free[nb]:
                    continue
                b = comp[nb]
                if b != a:
                    if root[b] != root[a]:
                        nm += 1
                elif when[nb] == layer and par[nb] == src:
                    nxt[n_next] = nb
                    n_next += 1
        if nm > 0:
            src_m = np.empty(nm, dtype=np.int64)
            nb_m = np.empty(nm, dtype=np.int64)
            m = 0
            for i in range(nf):
                src = cur[i]
                a = comp[src]
                for k in range(offs.size):
                    nb = src + offs[k]
                    if free[nb] and comp[nb] != a and root[comp[nb]] != root[a]:
                        src_m[m] = src
                        nb_m[m] = nb
                        m += 1
            return n_next, layer, src_m, nb_m
        for i in range(n_next):
            cur[i] = nxt[i]
        nf = n_next
    return 0, layer, np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)


@njit(cache=True, nogil=True)
def corner_cells(sf, ff, idx, w, out):  # pragma: no cover - compiled
    """`roadmap._repair_corners`' cells to add (into out; returns how many): where the diagram
    steps diagonally down past a blocked cell, the free cell on the other side.  Read from the
    diagram as it was: nothing added here is seen by a later cell."""
    n = 0
    for i in range(idx.size):
        c = idx[i]
        for off_c in (1, -1):
            o1, o2 = c + w, c + off_c
            f1, f2 = ff[o1], ff[o2]
            if sf[c + w + off_c] and not sf[o1] and not sf[o2] and f1 != f2:
                out[n] = o1 if f1 else o2
                n += 1
    return n


@njit(cache=True, nogil=True)
def neighbour_table(sf, ff, idx, offs, sides, pos, nbr):  # pragma: no cover - compiled
    """`roadmap._neighbours`: nbr[i, k] = the m-adjacent diagram neighbour of idx[i] in step k
    (its index in idx), or -1.  A diagonal step (sides[k] != 0) needs both cells beside it free
    and neither of them in the diagram.  pos is grid-sized scratch."""
    for i in range(idx.size):
        pos[idx[i]] = i
    for i in range(idx.size):
        c = idx[i]
        for k in range(offs.size):
            nb = c + offs[k]
            ok = sf[nb]
            if ok and sides[k, 0] != 0:
                o1, o2 = c + sides[k, 0], c + sides[k, 1]
                ok = not sf[o1] and not sf[o2] and ff[o1] and ff[o2]
            nbr[i, k] = pos[nb] if ok else -1


@njit(cache=True, nogil=True)
def chain_walk(nbr, same, roots, walk, head):  # pragma: no cover - compiled
    """`roadmap._walk`'s depth-first walk (scipy's depth_first_order from the first virtual
    cell, preorder, each cell's links in order) over the links of nbr where same, with virtual
    cells n + k linked to roots[k] and to n + k + 1.  The real cells walked go to walk, head[j]
    = the walk came to walk[j] from a virtual cell; returns how many."""
    n = nbr.shape[0]
    m = roots.size
    seen = np.zeros(n + m, dtype=np.bool_)
    stack = np.empty(n + m, dtype=np.int64)
    at = np.zeros(n + m, dtype=np.int64)  # where each stacked cell's scan of its links resumes
    top = 0
    stack[0] = n
    seen[n] = True
    count = 0
    while top >= 0:
        v = stack[top]
        nxt = -1
        if v < n:
            while at[v] < nbr.shape[1]:
                k = at[v]
                at[v] += 1
                if same[v, k] and not seen[nbr[v, k]]:
                    nxt = nbr[v, k]
                    break
        else:
            while at[v] < 2:
                k = at[v]
                at[v] += 1
                u = roots[v - n] if k == 0 else v + 1
                if u < n + m and not seen[u]:
                    nxt = u
                    break
        if nxt < 0:
            top -= 1
            continue
        seen[nxt] = True
        if nxt < n:
            walk[count] = nxt
            head[count] = v >= n
            count += 1
        top += 1
        stack[top] = nxt
    return count


@njit(cache=True, nogil=True)
def components(n, u, v, label):  # pragma: no cover - compiled
    """Connected components of the undirected graph on n nodes with edges u[i]-v[i]: label[x]
    = its component, numbered by each one's lowest node (as scipy's connected_components);
    returns how many."""
    parent = np.arange(n)
    for i in range(u.size):
        a, b = u[i], v[i]
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a != b:
            if a < b:
                parent[b] = a
            else:
                parent[a] = b
    k = 0
    for x in range(n):
        r = x
        while parent[r] != r:
            r = parent[r]
        parent[x] = r
        if r == x:
            label[x] = k
            k += 1
        else:
            label[x] = label[r]
    return k


@njit(cache=True, nogil=True)
def simplify(  # pragma: no cover - compiled
    table, base1, stride0, stride1, pts, pinned, keep, dirty, rounds
):
    """`QueryIndex._simplify`'s prune, in place: rounds of odd, then even vertices of keep[:m]
    (indices into pts), each dropped when its two neighbours see each other; only vertices
    marked dirty are checked (a neighbour went since they were last), never pinned ones.  In
    one parity no two checked vertices are neighbours, so checking them one after another sees
    what the batch did.  Returns how many vertices are kept."""
    m = keep.size
    gone = np.zeros(m, dtype=np.bool_)
    for _ in range(rounds):
        removed = False
        for parity in (1, 2):
            any_gone = False
            for i in range(parity, m - 1, 2):
                if not dirty[i]:
                    continue
                dirty[i] = False
                a, b = keep[i - 1], keep[i + 1]
                if clear(table, base1, stride0, stride1, pts[a, 0], pts[a, 1], pts[b, 0],
                         pts[b, 1]):  # fmt: skip
                    gone[i] = True
                    any_gone = True
            if not any_gone:
                continue
            for i in range(parity, m - 1, 2):
                if gone[i]:
                    dirty[i - 1] = True
                    dirty[i + 1] = True
            j = 0
            for i in range(m):
                if gone[i]:
                    gone[i] = False
                    continue
                keep[j] = keep[i]
                dirty[j] = dirty[i] and not pinned[keep[i]]
                j += 1
            m = j
            removed = True
        if not removed:
            break
    return m


@njit(cache=True, nogil=True)
def nearest_cells(tx, ty, qx, qy, bucket, at, dist):  # pragma: no cover - compiled
    """For each query cell (qx, qy), the nearest of the cells (tx, ty): at = its index (the
    lowest of equally near ones), dist = the distance.  The cells are binned in square buckets
    of `bucket` cells; a query looks at rings of buckets round its own until no farther ring
    can hold anything nearer."""
    n = tx.size
    x0, y0 = tx.min(), ty.min()
    nbx = (tx.max() - x0) // bucket + 1
    nby = (ty.max() - y0) // bucket + 1
    start = np.zeros(nbx * nby + 1, dtype=np.int64)
    for i in range(n):
        start[((ty[i] - y0) // bucket) * nbx + (tx[i] - x0) // bucket + 1] += 1
    for b in range(nbx * nby):
        start[b + 1] += start[b]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):  # in index order: each bucket's cells ascending
        b = ((ty[i] - y0) // bucket) * nbx + (tx[i] - x0) // bucket
        order[fill[b]] = i
        fill[b] += 1
    for q in range(qx.size):
        x, y = qx[q], qy[q]
        bx = min(max((x - x0) // bucket, 0), nbx - 1)
        by = min(max((y - y0) // bucket, 0), nby - 1)
        best, best_i = np.int64(1) << 62, -1
        r = 0
        while True:
            for j in range(max(by - r, 0), min(by + r, nby - 1) + 1):
                edge = j == by - r or j == by + r
                step = 1 if edge else 2 * r
                i = bx - r
                while i <= bx + r:
                    if 0 <= i < nbx:
                        b = j * nbx + i
                        for k in range(start[b], start[b + 1]):
                            c = order[k]
                            dx, dy = tx[c] - x, ty[c] - y
                            d2 = dx * dx + dy * dy
                            if d2 < best or (d2 == best and c < best_i):
                                best, best_i = d2, c
                    i += step if step > 0 else 1
            # Everything in the next ring is at least r buckets away.
            if (best_i >= 0 and best < (r * bucket) ** 2) or (r > nbx and r > nby):
                break
            r += 1
        at[q] = best_i
        dist[q] = math.sqrt(best)


# -- a small change patched in (patch.py) -------------------------------------------------------


@njit(cache=True, nogil=True)
def cut_scan(  # pragma: no cover - compiled
    flat, starts, active, w, wy0, wy1, wx0, wx1, first_in, last_in, jump_at, jump_edge
):
    """Where the active edges (cells flat[starts[e]:starts[e + 1]], flat cells of a grid w
    wide) meet the window rows wy0..wy1-1, columns wx0..wx1-1: first_in[e] / last_in[e] = the
    first / last place in edge e of a cell inside it (-1: none), and the steps that are no grid
    move (a bridge's straight segment) whose box meets the window, each as its first cell's
    flat index (into jump_at) and its edge (jump_edge); returns how many such steps."""
    nj = 0
    for e in range(starts.size - 1):
        first_in[e] = -1
        last_in[e] = -1
        if not active[e]:
            continue
        lo, hi = starts[e], starts[e + 1]
        for i in range(lo, hi):
            r, c = flat[i] // w, flat[i] % w
            if wy0 <= r < wy1 and wx0 <= c < wx1:
                if first_in[e] < 0:
                    first_in[e] = i - lo
                last_in[e] = i - lo
            if i + 1 < hi:
                d = abs(flat[i + 1] - flat[i])
                if d == 1 or d == w or d == w + 1 or d == w - 1:
                    continue
                r1, c1 = flat[i + 1] // w, flat[i + 1] % w
                if (max(r, r1) >= wy0 and min(r, r1) < wy1 and max(c, c1) >= wx0
                        and min(c, c1) < wx1):  # fmt: skip
                    jump_at[nj] = i
                    jump_edge[nj] = e
                    nj += 1
    return nj


@njit(cache=True, nogil=True)
def grid_joins(free, w, src, dist, pred, owner):  # pragma: no cover - compiled
    """The joins between the crossings `src` (flat cells of `free`, a padded window w wide whose
    border is blocked): one Dijkstra from all of them at once over the eight moves (a diagonal
    needs both cells beside it free; lengths 1 and sqrt 2), so each cell learns its nearest
    crossing (owner: its index in src), its distance and the cell before it (pred, -1 at a
    crossing); then, for every two crossings whose cells touch across a valid move, the
    cheapest such move.  What patch._joins did with scipy's dijkstra over `grid_graph`.

    Returns (a, b, starts, cells): join k runs from src[a[k]] to src[b[k]] (a < b) over
    cells[starts[k]:starts[k + 1]], ordered by (a, b)."""
    n = free.size
    m = src.size
    dist[:] = np.inf
    pred[:] = -1
    owner[:] = -1
    done = np.zeros(n, dtype=np.bool_)
    offs = np.array([1, -1, w, -w, w + 1, w - 1, -w + 1, -w - 1])
    side1 = np.array([0, 0, 0, 0, 1, -1, 1, -1])
    side2 = np.array([0, 0, 0, 0, w, w, -w, -w])
    step = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2])
    cap = 8 * n + m + 1
    heap_d = np.empty(cap)
    heap_v = np.empty(cap, dtype=np.int64)
    size = 0
    for i in range(m):
        c = src[i]
        if owner[c] >= 0:
            continue
        dist[c] = 0.0
        owner[c] = i
        heap_d[size], heap_v[size] = 0.0, c
        size += 1  # all keys 0: already a heap
    while size:
        d, v, size = _heap_pop(heap_d, heap_v, size)
        if done[v]:
            continue
        done[v] = True
        for k in range(8):
            u = v + offs[k]
            if not free[u] or done[u]:
                continue
            if k >= 4 and not (free[v + side1[k]] and free[v + side2[k]]):
                continue
            nd = d + step[k]
            if nd >= dist[u]:
                continue
            dist[u] = nd
            pred[u] = v
            owner[u] = owner[v]
            size = _heap_push(heap_d, heap_v, size, nd, u)
    # The cheapest meeting of each pair of crossings: a move between two cells they own (the
    # four forward moves: a move is found from either of its cells).
    best = np.full((m, m), np.inf)
    bx = np.full((m, m), -1, dtype=np.int64)
    by = np.full((m, m), -1, dtype=np.int64)
    for x in range(n):
        ox = owner[x]
        if ox < 0:
            continue
        for k in (0, 2, 4, 5):
            y = x + offs[k]
            if y >= n or not free[y]:
                continue
            oy = owner[y]
            if oy < 0 or oy == ox:
                continue
            if k >= 4 and not (free[x + side1[k]] and free[x + side2[k]]):
                continue
            cost = dist[x] + step[k] + dist[y]
            a, b, ca, cb = (ox, oy, x, y) if ox < oy else (oy, ox, y, x)
            if cost < best[a, b]:
                best[a, b], bx[a, b], by[a, b] = cost, ca, cb
    nj = 0
    total = 0
    for a in range(m):
        for b in range(a + 1, m):
            if bx[a, b] >= 0:
                nj += 1
                for end in (bx[a, b], by[a, b]):
                    c = end
                    while c >= 0:
                        total += 1
                        c = pred[c]
    ja = np.empty(nj, dtype=np.int64)
    jb = np.empty(nj, dtype=np.int64)
    starts = np.zeros(nj + 1, dtype=np.int64)
    cells = np.empty(total, dtype=np.int64)
    k = 0
    at = 0
    for a in range(m):
        for b in range(a + 1, m):
            if bx[a, b] < 0:
                continue
            ja[k], jb[k] = a, b
            # Back from a's side of the meeting to src[a], laid out reversed, then on to src[b].
            n_a = 0
            c = bx[a, b]
            while c >= 0:
                n_a += 1
                c = pred[c]
            c = bx[a, b]
            for i in range(n_a):
                cells[at + n_a - 1 - i] = c
                c = pred[c]
            at += n_a
            c = by[a, b]
            while c >= 0:
                cells[at] = c
                at += 1
                c = pred[c]
            k += 1
            starts[k] = at
    return ja, jb, starts, cells


def warm_up() -> None:
    """Load (or compile, on a cold cache) every kernel, with the types the planner passes: a
    few seconds once, not in a query."""
    table = np.zeros(16, dtype=np.int32)
    pts = np.full((1, 2), 0.5)
    visible(table, 8, 4, 4, pts, pts, np.zeros(1, dtype=np.bool_))
    line = np.full((3, 2), 0.5)
    prune(table, 8, 4, 4, line, 5, np.zeros(3, dtype=np.int64))
    tighten(table, 8, 4, 4, line, np.ones(1), 1)
    free = np.ones(9, dtype=np.bool_)
    free[[0, 1, 2, 3, 5, 6, 7, 8]] = False
    edge = np.full(9, -1, dtype=np.int32)
    w = 3
    moves = np.array([[1, 0, 0], [-1, 0, 0], [w, 0, 0], [-w, 0, 0]], dtype=np.int64)
    scratch = np.zeros(9, dtype=np.int32)
    nearest_roadmap(free, edge, moves, 4, -1, scratch, np.int32(1), scratch.copy(), scratch.copy())
    climb(free, np.zeros(9, dtype=np.float32), edge, moves, np.ones(4), 4, scratch.copy())
    indptr = np.array([0, 1, 1], dtype=np.int32)
    one, two = np.ones(1), np.zeros(2)
    tgt = np.array([1], dtype=np.int64)
    dijkstra(indptr, np.array([1], dtype=np.int32), one, 0, tgt, one, np.inf, np.zeros((1, 2)),
             two, two.copy(), np.zeros(2, dtype=np.int32))  # fmt: skip
    # A new map's passes, with the types a build passes: a small room built for a point robot
    # and for one that needs clearance, one query on each, and the bridges' waves and nearest
    # cells (which only some maps need).
    from .planner import GridPlanner  # here: the planner imports this module

    room = np.ones((24, 40), dtype=bool)
    room[:, 19:21] = False
    room[10:14, 19:21] = True  # a doorway
    room[4:8, 5:9] = False
    for need in (0.0, 1.5):
        GridPlanner(room, need).plan((2, 2), (37, 21))
    cells = np.zeros(9, dtype=np.int32)
    at = np.zeros(9, dtype=np.int64)
    waves(free, moves[:, 0].copy(), cells.copy(), np.zeros(1, dtype=np.int32), cells.copy(),
          cells.copy(), at, 0, at.copy(), 0)  # fmt: skip
    xy = np.zeros(1, dtype=np.int64)
    nearest_cells(xy, xy, xy, xy, 16, xy.copy(), np.zeros(1))
    # The exact transform's shared rows (only grids of PARALLEL_MIN cells or more share them).
    grid = np.zeros((6, 5), dtype=np.uint8)
    grid[1:5, 1:4] = 1
    near_row = np.empty((6, 5), dtype=np.int32)
    edt_columns(grid, near_row)
    edt_rows_shared(near_row, 1.5, np.empty((6, 5), dtype=np.float32), near_row.copy(),
                    grid.copy(), 4, np.zeros(2, dtype=np.uint8), False)  # fmt: skip
    one = np.zeros(1, dtype=np.int64)
    cut_scan(np.array([6, 7, 20], dtype=np.int64), np.array([0, 3], dtype=np.int64),
             np.ones(1, dtype=np.bool_), 5, 1, 3, 1, 4, one, one.copy(), np.zeros(3, np.int64),
             np.zeros(3, np.int64))  # fmt: skip
    box = np.zeros((4, 5), dtype=np.uint8)
    box[1:3, 1:4] = 1
    grid_joins(box.ravel(), 5, np.array([6, 8], dtype=np.int64), np.empty(20),
               np.empty(20, dtype=np.int64), np.empty(20, dtype=np.int64))  # fmt: skip

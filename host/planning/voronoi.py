"""Cells of the generalised Voronoi diagram (GVD) of the free space, from one distance transform.

`cv2.distanceTransformWithLabels` gives every free cell its nearest obstacle cell, and so its
nearest obstacle *component* (8-connected, the same notion of "touching" as a wall the robot can't
squeeze through).  The GVD is where the components meet.  Comparing components and not pixels is
what keeps it a roadmap: with pixel labels every boundary pixel would grow its own Voronoi edge.

This replaces iterative thinning of the whole free space (Murali et al.'s chamfer skeleton, or
`skimage.morphology.skeletonize`): one linear-time transform and a few array comparisons.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np


def pad(free: np.ndarray) -> np.ndarray:
    """A one-cell blocked border: nothing leaves the map, and neighbour lookups need no bounds."""
    return cv2.copyMakeBorder(free.astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)


# A same-component pair of nearest points counts as "far apart" (a corridor or doorway in one
# connected wall, not a concave corner, whose nearest points are only sqrt(2) * d apart) when their
# distance exceeds FAR_RATIO * d + FAR_SLACK cells.
FAR_RATIO = 1.5
FAR_SLACK = 1.0


# Grids smaller than this do the obstacle side inline: a thread hand-off costs ~0.1 ms.
PARALLEL_MIN = 100_000
_POOL: ThreadPoolExecutor | None = None


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="voronoi")
    return _POOL


_LOCAL = threading.local()


def scratch(name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
    """A per-thread work array that never leaves the call using it.

    Fresh grid-sized arrays cost page faults on every build (the allocator hands large blocks
    back to the system): reusing the label images saves about a millisecond on 640x480.
    """
    bufs = _LOCAL.__dict__.setdefault("bufs", {})
    a = bufs.get(name)
    if a is None or a.shape != shape or a.dtype != dtype:
        a = bufs[name] = np.empty(shape, dtype=dtype)
    return a


def _obstacle_side(free_u8: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Blocked cells (0/1), their flat indices, and the pixel label -> obstacle component table.

    Pixel label k of `distanceTransformWithLabels` is the k-th blocked cell in raster order.  The
    table has a small dtype so the one grid-wide lookup (np.take) moves few bytes; labels are
    >= 1 everywhere, so entry 0 is never read.
    """
    blocked_b = free_u8 == 0
    blocked = blocked_b.view(np.uint8)
    zeros = np.flatnonzero(blocked_b)
    comp_img = scratch("comp", free_u8.shape, np.int32)
    n_comp, _ = cv2.connectedComponents(blocked, labels=comp_img, connectivity=8)
    lut = np.empty(zeros.size + 1, dtype=np.uint8 if n_comp < 256 else np.int32)
    lut[0] = 0
    np.take(comp_img.ravel(), zeros, out=lut[1:], mode="clip")
    return blocked, zeros, lut


def _ridge(d: np.ndarray) -> np.ndarray:
    """255 where d is a local maximum across rows or columns (strict on the left/upper side)."""
    gt, ge = cv2.CMP_GT, cv2.CMP_GE  # cv2 compares: a few times faster than numpy's
    ridge = np.zeros(d.shape, dtype=np.uint8)
    ridge[:, 1:-1] = cv2.bitwise_and(
        cv2.compare(d[:, 1:-1], d[:, :-2], gt), cv2.compare(d[:, 1:-1], d[:, 2:], ge)
    )
    ridge[1:-1] |= cv2.bitwise_and(
        cv2.compare(d[1:-1], d[:-2], gt), cv2.compare(d[1:-1], d[2:], ge)
    )
    return ridge


def voronoi_mask(free_u8: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Voronoi cells of a padded uint8 grid (1 = free) and its distance transform (cells).

    Two kinds of cells, from one labelled distance transform:
    - component boundaries: of each pair of 4-neighbours whose nearest obstacle components
      differ, one cell is marked (the left/upper one, or the free one when the other is
      blocked: blocked cells carry their own component, so a one-cell doorway between two wall
      pieces, where the tie may fall to either side, is still marked where the passage is);
    - same-component ridges: ridge cells of the distance transform (a local maximum across rows
      or columns, strict on one side so the ridge is one cell thick) whose nearest obstacle
      point and a neighbour's are far apart -- a doorway or corridor in one connected wall, which
      the diagram of components alone would leave out.  Only ridge cells, a few per cent of
      the grid, are looked up.
    """
    # The obstacle side (blocked cells, their components, the label -> component table) does
    # not depend on the distance transform: on a worker thread it runs while cv2 (which drops
    # the GIL) does the transform, the one step that is most of the time.
    side = _pool().submit(_obstacle_side, free_u8) if free_u8.size >= PARALLEL_MIN else None
    labels = scratch("labels", free_u8.shape, np.int32)
    dist, _ = cv2.distanceTransformWithLabels(
        free_u8, cv2.DIST_L2, 5, labels=labels, labelType=cv2.DIST_LABEL_PIXEL
    )
    h, w = free_u8.shape
    blocked, zeros, lut = side.result() if side is not None else _obstacle_side(free_u8)
    # Ridge cells need only the distances: again on the worker, beside the component boundaries.
    ridge_f = _pool().submit(_ridge, dist) if side is not None else None
    nearest = scratch("nearest", labels.shape, lut.dtype)
    np.take(lut, labels, out=nearest, mode="clip")  # clip: no bounds checks
    # Component boundaries: of each differing pair, the first cell if free, else the second;
    # blocked cells are dropped by the final AND with `free`.
    mark = np.zeros((h, w), dtype=np.uint8)
    ne = cv2.CMP_NE
    for a, b in (
        ((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
        ((slice(None, -1), slice(None)), (slice(1, None), slice(None))),
    ):
        differ = cv2.compare(nearest[a], nearest[b], ne)
        mark[a] |= cv2.bitwise_and(differ, free_u8[a])
        mark[b] |= cv2.bitwise_and(differ, blocked[a])
    mark = cv2.bitwise_and(mark, free_u8)  # 0/1 and free: viewed as bool below

    d = dist
    ridge = ridge_f.result() if ridge_f is not None else _ridge(dist)
    ridge = cv2.bitwise_and(ridge, cv2.compare(mark, 0, cv2.CMP_EQ))
    pts = cv2.findNonZero(ridge)  # blocked cells have d = 0: never a strict maximum
    if pts is None:
        return mark.view(bool), dist
    pts = pts.reshape(-1, 2)
    cand = pts[:, 1].astype(np.int64) * w + pts[:, 0]
    lab, df, near = labels.ravel(), d.ravel(), nearest.ravel()
    zc = zeros[lab[cand] - 1]
    xc, yc, dc, kc = zc % w, zc // w, df[cand], near[cand]
    far = np.zeros(cand.size, dtype=bool)
    for off in (1, -1, w, -w):
        nb = cand + off
        zn = zeros[lab[nb] - 1]
        reach = FAR_RATIO * np.maximum(dc, df[nb]) + FAR_SLACK
        apart = (xc - zn % w) ** 2 + (yc - zn // w) ** 2 > reach * reach
        far |= apart & (near[nb] == kc)  # across components is the first kind's job
    # A one-cell-wide passage (blocked on both sides across it) is its own medial axis, but its
    # two walls' nearest points are too close for the test above: mark it as it is.
    thin = ((df[cand + 1] == 0) & (df[cand - 1] == 0)) | ((df[cand + w] == 0) & (df[cand - w] == 0))
    mark.ravel()[cand[far | thin]] = 1
    mark = mark.view(bool)
    return mark, dist

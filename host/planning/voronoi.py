"""Cells of the generalised Voronoi diagram (GVD) of the free space, from one distance transform.

A distance transform with its nearest blocked cells gives every free cell its nearest obstacle
*component* (8-connected, the same notion of "touching" as a wall the robot can't squeeze
through).  The GVD is where the components meet.  Comparing components and not pixels is what
keeps it a roadmap: with pixel labels every boundary pixel would grow its own Voronoi edge.

For a point robot the transform is cv2's labelled one.  For a robot that needs clearance r it is
one exact Euclidean transform of the map itself (kernels.py, two compiled passes): the cells the
robot fits in are those of clearance >= r, the obstacles it sees are the blocked cells grown by
r, and a free cell's nearest grown obstacle is the one that holds its nearest blocked cell (the
disc of radius r round that cell is grown obstacle, all of one piece).  So one transform, not
one to grow the obstacles and a labelled one of the grown map.

This replaces iterative thinning of the whole free space (Murali et al.'s chamfer skeleton, or
`skimage.morphology.skeletonize`): one linear-time transform and one compiled pass over the grid.
"""

from __future__ import annotations

import ctypes
import sys
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import cv2
import numpy as np

from . import kernels


def pad(free: np.ndarray) -> np.ndarray:
    """A one-cell blocked border: nothing leaves the map, and neighbour lookups need no bounds."""
    return cv2.copyMakeBorder(free.astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)


# A same-component pair of nearest points counts as "far apart" (a corridor or doorway in one
# connected wall, not a concave corner, whose nearest points are only sqrt(2) * d apart) when their
# distance exceeds FAR_RATIO * d + FAR_SLACK cells.
FAR_RATIO = 1.5
FAR_SLACK = 1.0


# Grids smaller than this are done on one thread: a thread hand-off costs ~0.1 ms.
PARALLEL_MIN = 100_000
EDT_CHUNK = 16  # rows: the exact transform's second pass is shared in chunks of this many
_POOL: ThreadPoolExecutor | None = None


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="voronoi")
    return _POOL


def submit(fn: Callable[..., Any], *args: Any) -> Future[Any] | None:
    """fn(*args) on the worker thread when the grid (args[0]) is large enough to gain from it,
    else None: the caller runs it itself when it needs the result."""
    if args[0].size < PARALLEL_MIN:
        return None
    return _pool().submit(fn, *args)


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


# glibc's malloc: allocations below HEAP_MAX come from the heap, whose freed memory is kept (up
# to KEEP_FREED at its top), not handed back to the system.  4 MB: every array of a 640x480
# build (the largest, the sight tables, 2.4 MB); a 1024x1024 map's bigger ones still get
# mappings of their own, so what a process peaks at grows little.
HEAP_MAX = 4 << 20
KEEP_FREED = 64 << 20


def keep_freed_pages() -> bool:
    """Have the process's allocator keep freed memory for its next allocations (glibc only;
    True if it took): what a process that builds planner after planner calls at start-up.

    A build's grid-sized arrays that a planner keeps (clearance, free cells, regions, sight
    tables, cell tables: some 5 MB on 640x480) cannot be `scratch`: the last planner may still
    be in use.  With glibc's default thresholds, arrays that big come from fresh mappings of
    the system, so the build pays a page fault for each 4 kB it touches: measured 800-1300 a
    build on the bench's 640x480 room, 2-3 ms of a 10 ms build.  Set here, they reuse the pages
    the last planners freed.  Process-wide, and not undone: up to KEEP_FREED of freed memory
    stays with the process."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:  # not glibc (musl, ...)
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3  # malloc.h
    return bool(libc.mallopt(m_mmap_threshold, HEAP_MAX)) and bool(
        libc.mallopt(m_trim_threshold, KEEP_FREED)
    )


def _components(blocked: np.ndarray, comp: np.ndarray) -> np.ndarray:
    """8-connected components of the blocked cells (nonzero) into comp (int32; 0: free)."""
    cv2.connectedComponents(blocked, labels=comp, connectivity=8, ltype=cv2.CV_32S)
    return comp


class Transform:
    """A padded grid's distance and feature transform, for a robot needing `required` cells of
    clearance: `clearance` (float32, cells from the nearest obstacle's edge), `feat` (each
    cell's nearest blocked cell of the map, flat), `free` (uint8 1/0: the robot fits) and
    `comp` (the 8-connected components of the cells it does not fit in, or None until
    `voronoi_cells` needs them).  Work arrays are the calling thread's (`scratch`).

    A robot that needs clearance gets the exact Euclidean transform (kernels.edt_*: whether it
    fits must be exact).  A point robot keeps cv2's labelled transform (5x5 mask, within a few
    per cent of exact): on the Moving AI rooms its nearest cells give a diagram with 15 % more
    nodes than the exact transform's ties do, and paths 2 % shorter in the median.
    """

    def __init__(self, free_u8: np.ndarray, required: float = 0.0) -> None:
        h, w = free_u8.shape
        parallel = free_u8.size >= PARALLEL_MIN
        if required > 0:
            self._exact(free_u8, float(required), parallel)
            return
        # The obstacle side (components, blocked cells in raster order) comes after the
        # transform, here: on the worker beside it, cv2's 8-connected labelling (itself run on
        # cv2's threads) slowed the transform down more than it saved (measured: 12 ms builds
        # against 8 ms).
        labels = scratch("feat", (h, w), np.int32)
        dist, _ = cv2.distanceTransformWithLabels(
            free_u8, cv2.DIST_L2, 5, labels=labels, labelType=cv2.DIST_LABEL_PIXEL
        )
        # in place, one pass: dist is ours and only the clearance is kept
        self.clearance = cv2.threshold(
            cv2.subtract(dist, 0.5, dst=dist), 0.0, 0.0, cv2.THRESH_TOZERO, dst=dist
        )[1]
        self.comp = _components(_blocked(free_u8), scratch("comp", (h, w), np.int32))
        kernels.pixel_features(labels, free_u8, scratch("zeros", (h * w,), np.int32))
        self.feat = labels
        self.free = free_u8

    def _exact(self, free_u8: np.ndarray, required: float, parallel: bool) -> None:
        h, w = free_u8.shape
        near_row = scratch("near_row", (h, w), np.int32)
        self.clearance = np.empty((h, w), dtype=np.float32)  # kept by the roadmap: not scratch
        self.feat = scratch("feat", (h, w), np.int32)
        self.free = np.empty((h, w), dtype=np.uint8)
        kernels.edt_columns(free_u8, near_row)
        if not parallel:
            kernels.edt_rows(near_row, required, self.clearance, self.feat, self.free, 0, h)
            self.comp = None
            return
        # Rows are independent: chunks of them shared with the worker, which takes them from the
        # bottom while this thread takes them from the top (kernels.edt_rows_shared).  On a
        # loaded machine the worker may start late or not at all: this thread does the rest,
        # and a worker that never started is called off, not waited for.
        claimed = np.zeros(-(-h // EDT_CHUNK), dtype=np.uint8)
        args = (near_row, required, self.clearance, self.feat, self.free, EDT_CHUNK, claimed)
        rows_f = _pool().submit(kernels.edt_rows_shared, *args, True)
        kernels.edt_rows_shared(*args, False)
        if not rows_f.cancel():
            rows_f.result()  # it has started: at most the chunk it is doing is left
        self.comp = None


def _blocked(free_u8: np.ndarray) -> np.ndarray:
    return cv2.compare(free_u8, 0, cv2.CMP_EQ)


def voronoi_cells(t: Transform) -> tuple[np.ndarray, np.ndarray]:
    """The Voronoi cells of a transformed grid: a bool mask, and their flat indices ascending.

    Two kinds of cells (one compiled pass, kernels.voronoi_cells):
    - component boundaries: of each pair of 4-neighbours whose nearest obstacle components
      differ, one cell is marked (the left/upper one, or the free one when the other is
      blocked: blocked cells carry their own component, so a one-cell doorway between two wall
      pieces, where the tie may fall to either side, is still marked where the passage is);
    - same-component ridges: ridge cells of the clearance (a local maximum across rows or
      columns, strict on one side so the ridge is one cell thick) whose nearest blocked cell and
      a neighbour's are far apart -- a doorway or corridor in one connected wall, which the
      diagram of components alone would leave out -- and one-cell-wide passages.
    The grid must have a blocked border (`pad`).
    """
    if t.comp is None:
        t.comp = _components(_blocked(t.free), scratch("comp", t.free.shape, np.int32))
    mark = np.empty(t.free.shape, dtype=np.uint8)
    near = scratch("near", t.free.shape, np.int32)
    out = scratch("cells", (t.free.size,), np.int64)
    n = kernels.voronoi_cells(t.free, t.comp, t.clearance, t.feat, FAR_RATIO, FAR_SLACK, near,
                              mark, out)  # fmt: skip
    return mark.view(bool), out[:n].copy()


def voronoi_mask(free_u8: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Voronoi cells of a padded uint8 grid (1 = free) as a bool mask, and its clearance."""
    t = Transform(free_u8)
    return voronoi_cells(t)[0], t.clearance

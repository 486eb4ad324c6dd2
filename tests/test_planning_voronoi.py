"""voronoi_mask against a plain reference (int64 component lookup, numpy comparisons)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from host.planning import voronoi


def reference(free_u8: np.ndarray) -> np.ndarray:
    dist, labels = cv2.distanceTransformWithLabels(
        free_u8, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
    )
    h, w = free_u8.shape
    zeros = np.flatnonzero(free_u8.ravel() == 0)
    _, comp_img = cv2.connectedComponents(1 - free_u8, connectivity=8)
    nearest = np.r_[0, comp_img.ravel()[zeros]].astype(np.int64)[labels]
    free = free_u8.astype(bool)
    mark = np.zeros((h, w), dtype=bool)
    for a, b in (
        ((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
        ((slice(None, -1), slice(None)), (slice(1, None), slice(None))),
    ):
        differ = nearest[a] != nearest[b]
        mark[a] |= differ & free[a]
        mark[b] |= differ & ~free[a]
    d = dist
    ridge = np.zeros((h, w), dtype=bool)
    ridge[:, 1:-1] = (d[:, 1:-1] > d[:, :-2]) & (d[:, 1:-1] >= d[:, 2:])
    ridge[1:-1] |= (d[1:-1] > d[:-2]) & (d[1:-1] >= d[2:])
    ridge &= ~mark
    for c in np.flatnonzero(ridge):
        if (d.flat[c - 1] == d.flat[c + 1] == 0) or (d.flat[c - w] == d.flat[c + w] == 0):
            mark.flat[c] = True  # a one-cell-wide passage
            continue
        zc = zeros[labels.flat[c] - 1]
        for nb in (c + 1, c - 1, c + w, c - w):
            zn = zeros[labels.flat[nb] - 1]
            reach = voronoi.FAR_RATIO * max(d.flat[c], d.flat[nb]) + voronoi.FAR_SLACK
            apart = (zc % w - zn % w) ** 2 + (zc // w - zn // w) ** 2 > reach * reach
            if apart and nearest.flat[nb] == nearest.flat[c]:
                mark.flat[c] = True
    return mark & free


def grids():
    rng = np.random.default_rng(7)
    for _ in range(12):
        h, w = rng.integers(6, 90, size=2)
        yield rng.random((h, w)) > rng.uniform(0.05, 0.5)
    many = np.ones((70, 70), dtype=bool)  # > 255 obstacle components: the int32 table
    many[1::3, 1::3] = False
    yield many
    rooms = np.ones((330, 420), dtype=bool)  # past PARALLEL_MIN: the worker-thread path
    rooms[:, 200:205] = False
    rooms[100:140, 200:205] = True
    for y, x in rng.integers(20, 300, size=(25, 2)):
        rooms[y : y + rng.integers(3, 30), x : x + rng.integers(3, 30)] = False
    assert voronoi.pad(rooms).size >= voronoi.PARALLEL_MIN
    yield rooms
    yield np.ones((12, 17), dtype=bool)  # one component (the border): no ridge, no diagram
    yield np.zeros((5, 4), dtype=bool)


@pytest.mark.parametrize("free", list(grids()))
def test_voronoi_mask_matches_reference(free):
    padded = voronoi.pad(free)
    mark, dist = voronoi.voronoi_mask(padded)
    assert mark.dtype == bool and mark.shape == padded.shape
    assert np.array_equal(mark, reference(padded))
    assert not (mark & (padded == 0)).any()


def test_voronoi_mask_threads_agree():
    """Per-thread scratch arrays and the shared worker: concurrent builds give the same result."""
    from concurrent.futures import ThreadPoolExecutor

    grids_ = [g for g in grids() if g.size >= 1000]
    want = [voronoi.voronoi_mask(voronoi.pad(g))[0] for g in grids_]
    with ThreadPoolExecutor(max_workers=3) as ex:
        for _ in range(3):
            got = list(ex.map(lambda g: voronoi.voronoi_mask(voronoi.pad(g))[0], grids_))
            assert all(np.array_equal(a, b) for a, b in zip(want, got, strict=True))

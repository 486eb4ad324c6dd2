"""voronoi_mask / voronoi_cells against a plain reference (scipy's components, numpy
comparisons), and the transforms they start from against cv2's labelled one (a point robot) and
scipy's exact one (a robot that needs clearance)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy import ndimage

from host.planning import voronoi


def reference(free_u8: np.ndarray, required: float = 0.0) -> np.ndarray:
    """The diagram's cells from the transform's clearance and nearest cells (each held by a
    test below), one cell at a time."""
    t = voronoi.Transform(free_u8, required)
    free = t.free.astype(bool)
    d = t.clearance
    feat = t.feat
    h, w = free_u8.shape
    comp, _ = ndimage.label(~free, structure=np.ones((3, 3)))
    nearest = np.where(free, comp.ravel()[feat.ravel()].reshape(h, w), comp)
    mark = np.zeros((h, w), dtype=bool)
    for a, b in (
        ((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
        ((slice(None, -1), slice(None)), (slice(1, None), slice(None))),
    ):
        differ = nearest[a] != nearest[b]
        mark[a] |= differ & free[a]
        mark[b] |= differ & ~free[a]
    ridge = np.zeros((h, w), dtype=bool)
    ridge[:, 1:-1] = (d[:, 1:-1] > d[:, :-2]) & (d[:, 1:-1] >= d[:, 2:])
    ridge[1:-1] |= (d[1:-1] > d[:-2]) & (d[1:-1] >= d[2:])
    ridge &= ~mark & free
    for c in np.flatnonzero(ridge):
        f = free.ravel()
        if not (f[c - 1] or f[c + 1]) or not (f[c - w] or f[c + w]):
            mark.flat[c] = True  # a one-cell-wide passage
            continue
        zc = feat.flat[c]
        for nb in (c + 1, c - 1, c + w, c - w):
            zn = feat.flat[nb]
            reach = voronoi.FAR_RATIO * (max(d.flat[c], d.flat[nb]) + 0.5) + voronoi.FAR_SLACK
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


@pytest.mark.parametrize("free", list(grids()))
@pytest.mark.parametrize("required", [1.5, 4.0])
def test_voronoi_cells_of_a_robot_match_reference(free, required):
    padded = voronoi.pad(free)
    mark, cells = voronoi.voronoi_cells(voronoi.Transform(padded, required))
    assert np.array_equal(mark, reference(padded, required))
    assert np.array_equal(cells, np.flatnonzero(mark))


@pytest.mark.parametrize("free", list(grids()))
def test_point_transform_is_cv2s(free):
    """A point robot: clearance and nearest cells from cv2's labelled transform (5x5 mask)."""
    padded = voronoi.pad(free)
    t = voronoi.Transform(padded)
    dist, labels = cv2.distanceTransformWithLabels(
        padded, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
    )
    zeros = np.flatnonzero(padded.ravel() == 0)
    assert np.array_equal(t.feat.ravel(), zeros[labels.ravel() - 1])
    assert np.array_equal(t.clearance, np.maximum(dist - 0.5, 0.0))
    assert t.free is padded


@pytest.mark.parametrize("free", list(grids()))
@pytest.mark.parametrize("required", [0.5, 1.5, 4.0])
def test_robot_transform_is_exact(free, required):
    """A robot that needs clearance: distances as scipy's exact transform; each nearest cell a
    blocked cell at that distance; the robot's cells those of clearance >= required."""
    padded = voronoi.pad(free)
    t = voronoi.Transform(padded, required)
    edt = ndimage.distance_transform_edt(padded)
    assert np.allclose(t.clearance, np.maximum(edt - 0.5, 0.0), atol=1e-5)
    h, w = padded.shape
    fy, fx = np.divmod(t.feat, w)
    yy, xx = np.mgrid[:h, :w]
    assert (padded.ravel()[t.feat.ravel()] == 0).all()
    assert np.allclose(np.hypot(fy - yy, fx - xx), edt, atol=1e-5)
    assert np.array_equal(t.free.astype(bool), np.maximum(edt - 0.5, 0) >= required)

"""Shortening a valid polyline while keeping every segment clear (string pulling).

Every step only ever replaces segments by ones `Sight` has checked, so the result is as valid as
the input.  The loops over vertices are compiled (kernels.py); `pull_ends` is one batch:

- `pull_ends`: start and goal jump to the farthest point they see of the dense stretch that
  retracts them onto the roadmap (and straight to each other when they can), one batch.
- `prune`: from each vertex kept, jump to the farthest of the next few it sees.
- `tighten`: slide each vertex towards the chord of its neighbours as far as the segments stay
  clear, which pulls the path onto the obstacle corners it has to go round.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .sight import Sight

TIGHTEN_STEPS = np.array([1.0, 0.75, 0.5, 0.25])  # fractions of the way to the chord, tried at once


def pull_ends(sight: Sight, pts: np.ndarray, head: int, tail: int) -> np.ndarray:
    """One batch: can the start see the goal, and how far along the path can each of them see?

    `head`/`tail` are how many points at each end are dense grid steps (the retraction onto the
    roadmap); each end jumps to the farthest point of its stretch it sees.
    """
    n = len(pts)
    fwd = np.arange(2, min(head + 1, n - 1))
    bwd = np.arange(max(n - 1 - tail, 1), n - 2)
    a = np.concatenate([pts[:1], np.repeat(pts[:1], fwd.size, 0), np.repeat(pts[-1:], bwd.size, 0)])
    b = np.concatenate([pts[-1:], pts[fwd], pts[bwd]])
    vis = sight.visible(a, b)
    if vis[0]:
        return pts[[0, -1]]
    vf, vb = vis[1 : 1 + fwd.size], vis[1 + fwd.size :]
    i = int(fwd[vf][-1]) if vf.any() else 1
    j = int(bwd[vb][0]) if vb.any() else n - 2
    if j <= i:  # both ends see the same stretch: keep it whole, prune will do the rest
        return pts
    return np.concatenate([pts[:1], pts[i : j + 1], pts[-1:]])


def prune(sight: Sight, pts: np.ndarray, window: int = 5, passes: int = 1) -> np.ndarray:
    """Windowed greedy: from each vertex kept, jump to the farthest of the next `window` it
    sees (compiled, kernels.py).  Each pass at least halves what a long straight run costs, so
    a few passes do what one check per vertex would."""
    pts = np.ascontiguousarray(pts, dtype=np.float64)
    for _ in range(passes):
        n = len(pts)
        if n < 3:
            break
        keep = np.empty(n, dtype=np.int64)
        m = kernels.prune(*sight.args, pts, window, keep)
        if m == n:
            break
        pts = pts[keep[:m]]
    return pts


def tighten(sight: Sight, pts: np.ndarray, passes: int = 2) -> np.ndarray:
    """Slide each vertex towards its neighbours' chord, as far as TIGHTEN_STEPS allows with
    both its segments clear (compiled, kernels.py)."""
    pts = np.array(pts, dtype=np.float64)
    kernels.tighten(*sight.args, pts, TIGHTEN_STEPS, passes)
    return pts


def string_pull(sight: Sight, pts: np.ndarray, dense_head: int, dense_tail: int) -> np.ndarray:
    """Shorten a polyline whose first/last stretches are dense grid steps."""
    if len(pts) < 3:
        return pts
    # Measured on the Moving AI rooms: tightening before pruning gives it more vertices to pull
    # onto corners (shorter paths) and leaves prune less to check (faster); one prune pass finds
    # all there is to find, junctions the path can cut included, so each stage runs once.
    pts = pull_ends(sight, pts, dense_head, dense_tail)
    pts = tighten(sight, pts, passes=1)
    return prune(sight, pts, passes=1)

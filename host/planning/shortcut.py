"""Shortening a valid polyline while keeping every segment clear (string pulling).

Every step only ever replaces segments by ones `Sight` has checked, so the result is as valid as
the input.  The work is done in a few vectorised rounds rather than one check per vertex:

- `pull_ends`: start and goal jump to the farthest point they see of the dense stretch that
  retracts them onto the roadmap (and straight to each other when they can), one batch.
- `prune`: check every vertex against the next few in one batch and walk the farthest jumps;
  a few passes for any length.
- `tighten`: slide each vertex towards the chord of its neighbours as far as the segments stay
  clear, which pulls the path onto the obstacle corners it has to go round.
"""

from __future__ import annotations

import numpy as np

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
    """Windowed greedy: one batch checks every vertex against the next `window` ones, then walk
    the farthest visible jumps.  Each pass at least halves what a long straight run costs, so a
    few passes (a few calls) do what one check per vertex would."""
    offsets = np.arange(2, window + 1)
    for _ in range(passes):
        n = len(pts)
        if n < 3:
            break
        i = np.repeat(np.arange(n - 2), offsets.size)
        j = i + np.tile(offsets, n - 2)
        ok = j < n
        i, j = i[ok], j[ok]
        vis = np.zeros((n, offsets.size + 1), dtype=bool)
        vis[:, 0] = True  # the next vertex is always visible: the input is valid
        vis[i, j - i - 1] = sight.visible(pts[i], pts[j])
        # Farthest visible jump from each vertex (visibility needn't be monotone: take the last).
        jump = np.arange(n) + 1 + (offsets.size - np.argmax(vis[:, ::-1], axis=1))
        keep = [0]
        k = 0
        jl = jump.tolist()
        while k < n - 1:
            k = min(jl[k], n - 1)
            keep.append(k)
        if len(keep) == n:
            break
        pts = pts[keep]
    return pts


def tighten(sight: Sight, pts: np.ndarray, passes: int = 2) -> np.ndarray:
    pts = pts.copy()
    k = TIGHTEN_STEPS.size
    for _ in range(passes):
        for parity in (1, 2):
            inner = np.arange(parity, len(pts) - 1, 2)
            if inner.size == 0:
                continue
            prev, cur, nxt = pts[inner - 1], pts[inner], pts[inner + 1]
            chord = nxt - prev
            t = np.einsum("ij,ij->i", cur - prev, chord) / np.maximum(
                np.einsum("ij,ij->i", chord, chord), 1e-12
            )
            foot = prev + np.clip(t, 0.0, 1.0)[:, None] * chord
            cand = cur[:, None, :] + TIGHTEN_STEPS[None, :, None] * (foot - cur)[:, None, :]
            cand = cand.reshape(-1, 2)
            m = cand.shape[0]
            both = sight.visible(
                np.concatenate([np.repeat(prev, k, axis=0), cand]),
                np.concatenate([cand, np.repeat(nxt, k, axis=0)]),
            )
            ok = (both[:m] & both[m:]).reshape(-1, k)
            best = np.argmax(ok, axis=1)  # steps are ordered from the chord back to the vertex
            move = ok[np.arange(inner.size), best]
            pts[inner[move]] = cand.reshape(-1, k, 2)[np.flatnonzero(move), best[move]]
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

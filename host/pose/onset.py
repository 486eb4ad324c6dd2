"""The first second of a sit-up, seen while the person is still moving (sans-I/O, per sample).

Sitting up moves the centre of pressure towards the foot of the bed as the trunk rises; turning
over moves it mostly sideways, and a limb hardly at all.  Each sample is compared with where the
person last lay still (the mean CoP of the latest still second that ended at least `ref_lag_s`
ago: a movement's own first moments never become its reference), in the same body-size-free
units as `features.dv_scaled`: a candidate onset is a footward shift beyond
`footward` that is still growing and that is not mostly sideways.  The tracker arms this only
while the person has lain settled, and decides what a candidate means.

The trunk's first degrees barely move its weight along the bed (the shift grows with
1 - cos(angle)), so the footward shift is small early on; see README "Performance" for what this
costs in latency and false onsets on emulated nights, and the bound no detector on these
features can beat (`scoring.earliest_separable`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class OnsetConfig:
    ref_lag_s: float = 1.0  # the reference second ends at least this long before the sample
    ref_len_s: float = 1.0
    still_energy: float = -5.0  # log10 of the largest cell variance / load^2: lying still
    short_s: float = 0.2  # the sample's CoP: the mean over this long (sensor noise)
    footward: float = 0.035  # shift towards the foot beyond this (dv_scaled units) ...
    rate: float = 0.01  # ... and still growing by this much over rate_s
    rate_s: float = 0.3
    lateral_ratio: float = 1.0  # ... and no further sideways than that
    # The footward shift of a full sit-up (trunk upright over the hips), dv_scaled units: how far
    # along the movement a shift is (tracker._lean).  Measured on generated nights 20-23, never
    # on the nights that are scored (0-7).
    full_footward: float = 0.23
    # The second branch, a move to the edge: for its first 1.5 s or so the trunk's rise and the
    # legs' swing cancel along the bed and across it (README "Performance"), so it is seen late,
    # once the person is near the edge (sideways beyond edge_sideways, a fifth of the bed's
    # width), the trunk up (footward beyond edge_footward) and the feet down (the bed's total load
    # short of the reference's by edge_drop of it, mean over drop_s: the bounce averages out).
    # Measured on generated nights 20-23, never on the scored nights 0-5.
    edge_sideways: float = 0.2
    edge_footward: float = 0.04
    edge_drop: float = 0.06
    drop_s: float = 0.5


@dataclass
class OnsetSamples:
    """Per new sample: is it a candidate, how far footward (dv_scaled units), how far sideways
    (u units, + towards the sleeper's right) against the reference."""

    t: np.ndarray
    candidate: np.ndarray
    footward: np.ndarray
    sideways: np.ndarray
    u_ref: np.ndarray  # the reference's lateral CoP
    growth: np.ndarray  # how much the footward shift grew over the last rate_s
    drop: np.ndarray  # the share of the reference's total load gone, mean over drop_s
    edge: np.ndarray  # the candidate is a move to the edge (the second branch)


class OnsetDetector:
    """Sample by sample (a live board sends one at a time; a block is the same samples in turn),
    with running sums, so a sample costs a few microseconds whatever the block size."""

    def __init__(self, fs: float, config: OnsetConfig | None = None):
        self.cfg = c = config or OnsetConfig()
        self.fs = fs
        self.n_short = max(1, round(c.short_s * fs))
        self.n_lag = max(1, round(c.ref_lag_s * fs))
        self.n_ref = max(2, round(c.ref_len_s * fs))
        self.n_rate = max(1, round(c.rate_s * fs))
        self.n_drop = max(1, round(c.drop_s * fs))
        # Total load over the longer of the reference's and the drop's windows, and their sums.
        self._p: deque[float] = deque(maxlen=max(self.n_ref, self.n_drop))
        self._sp_ref = self._sp_drop = 0.0
        self._n = 0  # samples seen
        self._cells = [(0.0, 0.0, 0.0, 0.0)] * self.n_ref  # the last second of loads, a ring
        self._s1 = [0.0] * 4  # per cell: sum and sum of squares over the ring
        self._s2 = [0.0] * 4
        self._u: deque[float] = deque(maxlen=self.n_ref)
        self._v: deque[float] = deque(maxlen=self.n_ref + self.n_rate + self.n_short)
        self._su = self._sv = 0.0  # sums of the last n_ref u and v
        # Still seconds, too recent yet: (sample, mean u, mean v, mean total load).
        self._pending: deque[tuple[int, float, float, float]] = deque()
        self._ref: tuple[float, float, float] | None = None  # the latest still second old enough

    def feed(self, t: np.ndarray, loads: np.ndarray) -> OnsetSamples:
        t = np.atleast_1d(np.asarray(t, float))
        rows = np.asarray(loads, float).reshape(-1, 4)
        n = len(t)
        cand, edge = np.zeros(n, bool), np.zeros(n, bool)
        foot, side, u_ref, grow, drop = (np.zeros(n) for _ in range(5))
        for k in range(n):
            r = self._step(rows[k])
            if r is not None:
                cand[k], edge[k], foot[k], side[k], u_ref[k], grow[k], drop[k] = r
        return OnsetSamples(t, cand, foot, side, u_ref, grow, drop, edge)

    def _step(self, row: np.ndarray) -> tuple[bool, bool, float, float, float, float, float] | None:
        c = self.cfg
        hl, hr, fl, fr = (float(x) for x in row)
        p = hl + hr + fl + fr
        safe = p if abs(p) > 1e-9 else 1.0
        u, v = ((hr + fr) - (hl + fl)) / (2 * safe), ((hl + hr) - (fl + fr)) / (2 * safe)
        n = self._n
        self._n += 1
        if len(self._u) == self.n_ref:
            self._su -= self._u[0]
            self._sv -= self._v[-self.n_ref]
        self._u.append(u)
        self._v.append(v)
        self._su += u
        self._sv += v
        ps = self._p
        if len(ps) >= self.n_drop:
            self._sp_drop -= ps[-self.n_drop]
        if len(ps) >= self.n_ref:
            self._sp_ref -= ps[-self.n_ref]
        ps.append(p)
        self._sp_ref += p
        self._sp_drop += p
        slot = n % self.n_ref
        for i, (new, gone) in enumerate(zip((hl, hr, fl, fr), self._cells[slot], strict=True)):
            self._s1[i] += new - gone
            self._s2[i] += new * new - gone * gone
        self._cells[slot] = (hl, hr, fl, fr)
        if n + 1 >= self.n_ref:
            # Still: every cell's variance over the last second small against the load.
            k = self.n_ref
            load = abs(sum(self._s1)) / k
            var = max(
                max(s2 / k - (s1 / k) ** 2, 0.0) for s1, s2 in zip(self._s1, self._s2, strict=True)
            )
            if var / max(load, 1e-9) ** 2 < 10.0**c.still_energy:
                k = self.n_ref
                self._pending.append((n, self._su / k, self._sv / k, self._sp_ref / k))
        while self._pending and self._pending[0][0] <= n - self.n_lag:
            self._ref = self._pending.popleft()[1:]
        if self._ref is None or len(self._v) < self.n_rate + self.n_short:
            return None
        u_ref, v_ref, p_ref = self._ref
        scale = max(0.5 - v_ref, 0.05)
        vs = list(self._v)
        v_now = sum(vs[-self.n_short :]) / self.n_short
        v_before = sum(vs[-self.n_rate - self.n_short : -self.n_rate]) / self.n_short
        u_now = sum(list(self._u)[-self.n_short :]) / self.n_short
        footward = (v_ref - v_now) / scale
        growth = (v_before - v_now) / scale
        sideways = u_now - u_ref
        drop = (p_ref - self._sp_drop / min(len(self._p), self.n_drop)) / max(abs(p_ref), 1e-9)
        sit = (
            footward > c.footward and growth > c.rate and abs(sideways) < c.lateral_ratio * footward
        )
        edge = (
            not sit
            and abs(sideways) > c.edge_sideways
            and footward > c.edge_footward
            and drop > c.edge_drop
        )
        return sit or edge, edge, footward, sideways, u_ref, growth, drop

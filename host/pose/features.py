"""Window features of four leg loads: load, centre of pressure, their spread and motion, energy.

The centre of pressure comes straight from the statics of a rigid frame on four legs:
u = x/W = (right - left) / 2P and v = y/L = (head - foot) / 2P, so no bed dimensions are needed.
Pose is a property of the person relative to themselves, so the "relative" set measures load and
CoP against the person's own lying baseline, and scales the along-bed shift by the distance from
the head end to that baseline (a person's lying CoP sits a fixed fraction of their height from the
pillow, so this turns a shift into a fraction of body size: tall and short people sit up alike).

"relative-v2" (the default) keeps only features that mean the same for any person in any unit:
- load and every energy are divided by the person's own lying load, so kg, counts or grams give
  the same numbers and a heavy and a light person breathe alike;
- the sideways shift is unsigned (`abs_du`): either edge, either knee, either side is one pose, and
  a signed shift would make every such class two-humped, which a Gaussian cannot fit;
- the along-bed shift is only `dv_scaled` (the raw `dv` grows with height, so beside `dv_scaled` it
  told naive Bayes the same thing twice, once wrongly for short and tall people);
- `abs_u` stays beside it: sitting on the edge puts the CoP near an edge of the bed wherever the
  person lay before, while a night's turn-overs carry the lying baseline across the bed (without
  it, lying on one's side near an edge looked like sitting on it and raised false `sat_up`s);
- one movement energy (mean over the cells) instead of four per-cell energies: the four rise and
  fall together, and naive Bayes counted that one fact four times.

"relative-v3" (the default) is relative-v2 plus the signed sideways shift `du`
(towards the sleeper's right, as a fraction of the bed's width, against their own lying
baseline): which side a person lies or sits up on is what decides which bedside the nightstand
goes to, and lying on the left and on the right look alike once the shift is unsigned.  `abs_du`
stays beside it, so a class that comes in both signs (the edge of either side) is still one hump.
Like every relative feature it is unit-free and needs no bed dimension.

"naive-cop-v1" is the yardstick, not a model to deploy: the window's mean centre of pressure and
its spread, absolute, as the plainest classifier would take them (see `evaluate.loso`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EMPTY_KG = 2.0  # no baseline (absolute sets, kg only): below this the CoP is undefined
EMPTY_SHARE = 0.05  # with a baseline: below this share of the person's lying load, likewise

# Spread, velocity, movement and breathing energy, shared by relative-v1 and absolute-v1 (order
# matters: saved models list their features by position).
_SHAPE = (
    "abs_u",
    "spread_u",
    "spread_v",
    "vel_u",
    "vel_v",
    "energy_head_left",
    "energy_head_right",
    "energy_foot_left",
    "energy_foot_right",
    "lf_energy",
)
FEATURE_SETS: dict[str, tuple[str, ...]] = {
    "relative-v1": (
        "load_ratio",
        "du",
        "dv",
        "dv_scaled",
        *_SHAPE,
    ),
    # Unit-free and body-size-free (see the module docstring for why each one).
    "relative-v2": (
        "load_ratio",
        "abs_du",
        "abs_u",
        "dv_scaled",
        "spread_u",
        "spread_v",
        "vel_u",
        "vel_v",
        "energy",
        "lf_energy",
    ),
    # The default: relative-v2 and the signed sideways shift (which side).
    "relative-v3": (
        "load_ratio",
        "du",
        "abs_du",
        "abs_u",
        "dv_scaled",
        "spread_u",
        "spread_v",
        "vel_u",
        "vel_v",
        "energy",
        "lf_energy",
    ),
    # The CoP part of relative-v3 only: what a pressure mat and a bed on load cells see alike
    # (a mat's total reading changes with posture and contact; load cells weigh the person).
    "relative-cop-v1": ("du", "abs_du", "abs_u", "dv_scaled"),
    # The naive baseline every score is printed beside: windowed CoP mean and spread.
    "naive-cop-v1": ("u", "v", "spread_u", "spread_v"),
    # Without a baseline (data with no lying segment to enrol from): absolute CoP and load.
    "absolute-v1": (
        "total",
        "u",
        "v",
        *_SHAPE,
    ),
}
DEFAULT_FEATURE_SET = "relative-v3"
NAIVE_FEATURE_SET = "naive-cop-v1"


@dataclass(frozen=True)
class Baseline:
    """The person lying still: their load and centre of pressure (bed-normalised)."""

    load: float
    u: float
    v: float

    @classmethod
    def from_loads(cls, loads: np.ndarray) -> Baseline:
        p, u, v = cop(loads.reshape(-1, 4).mean(axis=0))
        return cls(float(p), float(u), float(v))


def cop(loads: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Total load and CoP (u across, v along; -0.5..0.5) of loads (..., 4)."""
    hl, hr, fl, fr = (loads[..., i] for i in range(4))
    p = hl + hr + fl + fr
    safe = np.where(np.abs(p) > 1e-9, p, 1.0)
    return p, ((hr + fr) - (hl + fl)) / (2 * safe), ((hl + hr) - (fl + fr)) / (2 * safe)


def _log_energy(x: np.ndarray) -> np.ndarray:
    return np.log10(x + 1e-10)


def compute(
    windows: np.ndarray, fs: float, baseline: Baseline | None, feature_set: str
) -> np.ndarray:
    """Features (nw, nf) of windows (nw, ns, 4) sampled at fs, in FEATURE_SETS order."""
    names = FEATURE_SETS[feature_set]
    w = np.asarray(windows, dtype=float)
    nw, ns = w.shape[:2]
    if baseline is None and feature_set.startswith("relative"):
        raise ValueError(f"feature set {feature_set} needs the person's lying baseline")
    ref_load = baseline.load if baseline is not None else None
    p, u, v = cop(w.mean(axis=1))
    # Relative to the person's own load, so the threshold means the same in kg, counts or grams.
    empty_at = EMPTY_SHARE * ref_load if ref_load else EMPTY_KG
    empty = p < empty_at
    bu = baseline.u if baseline is not None else 0.0
    bv = baseline.v if baseline is not None else 0.0
    u = np.where(empty, bu, u)
    v = np.where(empty, bv, v)

    ps, us, vs = cop(w)
    occupied = ps >= empty_at
    us = np.where(occupied, us, u[:, None])
    vs = np.where(occupied, vs, v[:, None])
    third = max(1, ns // 3)
    span = (ns - third) / fs
    scale = np.full(nw, ref_load) if ref_load else np.maximum(p, EMPTY_KG)

    f: dict[str, np.ndarray] = {
        "total": p,
        "u": u,
        "v": v,
        "abs_u": np.abs(u),
        "spread_u": us.std(axis=1),
        "spread_v": vs.std(axis=1),
        "vel_u": np.abs(us[:, -third:].mean(1) - us[:, :third].mean(1)) / span,
        "vel_v": (vs[:, -third:].mean(1) - vs[:, :third].mean(1)) / span,
    }
    cell_var = w.var(axis=1) / (scale[:, None] ** 2)
    for i, name in enumerate(("head_left", "head_right", "foot_left", "foot_right")):
        f[f"energy_{name}"] = _log_energy(cell_var[:, i])
    f["energy"] = _log_energy(cell_var.mean(axis=1))
    f["lf_energy"] = _log_energy(_low_freq_var(vs, fs))
    if baseline is not None:
        f["load_ratio"] = p / baseline.load
        f["du"] = u - bu
        f["abs_du"] = np.abs(u - bu)
        f["dv"] = v - bv
        f["dv_scaled"] = (v - bv) / max(0.5 - bv, 0.05)
    return np.stack([f[n] for n in names], axis=1)


def _low_freq_var(vs: np.ndarray, fs: float) -> np.ndarray:
    """Variance of the CoP after a 1 s moving average and a linear detrend: breathing and sway.

    The moving average removes sensor noise (and HX711 quantisation) above ~1 Hz; the detrend
    removes the slow drift and the ramp of a movement, leaving the 0.2-0.3 Hz breathing band.
    """
    ns = vs.shape[1]
    k = int(min(max(1, round(fs)), ns))
    c = np.cumsum(np.pad(vs, ((0, 0), (1, 0))), axis=1)
    sm = (c[:, k:] - c[:, :-k]) / k
    m = sm.shape[1]
    if m < 3:
        return np.zeros(len(vs))
    x = np.arange(m) - (m - 1) / 2
    slope = (sm * x).sum(1) / (x * x).sum()
    resid = sm - sm.mean(1, keepdims=True) - slope[:, None] * x
    return resid.var(axis=1)

"""Matching detected events to ground truth: latency, misses, false alarms."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class EventScore:
    latencies: np.ndarray  # s, detection - truth, one per detected true event
    missed: int
    false_alarms: int
    n_true: int
    matched: np.ndarray | None = None  # per true event: index of its detection, -1 if missed

    @property
    def median(self) -> float:
        return float(np.median(self.latencies)) if len(self.latencies) else float("nan")

    @property
    def p95(self) -> float:
        return float(np.percentile(self.latencies, 95)) if len(self.latencies) else float("nan")


def match(
    detected: np.ndarray,
    truth: np.ndarray,
    onsets: np.ndarray,
    after_s: float = 5.0,
    from_onset: bool = False,
) -> EventScore:
    """A true event is found by the first detection from its movement's onset to after_s past
    its end; every detection that finds nothing is a false alarm.  Latency is measured from the
    end of the movement, or with from_onset from its start (for `sitting_up_started`).

    `detected` must be in time order; `matched` indexes into it."""
    detected = np.asarray(detected, float)
    if np.any(np.diff(detected) < 0):
        raise ValueError("detections must be in time order")
    used = np.zeros(len(detected), bool)
    lat = []
    matched = np.full(len(truth), -1)
    for k, (t, t0) in enumerate(zip(truth, onsets, strict=True)):
        hit = np.nonzero(~used & (detected >= t0) & (detected <= t + after_s))[0]
        if len(hit):
            used[hit[0]] = True
            matched[k] = hit[0]
            lat.append(detected[hit[0]] - (t0 if from_onset else t))
    missed = int((matched < 0).sum())
    return EventScore(np.array(lat), missed, int((~used).sum()), len(truth), matched)


def earliest_separable(
    positives: list[tuple[np.ndarray, np.ndarray]],
    negatives: np.ndarray,
    larger: tuple[bool, ...],
    episode: np.ndarray | None = None,
    allowed: int = 0,
) -> np.ndarray:
    """A lower bound on the latency of any detector that is monotone in its features.

    positives: per true event, (time since its onset (m,), features (m, d)) over the movement;
    negatives: features (n, d) of every sample where a detection would be false;
    larger[j]: a larger value of feature j is more like the event (False: smaller is);
    episode: per negative sample, which false detection it would be (samples of one movement
    share one; default: every sample its own); allowed: how many false detections are allowed.

    A negative sample at least as event-like as a positive one in every feature fires any such
    detector that the positive one fires.  So a detector with at most `allowed` false detections
    cannot fire before the first sample that fewer than `allowed` + 1 episodes of negatives
    cover: that time, per event (inf when there is none), is returned.  It holds for every
    threshold, whatever the tuning (a detector on other features is not bound by it).
    """
    sign = np.where(np.asarray(larger), 1.0, -1.0)
    neg = np.asarray(negatives, float) * sign
    ep = np.arange(len(neg)) if episode is None else np.asarray(episode)
    order = np.argsort(-neg[:, 0], kind="stable")
    neg, ep = neg[order], ep[order]
    out = np.full(len(positives), np.inf)
    for k, (tau, X) in enumerate(positives):
        P = np.asarray(X, float) * sign
        for i in range(len(tau)):
            p = P[i]
            n = np.searchsorted(-neg[:, 0], -p[0], side="right")  # negatives with f0 >= p0
            cover = np.all(neg[:n, 1:] >= p[1:], axis=1)
            if len(np.unique(ep[:n][cover])) <= allowed:
                out[k] = float(tau[i])
                break
    return out

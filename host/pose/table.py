"""From subjects' samples to a feature table: windows, per-subject baselines, features.

The enrolment protocol: a relative feature set measures each person against their own
lying baseline, and that baseline is taken the way a caregiver would enrol a person: the first
`enrol_s` seconds of their first `baseline_label` segment.  Every window that shares a sample with
those seconds is left out of the table, so no score is ever taken on data the baseline saw.  The
naive baseline's features are computed on exactly the same windows (`FeatureTable.naive`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from host.pose import features as F
from host.pose.dataset import DataError, SubjectData
from host.pose.windows import make_windows, segments


@dataclass(frozen=True)
class TableSpec:
    window_s: float = 2.0
    hop_s: float = 1.0
    feature_set: str = F.DEFAULT_FEATURE_SET
    baseline_label: str = "lying"
    enrol_s: float = 30.0  # the baseline: the first this-many seconds of the first lying segment
    exclude: tuple[str, ...] = ()


@dataclass
class FeatureTable:
    X: np.ndarray
    y: np.ndarray
    subject: np.ndarray
    t_end: np.ndarray
    names: tuple[str, ...]
    naive: np.ndarray | None = None  # naive-cop-v1 features of the same windows

    def rows(self, keep: np.ndarray) -> FeatureTable:
        return FeatureTable(
            self.X[keep],
            self.y[keep],
            self.subject[keep],
            self.t_end[keep],
            self.names,
            None if self.naive is None else self.naive[keep],
        )


@dataclass(frozen=True)
class Enrolment:
    baseline: F.Baseline
    t0: float  # s, first and last sample the baseline was taken from
    t1: float


def enrol(s: SubjectData, spec: TableSpec) -> Enrolment:
    """The person's lying baseline, as a caregiver would enrol it: lie still for enrol_s seconds.

    Taken from the start of the subject's first baseline-label segment only; `build` leaves out
    every window that overlaps it.
    """
    for a, b in segments(s):
        if s.labels[a] == spec.baseline_label:
            stop = max(min(int(np.searchsorted(s.t, s.t[a] + spec.enrol_s, side="left")), b), a + 1)
            base = F.Baseline.from_loads(s.loads[a:stop])
            if not base.load > 0:
                # Every relative feature is a ratio to this load: zero or negative means untared
                # or sign-flipped data, and would turn every feature into nonsense.
                raise DataError(
                    f"subject {s.subject!r} (from row {s.first_row}): the loads sum to "
                    f"{base.load:.4g} while {spec.baseline_label!r}; they must be tared so the "
                    f"empty bed reads 0 and a person adds a positive load"
                )
            return Enrolment(base, float(s.t[a]), float(s.t[stop - 1]))
    labels = sorted(set(s.labels.tolist()))
    raise DataError(
        f"subject {s.subject!r} (from row {s.first_row}) has no {spec.baseline_label!r} segment "
        f"to take the lying baseline from (labels: {', '.join(labels)}); name the lying label "
        f"with --baseline-label or use --features absolute-v1"
    )


def enrol_baseline(s: SubjectData, spec: TableSpec) -> F.Baseline:
    return enrol(s, spec).baseline


def build(
    subjects: list[SubjectData], spec: TableSpec, baselines: dict[str, F.Baseline] | None = None
) -> FeatureTable:
    """baselines: known ones (a room config's), used instead of enrolling from the data."""
    names = F.FEATURE_SETS[spec.feature_set]
    Xs, Ns, ys, gs, ts = [], [], [], [], []
    for s in subjects:
        w = make_windows(s, spec.window_s, spec.hop_s, spec.exclude)
        if not len(w.labels):
            continue
        base = None
        keep = np.ones(len(w.labels), bool)
        if spec.feature_set.startswith("relative"):
            base = (baselines or {}).get(s.subject)
            if base is None:
                e = enrol(s, spec)
                base = e.baseline
                t_start = w.t_end - (w.data.shape[1] - 1) / w.fs
                keep = ~((t_start <= e.t1 + 1e-9) & (w.t_end >= e.t0 - 1e-9))
        if not keep.any():
            continue
        with np.errstate(over="ignore", invalid="ignore"):  # checked just below
            X = F.compute(w.data[keep], w.fs, base, spec.feature_set)
        bad = ~np.isfinite(X).all(axis=1)
        if bad.any():
            t = float(w.t_end[keep][np.argmax(bad)])
            raise DataError(
                f"subject {s.subject!r}: the features of the window ending at t={t:g} s are not "
                f"finite; the loads there are far outside any real load (check the data's units)"
            )
        Xs.append(X)
        Ns.append(F.compute(w.data[keep], w.fs, None, F.NAIVE_FEATURE_SET))
        ys.append(w.labels[keep])
        gs.append(np.full(int(keep.sum()), s.subject, dtype=object))
        ts.append(w.t_end[keep])
    if not Xs:
        raise DataError(f"no complete {spec.window_s:g} s window in the data outside the enrolment")
    return FeatureTable(
        np.concatenate(Xs),
        np.concatenate(ys),
        np.concatenate(gs),
        np.concatenate(ts),
        names,
        np.concatenate(Ns),
    )

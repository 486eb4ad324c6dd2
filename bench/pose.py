"""Bed pose benchmark: accuracy and speed, every figure beside baselines measured in this run.

- Scores: LOSO balanced accuracy on 8 emulated people (mission classes and five poses) and on the
  real PMD pressure maps (supine / left / right, flat / raised), each beside the naive baseline
  (Gaussian naive Bayes on the windows' CoP mean and spread, same windows and folds).
- Throughput over the same windows: the features and classifier against a plain numpy mean over
  each window (the least any classifier must do) and against the naive baseline's own features
  and classifier, so a slow machine shifts all of them.
- Per live sample (one at a time, as the board delivers them): the tracker against a ring buffer
  and mean, and against the naive baseline run live (ring buffer, CoP mean and spread, naive
  Bayes every hop).

Counts become kg through the host's own two-point calibration from the installer's capture that
comes with each emulated recording, never through the emulator's true cell gains.
Run: `python -m bench.pose`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from host.pose import MISSION_CLASS, POSES, evaluate, scoring, table
from host.pose import features as F
from host.pose import model as M
from host.pose import pressure_map as PM
from host.pose.bayes import GaussianNB
from host.pose.calibration import Calibration
from host.pose.dataset import SubjectData
from host.pose.onset import OnsetDetector
from host.pose.tracker import BedTracker
from sim_devices.bed.night import Night, generate_night
from sim_devices.bed.recordings import generate

REPS = 5
ROOT = Path(__file__).resolve().parents[1]
PMD = ROOT / "tests" / "data" / "pmd-exp2"
RESULTS = ROOT / "out" / "bench.json"


def best(fn, reps: int = REPS) -> float:
    t = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        t = min(t, time.perf_counter() - t0)
    return t


def calibrated_kg(r) -> np.ndarray:
    ins = r.installer
    return Calibration.two_point(ins.empty, ins.loaded, ins.known_kg).to_kg(r.counts, r.t)


def subjects(recs) -> list[SubjectData]:
    return [SubjectData(r.subject, r.t, r.sample_labels(), calibrated_kg(r), 0) for r in recs]


def five_pose(r: dict) -> float:
    m = np.array(r["confusion"])
    return float(np.mean([m[i, i] / m[i].sum() for i in (r["classes"].index(c) for c in POSES)]))


def scores() -> dict:
    out: dict = {}
    spec = table.TableSpec(window_s=2.0, hop_s=1.0, exclude=("transition",))
    tab = table.build(subjects(generate(8, seed=2024)), spec)
    print("pose LOSO balanced accuracy (naive baseline: Gaussian NB on CoP mean + spread)")
    for kind in ("bayes", "fuzzy"):
        r = evaluate.loso(tab, spec, kind)
        g = evaluate.regrouped(r, tab.y, MISSION_CLASS)
        print(
            f"  8 emulated people, mission classes, {kind:<5} {g['balanced_accuracy']:.4f}"
            f"   naive {g['naive']['balanced_accuracy']:.4f}"
        )
        print(
            f"  8 emulated people, five poses,      {kind:<5} {five_pose(r):.4f}"
            f"   naive {five_pose({**r, 'confusion': r['naive']['confusion']}):.4f}"
        )
        out[f"emulated8_mission_{kind}"] = g["balanced_accuracy"]
        out[f"emulated8_five_{kind}"] = five_pose(r)
        out["emulated8_mission_naive"] = g["naive"]["balanced_accuracy"]
        out["emulated8_five_naive"] = five_pose({**r, "confusion": r["naive"]["confusion"]})
    maps = [m for m in PM.load_pmd(PMD) if m.subject != "S8"]  # S8 copies S4
    for task, label_of in (("supine/left/right", PM.lying_side), ("flat/raised", PM.head_raised)):
        labels = {m.code: label_of(m.code) for m in maps if label_of(m.code)}
        ps = table.TableSpec(window_s=2.0, hop_s=1.0, baseline_label=labels["B1"], enrol_s=5.0)
        pt = table.build(PM.as_subjects(maps, labels), ps)
        r = evaluate.loso(pt, ps, "bayes", group_of=lambda s: s.split("-")[0])
        print(
            f"  PMD exp. ii, 7 people, {task:<18} bayes {r['balanced_accuracy']:.4f}"
            f"   naive {r['naive']['balanced_accuracy']:.4f}"
        )
        key = "pmd_side" if label_of is PM.lying_side else "pmd_raised"
        out[f"{key}_bayes"] = r["balanced_accuracy"]
        out[f"{key}_naive"] = r["naive"]["balanced_accuracy"]
    out["pmd_side_ceiling"] = PM.side_ceiling(maps)
    fam = pmd_side_families(maps)
    out["pmd_side_families"] = fam
    print(
        "  PMD supine/left/right, other classifiers on the CoP of each map against B1 (u, v, "
        "du, dv; LOSO by person, B1 not scored): "
        + ", ".join(f"{k} {v:.3f}" for k, v in fam.items())
    )
    print(
        f"  PMD supine/left/right ceiling: lateral CoP from each session's own supine median, "
        f"thresholds fit on the scored maps (a cheat, an upper bound) {out['pmd_side_ceiling']:.4f}"
    )
    return out


DRAW_SPEC = table.TableSpec(window_s=2.0, hop_s=1.0, exclude=("transition",))
DRAWS = tuple(range(10))  # fixed before measuring; tests/test_pose_accuracy.py holds them


def draws(seeds, n: int = 8, kinds=("bayes", "fuzzy")) -> dict[str, np.ndarray]:
    """Per independent draw of n people: mission-class and five-pose LOSO balanced accuracy per
    classifier, and the naive baseline's mission-class score on the same windows."""
    out: dict[str, list[float]] = {}
    for seed in seeds:
        tab = table.build(subjects(generate(n, seed=seed)), DRAW_SPEC)
        for k in kinds:
            r = evaluate.loso(tab, DRAW_SPEC, k)
            g = evaluate.regrouped(r, tab.y, MISSION_CLASS)
            out.setdefault(f"{k} mission", []).append(g["balanced_accuracy"])
            out.setdefault(f"{k} five poses", []).append(five_pose(r))
            if k == kinds[0]:
                out.setdefault("naive mission", []).append(g["naive"]["balanced_accuracy"])
    return {k: np.array(v) for k, v in out.items()}


def draws_section() -> dict:
    got = draws(DRAWS)
    print(f"pose LOSO over draws {DRAWS[0]}-{DRAWS[-1]} of 8 emulated people (balanced accuracy)")
    out = {}
    for k, v in got.items():
        print(f"  {k:<17} median {np.median(v):.4f}  worst {v.min():.4f}")
        out[k] = {"median": float(np.median(v)), "worst": float(v.min())}
    return out


def pmd_side_families(maps: list) -> dict[str, float]:
    """Is it the classifier?  Six families (scikit-learn, classes weighted equally) on what the
    four corner loads give of each static map: its CoP, and its CoP against the session's B1."""
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.linear_model import LogisticRegression
    from sklearn.metrics import balanced_accuracy_score
    from sklearn.naive_bayes import GaussianNB as SkNB
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.svm import SVC

    b1 = {(m.subject, m.mat): F.Baseline.from_loads(m.loads) for m in maps if m.code == "B1"}
    rows = [m for m in maps if PM.lying_side(m.code) and m.code != "B1"]
    y = np.array([PM.lying_side(m.code) for m in rows])
    person = np.array([m.subject for m in rows])
    X = []
    for m in rows:
        _, u, v = F.cop(m.loads)
        b = b1[(m.subject, m.mat)]
        X.append((u, v, u - b.u, v - b.v))
    X = np.array(X, float)
    third = [1 / 3] * 3
    families = {
        "naive Bayes": lambda: SkNB(priors=third),
        "LDA": lambda: LinearDiscriminantAnalysis(priors=third),
        "logistic": lambda: LogisticRegression(class_weight="balanced", C=10.0),
        "SVM (RBF)": lambda: SVC(class_weight="balanced"),
        "15-NN": lambda: KNeighborsClassifier(15),
        "random forest": lambda: RandomForestClassifier(
            200, min_samples_leaf=5, class_weight="balanced", random_state=0
        ),
    }
    out = {}
    for name, make in families.items():
        pred = np.empty(len(y), dtype=object)
        for p in sorted(set(person.tolist())):
            test = person == p
            pred[test] = make().fit(X[~test], y[~test]).predict(X[test])
        out[name] = float(balanced_accuracy_score(y, pred.astype(str)))
    return out


SETTLE_S = 5.0  # after a lie-down, the tracker arms the onset detector only once settled
AFTER_S = 5.0  # a detection up to this long after a sit-up's end still counts as finding it
BOUND_NIGHTS = tuple(range(6))  # the 48 h of tests/test_pose_events.py's sweeps
REFRACTORY_S = 10.0  # the tracker's onset refractory: closer samples are one false onset


def onset_features(night: Night) -> tuple[list, np.ndarray, np.ndarray, list]:
    """The onset detector's own features (footward shift, its growth, |sideways|) on a night.

    Returns per sit-up (time since its onset, features) over the movement; the features of every
    sample where a detection would be false (lying settled, outside every sit-up) and which
    false onset each would be (samples closer than the refractory are one); and per sit-up (true
    side, sideways shift 1 s after its onset)."""
    r = night.recording
    o = OnsetDetector(r.fs).feed(r.t, calibrated_kg(r))
    X = np.c_[o.footward, o.growth, np.abs(o.sideways)]
    lays = sorted(e.t for e in night.truth if e.name == "lay_down")
    armed = r.t > (lays[0] + SETTLE_S if lays else np.inf)
    inside = np.zeros(len(r.t), bool)
    pos, sides = [], []
    for e in night.truth:
        if e.name != "sat_up":
            continue
        back = [t for t in lays if t > e.t]
        armed &= ~((r.t >= e.onset) & (r.t < (back[0] + SETTLE_S if back else np.inf)))
        k = (r.t >= e.onset) & (r.t <= e.t + AFTER_S)
        inside |= k
        pos.append((r.t[k] - e.onset, X[k]))
        sides.append((e.side, float(o.sideways[np.searchsorted(r.t, e.onset + 1.0)])))
    neg = armed & ~inside & (X[:, 0] > 0)  # the detector only ever fires footward
    t = r.t[neg]
    episode = np.cumsum(np.r_[True, np.diff(t) > REFRACTORY_S])
    return pos, X[neg], episode, sides


FIRST_TAUS = (0.4, 1.0, 1.5)  # s after a movement begins


def first_seconds(night: Night) -> dict:
    """What each kind of movement does to the four loads in its first 1.5 s ("is there
    an earlier sign of a sit-up"): per kind and time since the movement began, the 95th
    percentile of the total load's change (mean over 0.3 s, share of the load before), of the
    largest cell's rate of change (share of the load per second), and the median footward
    (along the bed, + towards the foot) and |sideways| CoP shift (u, v units)."""
    r = night.recording
    kg = calibrated_kg(r)
    p = kg.sum(axis=1)
    u = ((kg[:, 1] + kg[:, 3]) - (kg[:, 0] + kg[:, 2])) / (2 * p)
    v = ((kg[:, 0] + kg[:, 1]) - (kg[:, 2] + kg[:, 3])) / (2 * p)
    rate = np.r_[np.zeros((1, 4)), np.diff(kg, axis=0)] * r.fs
    out: dict = {}
    for kind in ("limb", "turn", "sit_up", "to_edge"):
        rows = []
        for t0, _t1, k in r.moves:
            i0 = int(np.searchsorted(r.t, t0))
            if k != kind or i0 < 20 or i0 + 20 > len(p):
                continue
            pre = slice(i0 - 15, i0 - 2)
            w, u0, v0 = p[pre].mean(), u[pre].mean(), v[pre].mean()
            row = []
            for tau in FIRST_TAUS:
                j = i0 + round(tau * r.fs)
                k3 = slice(j - 1, j + 2)
                row.append(
                    (
                        abs(p[k3].mean() - w) / w,
                        np.abs(rate[i0 : j + 1]).max() / w,
                        v0 - v[k3].mean(),
                        abs(u[k3].mean() - u0),
                    )
                )
            rows.append(row)
        a = np.array(rows)
        out[kind] = {
            "n": len(rows),
            "load_p95": np.percentile(a[:, :, 0], 95, axis=0).round(4).tolist(),
            "cell_rate_p95": np.percentile(a[:, :, 1], 95, axis=0).round(4).tolist(),
            "footward_median": np.median(a[:, :, 2], axis=0).round(4).tolist(),
            "sideways_median": np.median(a[:, :, 3], axis=0).round(4).tolist(),
        }
    return out


def onset_bound(seeds: tuple[int, ...], hours: float = 8.0, per_night: int = 1) -> dict:
    """How soon after its onset any detector monotone in the onset detector's features could see
    each sit-up with at most `per_night` false onsets a night (`scoring.earliest_separable`)."""
    pos, neg, eps, sides = [], [], [], []
    for seed in seeds:
        p, n, e, s = onset_features(generate_night(seed, hours=hours))
        pos += p
        neg.append(n)
        eps.append(e + 10**6 * seed)
        sides += s
    allowed = per_night * len(seeds)
    lat = scoring.earliest_separable(
        pos, np.concatenate(neg), (True, True, False), np.concatenate(eps), allowed
    )
    right = [(sw > 0) == (side == "right") for side, sw in sides]
    return {
        "n": len(lat),
        "allowed_false": allowed,
        "median_s": float(np.median(lat)),
        "p95_s": float(np.percentile(lat, 95)),
        "side_right_at_1s": float(np.mean(right)),
    }


def onsets_on_night(seed: int = 0) -> dict:
    """The tracker (shipped windowing, a model trained on other people) on one 8 h night:
    `sitting_up_started` from each movement's onset, and `sat_up` from its end."""
    night = generate_night(seed, hours=8.0)
    r = night.recording
    kg = calibrated_kg(r)
    spec = table.TableSpec(window_s=1.0, hop_s=0.5, exclude=("transition",))
    mdl = M.fit(table.build(subjects(generate(8, seed=11)), spec), spec, "bayes")
    tr = BedTracker(mdl, r.fs)
    b = round(10.0 * r.fs)
    events = [e for i in range(0, len(r.t), b) for e in tr.feed(r.t[i : i + b], kg[i : i + b])]
    ups = [e for e in night.truth if e.name == "sat_up"]
    t, t0 = np.array([e.t for e in ups]), np.array([e.onset for e in ups])
    found = [e for e in events if e.name == "sitting_up_started"]
    s = scoring.match([e.t for e in found], t, t0, from_onset=True)
    right = [found[j].side == u.side for j, u in zip(s.matched, ups, strict=True) if j >= 0]
    sat = scoring.match([e.t for e in events if e.name == "sat_up"], t, t0)
    return {
        "n": s.n_true,
        "missed": s.missed,
        "false": s.false_alarms,
        "median_s": s.median,
        "p95_s": s.p95,
        "side_right": float(np.mean(right)) if right else float("nan"),
        "sat_up_median_s": sat.median,
        "sat_up_p95_s": sat.p95,
        "sat_up_false": sat.false_alarms,
    }


def events_section() -> dict:
    got = onsets_on_night(0)
    bound = onset_bound(BOUND_NIGHTS)
    print("sit-up onset on generated night 0 (8 h, restless; a model trained on other people)")
    print(
        f"  sitting_up_started: {got['n'] - got['missed']} of {got['n']} seen, {got['false']} "
        f"false, from the onset median {got['median_s']:.2f} s p95 {got['p95_s']:.2f} s, side "
        f"right {got['side_right']:.3f}"
    )
    print(
        f"  bound over nights {BOUND_NIGHTS[0]}-{BOUND_NIGHTS[-1]} ({bound['n']} sit-ups, "
        f"{8 * len(BOUND_NIGHTS)} h) for any detector monotone in footward shift, its growth and "
        f"|sideways| with at most {bound['allowed_false']} false onsets (1 per 8 h): median "
        f"{bound['median_s']:.2f} s p95 {bound['p95_s']:.2f} s"
    )
    print(
        f"  on those nights the sideways shift 1 s after the onset points to the side sat up on "
        f"in {bound['side_right_at_1s']:.3f} of sit-ups"
    )
    print(
        f"  sat_up: from the end median {got['sat_up_median_s']:.2f} s p95 "
        f"{got['sat_up_p95_s']:.2f} s, {got['sat_up_false']} false"
    )
    first = first_seconds(generate_night(0, hours=8.0))
    taus = "/".join(f"{x:g}" for x in FIRST_TAUS)
    print(f"  the first seconds of each movement on night 0, at {taus} s after it begins:")
    for kind, f in first.items():
        print(
            f"    {kind:8s} (n={f['n']:3d}) total load change p95 "
            f"{'/'.join(f'{x:.3f}' for x in f['load_p95'])}, largest cell rate p95 "
            f"{'/'.join(f'{x:.2f}' for x in f['cell_rate_p95'])} /s, footward median "
            f"{'/'.join(f'{x:.3f}' for x in f['footward_median'])}, |sideways| median "
            f"{'/'.join(f'{x:.3f}' for x in f['sideways_median'])}"
        )
    return {"night0": got, "bound": bound, "first_seconds": first}


def save(figures: dict, path: Path = RESULTS) -> None:
    """This section's figures under "pose" in the bench's JSON, beside other sections' figures."""
    try:
        allf = json.loads(path.read_text())
    except (OSError, ValueError):
        allf = {}
    allf["pose"] = figures
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(allf, indent=1, sort_keys=True) + "\n")


def main() -> None:
    figures = {"scores": scores(), "draws": draws_section(), "events": events_section()}
    figures["speed"] = speeds()
    save(figures)
    report(figures)
    print(f"  (figures written to {RESULTS.relative_to(RESULTS.parents[1])} under 'pose')")


def report(figures: dict) -> None:
    """The figures to bench/results.json, each with the same-run baselines it is read against:
    scores beside the naive baseline, onset latencies beside the bound any detector has on the
    same nights, speeds beside the plain numpy and naive runs."""
    from bench import results

    sc, dr, ev, sp = figures["scores"], figures["draws"], figures["events"], figures["speed"]
    for what in ("mission", "five"):
        base = {"naive": sc[f"emulated8_{what}_naive"]}
        for kind in ("bayes", "fuzzy", "naive"):
            results.figure(f"pose.emulated8_{what}_{kind}", sc[f"emulated8_{what}_{kind}"], "",
                           base, f"LOSO balanced accuracy, 8 people, {what}, {kind}")  # fmt: skip
    for task in ("side", "raised"):
        base = {"naive": sc[f"pmd_{task}_naive"]}
        for kind in ("bayes", "naive"):
            results.figure(f"pose.pmd_{task}_{kind}", sc[f"pmd_{task}_{kind}"], "", base)
    side = {"naive": sc["pmd_side_naive"], "bayes": sc["pmd_side_bayes"]}
    fam = sc["pmd_side_families"].values()
    results.figure("pose.pmd_side_ceiling", sc["pmd_side_ceiling"], "", side)
    results.figure("pose.pmd_side_families_min", min(fam), "", side, "six other families")
    results.figure("pose.pmd_side_families_max", max(fam), "", side, "six other families")
    naive = {"naive_mission_median": dr["naive mission"]["median"]}
    for name, got in dr.items():
        for stat in ("median", "worst"):
            results.figure(f"pose.draws_{results.slug(name)}_{stat}", got[stat], "", naive,
                           f"draws {DRAWS[0]}-{DRAWS[-1]}: {name}, {stat}")  # fmt: skip
    n0, b = ev["night0"], ev["bound"]
    bound = {"bound_median_s": b["median_s"], "bound_p95_s": b["p95_s"]}
    for k in ("n", "missed", "false", "median_s", "p95_s", "side_right", "sat_up_median_s",
              "sat_up_p95_s", "sat_up_false"):  # fmt: skip
        unit = "s" if k.endswith("_s") else ""
        if n0[k] == n0[k]:  # NaN: nothing to take a median of (no sit-up seen)
            results.figure(f"pose.night0_{k}", n0[k], unit, bound, "generated night 0, 8 h")
    results.figure("pose.night0_seen", n0["n"] - n0["missed"], "", bound)
    if n0["side_right"] == n0["side_right"]:
        right = round(n0["side_right"] * (n0["n"] - n0["missed"]))
        results.figure(
            "pose.night0_side_right_n", right, "", bound, "sit-ups seen on the right side"
        )
    for k in ("n", "allowed_false", "median_s", "p95_s", "side_right_at_1s"):
        unit = "s" if k.endswith("_s") else ""
        results.figure(
            f"pose.bound_{k}",
            b[k],
            unit,
            bound,
            f"any monotone detector, nights {BOUND_NIGHTS[0]}-{BOUND_NIGHTS[-1]}",
        )
    first = ev["first_seconds"]
    fb = {"limb_load_p95_pct": 100 * first["limb"]["load_p95"][0]}
    for kind in ("sit_up", "limb", "turn"):  # 0.4 s (FIRST_TAUS[0]) after the movement began
        f = first[kind]
        results.figure(f"pose.first_{kind}_load_p95_pct", 100 * f["load_p95"][0], "%", fb,
                       f"{kind}: the total load's change 0.4 s in, p95, night 0")  # fmt: skip
        results.figure(f"pose.first_{kind}_cell_rate_p95_pct_s", 100 * f["cell_rate_p95"][0],
                       "%/s", fb, f"{kind}: the fastest cell's rate 0.4 s in, p95")  # fmt: skip
        results.figure(f"pose.first_{kind}_n", f["n"], "", fb)
    w, us = sp["windows_per_s"], sp["us_per_sample"]
    wb = {"numpy_mean_per_s": w["numpy_mean"], "naive_per_s": w["naive"]}
    ub = {"ring_buffer_us": us["ring_buffer"], "naive_live_us": us["naive_live"],
          "budget_80hz_us": 12500.0}  # fmt: skip
    for k, v in w.items():
        results.figure(f"pose.windows_per_s_{k}", v, "windows/s", wb)
    for k in ("bayes", "fuzzy"):
        v = w[f"features_{k}"]
        results.figure(f"pose.{k}_x_numpy_mean", v / w["numpy_mean"], "x", wb)
        results.figure(f"pose.{k}_x_naive", v / w["naive"], "x", wb)
    for k, v in us.items():
        results.figure(f"pose.us_per_sample_{k}", v, "us", ub)
    for k in ("bayes", "fuzzy"):
        v = us[f"tracker_{k}"]
        results.figure(f"pose.tracker_{k}_x_ring", v / us["ring_buffer"], "x", ub)
        results.figure(f"pose.tracker_{k}_x_naive_live", v / us["naive_live"], "x", ub)


def speeds() -> dict:
    out: dict = {}
    recs = generate(8, seed=5)
    spec = table.TableSpec(window_s=1.0, hop_s=0.5, exclude=("transition",))
    tab = table.build(subjects(recs), spec)
    models = {k: M.fit(tab, spec, k) for k in ("bayes", "fuzzy")}
    naive = GaussianNB.fit(tab.naive, tab.y, pool=0.0)

    r = recs[0]
    kg = calibrated_kg(r)
    ns = round(spec.window_s * r.fs)
    idx = np.arange(0, len(kg) - ns, 1)[:, None] + np.arange(ns)
    windows = kg[idx]
    base = F.Baseline.from_loads(kg[100:400])
    n = len(windows)
    fset = spec.feature_set

    def naive_batch() -> None:
        naive.predict_proba(F.compute(windows, r.fs, None, F.NAIVE_FEATURE_SET))

    t_mean = best(lambda: windows.mean(axis=1))
    t_naive = best(naive_batch)
    t_feat = best(lambda: F.compute(windows, r.fs, base, fset))
    X = F.compute(windows, r.fs, base, fset)
    print(f"pose classification, {n} windows of {spec.window_s:g} s at {r.fs:g} Hz (batch)")
    print(f"  baseline numpy mean over each window  {n / t_mean:12.0f} windows/s")
    print(f"  baseline naive CoP features + NB      {n / t_naive:12.0f} windows/s")
    print(f"  features ({fset})              {n / t_feat:12.0f} windows/s")
    out["windows_per_s"] = {"numpy_mean": n / t_mean, "naive": n / t_naive, "features": n / t_feat}
    for k, mdl in models.items():
        t = best(lambda mdl=mdl: mdl.predict_proba(F.compute(windows, r.fs, base, fset)))
        t_clf = best(lambda mdl=mdl: mdl.predict_proba(X))
        print(
            f"  features + {k:<5} classify             {n / t:12.0f} windows/s"
            f"  ({t_mean / t:.3f} x numpy mean, {t_naive / t:.2f} x naive; "
            f"classifier alone {n / t_clf:.0f}/s)"
        )
        out["windows_per_s"][f"features_{k}"] = n / t

    # Online: one sample at a time, as the board delivers them.
    m = min(len(kg), 3000)
    one = [kg[i : i + 1] for i in range(m)]
    hop = max(1, round(0.25 * r.fs))

    def ring_mean() -> None:
        buf = np.zeros((ns, 4))
        for i in range(m):
            buf = np.roll(buf, -1, axis=0)
            buf[-1] = one[i][0]
            buf.mean(axis=0)

    def naive_live() -> None:
        buf = np.zeros((ns, 4))
        for i in range(m):
            buf = np.roll(buf, -1, axis=0)
            buf[-1] = one[i][0]
            if i % hop == 0:
                naive.predict_proba(F.compute(buf[None], r.fs, None, F.NAIVE_FEATURE_SET))

    def tracker_stream(mdl) -> None:
        tr = BedTracker(mdl, r.fs, baseline=base)
        for i in range(m):
            tr.feed(r.t[i], one[i])

    def onset_alone() -> None:
        det = OnsetDetector(r.fs)
        for i in range(m):
            det.feed(r.t[i : i + 1], one[i])

    t_b = best(ring_mean, 3)
    t_nl = best(naive_live, 3)
    print(f"per-sample latency, {m} samples fed one at a time (classify every {hop} samples)")
    print(f"  baseline ring buffer + numpy mean     {t_b / m * 1e6:10.1f} us/sample")
    print(f"  baseline naive CoP + NB, live         {t_nl / m * 1e6:10.1f} us/sample")
    t_o = best(onset_alone, 3)
    print(
        f"  sit-up onset detector alone           {t_o / m * 1e6:10.1f} us/sample"
        f"  ({t_o / t_b:.1f} x ring buffer)"
    )
    us = {"ring_buffer": t_b / m * 1e6, "naive_live": t_nl / m * 1e6, "onset": t_o / m * 1e6}
    out["us_per_sample"] = us
    for k, mdl in models.items():
        t_k = best(lambda mdl=mdl: tracker_stream(mdl), 3)
        print(
            f"  tracker ({k:<5}, with sit-up onset)    {t_k / m * 1e6:10.1f} us/sample"
            f"  ({t_k / t_b:.1f} x ring buffer, {t_k / t_nl:.1f} x naive live; "
            f"budget at 80 Hz: 12500 us)"
        )
        us[f"tracker_{k}"] = t_k / m * 1e6
    return out


if __name__ == "__main__":
    main()

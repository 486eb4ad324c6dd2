"""What must be shown: LOSO accuracy on emulated people, and on real pressure maps.

Every score is printed beside the naive baseline (Gaussian naive Bayes on the windows' CoP mean
and spread, same windows and folds, same run).  The mission's classes are lying, reclining,
upright, on the edge and out of bed (`host.pose.MISSION_CLASS`): it never needs to tell one leg
up from two, and with a typical 45-65 deg knee flexion the four cells barely can.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_pose_support import POSES, pmd_root, pose_subjects

from bench.pose import draws
from host.pose import MISSION_CLASS, evaluate, table
from host.pose import features as F
from host.pose import pressure_map as PM

SPEC = table.TableSpec(window_s=2.0, hop_s=1.0, exclude=("transition",))


def five_pose_balanced(r: dict) -> float:
    """Balanced accuracy over the five poses' windows (predictions as made among all six)."""
    m = np.array(r["confusion"])
    idx = [r["classes"].index(c) for c in POSES]
    return float(np.mean([m[i, i] / m[i].sum() for i in idx]))


def run(subjects, kind):
    tab = table.build(list(subjects), SPEC)
    return evaluate.loso(tab, SPEC, kind), tab


def mission(r: dict, tab) -> dict:
    return evaluate.regrouped(r, tab.y, MISSION_CLASS)


def test_people_differ():
    subs = pose_subjects(8)
    weights = [s.loads[s.labels == "lying"].sum(axis=1).mean() for s in subs]
    assert max(weights) - min(weights) > 20  # kg


def test_bayes_loso_on_eight_emulated_people():
    r, tab = run(pose_subjects(8), "bayes")
    assert r["n_subjects"] == 8 and set(POSES) | {"out_of_bed"} == set(r["classes"])
    g = mission(r, tab)
    five = five_pose_balanced(r)
    print(
        f"bayes LOSO: mission classes {g['balanced_accuracy']:.4f} "
        f"(naive baseline {g['naive']['balanced_accuracy']:.4f}); five poses {five:.4f}"
    )
    assert g["balanced_accuracy"] >= 0.985, g["confusion"]
    assert g["balanced_accuracy"] >= g["naive"]["balanced_accuracy"] + 0.05
    # Reported, not held to the bar: one knee up at 45-65 deg moves the CoP by about as much as
    # people differ; measured 0.935 on this draw.
    assert five >= 0.90, r["confusion"]


def test_fuzzy_is_reported_beside_it():
    r, tab = run(pose_subjects(8), "fuzzy")
    g = mission(r, tab)
    print(f"fuzzy LOSO: mission classes {g['balanced_accuracy']:.4f}, five poses "
          f"{five_pose_balanced(r):.4f}", r["confusion"])  # fmt: skip
    assert g["balanced_accuracy"] >= 0.975


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 7, 3])
def test_bayes_loso_sweep_sixteen_people(seed):
    r, tab = run(pose_subjects(16, seed=seed), "bayes")
    assert mission(r, tab)["balanced_accuracy"] >= 0.985, r["confusion"]


@pytest.mark.slow
def test_bayes_loso_at_80hz():
    r, tab = run(pose_subjects(8, seed=2024, fs=80.0), "bayes")
    assert mission(r, tab)["balanced_accuracy"] >= 0.985, r["confusion"]


def report(got: dict[str, np.ndarray]) -> None:
    for k, v in got.items():
        print(f"{k}: median {np.median(v):.4f}, worst {v.min():.4f}, per draw {np.round(v, 4)}")


def test_loso_over_three_draws_of_eight_people():
    """make test's bounded sample of the ten draws below (seeds 0-2), to the same bars."""
    got = draws(range(3))
    assert got["bayes mission"].min() >= 0.985, got["bayes mission"]
    assert got["fuzzy mission"].min() >= 0.97, got["fuzzy mission"]
    assert np.all(got["bayes mission"] >= got["naive mission"] + 0.05)


@pytest.mark.slow
def test_loso_over_ten_draws_of_eight_people():
    """Ten independent draws (seeds 0-9, fixed before measuring), Bayes and fuzzy beside it.

    Measured: Bayes mission classes worst 0.990 (median 0.998), fuzzy worst 0.981 (median
    1.000; its worst five-pose draw was 0.875 with the knee drawn up 70-85 deg), the naive
    baseline median 0.77.  Five poses: Bayes median 0.93, fuzzy 0.94.
    """
    got = draws(range(10))
    report(got)
    assert got["bayes mission"].min() >= 0.985, got["bayes mission"]
    assert got["fuzzy mission"].min() >= 0.97, got["fuzzy mission"]
    assert np.all(got["bayes mission"] >= got["naive mission"] + 0.05)
    assert np.median(got["bayes five poses"]) >= 0.90


@pytest.mark.slow
@pytest.mark.timeout(900)  # forty draws, two classifiers each
def test_loso_over_forty_more_draws():
    """Measured: Bayes mission classes median 0.999, 38 of 40 draws >= 0.985, worst 0.980;
    fuzzy median 1.000, worst 0.958; the naive baseline median 0.73."""
    got = draws(range(200, 240))
    report(got)
    b = got["bayes mission"]
    assert np.median(b) >= 0.985 and np.mean(b >= 0.985) >= 0.9 and b.min() >= 0.97, b
    assert got["fuzzy mission"].min() >= 0.94, got["fuzzy mission"]
    assert np.all(b >= got["naive mission"] + 0.05)


# ---- real data: PMD experiment ii ---------------------------------------------------------------


def pmd_maps():
    """Every map once: subject 8's files copy subject 4's, so S8 is left out."""
    return [m for m in PM.load_pmd(pmd_root()) if m.subject != "S8"]


def by_person(session: str) -> str:
    return session.split("-")[0]  # S3-Air and S3-Sponge are one person: test them together


def pmd_task(label_of, feature_set: str = F.DEFAULT_FEATURE_SET, kind: str = "bayes"):
    """LOSO by person over both mats.  The enrolment is each session's first map (B1, supine and
    flat, 5 s), never scored; the naive baseline runs on the same windows."""
    maps = pmd_maps()
    labels = {m.code: label_of(m.code) for m in maps if label_of(m.code)}
    spec = table.TableSpec(
        window_s=2.0, hop_s=1.0, feature_set=feature_set, baseline_label=labels["B1"], enrol_s=5
    )
    tab = table.build(PM.as_subjects(maps, labels), spec)
    assert not any(t < 5 for s, t in zip(tab.subject, tab.t_end, strict=True)), (
        "the enrolment map is never scored"
    )
    r = evaluate.loso(tab, spec, kind, group_of=by_person)
    assert r["n_subjects"] == 7
    print(
        f"PMD {label_of.__name__} ({feature_set}, {kind}): balanced accuracy "
        f"{r['balanced_accuracy']:.3f}, naive baseline {r['naive']['balanced_accuracy']:.3f}, "
        f"{r['n_windows']} windows",
        r["classes"],
        r["confusion"],
    )
    return r


def test_pmd_which_side():
    """supine / left / right.  Measured 0.730 against the naive baseline's 0.751: the bar (0.85,
    and naive + 0.05) is NOT met.  The sign of the sideways shift tells left from right without
    a single error; what four corner loads cannot tell is lying on one's side from lying on
    one's back a little further over, and this protocol puts people at different places across
    the mat from one posture to the next."""
    r = pmd_task(PM.lying_side)
    m = np.array(r["confusion"])
    left, right = r["classes"].index("left"), r["classes"].index("right")
    assert m[left, right] == 0 and m[right, left] == 0
    assert 0.70 <= r["balanced_accuracy"] <= 0.77
    assert abs(r["balanced_accuracy"] - r["naive"]["balanced_accuracy"]) < 0.05


def test_pmd_which_side_ceiling_is_below_the_bar():
    """Why 0.85 cannot be reached on this data: even cheating (each session measured from its
    own supine median, which needs the labels being scored; the two thresholds chosen on the
    scored maps themselves), the lateral CoP of the four corner loads tells supine / left /
    right at 0.827.  Measured 0.827; the honest LOSO above scores 0.730, naive 0.751."""
    ceiling = PM.side_ceiling(pmd_maps())
    print(f"PMD supine/left/right ceiling (oracle reference, thresholds fit on the test): "
          f"{ceiling:.3f}")  # fmt: skip
    assert 0.78 <= ceiling < 0.85
    # The bound is not loose: a cheat that sees the labels does reach it on the data it saw,
    # and it holds more than the honest classifier and the naive baseline get.
    r = pmd_task(PM.lying_side)
    assert ceiling > r["balanced_accuracy"] and ceiling > r["naive"]["balanced_accuracy"]


def test_side_ceiling_is_perfect_on_separable_maps():
    """The ceiling is a real bound, not a constant: maps that are apart across the bed score 1."""
    maps = []
    for subject, shift in (("S1", 0.0), ("S2", 0.15)):  # people lie at different spots
        for code, u in (("B2", 0.0), ("B3", 0.01), ("C1", -0.2), ("D1", 0.2)):
            loads = 25.0 * (1.0 + PM.X_SIGN * 2 * (u + shift))
            maps.append(PM.MapLoads(subject, "Air", code, loads))
    assert PM.side_ceiling(maps) == 1.0
    swapped = [PM.MapLoads(m.subject, m.mat, {"C1": "D1", "D1": "C1"}.get(m.code, m.code),
                           m.loads) for m in maps]  # fmt: skip
    assert PM.side_ceiling(swapped) < 1.0


def test_pmd_head_raised():
    """flat / raised (head of the bed at 30 deg or more).  Measured 0.827 against the naive
    baseline's 0.754 (+0.07); with the CoP features alone (what load cells would see alike)
    0.734 against 0.754: the gain comes from the mat's total reading, which falls as the head is
    raised, and a bed on load cells does not see that."""
    r = pmd_task(PM.head_raised)
    assert r["balanced_accuracy"] >= r["naive"]["balanced_accuracy"] + 0.05
    assert r["balanced_accuracy"] >= 0.80
    cop = pmd_task(PM.head_raised, "relative-cop-v1")
    assert abs(cop["balanced_accuracy"] - cop["naive"]["balanced_accuracy"]) < 0.05


# ---- head of bed 0-20 deg vs 50-60 deg, against the flat map -----------------------------------

HEAD_UP = {"F2": "head_0_20", "F3": "head_0_20", "F6": "head_50_60", "F7": "head_50_60"}


def pmd_table(relative: bool):
    maps = PM.load_pmd(pmd_root(), tuple(f"F{i}" for i in range(1, 8)))
    if relative:
        # The tracker's way: the person lies flat (F1, 0 deg) and that is their baseline; the
        # 0-20 deg class is then F2-F3 so that the baseline map is never scored.
        flat = {}
        for m in maps:
            if m.code in ("F1", "F2"):
                flat.setdefault(f"{m.subject}-{m.mat}", {})[m.code] = m.loads
        base = {s: F.Baseline.from_loads(d.get("F1", d.get("F2"))) for s, d in flat.items()}
        spec = table.TableSpec(window_s=2.0, hop_s=1.0)
        return table.build(PM.as_subjects(maps, HEAD_UP), spec, baselines=base), spec
    spec = table.TableSpec(window_s=2.0, hop_s=1.0, feature_set="absolute-v1")
    labels = {"F1": "head_0_20", **HEAD_UP}
    return table.build(PM.as_subjects(maps, labels), spec), spec


def test_pmd_features_separate_head_up_for_unseen_subjects():
    tab, spec = pmd_table(relative=True)
    r = evaluate.loso(tab, spec, "bayes", group_of=by_person)
    assert r["n_subjects"] == 8
    print("PMD relative LOSO", r["balanced_accuracy"], r["confusion"])
    assert r["balanced_accuracy"] >= 0.87  # measured 0.891 (relative-v2 had 0.94)
    # Without the person's own flat baseline it is much harder: the between-person spread of
    # where people lie is as large as the reclining shift itself.
    tab_a, spec_a = pmd_table(relative=False)
    ra = evaluate.loso(tab_a, spec_a, "bayes", group_of=by_person)
    print("PMD absolute LOSO", ra["balanced_accuracy"], ra["confusion"])
    assert 0.6 <= ra["balanced_accuracy"] < r["balanced_accuracy"]


def test_pmd_head_raised_moves_the_centre_of_pressure_footward(held):
    """Each session (person and mat) from flat (F1, or F2 where F1 is missing: the tracker's
    baseline) to the head of the bed at 60 deg (F7): the centre of pressure moves towards the
    foot end in every one, by 2.2 % (S1 on air) to 10.3 % (S4 on sponge) of the mat's length."""
    maps = PM.load_pmd(pmd_root(), ("F1", "F2", "F7"))
    along: dict[tuple[str, str], dict[str, float]] = {}
    for m in maps:
        # the loads' centre along the bed, as a fraction of the mat's length (+ to the head)
        v = float((PM.Y_SIGN * m.loads).sum() / (2 * m.loads.sum()))
        along.setdefault((m.subject, m.mat), {})[m.code] = v
    shift = {s: 100 * (d.get("F1", d.get("F2")) - d["F7"]) for s, d in along.items() if "F7" in d}
    assert len(shift) == 16, sorted(shift)  # eight people, two mats
    print("PMD head raised to 60 deg: footward CoP shift (% of the mat's length)",
          {f"{p}-{mat}": round(x, 1) for (p, mat), x in sorted(shift.items())})  # fmt: skip
    held("PMD head raised to 60 deg: CoP shift footward, smallest session", min(shift.values()),
         ">=", 2.0, "%")  # fmt: skip
    held("PMD head raised to 60 deg: CoP shift footward, largest session", max(shift.values()),
         "<=", 10.5, "%")  # fmt: skip


def test_pmd_s8_duplicates_s4():
    """S8's maps are byte-identical copies of S4's for most postures: LOSO over 8 subjects is
    really over 7 people, so the result is also checked with S4 and S8 held out together."""
    maps = {(m.subject, m.mat, m.code): m.loads for m in PM.load_pmd(pmd_root(), ("F1", "F7"))}
    assert np.array_equal(maps[("S4", "Air", "F1")], maps[("S8", "Air", "F1")])
    tab, spec = pmd_table(relative=True)
    r = evaluate.loso(tab, spec, "bayes", group_of=lambda s: {"S8": "S4"}.get(*[by_person(s)] * 2))
    assert r["n_subjects"] == 7 and r["balanced_accuracy"] >= 0.87

"""Bed events on emulated nights: sat_up latency, misses, false alarms, and the rest."""

from __future__ import annotations

import time

import numpy as np
import pytest
from test_pose_support import calibrated_kg, night_and_events, night_model, run_night, truth

from host.pose import scoring
from host.pose.onset import OnsetDetector
from host.pose.tracker import BedTracker
from sim_devices.bed import posture as P
from sim_devices.bed import scenes as S
from sim_devices.bed.anthropometry import random_person
from sim_devices.bed.bed import Bed
from sim_devices.bed.cells import random_cells
from sim_devices.bed.motion import Hold, Move
from sim_devices.bed.night import generate_night
from sim_devices.bed.recording import record
from sim_devices.bed.statics import corner_loads


def score(night, events, name):
    t, onset = truth(night, name)
    return scoring.match([e.t for e in events if e.name == name], t, onset)


@pytest.mark.timeout(300)  # CPU-bound (eight hours at 10 Hz): minutes on a shared machine
def test_sat_up_on_an_eight_hour_night():
    night, events = night_and_events(0)
    assert night.recording.t[-1] >= 8 * 3600
    s = score(night, events, "sat_up")
    assert s.n_true >= 8
    assert s.missed == 0, "every real sit-up detected"
    assert s.false_alarms <= 1
    assert s.median <= 1.0 and s.p95 <= 2.0, s.latencies
    assert all(0.0 < e.confidence <= 1.0 for e in events)


def test_other_events_on_the_night():
    night, events = night_and_events(0)
    for name in ("out_of_bed", "in_bed", "bed_exit_imminent"):
        s = score(night, events, name)
        assert s.missed == 0 and s.false_alarms == 0, (name, s)
        assert s.median <= 2.0
    s = score(night, events, "lay_down")
    # The very first lie-down after getting in comes before any baseline exists.
    assert s.missed <= 1 and s.false_alarms == 0
    names = {e.name for e in events}
    assert {"lying", "restless"} <= names
    assert sorted(events, key=lambda e: e.t) == events


def test_tracker_runs_much_faster_than_real_time():
    night = generate_night(seed=5, hours=1.0, fs=10.0, sit_ups=2, exits=1)
    t0 = time.perf_counter()
    run_night(night, night_model())
    assert time.perf_counter() - t0 < 3600 / 100


def test_one_sample_at_a_time_matches_blocks():
    night = generate_night(seed=6, hours=0.5, fs=10.0, sit_ups=1, exits=0)
    blocks = [(e.name, round(e.t, 3)) for e in run_night(night, night_model(), block_s=1.0)]
    r = night.recording
    kg = calibrated_kg(r)
    tr = BedTracker(night_model(), r.fs)
    single = []
    for i in range(len(r.t)):
        single += [(e.name, round(e.t, 3)) for e in tr.feed(r.t[i], kg[i])]
    # The baseline follows at block granularity; the events must be the same.
    assert [n for n, _ in single] == [n for n, _ in blocks]
    assert np.allclose([t for _, t in single], [t for _, t in blocks], atol=0.3)


@pytest.mark.slow
@pytest.mark.timeout(1200)  # six 8 h nights
def test_sat_up_sweep_of_nights(held):
    """Nights 0-5 (48 h).  Measured: 48 of 48 seen, 4 false (at most 2 in a night: the
    classifier took a person still settling after a turn-over for one on the edge), 0.60 s
    median and 0.90 s p95 after the end of the movement."""
    lat, false = [], 0
    for seed in range(6):
        night, events = night_and_events(seed)
        s = score(night, events, "sat_up")
        assert s.missed == 0 and s.false_alarms <= 2, (seed, s)
        lat += list(s.latencies)
        false += s.false_alarms
    print(f"sat_up over 48 h: {len(lat)} seen, {false} false, latency from the end of the "
          f"movement median {np.median(lat):.2f} s p95 {np.percentile(lat, 95):.2f} s")  # fmt: skip
    held("48 h: sat_up seen", len(lat), "==", 48)
    held("48 h: false sat_ups", false, "<=", 4)
    held("48 h: sat_up latency median", float(np.median(lat)), "<=", 0.70, "s")
    held("48 h: sat_up latency p95", float(np.percentile(lat, 95)), "<=", 1.05, "s")


@pytest.mark.slow
@pytest.mark.timeout(900)  # 2.3 million samples, each through the onset detector
def test_sat_up_at_80hz():
    night, events = night_and_events(7, fs=80.0)
    s = score(night, events, "sat_up")
    assert s.missed == 0 and s.false_alarms <= 1
    assert s.median <= 1.0 and s.p95 <= 2.0, s.latencies


# ---- issue 13: the sit-up seen as it starts, and which side -------------------------------------


def decided_sides(events) -> list[str]:
    """Per sitting_up_started, the side it ends up with: its own guess, or the sitting_up_side
    that followed it before the sit-up was resolved."""
    out = []
    for i, e in enumerate(events):
        if e.name != "sitting_up_started":
            continue
        side = e.side
        for f in events[i + 1 :]:
            if f.name in ("sat_up", "sitting_up_cancelled", "sitting_up_started"):
                break
            if f.name == "sitting_up_side":
                assert f.side != side, (e, f)  # said only when the side changes
                side = f.side
        out.append(side)
    return out


def onsets(night, events):
    """sitting_up_started against every sit-up (in bed or to the edge), from its onset; the side
    each ends up with."""
    t, onset = truth(night, "sat_up")
    sides = [e.side for e in night.truth if e.name == "sat_up"]
    found = [e for e in events if e.name == "sitting_up_started"]
    decided = decided_sides(events)
    s = scoring.match([e.t for e in found], t, onset, from_onset=True)
    right = [decided[j] == side for j, side in zip(s.matched, sides, strict=True) if j >= 0]
    return s, np.array(right), found


def test_sitting_up_started_on_an_eight_hour_night(held):
    """One night in the default run (the 48 h sweep is slow).  Measured on this night: all 8
    seen, no false onset, 1.2 s median and 1.73 s p95 after the movement began (2.9 s before
    the detector's second branch, for moves to the edge; the bar of 1.0 s and 1.5 s is not met:
    see README), side right in 8 of 8 (7 of 8 before the lean was taken net of the way back to
    the midline)."""
    night, events = night_and_events(0)
    s, right, found = onsets(night, events)
    print("sitting_up_started from onset:", np.round(s.latencies, 2), "side right:", right)
    held("night 0: sit-ups missed", s.missed, "==", 0)
    held("night 0: false onsets", s.false_alarms, "<=", 1)
    held("night 0: onset latency median", s.median, "<=", 1.3, "s")
    held("night 0: onset latency p95", s.p95, "<=", 2.0, "s")
    held("night 0: side right", float(np.mean(right)), ">=", 1.0)  # 7 of 8 without tracker._lean
    assert all(e.side in ("left", "right") and 0 < e.confidence <= 1 for e in found)
    # Never after the sat_up that ends it (with it at the latest, when the start was missed).
    t, onset = truth(night, "sat_up")
    sat = [e.t for e in events if e.name == "sat_up"]
    up = scoring.match(sat, t, onset)
    for j, k in zip(s.matched, up.matched, strict=True):
        assert found[j].t <= sat[k]


def to_the_edge(drop: float, seed: int = 0) -> np.ndarray:
    """Four corner loads at 10 Hz: 70 kg lying still for 5 s, then over 2 s the centre of
    pressure goes 27 cm sideways (0.3 of the bed's width) and 7 cm footward, and `drop` of the
    load leaves the bed; held 1 s.  With sensor noise as the bed board's cells have it."""
    s = np.r_[np.zeros(50), np.linspace(0.0, 1.0, 20), np.ones(10)]
    p, x, y = 70.0 * (1.0 - drop * s), 0.27 * s, 0.30 - 0.07 * s
    noise = np.random.default_rng(seed).normal(0.0, 0.02, (len(s), 4))
    return corner_loads(p, x, y, 0.9, 2.0) + noise


def test_a_move_to_the_edge_is_an_onset_and_a_turn_towards_it_is_not():
    """The onset detector's second branch: far towards an edge with the trunk up is a move to
    the edge only once the feet take load off the bed; the same shift with the load all on the
    bed (a turn-over towards the edge) is no onset, and neither branch fires while lying still."""
    t = np.arange(80) / 10.0
    edge = OnsetDetector(10.0).feed(t, to_the_edge(drop=0.1))
    assert not edge.candidate[:50].any()
    assert edge.candidate[-5:].all() and edge.edge[-5:].all()
    assert edge.sideways[-1] > 0.25 and edge.drop[-1] > 0.09 and edge.footward[-1] > 0.04
    turn = OnsetDetector(10.0).feed(t, to_the_edge(drop=0.0))
    assert not turn.candidate.any()
    assert abs(turn.drop[-1]) < 0.01


def from_side_lying(seed: int, lie: float, toward: float, kind: str):
    """A person gets in, lies on their back, turns onto one side (`lie`: +1 right), lies still,
    then sits up in bed or moves to the edge towards `toward`; the recording and the sit-up's
    onset (s)."""
    rng = np.random.default_rng([seed, 13])
    bed, person, cells = Bed(), random_person(rng), random_cells(rng)
    steps = [Hold(P.out_of_bed(person, bed, rng), 20.0, "out_of_bed")]
    scene, now = S.get_in(person, bed, rng)
    steps += [*scene, Hold(now, 30.0, "lying")]
    side = P.lying_side(person, bed, rng, side=lie)
    steps += [Move(now, side, 3.0, kind="turn", spike=0.15, sweep_x=0.05 * lie)]
    steps += [Hold(side, 40.0, "lying")]
    go = S.to_edge if kind == "edge" else S.sit_up
    scene, up = go(person, bed, rng, side, side=toward)
    onset = sum(round(s.duration * 10.0) / 10.0 for s in steps)
    steps += [*scene, Hold(up, 10.0, "sitting")]
    return record(f"side{seed}", person, bed, cells, steps, 10.0, rng), onset


def test_the_side_from_lying_on_either_side(held):
    """From lying on one side, the first moments of a sit-up are the hips and legs going back
    towards the midline, whichever side the person then sits up on: the lean is taken net of
    that return, and where that leaves it unsure (close to none, or against the raw shift by
    less than half the return) the onset goes with its best guess and the side stays open for
    a clearer lean (`sitting_up_side` when that says the other side).  Five people, each
    sitting up and moving to the edge from either side towards either side (40 sit-ups): the
    side decided right in 40 of 40.  Measured: the guess right in 38 of 40 (both wrong ones
    corrected 0.1-0.5 s later), median 1.5 s from the onset."""
    right, guessed, lat = [], [], []
    for seed in range(5):
        for kind in ("sit", "edge"):
            for lie, toward in ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)):
                r, onset = from_side_lying(seed, lie, toward, kind)
                tr = BedTracker(night_model(), r.fs)
                kg = calibrated_kg(r)
                ev = [
                    e
                    for i in range(0, len(r.t), 10)
                    for e in tr.feed(r.t[i : i + 10], kg[i : i + 10])
                ]
                up = [e for e in ev if e.name == "sitting_up_started"]
                assert len(up) == 1 and up[0].t >= onset, (seed, kind, lie, toward, up)
                want = "right" if toward > 0 else "left"
                right.append(decided_sides(ev)[0] == want)
                guessed.append(up[0].side == want)
                lat.append(up[0].t - onset)
    print("side guessed right", sum(guessed), "of 40; onset median", np.median(lat))
    held("side right from lying on a side", sum(right), "==", len(right), "of 40")
    held("side guessed right at the onset", sum(guessed), ">=", 36, "of 40")
    held("onset from side lying, median", float(np.median(lat)), "<=", 2.0, "s")


def test_an_onset_that_was_no_sit_up_is_cancelled():
    night, events = night_and_events(0)
    names = [e.name for e in events]
    for i, e in enumerate(events):
        if e.name == "sitting_up_started":
            nxt = [n for n in names[i + 1 :] if n in ("sat_up", "sitting_up_cancelled")]
            assert nxt and nxt[0] in ("sat_up", "sitting_up_cancelled")


@pytest.mark.slow
@pytest.mark.timeout(1800)  # six 8 h nights (shared with the sat_up sweep when run together)
def test_sitting_up_started_on_forty_eight_hours_of_nights(held):
    """Six nights of 8 h (48 h, restless, with turn-overs).  Measured: 48 sit-ups, none missed,
    6 false onsets (4 of them the classifier's own false sat_ups), median 1.2 s and p95 2.66 s
    from the onset (3.4 s before the second branch for moves to the edge), side right in 48 of
    48 (the onset's own guess in 47, one corrected by `sitting_up_side`; 43 before the lean was
    taken net of the way back to the midline).  The p95 is the moves to the edge (12 of the 48):
    for their first 1.5 s the trunk's rise towards the foot end and the legs' swing towards the
    head end cancel along the bed, the head's swing away from the edge and the hips' travel
    towards it cancel across it, and the load's transient is no larger than a limb movement's
    (`bench.pose.first_seconds`), so they are seen late (the second branch) or with their
    sat_up."""
    lat, right, missed, false, n = [], [], 0, 0, 0
    for seed in range(6):
        night, events = night_and_events(seed)
        s, r, _ = onsets(night, events)
        lat += list(s.latencies)
        right += list(r)
        missed += s.missed
        false += s.false_alarms
        n += s.n_true
    lat = np.array(lat)
    print(
        f"sitting_up_started over 48 h: {n} sit-ups, {missed} missed, {false} false, latency "
        f"from onset median {np.median(lat):.2f} s p95 {np.percentile(lat, 95):.2f} s, side "
        f"right {np.mean(right):.3f}"
    )
    held("48 h: sit-ups", n, "==", 48)
    held("48 h: sit-ups missed", missed, "==", 0)
    held("48 h: false onsets (bar: 1 per 8 h)", false, "<=", 6)
    held("48 h: side right (bar 0.98)", float(np.mean(right)), ">=", 0.98)
    held("48 h: onset latency median (bar 1.0 s)", float(np.median(lat)), "<=", 1.3, "s")
    held("48 h: onset latency p95 (bar 1.5 s)", float(np.percentile(lat, 95)), "<=", 2.8, "s")


def test_earliest_separable_bounds_every_threshold():
    """The bound behind the README's "no detector on these features can": a sit-up whose
    footward shift grows past every false sample's is separable from then on; one that a false
    sample always covers never is, unless that many false onsets are allowed."""
    tau = np.arange(5) * 0.5
    rising = np.c_[np.linspace(0.0, 0.2, 5), np.full(5, 0.1)]  # footward, |sideways|
    hidden = np.c_[np.full(5, 0.05), np.full(5, 0.3)]  # small and very sideways
    neg = np.array([[0.06, 0.25], [0.12, 0.1]])  # a turn-over's samples
    got = scoring.earliest_separable([(tau, rising), (tau, hidden)], neg, (True, False))
    assert got[0] == 1.5 and got[1] == np.inf
    # With one false onset allowed (both samples one episode), the second is seen at once.
    got = scoring.earliest_separable(
        [(tau, rising), (tau, hidden)], neg, (True, False), np.array([0, 0]), allowed=1
    )
    assert got[0] == 0.0 and got[1] == 0.0
    # Brute force over thresholds on the same data agrees: no rule "footward > a and
    # |sideways| < b" fires on `rising` before 1.5 s without firing on a negative.
    first = np.inf
    for a in np.linspace(-0.01, 0.25, 53):
        for b in np.linspace(0.0, 0.4, 41):
            if np.any((neg[:, 0] > a) & (neg[:, 1] < b)):
                continue
            hit = np.nonzero((rising[:, 0] > a) & (rising[:, 1] < b))[0]
            if len(hit):
                first = min(first, tau[hit[0]])
    assert first == 1.5


@pytest.mark.slow
@pytest.mark.timeout(1800)  # six 8 h nights through the onset detector
def test_no_detector_on_the_onset_features_meets_the_latency_bar():
    """Why the bar of 1.0 s median and 1.5 s p95 from the onset is not met: on the same 48 h,
    no detector monotone in the onset detector's features (footward shift, its growth,
    |sideways|) can see every sit-up by 1.5 s at p95 with at most 1 false onset per 8 h, however
    its thresholds are set (`scoring.earliest_separable`).  Measured: median 0.95 s, p95 1.70 s,
    and one sit-up (to the edge, mostly sideways) never separable at all; with none allowed
    1.10 s and 2.10 s.  The detector's own figures are 1.2 s and 2.66 s (3.4 s on these
    features alone: its second branch, for moves to the edge, also takes the load leaving)."""
    from bench.pose import onset_bound

    b = onset_bound(tuple(range(6)), per_night=1)
    print("onset latency bound over 48 h:", b)
    assert b["n"] == 48 and b["allowed_false"] == 6
    assert b["p95_s"] > 1.5
    assert 0.7 <= b["median_s"] <= 1.2

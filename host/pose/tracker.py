"""The online bed tracker: tared kg samples in, pose and bed events out (sans-I/O).

feed() takes any number of samples (one at a time from the board, or blocks when replaying a
recording); every hop it classifies the last window, filters the pose with the HMM and turns
changes into events.  Features are computed for all hops of a block at once with the baseline as
it was at the start of the block, which is exact for one-sample feeds and lags the slow baseline by
at most one block otherwise.

The person's lying baseline comes from the room config when known; otherwise the first still
period after getting into bed is taken as lying (people get into bed to lie down), and while the
pose is confidently lying and still the baseline follows slowly (a turn-over moves it a little).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from host.pose import OUT, RECUMBENT, UPRIGHT
from host.pose import features as F
from host.pose.events import BedEvent
from host.pose.model import PoseModel
from host.pose.onset import OnsetConfig, OnsetDetector, OnsetSamples
from host.pose.temporal import PoseFilter


@dataclass(frozen=True)
class TrackerConfig:
    hop_s: float = 0.25
    occupied_kg: float = 15.0  # in bed above max(this, 40 % of the person's weight)
    empty_kg: float = 5.0  # out of bed below this
    occupancy_hold_s: float = 1.0  # a load change must last this long to count
    settle_s: float = 5.0  # still this long after getting in: take the baseline
    still_energy: float = -5.5  # log10 cell variance / load^2: breathing only
    move_energy: float = -4.5  # above this a hop is movement (limb, turn-over)
    move_merge_s: float = 5.0  # movement hops closer than this are one movement episode
    baseline_tau_s: float = 60.0
    partial_load: float = 0.75  # below this share of the baseline load someone is getting in/out
    exit_confidence: float = 0.9
    settled_s: float = 3.0  # recumbent this long before a sit-up or an exit warning can fire
    upright_on: float = 0.8  # posterior mass of the upright poses that makes it "sat up"
    recumbent_on: float = 0.8
    restless_window_s: float = 600.0
    restless_count: int = 4  # movement episodes within the window that make it restless
    dwell_s: float = 20.0
    temper: float = 0.25
    onset: OnsetConfig = OnsetConfig()
    onset_timeout_s: float = 6.0  # no sat_up this long after an onset, and lying: cancelled
    onset_refractory_s: float = 10.0
    # A lean within side_margin (u units) of none does not yet say which side, nor does one that
    # points against the raw sideways shift by less than side_share of the way back to the
    # midline it was taken net of (that return is estimated from how far the sit-up has gone,
    # and early on the estimate is rough).  The onset goes out at once with the best guess, and
    # the side stays open for a clearer lean, at most side_wait_s: `sitting_up_side` says so
    # when the side decided is not the one guessed.
    side_margin: float = 0.01
    side_share: float = 0.5
    side_wait_s: float = 0.6


class BedTracker:
    def __init__(
        self,
        model: PoseModel,
        fs: float,
        baseline: F.Baseline | None = None,
        config: TrackerConfig | None = None,
    ):
        self.model = model
        self.fs = fs
        self.cfg = config or TrackerConfig()
        self.ns = max(2, round(model.spec.window_s * fs))
        self.hop_n = max(1, round(self.cfg.hop_s * fs))
        self.baseline = baseline
        self.baseline_assumed = False
        self.filter = PoseFilter(model.classes, self.hop_n / fs, self.cfg.dwell_s, self.cfg.temper)
        self._A = np.exp(self.filter.log_A)
        self._alpha = np.full(len(model.classes), 1.0 / len(model.classes))
        self._cls = np.array(model.classes, dtype=object)
        self._up = np.isin(self._cls, UPRIGHT)
        self._down = np.isin(self._cls, RECUMBENT)
        self._t = np.empty(0)
        self._l = np.empty((0, 4))
        self._since = 0
        self.in_bed = False
        self._occ_since: float | None = None
        self._still_since: float | None = None
        self.pose: str | None = None
        self.posture = None  # "up" / "down" with hysteresis, for sat_up / lay_down
        self._down_since: float | None = None
        self._settled = False  # lay recumbent for settled_s since getting in
        self._exit_warned = False
        self._moves: list[float] = []  # start times of movement episodes
        self._last_move_t = -1e18
        self._restless_at = -1e18
        self.last_posterior: np.ndarray | None = None
        self.onset = OnsetDetector(fs, self.cfg.onset)
        self._ons: OnsetSamples | None = None  # this feed's per-sample onset candidates
        self._ons_i = 0
        self._onset_t: float | None = None  # a sitting_up_started not yet resolved
        self._onset_side = "right"
        self._last_onset = -1e18
        self._side_open: float | None = None  # an onset's side not yet clear: its first time
        self._side_last = -1e18  # ... and its latest candidate
        self._u_now = 0.0
        # Where the person lies on their back (lateral CoP): a sit-up ends near it, so the way
        # back to it from a side-lying start is not the side they sit up on (see _lean).
        self.midline_u: float | None = baseline.u if baseline is not None else None
        self._midline_due: float | None = None

    # ---- input ---------------------------------------------------------------------------

    def feed(self, t: np.ndarray | float, loads: np.ndarray) -> list[BedEvent]:
        t = np.atleast_1d(np.asarray(t, float))
        loads = np.asarray(loads, float).reshape(-1, 4)
        self._ons, self._ons_i = self.onset.feed(t, loads), 0
        events = self._feed(t, loads)
        self._onset_upto(float("inf"), events)
        return events

    def _feed(self, t: np.ndarray, loads: np.ndarray) -> list[BedEvent]:
        buf_t = np.concatenate([self._t, t])
        buf_l = np.concatenate([self._l, loads])
        old = len(self._t)
        first = self.hop_n - self._since - 1
        ends = np.arange(first, len(t), self.hop_n) + old
        self._since = (self._since + len(t)) % self.hop_n
        ends = ends[ends >= self.ns - 1]
        keep = max(self.ns - 1, 0)
        self._t, self._l = buf_t[-keep:], buf_l[-keep:]
        if not len(ends):
            return []
        idx = ends[:, None] - self.ns + 1 + np.arange(self.ns)[None, :]
        windows = buf_l[idx]
        return self._hops(buf_t[ends], windows)

    # ---- per hop -------------------------------------------------------------------------

    def _hops(self, t_end: np.ndarray, windows: np.ndarray) -> list[BedEvent]:
        cfg = self.cfg
        total = windows.sum(axis=2).mean(axis=1)
        scale = self.baseline.load if self.baseline else np.maximum(total, 1.0)
        energy = np.log10(windows.var(axis=1).max(axis=1) / np.square(scale) + 1e-12)
        proba = None
        if self.baseline is not None:
            X = F.compute(windows, self.fs, self.baseline, self.model.spec.feature_set)
            proba = self.model.predict_proba(X)
        events: list[BedEvent] = []
        for i, t in enumerate(t_end):
            t = float(t)
            self._onset_upto(t, events)
            self._occupancy(t, float(total[i]), events)
            if not self.in_bed:
                self._set_out(t, events)
                continue
            self._movement(t, float(energy[i]), events)
            if self.baseline is None:
                if energy[i] < cfg.still_energy:
                    self._still_since = t if self._still_since is None else self._still_since
                    if t - self._still_since >= cfg.settle_s:
                        self.baseline = F.Baseline.from_loads(windows[i])
                        self.baseline_assumed = True
                        self.midline_u = self.baseline.u
                        # The rest of this block was featurised without a baseline: redo it.
                        return events + self._hops(t_end[i + 1 :], windows[i + 1 :])
                else:
                    self._still_since = None
                continue
            if proba is None:
                return events + self._hops(t_end[i:], windows[i:])
            self._classify(t, proba[i], float(energy[i]), windows[i], events)
        return events

    def _onset_upto(self, t_limit: float, events: list[BedEvent]) -> None:
        """This feed's samples up to t_limit, in the state the tracker is in now."""
        o = self._ons
        if o is None:
            return
        cfg = self.cfg
        while self._ons_i < len(o.t) and o.t[self._ons_i] <= t_limit:
            k = self._ons_i
            self._ons_i += 1
            self._u_now = float(o.u_ref[k] + o.sideways[k])
            t = float(o.t[k])
            if self._side_open is not None:
                self._onset_side_upto(k, t, events)
                continue
            armed = (
                self.in_bed
                and self.baseline is not None
                and self.posture == "down"
                and self._settled
                and self._onset_t is None
                and o.t[k] - self._last_onset >= cfg.onset_refractory_s
            )
            if not (armed and o.candidate[k]):
                continue
            lean, unsure = self._side_of(k)
            self._onset_t = self._last_onset = t
            if unsure:
                self._side_open = self._side_last = t
            c = cfg.onset
            conf = o.drop[k] / (2 * c.edge_drop) if o.edge[k] else o.footward[k] / (2 * c.footward)
            conf = float(min(1.0, conf))
            self._onset_side = "right" if lean > 0 else "left"
            events.append(BedEvent("sitting_up_started", t, conf, self.pose, self._onset_side))

    def _onset_side_upto(self, k: int, t: float, events: list[BedEvent]) -> None:
        """An onset went out with a guessed side: a clear lean, or the best guess side_wait_s
        after the first candidate, decides it (a run of candidates broken for longer than that
        leaves the guess standing)."""
        o, cfg = self._ons, self.cfg
        if self._onset_t is None or t - self._side_last > cfg.side_wait_s:
            self._side_open = None  # resolved (sat up, cancelled, out) or the movement paused
            return
        if not o.candidate[k]:
            return
        self._side_last = t
        lean, unsure = self._side_of(k)
        if unsure and t - self._side_open < cfg.side_wait_s:
            return
        self._side_open = None
        side = "right" if lean > 0 else "left"
        if side != self._onset_side:
            self._onset_side = side
            events.append(BedEvent("sitting_up_side", t, 1.0, self.pose, side))

    def _side_of(self, k: int) -> tuple[float, bool]:
        """The starting sit-up's sideways lean at onset sample k, and whether it is unsure."""
        o, cfg = self._ons, self.cfg
        # Which way the person leans as they start: the end of a sit-up from lying on one side
        # can be anywhere, the start of it points the way.
        sideways = float(o.sideways[k])
        if o.edge[k]:  # a fifth of the bed's width towards an edge: no return is that large
            lean, back = sideways, 0.0
        else:
            lean, back = self._lean(float(o.footward[k]), sideways, float(o.u_ref[k]))
        unsure = abs(lean) < cfg.side_margin or (
            lean * sideways < 0 and abs(lean) < cfg.side_share * abs(back)
        )
        return lean, unsure

    def _lean(self, footward: float, sideways: float, u_ref: float) -> tuple[float, float]:
        """The sideways lean of a starting sit-up (+ towards the sleeper's right), and the way
        back to the midline it is taken net of.

        From lying on one side the hips and bent legs go back towards the midline as the trunk
        rises, and early on that return can outweigh the lean the person sits up with.  The
        return so far is the share of the movement done times the way back to the midline; the
        share comes from the footward shift, which grows with 1 - cos of the trunk's angle and
        reaches `full_footward` sitting upright."""
        if self.midline_u is None:
            return sideways, 0.0
        c = self.cfg.onset
        done = math.acos(1.0 - min(max(footward / c.full_footward, 0.0), 1.0)) / (math.pi / 2)
        back = done * (self.midline_u - u_ref)
        return sideways - back, back

    def _occupancy(self, t: float, total: float, events: list[BedEvent]) -> None:
        cfg = self.cfg
        weight = self.baseline.load if self.baseline else 0.0
        on = max(cfg.occupied_kg, 0.4 * weight)
        wants = total > on if not self.in_bed else not (total < cfg.empty_kg)
        if wants == self.in_bed:
            self._occ_since = None
            return
        if self._occ_since is None:
            self._occ_since = t
        if t - self._occ_since < cfg.occupancy_hold_s:
            return
        self._occ_since = None
        self.in_bed = wants
        if wants:
            conf = float(min(1.0, total / (2 * on)))
            events.append(BedEvent("in_bed", t, conf, None))
            self._alpha = np.where(self._cls == "sitting", 0.5, 0.5 / max(len(self._cls) - 1, 1))
            self._alpha /= self._alpha.sum()
        else:
            conf = float(min(1.0, 1.0 - total / cfg.empty_kg))
            events.append(BedEvent("out_of_bed", t, max(conf, 0.5), OUT))

    def _set_out(self, t: float, events: list[BedEvent]) -> None:
        self.pose = OUT
        self._onset_t = None
        self.posture = None
        self._down_since = None
        self._settled = False
        self._exit_warned = False
        self._still_since = None
        if OUT in self.model.classes:
            self._alpha = np.where(self._cls == OUT, 1.0 - 1e-3, 1e-3 / len(self._cls))

    def _movement(self, t: float, energy: float, events: list[BedEvent]) -> None:
        cfg = self.cfg
        if energy <= cfg.move_energy:
            return
        if t - self._last_move_t > cfg.move_merge_s:
            self._moves.append(t)
        self._last_move_t = t
        horizon = t - cfg.restless_window_s
        self._moves = [m for m in self._moves if m >= horizon]
        n = len(self._moves)
        if n >= cfg.restless_count and t - self._restless_at >= cfg.restless_window_s:
            self._restless_at = t
            conf = float(min(1.0, n / (2 * cfg.restless_count)))
            events.append(BedEvent("restless", t, conf, self.pose))

    def _classify(
        self, t: float, proba: np.ndarray, energy: float, window: np.ndarray, events: list[BedEvent]
    ) -> None:
        cfg = self.cfg
        if window.sum(axis=1).mean() < cfg.partial_load * self.baseline.load:
            # Half on the bed (climbing in, standing up): no pose means anything; wait.
            return
        a = (self._alpha @ self._A) * np.power(np.maximum(proba, 1e-300), cfg.temper)
        self._alpha = a / a.sum()
        post = self._alpha
        self.last_posterior = post
        k = int(post.argmax())
        pose = str(self._cls[k])
        p_up, p_down = float(post[self._up].sum()), float(post[self._down].sum())
        if self.posture == "down" and self._down_since is not None:
            # Sitting on the edge on the way in is not a sit-up: the person must have lain first.
            self._settled = self._settled or t - self._down_since >= cfg.settled_s
        if p_up >= cfg.upright_on and self.posture != "up":
            if self.posture == "down" and self._settled:
                if self._onset_t is None:  # not seen starting: say so now, with the sit-up
                    mid = self.midline_u if self.midline_u is not None else self.baseline.u
                    self._onset_side = "right" if self._u_now > mid else "left"
                    events.append(BedEvent("sitting_up_started", t, p_up, pose, self._onset_side))
                    self._last_onset = t
                events.append(BedEvent("sat_up", t, p_up, pose, self._onset_side))
            self._onset_t = None
            self.posture = "up"
        elif (
            self._onset_t is not None
            and t - self._onset_t >= cfg.onset_timeout_s
            and p_down >= cfg.recumbent_on
        ):
            events.append(BedEvent("sitting_up_cancelled", t, p_down, pose))
            self._onset_t = None
        elif p_down >= cfg.recumbent_on and self.posture != "down":
            if self.posture == "up":
                events.append(BedEvent("lay_down", t, p_down, pose))
            self.posture = "down"
            self._down_since = t
            self._midline_due = t + cfg.settle_s  # people lie back down on their back
        if pose != self.pose and post[k] >= 0.6:
            if pose == "lying":
                events.append(BedEvent("lying", t, float(post[k]), pose))
            exit_sure = post[k] >= cfg.exit_confidence
            if pose == "sitting" and exit_sure and not self._exit_warned and self._settled:
                events.append(BedEvent("bed_exit_imminent", t, float(post[k]), pose))
                self._exit_warned = True
            if pose != "sitting":
                self._exit_warned = False
            self.pose = pose
        if (
            self._midline_due is not None
            and t >= self._midline_due
            and pose == "lying"
            and energy < cfg.still_energy
        ):
            self.midline_u = float(F.cop(window.mean(axis=0))[1])
            self._midline_due = None
        if pose == "lying" and post[k] > 0.9 and energy < cfg.still_energy:
            b = F.Baseline.from_loads(window)
            a_ = (self.hop_n / self.fs) / cfg.baseline_tau_s
            old = self.baseline
            self.baseline = F.Baseline(
                old.load + a_ * (b.load - old.load),
                old.u + a_ * (b.u - old.u),
                old.v + a_ * (b.v - old.v),
            )

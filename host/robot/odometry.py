"""World pose from the base's odometry and the ceiling camera's pose fixes (MicroPython-compatible).

The base's odometry drifts (wheel scale, skid-steer slip); the camera's fixes do not drift but
arrive late (~100-300 ms after the image), at a few Hz, sometimes wrong.  So:

    world pose = correction (a rigid 2-D transform) composed with the latest odometry

    fusion = PoseFusion()
    fusion.add_odometry(t, x_m, y_m, theta)     # every SIP (Odometry.t, Odometry.pose_m)
    fusion.add_fix(t_image, x, y, theta, confidence)  # -> "accepted" / "initialised" / reason
    fusion.pose        # (x, y, theta) world, at fusion.pose_time; None until initialised
    fusion.fix_time    # time of the last accepted fix (None): give it to the follower
    fusion.fix_age(now)

A fix carries the time its image was taken.  The odometry kept for `history_s` says where the
robot was then (linear interpolation between SIPs), so the innovation is computed against the pose
at that moment, not against the newer current one: a 200 ms old fix of a robot at 0.3 m/s would
otherwise look 6 cm wrong.  The corrected pose at the fix time moves towards the fix by
`gain * confidence` (position; heading too when the fix has one) and the correction transform is
recomputed from it, so the whole odometry track after the fix shifts with it.

Outliers: a fix whose innovation is larger than the camera's noise (`gate_m`, `gate_rad`) plus
what the odometry can plausibly have drifted since the last accepted fix (`drift_per_m` per metre
driven, `drift_rad_per_rad` per radian turned) is rejected ("jump").  If `reinit_after`
rejected fixes in a row agree with one another the odometry is what is wrong (wheels slipped, the
robot was pushed or lifted): the correction is re-initialised from the newest fix ("reinitialised").
The first fix (it must have a heading) initialises the correction outright; `reset()` does the same
from a known pose.
Other rejections: "confidence" (below min_confidence), "no_odometry", "too_old" (before the kept
history), "future" (newer than the newest odometry by more than max_lead_s: clocks disagree),
"needs_heading" (a first fix without heading), "not_finite".
"""

import math
from array import array

from protocol.wire.stats import Counters

from .angles import finite, wrap_angle

_INF = float("inf")
_WIDTH = 6  # doubles a kept odometry sample takes (PoseFusion)


def compose(corr, pose):
    """corr (cx, cy, cth) applied to pose (x, y, th): rotate by cth, then translate."""
    cx, cy, cth = corr
    x, y, th = pose
    c = math.cos(cth)
    s = math.sin(cth)
    return (cx + c * x - s * y, cy + s * x + c * y, th + cth)


def correction_for(world, odo):
    """The correction that maps the odometry pose odo onto the world pose world."""
    cth = world[2] - odo[2]
    c = math.cos(cth)
    s = math.sin(cth)
    return (world[0] - (c * odo[0] - s * odo[1]), world[1] - (s * odo[0] + c * odo[1]), cth)


class FusionStats(Counters):
    """Fixes accepted, re-initialisations, and the rejected ones by reason ({reason: count})."""

    def __init__(self):
        Counters.__init__(self, ("accepted", "reinitialised"))
        self.rejected = {}

    def as_dict(self):
        out = dict(self.__dict__)
        out["rejected"] = dict(self.rejected)
        return out


class PoseFusion:
    """Odometry + delayed absolute fixes -> world pose; see the module docstring."""

    def __init__(
        self,
        history_s=2.0,
        max_lead_s=0.3,
        gain=0.5,
        min_confidence=0.05,
        gate_m=0.20,
        gate_rad=0.35,
        drift_per_m=0.10,
        drift_rad_per_rad=0.15,
        reinit_after=5,
    ):
        if not 0.0 < gain <= 1.0:
            raise ValueError("gain = %s: must be in (0, 1]" % (gain,))
        self.history_s = history_s
        self.max_lead_s = max_lead_s
        self.gain = gain
        self.min_confidence = min_confidence
        self.gate_m = gate_m
        self.gate_rad = gate_rad
        self.drift_per_m = drift_per_m
        self.drift_rad_per_rad = drift_rad_per_rad
        self.reinit_after = reinit_after
        self.correction = None  # (cx, cy, cth), None until the first fix or reset()
        self.fix_time = None
        self.last_innovation = None  # (dx, dy, dth) of the last accepted fix
        self.stats = FusionStats()
        # The odometry kept: samples (t, x, y, th unwrapped, path length so far, turn so far),
        # oldest first, in a ring of doubles (_n samples from _first, growing when full): as
        # tuples of boxed floats each sample held ~160 bytes of a board's heap (MicroPython's
        # 64-bit port), here 48.
        self._ring = array("d", bytes(8 * _WIDTH * 32))  # a bytes initializer: its raw items
        self._first = 0
        self._n = 0
        self._fix_s = 0.0  # path length / turn at the last accepted fix
        self._fix_turn = 0.0
        self._rejected = []  # corrections implied by the fixes rejected in a row

    # -- the kept odometry -----------------------------------------------------------------------
    def _at_index(self, i):
        """Where the i-th kept sample (0: the oldest) starts in the ring."""
        return (self._first + i) % (len(self._ring) // _WIDTH) * _WIDTH

    def _sample(self, i):
        """The i-th kept sample (0: the oldest) as (t, x, y, th, s, turn)."""
        j = self._at_index(i)
        r = self._ring
        return (r[j], r[j + 1], r[j + 2], r[j + 3], r[j + 4], r[j + 5])

    def _time(self, i):
        return self._ring[self._at_index(i)]

    def _last(self):
        return self._sample(self._n - 1)

    def _grow(self):
        """Twice the room, the samples copied oldest first (to the start of the new ring)."""
        old = [self._sample(i) for i in range(self._n)]
        self._ring = array("d", bytes(2 * 8 * len(self._ring)))
        self._first = 0
        r = self._ring
        for i, sample in enumerate(old):
            for k in range(_WIDTH):
                r[i * _WIDTH + k] = sample[k]

    # -- odometry -------------------------------------------------------------------------------
    def add_odometry(self, t, x, y, theta):
        """One odometry sample (metres, radians, odometry frame) taken at time t."""
        n = self._n
        if n:
            last = self._last()
            if t < last[0]:
                return  # out of order: the history must stay sorted
            th = last[3] + wrap_angle(theta - last[3])
            s = last[4] + math.sqrt((x - last[1]) ** 2 + (y - last[2]) ** 2)
            turn = last[5] + abs(th - last[3])
        else:
            th, s, turn = theta, 0.0, 0.0
        if n * _WIDTH == len(self._ring):
            self._grow()
        j = self._at_index(n)
        r = self._ring
        r[j] = t
        r[j + 1] = x
        r[j + 2] = y
        r[j + 3] = th
        r[j + 4] = s
        r[j + 5] = turn
        n += 1
        # Keep history_s of samples (at least two, for interpolation).
        while n > 2 and self._time(1) < t - self.history_s:
            self._first = (self._first + 1) % (len(r) // _WIDTH)
            n -= 1
        self._n = n

    @property
    def initialised(self):
        return self.correction is not None

    @property
    def pose_time(self):
        """Time of the newest odometry (None without any)."""
        return self._time(self._n - 1) if self._n else None

    @property
    def odometry(self):
        """The newest odometry pose (x, y, theta unwrapped), or None."""
        if not self._n:
            return None
        h = self._last()
        return (h[1], h[2], h[3])

    @property
    def pose(self):
        """World pose (x, y, theta in (-pi, pi]) at pose_time; None until initialised."""
        if self.correction is None or not self._n:
            return None
        h = self._last()
        x, y, th = compose(self.correction, (h[1], h[2], h[3]))
        return (x, y, wrap_angle(th))

    def fix_age(self, now):
        """Seconds since the last accepted fix was taken (inf if none)."""
        return _INF if self.fix_time is None else now - self.fix_time

    def reset(self, x, y, theta, t=None):
        """Declare the world pose at the newest odometry sample (a known start pose).

        `t` (default: the newest odometry's time) counts as a fix time for fix_age().
        """
        if not self._n:
            raise ValueError("PoseFusion.reset: no odometry yet, add_odometry() first")
        h = self._last()
        self.correction = correction_for((x, y, theta), (h[1], h[2], h[3]))
        self.fix_time = h[0] if t is None else t
        self._fix_s, self._fix_turn = h[4], h[5]
        self._rejected = []

    # -- fixes ----------------------------------------------------------------------------------
    def _reject(self, reason):
        r = self.stats.rejected
        r[reason] = r.get(reason, 0) + 1
        return reason

    def _at(self, t):
        """Interpolated (x, y, th, s, turn) at t, or a rejection reason (str)."""
        n = self._n
        if not n:
            return "no_odometry"
        newest = self._time(n - 1)
        if t > newest:
            if t - newest > self.max_lead_s:
                return "future"
            return self._last()[1:]
        if t < self._time(0):
            return "too_old"
        i = n - 1
        while self._time(i - 1) > t:
            i -= 1
        a = self._sample(i - 1 if i > 0 else 0)
        b = self._sample(i)
        span = b[0] - a[0]
        f = (t - a[0]) / span if span > 0 else 1.0
        return tuple(a[k] + f * (b[k] - a[k]) for k in range(1, 6))

    def add_fix(self, t, x, y, theta=None, confidence=1.0):
        """An absolute pose fix (world frame) of the image taken at t.

        theta None: a position-only fix (the heading keeps its odometry-based estimate).
        Returns "initialised", "accepted", "reinitialised" or the rejection reason.
        """
        if not (finite(t) and finite(x) and finite(y) and finite(confidence)):
            return self._reject("not_finite")
        if theta is not None and not finite(theta):
            return self._reject("not_finite")
        if confidence < self.min_confidence:
            return self._reject("confidence")
        c = min(confidence, 1.0)
        at = self._at(t)
        if isinstance(at, str):
            return self._reject(at)
        odo = (at[0], at[1], at[2])
        if self.correction is None:
            if theta is None:
                return self._reject("needs_heading")
            self._accept_hard((x, y, theta), odo, at, t)
            return "initialised"
        px, py, pth = compose(self.correction, odo)
        ex, ey = x - px, y - py
        eth = 0.0 if theta is None else wrap_angle(theta - pth)
        gate = self.gate_m + self.drift_per_m * max(0.0, at[3] - self._fix_s)
        gate_th = self.gate_rad + self.drift_rad_per_rad * max(0.0, at[4] - self._fix_turn)
        if math.sqrt(ex * ex + ey * ey) > gate or abs(eth) > gate_th:
            return self._jump((x, y, pth + eth), odo, at, t)
        self._rejected = []
        k = self.gain * c
        new = (px + k * ex, py + k * ey, pth + k * eth)
        self.correction = correction_for(new, odo)
        self.last_innovation = (ex, ey, eth)
        self._mark(at, t)
        self.stats.accepted += 1
        return "accepted"

    def _jump(self, fix, odo, at, t):
        # A fix without heading implies the heading we already had: it can only reinitialise
        # the position part, which is what correction_for then does.
        self._rejected.append(correction_for(fix, odo))
        self._rejected = self._rejected[-self.reinit_after :]
        if len(self._rejected) >= self.reinit_after and self._consistent():
            self._accept_hard(fix, odo, at, t)
            self.stats.reinitialised += 1
            return "reinitialised"
        return self._reject("jump")

    def _consistent(self):
        # The fixes are taken at different odometry poses, so compare what each implies for
        # the robot's *current* odometry pose, not the raw correction parameters.
        h = self._last()
        here = (h[1], h[2], h[3])
        ref = compose(self._rejected[-1], here)
        for corr in self._rejected[:-1]:
            p = compose(corr, here)
            if math.sqrt((p[0] - ref[0]) ** 2 + (p[1] - ref[1]) ** 2) > self.gate_m:
                return False
            if abs(wrap_angle(p[2] - ref[2])) > self.gate_rad:
                return False
        return True

    def _accept_hard(self, fix, odo, at, t):
        self.correction = correction_for(fix, odo)
        self.last_innovation = None
        self._rejected = []
        self._mark(at, t)
        self.stats.accepted += 1

    def _mark(self, at, t):
        if self.fix_time is None or t > self.fix_time:
            self.fix_time = t
        self._fix_s, self._fix_turn = at[3], at[4]

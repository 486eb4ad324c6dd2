"""Pure-pursuit path follower for the differential-drive base (MicroPython-compatible).

    follower = PathFollower(max_v=0.3, max_w=1.0)
    follower.set_path([(x0, y0), (x1, y1), ...], goal_heading=None)   # metres, world frame
    v, w = follower.update(now, pose, pose_time, fix_time)           # m/s, rad/s
    for ev in follower.events(): ...                                 # FollowerChanged
    follower.state, follower.reason

`pose` is (x, y, theta) in the world frame (PoseFusion.pose) valid at `pose_time`; `fix_time` is
when the last absolute fix was taken (PoseFusion.fix_time), or None.  All times on one clock.

Steering: the lookahead point is `lookahead_m` further along the path than the robot's projection
on it (the projection only moves forward, so a path that doubles back is not short-cut); the arc
through it gives the curvature, w = curvature * v.  A target more than `rotate_in_place_rad` off
the heading (the start, a sharp corner) is turned towards on the spot first.  v is the least of
max_v, the speed that keeps the lateral acceleration under `lateral_accel`, max_w / curvature and
the speed from which the robot can still stop at the goal at `decel` (never below `creep_v`, so it
gets there); v and w then change by at most max_accel / max_w_accel per second (a turn speeds up
at w_spinup, the base's own SETRA: on the spot the nightstand's disc sweeps nothing new).  A new
path that leaves more than REALIGN_RAD (20 deg; from a standstill START_ALIGN_RAD, 6 deg) off the
robot's heading is not swept into (a replan round a chair pushed into the way turns away from
where the robot was going, and an arc from full speed carried it on towards the chair, to within
a centimetre): the robot brakes (at `brake`, the base's stop deceleration), turns towards the
path on the spot, then goes.  Within
`goal_tol_m` of the goal, once the goal is abeam or behind (or within half the tolerance), the
position is reached; then, if there is a goal heading, the robot turns (TURNING)
on the spot until within `heading_tol_rad`, and the state is ARRIVED.  An overshoot of the goal
by less than `reverse_zone_m` is corrected by backing up instead of turning round.

Safety ("any doubt -> stop the base"): update() returns (0, 0) and says why in `reason`:
  HOLDING / HOLDING_TURN (resume by themselves once the doubt is gone, from standstill under the
    ramps, into FOLLOWING / TURNING): "no_pose", "pose_stale" (pose older than max_pose_age_s),
    "no_fix", "fix_stale" (last absolute fix older than max_fix_age_s; max_fix_age_s=None drives
    on odometry alone)
  STOPPED (needs a new set_path()): "off_path" (farther than max_off_path_m from the path, or the
    path starts that far away), "commanded" (stop()) or the reason given to stop()
  IDLE, reason "no_path": nothing to follow yet.

One state variable, `state`, moved only through TRANSITIONS (by `_go`):

    any --set_path--> FOLLOWING                  any --stop--> STOPPED
    FOLLOWING --doubt--> HOLDING --clear--> FOLLOWING
    TURNING --doubt--> HOLDING_TURN --clear--> TURNING
    FOLLOWING --off_path--> STOPPED
    FOLLOWING --at_goal--> TURNING (a goal heading to turn to)
    FOLLOWING | TURNING --arrive--> ARRIVED

The two holding states are what a hold resumes (the way there, or the final turn): the state
says it, not a second variable.  Events (`events()` returns and clears them, oldest first):
FollowerChanged(old, new, reason) for every transition, except a doubt that goes on unchanged
(the same hold for the same reason on every update).  Errors (PathError for a bad
path or goal, FollowerError for a bad setting or a transition the table does not have) carry a
short `reason` word.
"""

import math

from .angles import finite, wrap_angle

_NOTHING = ()

# -- states (the one state variable's values) -----------------------------------------------------
IDLE = "idle"  # no path yet
FOLLOWING = "following"  # on the way along the path
TURNING = "turning"  # at the goal position, turning to the goal heading
ARRIVED = "arrived"  # done: (0, 0) until a new path
HOLDING = "holding"  # on the way, but a doubt (pose, fix): (0, 0), resumes FOLLOWING by itself
HOLDING_TURN = "holding_turn"  # the same during the final turn: resumes TURNING
STOPPED = "stopped"  # stop() or off the path: (0, 0) until a new path

STATES = (IDLE, FOLLOWING, TURNING, ARRIVED, HOLDING, HOLDING_TURN, STOPPED)

# A new path that leaves more than this off the robot's heading is turned to on the spot first;
# from a standstill, more than START_ALIGN_RAD: an arc from rest swings the nightstand off the
# path towards the lookahead point, and the turn on the spot speeds up at w_spinup.
REALIGN_RAD = 0.35
START_ALIGN_RAD = 0.1

# -- inputs ---------------------------------------------------------------------------------------
SET_PATH = "set_path"
STOP = "stop"
DOUBT = "doubt"
CLEAR = "clear"
OFF_PATH = "off_path"
AT_GOAL = "at_goal"
ARRIVE = "arrive"

TRANSITIONS = {
    (FOLLOWING, DOUBT): HOLDING,
    (HOLDING, DOUBT): HOLDING,  # the reason may change (no_fix -> fix_stale)
    (HOLDING, CLEAR): FOLLOWING,
    (TURNING, DOUBT): HOLDING_TURN,
    (HOLDING_TURN, DOUBT): HOLDING_TURN,
    (HOLDING_TURN, CLEAR): TURNING,
    (FOLLOWING, OFF_PATH): STOPPED,
    (FOLLOWING, AT_GOAL): TURNING,
    (FOLLOWING, ARRIVE): ARRIVED,
    (TURNING, ARRIVE): ARRIVED,
}
for _s in STATES:
    TRANSITIONS[(_s, SET_PATH)] = FOLLOWING
    TRANSITIONS[(_s, STOP)] = STOPPED


def _ramp(value, target, rate, dt):
    step = rate * dt
    if target > value + step:
        return value + step
    if target < value - step:
        return value - step
    return target


def _clip(v, lim):
    return max(-lim, min(lim, v))


class FollowerError(ValueError):
    """A setting the follower cannot take, or a transition its table does not have; `reason` is
    a short word (bad_setting, bad_transition, bad_path)."""

    def __init__(self, reason, message):
        super().__init__(message)
        self.reason = reason


class PathError(FollowerError):
    """A path or goal given to the follower is not usable (the message says why)."""

    def __init__(self, message):
        FollowerError.__init__(self, "bad_path", message)


# -- events ---------------------------------------------------------------------------------------
class FollowerChanged:
    """The follower went from `old` to `new` (a state above) because of `reason` ("" when there
    is nothing to say: a new path, the goal reached, a doubt cleared)."""

    def __init__(self, old, new, reason):
        self.old = old
        self.new = new
        self.reason = reason

    def __repr__(self):
        return "FollowerChanged(%s -> %s: %s)" % (self.old, self.new, self.reason)


class PathFollower:
    """Pure pursuit with limits and safety stops; see the module docstring."""

    def __init__(
        self,
        max_v=0.3,
        max_w=1.0,
        max_accel=0.3,
        max_w_accel=1.5,
        decel=0.2,
        lateral_accel=0.3,
        lookahead_m=0.35,
        goal_tol_m=0.03,
        heading_tol_rad=0.05,
        max_off_path_m=0.4,
        max_pose_age_s=0.5,
        max_fix_age_s=2.0,
        rotate_in_place_rad=0.9,
        creep_v=0.03,
        turn_gain=2.0,
        min_turn_w=0.1,
        reverse_zone_m=0.15,
        brake=None,
        w_spinup=None,
    ):
        for name, value in (
            ("max_v", max_v),
            ("max_w", max_w),
            ("max_accel", max_accel),
            ("max_w_accel", max_w_accel),
            ("decel", decel),
            ("lookahead_m", lookahead_m),
            ("goal_tol_m", goal_tol_m),
            ("heading_tol_rad", heading_tol_rad),
            ("max_pose_age_s", max_pose_age_s),
            ("brake", max_accel if brake is None else brake),
            ("w_spinup", max_w_accel if w_spinup is None else w_spinup),
        ):
            if not finite(value) or value <= 0:
                raise FollowerError(
                    "bad_setting", "PathFollower: %s = %r must be a number > 0" % (name, value)
                )
        self.max_v = max_v
        self.max_w = max_w
        self.max_accel = max_accel
        self.max_w_accel = max_w_accel  # slowing a turn, and the stop profile of _turn
        self.w_spinup = max_w_accel if w_spinup is None else w_spinup  # speeding one up
        self.decel = decel
        self.lateral_accel = lateral_accel
        self.lookahead_m = lookahead_m
        self.goal_tol_m = goal_tol_m
        self.heading_tol_rad = heading_tol_rad
        self.max_off_path_m = max_off_path_m
        self.max_pose_age_s = max_pose_age_s
        self.max_fix_age_s = max_fix_age_s
        self.rotate_in_place_rad = rotate_in_place_rad
        self.creep_v = creep_v
        self.turn_gain = turn_gain
        self.min_turn_w = min_turn_w
        self.reverse_zone_m = reverse_zone_m
        # how hard it brakes for a new path that turns away (the base's own stop deceleration:
        # an obstacle that caused a replan is usually ahead); None: max_accel
        self.brake = max_accel if brake is None else brake
        self.state = IDLE
        self.reason = "no_path"
        self._events = []
        self.off_path_m = 0.0
        self.remaining_m = 0.0
        self._pts = None
        self._cum = None
        self._goal_heading = None
        self._fresh = False  # the path has not met the robot's pose yet
        self._realign = False
        self._seg = 0
        self._s = 0.0
        self._v = 0.0  # last command, for the ramps
        self._w = 0.0
        self._t = None

    # -- commands -------------------------------------------------------------------------------
    def set_path(self, points, goal_heading=None):
        """Follow `points` ([(x, y), ...] metres, world frame, >= 1 point) to its last point."""
        pts = []
        try:
            items = list(points)
        except TypeError:
            raise PathError("path must be a list of (x, y) points") from None
        for i, p in enumerate(items):
            try:
                x, y = p
            except (TypeError, ValueError):
                raise PathError("path point %d must be an (x, y) pair, got %r" % (i, p)) from None
            if not (finite(x) and finite(y)):
                raise PathError("path point %d = %r: coordinates must be finite numbers" % (i, p))
            x, y = float(x), float(y)
            if pts and abs(pts[-1][0] - x) < 1e-6 and abs(pts[-1][1] - y) < 1e-6:
                continue  # a repeated point is a zero-length segment: no direction
            pts.append((x, y))
        if not pts:
            raise PathError("path is empty: give at least the goal point")
        if goal_heading is not None and not finite(goal_heading):
            raise PathError("goal_heading = %r: must be a finite angle or None" % (goal_heading,))
        self._pts = pts
        self._cum = None
        self._goal_heading = None if goal_heading is None else wrap_angle(goal_heading)
        self._fresh = True
        self._realign = True  # until the heading first agrees with the new path
        self._seg = 0
        self._s = 0.0
        self._go(SET_PATH, "")

    def stop(self, reason="commanded"):
        """Stop now and forget the path (the next update() returns (0, 0))."""
        self._pts = None
        self._v = self._w = 0.0
        self._go(STOP, reason)

    def pause(self):
        """The base was stopped from outside (the safety supervisor): keep the path, but ramp up
        again from standstill when updates resume, not from the last command."""
        self._v = self._w = 0.0

    @property
    def path(self):
        """A copy of the path being followed (None: none)."""
        return None if self._pts is None else list(self._pts)

    @property
    def has_path(self):
        """Whether there is a path (no copy: the control loop asks this on every pass)."""
        return self._pts is not None

    @property
    def command(self):
        """The last (v, w) returned."""
        return (self._v, self._w)

    def events(self):
        """What happened since the last call, oldest first (nothing allocated when empty)."""
        out = self._events
        if not out:
            return _NOTHING
        self._events = []
        return out

    # -- the machine ----------------------------------------------------------------------------
    def _go(self, what, reason):
        old = self.state
        new = TRANSITIONS.get((old, what))
        if new is None:
            raise FollowerError("bad_transition", "path follower: %s is not possible in %s"
                                % (what, old))  # fmt: skip
        if what == DOUBT and new == old and reason == self.reason:
            return  # the same hold goes on: said once, when it began
        self.state = new
        self.reason = reason
        self._events.append(FollowerChanged(old, new, reason))

    def _halt(self, what, reason):
        """(0, 0) now, after the transition `what` (None: the state stays as it is)."""
        self._v = self._w = 0.0
        if what is not None:
            self._go(what, reason)
        return (0.0, 0.0)

    # -- the loop -------------------------------------------------------------------------------
    def _doubt(self, now, pose, pose_time, fix_time):
        """Why the pose cannot be trusted now (None: it can)."""
        if pose is None or pose_time is None:
            return "no_pose"
        if now - pose_time > self.max_pose_age_s:
            return "pose_stale"
        if self.max_fix_age_s is not None:
            if fix_time is None:
                return "no_fix"
            if now - fix_time > self.max_fix_age_s:
                return "fix_stale"
        x, y, th = pose
        if not (finite(x) and finite(y) and finite(th)):
            return "no_pose"
        return None

    def update(self, now, pose, pose_time, fix_time=None):
        """(v m/s, w rad/s) to command now; see the module docstring for the stop reasons."""
        dt = 0.1 if self._t is None else max(0.0, min(0.5, now - self._t))
        self._t = now
        state = self.state
        if state == IDLE or state == STOPPED or state == ARRIVED:
            return self._halt(None, "")
        doubt = self._doubt(now, pose, pose_time, fix_time)
        if doubt is not None:
            return self._halt(DOUBT, doubt)
        if state == HOLDING or state == HOLDING_TURN:
            self._go(CLEAR, "")
        x, y, th = pose
        if self._fresh:
            if not self._attach(x, y):
                self._pts = None
                return self._halt(OFF_PATH, "off_path")
        if self.state == TURNING:
            return self._turn(th, dt)
        return self._follow(x, y, th, dt)

    def _attach(self, x, y):
        """First pose for a new path: start it at the robot (or refuse a path that is far)."""
        pts = self._pts
        d = math.sqrt((pts[0][0] - x) ** 2 + (pts[0][1] - y) ** 2)
        if len(pts) > 1:
            # The room gateway plans from where it saw the robot: its path may start a little
            # behind or beside it.  The nearest point of the first segment is where we are.
            d = min(d, _seg_dist(pts[0], pts[1], x, y)[0])
        if len(pts) == 1 or d > 0.01:
            if len(pts) > 1 and d > self.max_off_path_m:
                self.off_path_m = d
                return False
            if math.sqrt((pts[0][0] - x) ** 2 + (pts[0][1] - y) ** 2) > 0.01:
                pts.insert(0, (x, y))
        cum = [0.0]
        for i in range(1, len(pts)):
            a, b = pts[i - 1], pts[i]
            cum.append(cum[-1] + math.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2))
        self._cum = cum
        self._fresh = False
        return True

    def _project(self, x, y):
        """Nearest point on the path ahead of the last projection: (distance, s)."""
        pts, cum = self._pts, self._cum
        best = None
        i = self._seg
        # Look at most a lookahead and a bit further on, so that a later part of the path that
        # passes close by does not capture the robot.
        horizon = self._s + 2.0 * self.lookahead_m + 0.2
        while i < len(pts) - 1 and cum[i] <= horizon:
            d, f = _seg_dist(pts[i], pts[i + 1], x, y)
            if best is None or d < best[0] - 1e-9:
                best = (d, i, cum[i] + f * (cum[i + 1] - cum[i]))
            i += 1
        if best is None:  # one-point path after attach cannot happen (attach adds the robot)
            return 0.0, cum[-1]
        self._seg = best[1]
        self._s = max(self._s, best[2])
        return best[0], self._s

    def _point_at(self, s):
        pts, cum = self._pts, self._cum
        if s >= cum[-1]:
            return pts[-1]
        i = self._seg
        while i < len(pts) - 2 and cum[i + 1] < s:
            i += 1
        span = cum[i + 1] - cum[i]
        f = (s - cum[i]) / span if span > 0 else 1.0
        a, b = pts[i], pts[i + 1]
        return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))

    def _follow(self, x, y, th, dt):
        off, s = self._project(x, y)
        self.off_path_m = off
        if off > self.max_off_path_m:
            self._pts = None
            return self._halt(OFF_PATH, "off_path")
        goal = self._pts[-1]
        gdx, gdy = goal[0] - x, goal[1] - y
        d_goal = math.sqrt(gdx * gdx + gdy * gdy)
        self.remaining_m = max(d_goal, self._cum[-1] - s)
        c, sn = math.cos(th), math.sin(th)
        # Within the tolerance, creep on until the goal is abeam or behind (or very close):
        # stopping at the edge of the circle would leave the whole tolerance as error.
        if d_goal < self.goal_tol_m and (c * gdx + sn * gdy <= 0 or d_goal < self.goal_tol_m / 2):
            if self._goal_heading is None:
                return self._halt(ARRIVE, "")
            self._go(AT_GOAL, "")
            return self._turn(th, dt)
        if self._cum[-1] - s < self.lookahead_m:
            tx, ty = gdx, gdy  # the lookahead point has reached the goal
        else:
            p = self._point_at(s + self.lookahead_m)
            tx, ty = p[0] - x, p[1] - y
        # The target in the robot's frame.
        rx = c * tx + sn * ty
        ry = -sn * tx + c * ty
        dist2 = rx * rx + ry * ry
        kappa = 2.0 * ry / dist2 if dist2 > 1e-12 else 0.0
        alpha = math.atan2(ry, rx)
        # Slow enough to stop at the edge of the goal circle, then creep in: the base answers
        # a command ~0.1-0.2 s late, so arriving fast would overshoot by centimetres.
        v_stop = max(
            self.creep_v, math.sqrt(2.0 * self.decel * max(0.0, d_goal - self.goal_tol_m / 2))
        )
        if rx < 0 and d_goal < self.reverse_zone_m:
            # Overshot the goal by a little: back up to it instead of turning round.
            v_t = -min(self.max_v, v_stop)
            if abs(kappa) > 1e-9:  # an arc the turn rate can follow, or it circles the goal
                v_t = max(v_t, -self.max_w / abs(kappa))
            w_t = _clip(kappa * v_t, self.max_w)
        elif self._realign and abs(alpha) > (
            START_ALIGN_RAD if abs(self._v) < self.creep_v else REALIGN_RAD
        ):
            # A new path that leaves the way the robot is going: no sweeping arc at speed
            # into it (the old heading is where the obstacle that caused it usually is):
            # brake, turn on the spot, then go.
            v_t = 0.0
            w_t = _clip(self.turn_gain * alpha, self.max_w) if abs(self._v) < self.creep_v else 0.0
            self._v = _ramp(self._v, 0.0, self.brake, dt)
        elif abs(alpha) > self.rotate_in_place_rad:
            v_t = 0.0
            w_t = _clip(self.turn_gain * alpha, self.max_w)
        else:
            self._realign = False
            v_t = min(self.max_v, v_stop)
            if abs(kappa) > 1e-9:
                v_t = min(v_t, math.sqrt(self.lateral_accel / abs(kappa)), self.max_w / abs(kappa))
            w_t = kappa * v_t
        self._v = _ramp(self._v, v_t, self.max_accel, dt)
        # Keep the arc's curvature with the ramped speed (w follows v), except on the spot.
        if v_t != 0.0:
            w_t = _clip(kappa * self._v, self.max_w)
        self._w = self._ramp_w(w_t, dt)
        return (self._v, self._w)

    def _ramp_w(self, target, dt):
        w = self._w
        if abs(target) > abs(w) and (w == 0.0 or (w > 0) == (target > 0)):
            return _ramp(w, target, self.w_spinup, dt)
        return _ramp(w, target, self.max_w_accel, dt)

    def _turn(self, th, dt):
        err = wrap_angle(self._goal_heading - th)
        if abs(err) < self.heading_tol_rad:
            return self._halt(ARRIVE, "")
        # The fastest turn that can still stop at the heading at max_w_accel (with a margin for
        # the base's lag), not slower than min_turn_w so that it gets there.
        w_mag = max(self.min_turn_w, min(self.max_w, math.sqrt(self.max_w_accel * abs(err))))
        w_t = w_mag if err > 0 else -w_mag
        self._v = _ramp(self._v, 0.0, self.max_accel, dt)
        self._w = self._ramp_w(w_t, dt)
        return (self._v, self._w)


def _seg_dist(a, b, x, y):
    """(distance from (x, y) to segment a-b, fraction 0..1 of the nearest point along it)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    n2 = dx * dx + dy * dy
    f = ((x - a[0]) * dx + (y - a[1]) * dy) / n2 if n2 > 0 else 0.0
    f = max(0.0, min(1.0, f))
    px, py = a[0] + f * dx, a[1] + f * dy
    return math.sqrt((x - px) ** 2 + (y - py) ** 2), f

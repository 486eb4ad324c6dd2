"""Closed loop: PathFollower + PoseFusion + BaseSession against the emulated Pioneer, in real time.

Pose fixes are what the ceiling camera would send: the emulator's *true* pose, taken every 0.2 s,
with noise, delivered 150 ms after the moment they describe.  Accuracy is judged against the true
pose, never against the robot's own estimate.
"""

from __future__ import annotations

import math
import random
import time

import pytest

from host.robot.base import Odometry
from host.robot.follower import PathFollower
from host.robot.odometry import PoseFusion, wrap_angle
from host.robot.serial_io import BaseSerial
from sim_devices.pioneer import PioneerEmulator
from sim_devices.robot_base import BaseParams, Pose

NO_DRIFT = dict(
    wheel_scale=(0.0, 0.0),
    track_scale=0.0,
    odo_slip_sd=0.0,
    odo_rot_slip_sd=0.0,
)
# Much worse than a healthy P3-AT (4 % / 2 % wheel scale errors, a 5 % track error): the fixes
# must be doing the work.
DRIFT = dict(
    wheel_scale=(0.05, 0.03),
    track_scale=0.05,
    odo_slip_sd=0.004,
    odo_rot_slip_sd=0.03,
)
START = Pose(1.0, 1.0, 0.0)
L_PATH = [(1.0, 1.0), (1.8, 1.0), (1.8, 1.5)]
GOAL_HEADING = math.pi


class Rig:
    """The robot gateway's loop as the demo runs it, plus a fake camera fed by the truth."""

    def __init__(self, tmp_path, odo, seed=1, fix_delay_s=0.15, fix_period_s=0.2, **follower):
        self.emu = PioneerEmulator(
            str(tmp_path / "pioneer"), params=BaseParams(**odo), pose=START, seed=seed
        ).start()
        self.link = BaseSerial(self.emu.path)
        self.fusion = PoseFusion()
        self.follower = PathFollower(**follower)
        self.rng = random.Random(seed)
        self.fix_delay_s = fix_delay_s
        self.fix_period_s = fix_period_s
        self.fixes_on = True
        self._pending: list[tuple[float, tuple]] = []
        self._next_fix = 0.0
        self.commands: list[tuple[float, float, float, str]] = []  # (t, v, w, follower state)
        self.first_odometry_world = None  # the odometry's start, mapped by the first fix

    def close(self):
        self.link.close()
        self.emu.stop()

    def _camera(self, now):
        if self.fixes_on and now >= self._next_fix:
            self._next_fix = now + self.fix_period_s
            p = self.emu.true_pose()
            fix = (
                now,
                p.x + self.rng.gauss(0, 0.01),
                p.y + self.rng.gauss(0, 0.01),
                p.theta + self.rng.gauss(0, 0.02),
            )
            self._pending.append((now + self.fix_delay_s, fix))
        while self._pending and self._pending[0][0] <= now:
            _, (t, x, y, th) = self._pending.pop(0)
            self.fusion.add_fix(t, x, y, th, confidence=0.8)

    def run(self, seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            events = self.link.step()
            now = time.monotonic()
            self._camera(now)
            for info in events:
                if not isinstance(info, Odometry):
                    continue
                self.fusion.add_odometry(info.t, *info.pose_m)
                f = self.fusion
                v, w = self.follower.update(now, f.pose, f.pose_time, f.fix_time)
                self.commands.append((now, v, w, self.follower.state))
                self.link.session.set_velocity(v * 1000.0, math.degrees(w))
            if until is not None and until():
                return True
        return False

    def connect(self):
        assert self.run(3.0, until=lambda: self.fusion.initialised), (
            f"no connection / first fix: base {self.link.session.state}, "
            f"error {self.link.last_error}"
        )


def _errors(rig):
    true = rig.emu.true_pose()
    goal = L_PATH[-1]
    return (
        math.hypot(true.x - goal[0], true.y - goal[1]),
        abs(wrap_angle(true.theta - GOAL_HEADING)),
        true,
    )


# Exact odometry in make soak only: the drift case is the harder one, and the robot gateway's
# tests drive the same follower to the goal on the emulated home in make test.
@pytest.mark.parametrize(
    "odo", [pytest.param(NO_DRIFT, marks=pytest.mark.slow), DRIFT], ids=["no_drift", "drift"]
)
def test_follows_an_l_shaped_path_to_the_goal(tmp_path, odo, held):
    rig = Rig(tmp_path, odo)
    try:
        rig.connect()
        rig.follower.set_path(L_PATH, goal_heading=GOAL_HEADING)
        arrived = rig.run(16.0, until=lambda: rig.follower.state == "arrived")
        assert arrived, f"follower {rig.follower.state} {rig.follower.reason}"
        rig.run(0.6)  # the base's own deceleration finishes
        pos_err, head_err, true = _errors(rig)
        print(f"\n{odo is DRIFT and 'drift' or 'no drift'}: final error {pos_err * 100:.1f} cm, "
              f"{math.degrees(head_err):.1f} deg, true {true}")  # fmt: skip
        # The README's 0.5 cm (exact odometry) and 0.7-0.9 cm (5 % drift), with room for noise
        # (three runs at a load of 9 on 2 cores: 0.47-0.50 cm and 0.74-0.87 cm).
        how, bound = ("5 % drift", 0.015) if odo is DRIFT else ("exact odometry", 0.010)
        held(f"L path ({how}): final error from the goal", pos_err, "<", bound, "m")
        assert head_err < math.radians(4)
        assert rig.emu.collisions == 0
        # Limits held: speeds and per-update changes of what was commanded.
        vs = [c[1] for c in rig.commands]
        ws = [c[2] for c in rig.commands]
        assert max(abs(v) for v in vs) <= rig.follower.max_v + 1e-9
        assert max(abs(w) for w in ws) <= rig.follower.max_w + 1e-9
        for a, b in zip(rig.commands, rig.commands[1:], strict=False):
            dt = min(0.5, b[0] - a[0])
            assert abs(b[1] - a[1]) <= rig.follower.max_accel * dt + 1e-6
        if odo is DRIFT:
            # The odometry alone would have ended far off: the fixes did the correcting.
            odo_pose = rig.emu.odometry()
            c = rig.fusion.stats
            assert c.accepted > 20
            true_start_to_end = math.hypot(true.x - START.x, true.y - START.y)
            odo_start_to_end = math.hypot(odo_pose.x, odo_pose.y)
            odo_heading_err = abs(wrap_angle(odo_pose.theta - (true.theta - START.theta)))
            drift = abs(true_start_to_end - odo_start_to_end) + odo_heading_err
            print(f"odometry drift over the run: {drift:.3f} (m + rad)")
            # 0.05-0.1 measured: on an L the two legs' heading errors partly cancel; what it
            # must show is that uncorrected odometry would end centimetres off, not millimetres
            assert drift > 0.03
    finally:
        rig.close()


@pytest.mark.slow  # make test: test_robot_gateway_core holds the base on a stale fix
def test_the_base_stops_when_the_fixes_stop(tmp_path):
    rig = Rig(tmp_path, DRIFT, max_fix_age_s=1.0)
    try:
        rig.connect()
        rig.follower.set_path([(1.0, 1.0), (4.0, 1.0)])
        rig.run(1.5)
        assert rig.emu.velocity()[0] > 0.15, "it should be driving along the path by now"
        rig.fixes_on = False
        cut = time.monotonic()
        rig.run(2.4)
        assert rig.follower.state == "holding"
        assert rig.follower.reason == "fix_stale"
        assert rig.emu.velocity() == pytest.approx((0.0, 0.0), abs=1e-3)
        # Motion was commanded only while the last fix was fresh enough (its image is
        # fix_delay older than its arrival, so the follower gave up within max_fix_age_s).
        last_motion = max(t for t, v, w, _ in rig.commands if v or w)
        assert last_motion - cut < 1.0
        # And once the fixes come back, it drives on.
        rig.fixes_on = True
        rig.run(1.5)
        assert rig.follower.state == "following"
        assert rig.emu.velocity()[0] > 0.1
    finally:
        rig.close()

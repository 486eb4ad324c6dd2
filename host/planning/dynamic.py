"""Keeping the current path as the obstacle map changes: re-validate, and replan only for a reason.

On every new obstacle map the planner is updated (a small change patched in, a big one rebuilt:
milliseconds either way) and the part of the current path still ahead of the robot is checked
against it.  The robot switches to a new path only when

- the current one is blocked (or no longer keeps the robot's clearance), or
- the new one is at least `switch_gain` (15 %) and `MIN_SAVING_M` shorter than what is left of
  the current one, and the robot is not already at the goal (within `AT_GOAL_M`).

The hysteresis is what stops flip-flopping: two routes of similar length, nudged back and forth
by camera noise, never make the robot turn round; and a robot finishing its trip (a few
centimetres short of the goal, or turning to its heading there) is not sent a "shorter" path of
no length at all.

"Keeps the robot's clearance" is the path's: its radius, the margin and the tracking allowance.
The robot itself may be a little inside that (the allowance is there for tracking, and a path
hugs it on every corner): the way back onto the path from where it is, at most `MAX_LEAD_M` long,
needs only the robot's body to clear; the way into a goal inside the allowance (the planner's
climb, reversed, at most `MAX_TAIL_M`) needs radius + margin; everything else the full clearance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grid import GridFrame
from .metric import MetricPath, RoomPlanner
from .sight import polyline_length

SWITCH_GAIN = 0.15
MIN_SAVING_M = 0.3  # a shorter way must save at least this much as well (a robot's width)
AT_GOAL_M = 0.10  # this near the goal the trip is ending: no switch for a shorter way
MAX_LEAD_M = 0.15  # the longest way back onto the path that may lie inside the margin
MAX_TAIL_M = 0.15  # the longest way into the goal that may lie inside the tracking allowance


@dataclass(frozen=True)
class Update:
    path: MetricPath  # the path to follow from now on
    changed: bool  # True when it differs from the one before
    reason: str  # "new goal", "kept", "blocked", "shorter", "no path"


class PathKeeper:
    def __init__(
        self,
        frame: GridFrame,
        robot_radius: float,
        margin: float = 0.05,
        switch_gain: float = SWITCH_GAIN,
        pose_tolerance: float = 0.0,
        tracking: float = 0.0,
    ) -> None:
        self.frame = frame
        self.pose_tolerance = pose_tolerance  # see RoomPlanner
        self.robot_radius = robot_radius
        self.margin = margin
        self.tracking = tracking
        self.switch_gain = switch_gain
        self.planner: RoomPlanner | None = None
        self.path: MetricPath | None = None
        self.goal: tuple[float, float] | None = None

    def set_map(self, blocked: np.ndarray) -> None:
        self.planner = RoomPlanner(blocked, self.frame, self.robot_radius, self.margin,
                                   pose_tolerance=self.pose_tolerance,
                                   tracking=self.tracking)  # fmt: skip

    def set_goal(self, start: tuple[float, float], goal: tuple[float, float]) -> Update:
        assert self.planner is not None, "set_map first"
        self.goal = goal
        self.path = self.planner.plan(start, goal)
        return Update(self.path, True, "new goal" if self.path.found else "no path")

    def adopt(self, goal: tuple[float, float], path: MetricPath) -> Update:
        """Keep `path` (planned by another keeper, to `goal`) as this one's current path: from
        now on it is what update() re-validates."""
        assert self.planner is not None, "set_map first"
        self.goal, self.path = goal, path
        return Update(path, False, "kept")

    def update(self, blocked: np.ndarray, position: tuple[float, float] | None = None) -> Update:
        """A new obstacle map; `position` is where the robot is now (default: the path's start).

        A small change is patched into the planner (see patch.py), a big one rebuilds it."""
        if self.planner is None or self.planner.blocked.shape != np.shape(blocked):
            self.set_map(blocked)
        else:
            self.planner.update(blocked)
        assert self.planner is not None
        if self.path is None or self.goal is None:
            return Update(MetricPath(False, message="no goal"), False, "kept")
        if not self.path.found:  # nothing to keep: try again on the new map
            return self.set_goal(position or self._start(), self.goal)
        here = position if position is not None else self._start()
        ahead = remaining(self.path.points, here)
        if not self._keeps_clear(ahead):
            self.path = self.planner.plan(here, self.goal)
            return Update(self.path, True, "blocked" if self.path.found else "no path")
        if np.hypot(here[0] - self.goal[0], here[1] - self.goal[1]) <= AT_GOAL_M:
            return Update(self.path, False, "kept")
        left = polyline_length(ahead)
        fresh = self.planner.plan(here, self.goal)
        saving = left - fresh.length
        if fresh.found and saving >= max(self.switch_gain * left, MIN_SAVING_M):
            self.path = fresh
            return Update(fresh, True, "shorter")
        return Update(self.path, False, "kept")

    def _keeps_clear(self, ahead: np.ndarray) -> bool:
        """The path ahead keeps the robot's clearance, but for a short way onto it from inside
        the margin that clears the robot's body, and a short way into the goal that keeps radius
        + margin (see the module doc)."""
        pl = self.planner
        assert pl is not None
        pts = self.frame.to_units(ahead)
        if len(pts) < 2 or pl.is_clear_units(pts):
            return pl.is_clear_units(pts)
        clear = pl.grid.index.sight.visible(pts[:-1], pts[1:])
        seg = np.hypot(*np.diff(np.asarray(ahead, dtype=float), axis=0).T)
        done = np.cumsum(seg)  # metres along the path to each segment's end
        bad = np.flatnonzero(~clear)
        lead = bad[done[bad] <= MAX_LEAD_M]
        tail = bad[done[-1] - (done[bad] - seg[bad]) <= MAX_TAIL_M]
        if len(np.setdiff1d(bad, np.union1d(lead, tail))):
            return False
        cell = self.frame.cell_size
        if len(lead) and pl.clearance_units(pts[: lead.max() + 2]) * cell < self.robot_radius:
            return False
        rest = np.setdiff1d(tail, lead)
        return not len(rest) or pl.clearance_units(pts[rest.min() :]) * cell >= pl.kept - 1e-9

    def _start(self) -> tuple[float, float]:
        assert self.path is not None
        x, y = self.path.points[0]
        return float(x), float(y)


def remaining(points: np.ndarray, here: tuple[float, float]) -> np.ndarray:
    """The part of a polyline after the point on it nearest to `here`, starting at `here`."""
    p = np.asarray(points, dtype=float)
    h = np.asarray(here, dtype=float)
    if len(p) < 2:
        return np.stack([h, h])
    a, b = p[:-1], p[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", h - a, ab) / np.maximum((ab * ab).sum(1), 1e-12), 0, 1)
    foot = a + t[:, None] * ab
    k = int(np.argmin(((foot - h) ** 2).sum(1)))
    return np.concatenate([h[None, :], foot[k : k + 1], p[k + 1 :]])

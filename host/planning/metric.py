"""The planner in metres, for the room: a robot of some radius plus a safety margin.

    planner = RoomPlanner(blocked, GridFrame(cell_size=0.02), robot_radius=0.30, margin=0.05)
    path = planner.plan((0.5, 0.5), (3.2, 2.4))
    path.found, path.points (metres), path.length, path.clearance, path.message

An unreachable goal is a result, never an exception: `found` is False and `message` says why, with
the place and width of the gap that stopped the robot when that is the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import diagnose, escape
from .grid import GridFrame
from .planner import GridPath, GridPlanner
from .sight import polyline_length


@dataclass(frozen=True)
class Gap:
    x: float  # metres, the narrowest point of the widest way through
    y: float
    width: float  # metres: twice the clearance there
    needed: float  # metres: the robot's diameter plus margins


@dataclass(frozen=True)
class MetricPath:
    found: bool
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # metres
    length: float = 0.0  # metres
    clearance: float = 0.0  # metres from the path to the nearest obstacle (grid resolution)
    message: str = ""
    gap: Gap | None = None
    # Points [0, escape) are the way out of the robot's own radius (a start the camera puts a few
    # cm into an obstacle: see RoomPlanner.plan), to be driven slowly; 0 when the start is clear.
    escape: int = 0


class RoomPlanner:
    def __init__(
        self,
        blocked: np.ndarray,
        frame: GridFrame,
        robot_radius: float,
        margin: float = 0.05,
        pose_tolerance: float = 0.0,
    ) -> None:
        """`blocked`: bool grid [row, column], True where an obstacle is (walls, furniture).
        `pose_tolerance`: metres the camera's fix may be off by; a start that far inside the
        robot's radius is taken as the fix's error, not a collision (see `plan`)."""
        self.frame = frame
        self.blocked = np.asarray(blocked, dtype=bool)
        self.radius = robot_radius  # metres: closer than this to an obstacle is a collision
        self.pose_tolerance = pose_tolerance
        self.needed = robot_radius + margin  # metres from the robot's centre to any obstacle
        self.grid = GridPlanner(~self.blocked, required=self.needed / frame.cell_size)

    def update(self, blocked: np.ndarray) -> str:
        """A new obstacle map: "unchanged", "patched" (a small change) or "rebuilt"."""
        self.blocked = np.asarray(blocked, dtype=bool)
        return self.grid.update(~self.blocked)

    @property
    def roadmap(self):
        return self.grid.roadmap

    def plan(self, start: tuple[float, float], goal: tuple[float, float]) -> MetricPath:
        """A start inside the margin but clear of the robot's body (tracking, a fix a little off)
        begins with the way out of the margin (escape.py).  A start inside the body by at most
        `pose_tolerance` is the camera's error near a wall (the robot is not in the wall): the
        path begins with the same climb, and `escape` says how many points that leg has, for
        the robot to drive slowly.  Deeper inside the body it is refused: no motion."""
        cs, cg = self.frame.cell_of(start), self.frame.cell_of(goal)
        way_out: list[tuple[int, int]] = []  # padded (row, column) cells, the start's first
        escape_n = 0
        for name, xy, cell in (("start", start, cs), ("goal", goal, cg)):
            problem = self._where_problem(name, xy, cell, way_out if name == "start" else None)
            if problem:
                return MetricPath(False, message=problem)
        if way_out:
            cs = (way_out[-1][1] - 1, way_out[-1][0] - 1)  # the first cell of full clearance
        res = self.grid.plan(cs, cg)
        if not res.found:
            return self._no_path(cs, cg, res)
        # Start and goal themselves, not their cell centres (each is within half a cell).
        pts = res.points.copy()
        if way_out:
            pts[-1] = self.frame.to_units(goal)
            if not self.is_clear_units(pts):
                pts = res.points
            # Straight out when the body clears that segment, else cell by cell up the climb.
            here = self.frame.to_units(start)[None, :]
            body = self.radius / self.frame.cell_size
            if self.clearance_units(np.concatenate([here, pts[:1]])) < body:
                centres = np.array([(c - 0.5, r - 0.5) for r, c in way_out[1:-1]]).reshape(-1, 2)
                here = np.concatenate([here, centres])
            pts = np.concatenate([here, pts])
            if self._clearance_at(way_out[0]) < self.radius:
                escape_n = len(here) + 1  # up to the first point of full clearance
        else:
            pts[0], pts[-1] = self.frame.to_units(start), self.frame.to_units(goal)
            if not self.is_clear_units(pts):
                pts = res.points  # the exact end points cut a corner: keep the centres
        world = self.frame.to_world(pts)
        return MetricPath(
            True,
            world,
            polyline_length(world),
            self.clearance_units(pts) * self.frame.cell_size,
            escape=escape_n,
        )

    # -- checks used by the dynamic planner -----------------------------------------------------

    def is_clear(self, points: np.ndarray) -> bool:
        """True when every segment keeps the robot's clearance on the current map."""
        return self.is_clear_units(self.frame.to_units(points))

    def is_clear_units(self, pts: np.ndarray) -> bool:
        if len(pts) == 1:
            pts = np.concatenate([pts, pts])
        return bool(self.grid.index.sight.visible(pts[:-1], pts[1:]).all())

    def clearance_units(self, pts: np.ndarray) -> float:
        if len(pts) == 1:
            pts = np.concatenate([pts, pts])
        _, cells = self.grid.index.sight.cells(pts[:-1], pts[1:])
        # After a patch, clearance above the robot's need is only known to be at least so much.
        return min(float(self.roadmap.clearance.ravel()[cells].min()),
                   self.grid.index.clearance_exact)  # fmt: skip

    # -- explaining failures --------------------------------------------------------------------

    def _where_problem(self, name: str, xy: tuple[float, float], cell: tuple[int, int],
                       way_out: list[tuple[int, int]] | None = None) -> str:  # fmt: skip
        """Why a start or goal cannot be planned from ("" when it can).  Given `way_out` (the
        start's), a point inside the margin but clear of the body is no problem: the climb out
        of the margin goes into `way_out`."""
        h, w = self.blocked.shape
        if not (0 <= cell[0] < w and 0 <= cell[1] < h):
            return f"no path: the {name} {_fmt(xy)} is outside the map"
        if self.blocked[cell[1], cell[0]]:
            return f"no path: the {name} {_fmt(xy)} is inside an obstacle"
        if not self.grid.cell_free(cell):
            cells = self.roadmap.clearance
            clear = float(cells[cell[1] + 1, cell[0] + 1]) * self.frame.cell_size
            problem = (
                f"no path: the {name} {_fmt(xy)} is {clear:.2f} m from an obstacle, "
                f"the robot needs {self.needed:.2f} m"
            )
            if way_out is None:
                return problem  # a goal in the margin
            if clear < self.radius - self.pose_tolerance:
                if self.pose_tolerance <= 0:
                    return problem  # a start inside the robot's body
                return (f"{problem}: {self.radius - clear:.2f} m inside the robot's body, more "
                        f"than the camera's {self.pose_tolerance:.2f} m pose tolerance, so it "
                        "does not move by itself")  # fmt: skip
            cs = self.frame.cell_size
            # Inside the body by at most the tolerance: the climb keeps what the start has.
            need, body = self.grid.required, min(self.radius, clear) / cs
            short = need - float(cells[cell[1] + 1, cell[0] + 1])
            climbed = escape.climb(cells, (cell[1] + 1, cell[0] + 1), need, body,
                                   max_steps=int(math.ceil(2 * short)) + 4)  # fmt: skip
            if climbed is None:
                return problem + ", and no way out of its margin from there"
            way_out[:] = climbed
        return ""

    def _clearance_at(self, padded: tuple[int, int]) -> float:
        """Metres from the padded (row, column) cell to the nearest obstacle."""
        return float(self.roadmap.clearance[padded]) * self.frame.cell_size

    def _no_path(self, cs: tuple[int, int], cg: tuple[int, int], res: GridPath) -> MetricPath:
        clearance = self.roadmap.clearance  # padded, cells: what the planner itself used
        w = clearance.shape[1]
        neck = diagnose.widest_gap(
            clearance, (cs[1] + 1) * w + cs[0] + 1, (cg[1] + 1) * w + cg[0] + 1
        )
        if neck is None:
            return MetricPath(False, message="no path: the goal is walled off from the start")
        required = self.needed / self.frame.cell_size
        if neck.clearance >= required:  # the planner missed a way the diagnosis sees
            return MetricPath(False, message=f"no path found ({res.reason}); this is a planner "
                              "fault, please report it with the map")  # fmt: skip
        xy = self.frame.to_world(self.grid.index.points([neck.cell])[0])
        gap = Gap(float(xy[0]), float(xy[1]), 2 * neck.clearance * self.frame.cell_size,
                  2 * self.needed)  # fmt: skip
        # Width rounded down and need rounded up: the two printed figures never look equal.
        message = (
            f"no path: the gap at ({gap.x:.2f}, {gap.y:.2f}) is "
            f"{math.floor(gap.width * 100) / 100:.2f} m, "
            f"the robot needs {math.ceil(gap.needed * 100 - 1e-9) / 100:.2f} m"
        )
        return MetricPath(False, message=message, gap=gap)


def _fmt(xy: tuple[float, float]) -> str:
    return f"({xy[0]:.2f}, {xy[1]:.2f})"

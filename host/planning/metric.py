"""The planner in metres, for the room: a robot of some radius, a safety margin and an allowance
for tracking.

    planner = RoomPlanner(blocked, GridFrame(cell_size=0.02), robot_radius=0.30, margin=0.05,
                          tracking=0.03)
    path = planner.plan((0.5, 0.5), (3.2, 2.4))
    path.found, path.points (metres), path.length, path.clearance, path.message

An unreachable goal is a result, never an exception: `found` is False and `message` says why, with
the place and width of the gap that stopped the robot when that is the reason.

The margin is what the robot keeps from everything; the tracking allowance is what the follower
takes on the way (pure pursuit cuts each corner by up to a few centimetres, towards what the
path bends round), so a path keeps radius + margin + tracking.  A goal needs only radius +
margin: the robot comes to it slowly, at the end of a short straight way in, and a service point
placed to the margin stays usable.  A goal inside the allowance is reached by the way up its
clearance, reversed (escape.climb, as a start inside the margin leaves it).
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
        tracking: float = 0.0,
    ) -> None:
        """`blocked`: bool grid [row, column], True where an obstacle is (walls, furniture).
        `pose_tolerance`: metres the camera's fix may be off by; a start that far inside the
        robot's radius is taken as the fix's error, not a collision (see `plan`)."""
        self.frame = frame
        self.blocked = np.asarray(blocked, dtype=bool)
        self.radius = robot_radius  # metres: closer than this to an obstacle is a collision
        self.pose_tolerance = pose_tolerance
        self.kept = robot_radius + margin  # metres the robot's centre keeps from any obstacle
        self.needed = self.kept + tracking  # ... and a path's, for what tracking takes of it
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
        the robot to drive slowly.  Deeper inside the body it is refused: no motion.  A goal
        inside the tracking allowance ends with the way in; inside the margin it is refused."""
        cs, cg = self.frame.cell_of(start), self.frame.cell_of(goal)
        way_out: list[tuple[int, int]] = []  # padded (row, column) cells, the start's first
        way_in: list[tuple[int, int]] = []  # ... and up from the goal, the goal's first
        escape_n = 0
        for name, xy, cell, way in (("start", start, cs, way_out), ("goal", goal, cg, way_in)):
            problem = self._where_problem(name, xy, cell, way)
            if problem:
                return MetricPath(False, message=problem)
        if way_out:
            cs = (way_out[-1][1] - 1, way_out[-1][0] - 1)  # the first cell of full clearance
        if way_in:
            cg = (way_in[-1][1] - 1, way_in[-1][0] - 1)
        res = self.grid.plan(cs, cg)
        if not res.found:
            return self._no_path(cs, cg, res)
        pts = res.points.copy()
        if len(pts) == 1:
            pts = np.concatenate([pts, pts])  # one cell: the way from the start to the goal in it
        pts = self._end(pts, goal, way_in, self.kept, at_start=False)
        n_planned = len(pts)
        pts = self._end(pts, start, way_out, self.radius, at_start=True)
        if way_out and self._clearance_at(way_out[0]) < self.radius:
            escape_n = len(pts) - n_planned + 1  # up to the first point of full clearance
        world = self.frame.to_world(pts)
        return MetricPath(
            True,
            world,
            polyline_length(world),
            self.clearance_units(pts) * self.frame.cell_size,
            escape=escape_n,
        )

    def _end(self, pts: np.ndarray, xy: tuple[float, float], way: list[tuple[int, int]],
             need: float, at_start: bool) -> np.ndarray:  # fmt: skip
        """The path's start or goal itself, not its cell centre (within half a cell): in place
        of the centre when that end's segment keeps the full clearance (else the centre stays);
        ahead of it, straight, when it has a climb (`way`) and that segment keeps `need` (the
        body for a start, radius + margin for a goal), else cell by cell along the climb."""
        here = self.frame.to_units(xy)[None, :]
        if not way:
            trial = pts.copy()
            trial[0 if at_start else -1] = here[0]
            end = trial[:2] if at_start else trial[-2:]
            return trial if self.is_clear_units(end) else pts
        near = pts[:1] if at_start else pts[-1:]
        if self.clearance_units(np.concatenate([here, near])) < need / self.frame.cell_size:
            centres = np.array([(c - 0.5, r - 0.5) for r, c in way[1:-1]]).reshape(-1, 2)
            here = np.concatenate([here, centres])
        return np.concatenate([here, pts]) if at_start else np.concatenate([pts, here[::-1]])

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
        """Why a start or goal cannot be planned from ("" when it can).  A start inside the
        margin but clear of the body, or a goal inside the tracking allowance but clear of the
        margin, is no problem: its climb to the full clearance goes into `way_out`."""
        h, w = self.blocked.shape
        if not (0 <= cell[0] < w and 0 <= cell[1] < h):
            return f"no path: the {name} {_fmt(xy)} is outside the map"
        if self.blocked[cell[1], cell[0]]:
            return f"no path: the {name} {_fmt(xy)} is inside an obstacle"
        if not self.grid.cell_free(cell):
            cells = self.roadmap.clearance
            clear = float(cells[cell[1] + 1, cell[0] + 1]) * self.frame.cell_size
            floor = self.radius if name == "start" else self.kept
            problem = (
                f"no path: the {name} {_fmt(xy)} is {clear:.2f} m from an obstacle, "
                f"the robot needs {self.needed if name == 'start' else self.kept:.2f} m"
            )
            if way_out is None:
                return problem
            cs = self.frame.cell_size
            if name == "start":
                if clear < self.radius - self.pose_tolerance:
                    if self.pose_tolerance <= 0:
                        return problem  # a start inside the robot's body
                    return (f"{problem}: {self.radius - clear:.2f} m inside the robot's body, "
                            f"more than the camera's {self.pose_tolerance:.2f} m pose tolerance, "
                            "so it does not move by itself")  # fmt: skip
                # Inside the body by at most the tolerance: the climb keeps what the start has.
                body = min(self.radius, clear) / cs
            elif clear < floor:
                return problem  # a goal in the margin
            else:
                body = floor / cs
            need = self.grid.required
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

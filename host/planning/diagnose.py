"""Why is there no path?  The narrowest point of the widest way between start and goal.

The robot needs `required` cells of clearance, so its free space is {clearance >= required}, and a
step there may not cut a corner: reachability in it is 4-connectivity.  The widest way from start
to goal is then the largest r for which start and goal lie in one 4-connected component of
{clearance >= r}: found by a binary search over the clearances that occur, one labelling per
step.  Below `required` there is no path, at or above there is one, so the report can never
contradict the planner (a gap wider than the robot, as the roadmap-based estimate this replaces
could say when the narrow point was a diagonal pinch or between two polyline vertices).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse.csgraph import dijkstra

from .gridgraph import grid_graph


@dataclass(frozen=True)
class Bottleneck:
    cell: int  # flat padded index of a cell at the narrowest point
    clearance: float  # its clearance, cells (half the width of the gap)


def _labels(clearance: np.ndarray, r: float) -> np.ndarray:
    mask = (clearance >= r).view(np.uint8)
    return cv2.connectedComponents(mask, connectivity=4, ltype=cv2.CV_32S)[1].ravel()


def widest_gap(clearance: np.ndarray, s: int, g: int) -> Bottleneck | None:
    """The narrowest point of the widest way from cell s to cell g (flat indices into the padded
    `clearance` grid, which is 0 on blocked cells and > 0 on free ones), or None when no way
    exists at all (s or g blocked, or in different free regions)."""
    flat = clearance.ravel()
    top = min(float(flat[s]), float(flat[g]))
    if top <= 0.0:
        return None
    values = np.unique(flat[(flat > 0.0) & (flat <= top)])

    def joined(r: float) -> bool:
        lab = _labels(clearance, r)
        return bool(lab[s] == lab[g])

    if not joined(float(values[0])):
        return None
    lo, hi = 0, values.size - 1  # joined at values[lo]; find the last joined value
    if joined(float(values[hi])):
        lo = hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if joined(float(values[mid])):
            lo = mid
        else:
            hi = mid
    width = float(values[lo])
    if lo == values.size - 1:  # joined all the way up: start or goal is the narrowest place
        return Bottleneck(s if flat[s] <= flat[g] else g, width)
    # The gap: along a shortest way through {clearance >= width}, the run of cells at exactly
    # that clearance (every 4-connected way must squeeze through some), and its middle cell.
    mask = (clearance >= width).astype(np.uint8)
    _, pred = dijkstra(grid_graph(mask), indices=s, return_predecessors=True, min_only=False)
    way = [g]
    while way[-1] != s:
        back = int(pred[way[-1]])
        if back < 0:  # cannot be: the labelling joined s and g at this width
            raise RuntimeError(f"cell {way[-1]} has no way back to the start at width {width}")
        way.append(back)
    way4 = _straight_steps(np.array(way[::-1]), flat, clearance.shape[1])
    squeeze = way4[flat[way4] == width]
    return Bottleneck(int(squeeze[squeeze.size // 2]), width)


def _straight_steps(way: np.ndarray, flat: np.ndarray, w: int) -> np.ndarray:
    """The 8-connected `way` as a 4-connected one: each diagonal step goes through the lower of
    its two side cells (both free: no corner is cut).  A diagonal step can pass between two
    cells of the gap's clearance without entering either, so only the 4-connected way is sure to
    hold a cell at exactly the gap's width: it is the robot's reachability (see the docstring)."""
    a, d = way[:-1], np.diff(way)
    diagonal = np.abs(d) > 1
    dy = np.sign(d) * w  # a diagonal step is dy*w + dx with dx, dy in {-1, 1}; |d| >= w - 1 > 1
    side_x, side_y = a + (d - dy), a + dy
    side = np.where(flat[side_x] <= flat[side_y], side_x, side_y)
    out = np.empty(way.size + int(diagonal.sum()), dtype=way.dtype)
    at = np.arange(way.size) + np.r_[0, np.cumsum(diagonal)]  # where each way cell lands
    out[at] = way
    out[at[:-1][diagonal] + 1] = side[diagonal]
    return out

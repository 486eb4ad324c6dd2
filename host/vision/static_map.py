"""The static obstacle map: mean-shift segmentation of the empty-room reference.

Mean shift (cv2.pyrMeanShiftFiltering) flattens the floor's grain and the sensor noise into
uniform regions with sharp edges, so a flood fill from points known to be floor (beside the
surveyed floor markers) stops at the furniture's edge instead of leaking through it.  Whatever
in the room is not floor is an obstacle.  It runs at half resolution and only when the reference
changes (~15 ms): once for the recorded reference, then whenever the maintained background has
absorbed a lasting change (`upkeep.py`), in a worker thread (`rebuild.py`), never per frame.
"""

from __future__ import annotations

import cv2
import numpy as np

from .calibration import FloorCalibration, FloorMarkerSpec
from .floorgrid import FloorWarp, GridSpec

SPATIAL_RADIUS = 6  # px at half resolution
COLOUR_RADIUS = 16
FILL_TOLERANCE = 22  # per channel, from the seed's colour
SEED_INSET_M = 0.02  # a seed this near a wall may already see the wall's foot


def floor_seeds(markers: list[FloorMarkerSpec], offset: float = 0.08,
                floor: tuple[float, float] | None = None) -> np.ndarray:  # fmt: skip
    """Floor points just outside each marker's quiet zone, on all four sides (metres); with
    `floor` (width, depth), only those on it: a marker in a corner has two sides against the
    walls, and what lies beyond them is no floor (as many such seeds as floor ones made their
    median colour neither, and every seed was refused)."""
    pts = []
    for m in markers:
        d = m.size * 0.7 + offset  # the printed quiet zone reaches ~0.7 x size from the centre
        pts += [(m.x + d, m.y), (m.x - d, m.y), (m.x, m.y + d), (m.x, m.y - d)]
    out = np.array(pts)
    if floor is not None:
        on = ((out[:, 0] > SEED_INSET_M) & (out[:, 0] < floor[0] - SEED_INSET_M)
              & (out[:, 1] > SEED_INSET_M) & (out[:, 1] < floor[1] - SEED_INSET_M))  # fmt: skip
        out = out[on]
    return out


def segment_floor(small: np.ndarray, calib: FloorCalibration, markers: list[FloorMarkerSpec],
                  floor: tuple[float, float] | None = None) -> np.ndarray:  # fmt: skip
    """`small`: the reference at half resolution.  uint8 mask: 255 where the floor shows.
    `floor`: the surveyed floor's (width, depth), where seeds may be."""
    flat = cv2.pyrMeanShiftFiltering(small, SPATIAL_RADIUS, COLOUR_RADIUS)
    h, w = flat.shape[:2]
    seeds = np.round(calib.to_px(floor_seeds(markers, floor=floor)) / 2).astype(int)
    inside = (seeds[:, 0] >= 0) & (seeds[:, 0] < w) & (seeds[:, 1] >= 0) & (seeds[:, 1] < h)
    seeds = seeds[inside]
    if len(seeds) == 0:
        raise ValueError("no floor seed inside the image: are the floor markers configured?")
    colours = flat[seeds[:, 1], seeds[:, 0]].astype(int)
    typical = np.median(colours, axis=0)
    mask = np.zeros((h + 2, w + 2), np.uint8)
    tol = (FILL_TOLERANCE,) * 3
    flags = 4 | cv2.FLOODFILL_MASK_ONLY | cv2.FLOODFILL_FIXED_RANGE | (255 << 8)
    for (u, v), col in zip(seeds, colours, strict=True):
        # A seed that landed on a rug or a chair leg is not floor: it would flood the wrong thing.
        if np.abs(col - typical).max() > FILL_TOLERANCE or mask[v + 1, u + 1]:
            continue
        cv2.floodFill(flat, mask, (int(u), int(v)), 0, tol, tol, flags)
    floor = mask[1:-1, 1:-1]
    for m in markers:  # the markers are printed on free floor
        quad = calib.to_px(FloorMarkerSpec(m.id, m.x, m.y, m.size * 1.4, m.theta_deg).corners())
        cv2.fillPoly(floor, [np.round(quad / 2).astype(np.int32)], 255)
    return floor


def static_blocked(reference: np.ndarray, calib: FloorCalibration, grid: GridSpec,
                   markers: list[FloorMarkerSpec]) -> np.ndarray:  # fmt: skip
    """Bool grid, True where furniture stands (the room's walls are the grid's edges).

    `reference`: a full-resolution picture of the room."""
    return static_blocked_half(cv2.pyrDown(reference), calib, grid, markers)


def static_blocked_half(small: np.ndarray, calib: FloorCalibration, grid: GridSpec,
                        markers: list[FloorMarkerSpec]) -> np.ndarray:  # fmt: skip
    """`static_blocked` from a half-resolution picture (what `Reference.small` holds)."""
    floor = segment_floor(small, calib, markers, (grid.width_m, grid.height_m))
    free = FloorWarp(calib.H, grid).to_grid(floor, scale=0.5)
    blocked = ~free
    # Specks a few cells wide are grain the fill missed, not furniture.
    kernel = np.ones((3, 3), np.uint8)
    return cv2.morphologyEx(blocked.astype(np.uint8), cv2.MORPH_OPEN, kernel).astype(bool)

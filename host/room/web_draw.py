"""The live view's picture: the camera frame with what the room gateway makes of it drawn over.

Drawn on the camera image itself, through the installation's floor calibration (floor metres ->
pixels): the obstacle map (red, blended), the planner's roadmap (blue), the current path
(green), the bed's footprint, the service points and home (cyan), the person (yellow) and the
robot's pose (magenta disc with a heading line, ringed in grey when the fix is old).  Pure:
arrays in, a BGR image out; the live view calls it on its own thread, never on the loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from host.planning.roadmap import build_roadmap
from host.vision.floorgrid import FloorWarp, GridSpec

OBSTACLE = (40, 40, 230)  # BGR
ROADMAP = (230, 140, 20)
PATH = (40, 200, 40)
PLACE = (230, 220, 0)
BED = (235, 235, 235)
PERSON = (0, 220, 255)
ROBOT = (255, 0, 255)  # magenta: nothing in a room is drawn in it (the browser test looks for it)
ROBOT_STALE = (150, 150, 150)
OBSTACLE_ALPHA = 0.45
ROBOT_RADIUS_PX = 11


@dataclass(frozen=True)
class Scene:
    """What is drawn over one frame; every position in floor metres."""

    blocked: np.ndarray | None = None  # bool grid (GridSpec)
    roadmap: np.ndarray | None = None  # bool grid: the roadmap's cells
    path: np.ndarray | None = None  # (N, 2)
    robot: tuple[float, float, float] | None = None  # x, y, theta (rad)
    robot_fresh: bool = False
    person: tuple[float, float] | None = None
    bed: Sequence[tuple[float, float]] = ()  # its corners
    places: Sequence[tuple[str, float, float, float]] = ()  # name, x, y, theta


class Overlay:
    """Draws a Scene over frames of one calibrated camera (H: floor metres -> pixels)."""

    def __init__(self, H: np.ndarray, grid: GridSpec) -> None:
        self.H = np.asarray(H, float)
        self.grid = grid
        self.warp = FloorWarp(self.H, grid)
        self._solids: dict[tuple, np.ndarray] = {}

    def _solid(self, shape: tuple, colour: tuple) -> np.ndarray:
        """An image of one colour, made once (filling one per frame cost more than the rest)."""
        key = (shape, colour)
        if key not in self._solids:
            self._solids[key] = np.full(shape, colour, np.uint8)
        return self._solids[key]

    def to_px(self, xy: np.ndarray) -> np.ndarray:
        pts = np.asarray(xy, np.float64).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(pts, self.H).reshape(-1, 2)

    def draw(self, image: np.ndarray, scene: Scene, max_width: int = 0) -> np.ndarray:
        """A copy of `image` with the scene drawn; scaled down to `max_width` px if wider."""
        img = image.copy() if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        h, w = img.shape[:2]
        if scene.blocked is not None:
            mask = self.warp.to_image(scene.blocked, (w, h)).astype(np.uint8)
            tinted = cv2.addWeighted(img, 1 - OBSTACLE_ALPHA, self._solid(img.shape, OBSTACLE),
                                     OBSTACLE_ALPHA, 0)  # fmt: skip
            cv2.copyTo(tinted, mask, img)  # masked copies: far cheaper than boolean indexing
        if scene.roadmap is not None:
            mask = self.warp.to_image(scene.roadmap, (w, h)).astype(np.uint8)
            cv2.copyTo(self._solid(img.shape, ROADMAP), mask, img)
        if len(scene.bed) >= 3:
            cv2.polylines(img, [self._ints(scene.bed)], True, BED, 2, cv2.LINE_AA)
        for _name, x, y, th in scene.places:
            self._heading_mark(img, x, y, th, PLACE, 7)
        if scene.path is not None and len(scene.path) > 1:
            pts = self._ints(scene.path)
            cv2.polylines(img, [pts], False, PATH, 3, cv2.LINE_AA)
            cv2.drawMarker(img, tuple(int(v) for v in pts[-1]), PATH, cv2.MARKER_CROSS, 16, 3)
        if scene.person is not None:
            (u, v), = self._ints([scene.person])  # fmt: skip
            cv2.circle(img, (u, v), 9, PERSON, 3, cv2.LINE_AA)
        if scene.robot is not None:
            x, y, th = scene.robot
            (u, v), = self._ints([(x, y)])  # fmt: skip
            if not scene.robot_fresh:  # where it was last seen: the page says how long ago
                cv2.circle(img, (u, v), ROBOT_RADIUS_PX + 5, ROBOT_STALE, 3, cv2.LINE_AA)
            cv2.circle(img, (u, v), ROBOT_RADIUS_PX, ROBOT, -1, cv2.LINE_AA)
            tip = self._ints([(x + 0.35 * math.cos(th), y + 0.35 * math.sin(th))])[0]
            cv2.line(img, (u, v), tuple(int(t) for t in tip), ROBOT, 3, cv2.LINE_AA)
        if max_width and w > max_width:
            img = cv2.resize(img, (max_width, round(h * max_width / w)),
                             interpolation=cv2.INTER_AREA)  # fmt: skip
        return img

    def _heading_mark(self, img: np.ndarray, x: float, y: float, th: float, colour: tuple,
                      size: int) -> None:  # fmt: skip
        (u, v), tip = self._ints([(x, y), (x + 0.2 * math.cos(th), y + 0.2 * math.sin(th))])
        cv2.drawMarker(img, (int(u), int(v)), colour, cv2.MARKER_TILTED_CROSS, 2 * size, 2)
        cv2.line(img, (int(u), int(v)), (int(tip[0]), int(tip[1])), colour, 2, cv2.LINE_AA)

    def _ints(self, xy: Sequence | np.ndarray) -> np.ndarray:
        return np.round(self.to_px(np.asarray(xy, float))).astype(np.int32)


def roadmap_cells(blocked: np.ndarray, clearance_cells: float) -> np.ndarray:
    """The Voronoi roadmap the planner builds on this map (host/planning), as a grid mask."""
    rm = build_roadmap(~np.asarray(blocked, bool), clearance_cells)
    return rm.skeleton[1:-1, 1:-1].copy()


def encode_jpeg(image: np.ndarray, quality: int) -> bytes:
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("the frame could not be encoded as JPEG")
    return buf.tobytes()

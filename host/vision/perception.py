"""Everything the room gateway needs from one frame: robot pose, blocked grid, the person.

Per frame (a few ms at 640x480): pyrDown, a gain against the reference, one colour difference,
one warp of the foreground onto the floor grid, marker detection in a window round the last
pose.  The robot is taken out of the obstacles by its outline on the floor grid (its boxes as
the camera sees them), which needs the calibration's camera model; without one the robot is
"not seen" (with the reason) and obstacles and the person are found as before.

A frame in which the marker is lost (a hand over the top, a frame the detector misses) still
takes the robot out of the obstacles where it was last seen, turned to the heading the
difference fills best (it may have turned on its spot), for up to `hold_s` and while the
difference still fills that outline (`Perception.robot_held`): the room goes on planning from
its last fix for that long, and the robot's own body must never block its way there.  Nothing
else is taken out: a person standing next to it stays an obstacle.

The reference is maintained (`upkeep.py`): what has changed for good (a chair moved and left,
both at its new place and the ghost at its old one) is learnt after tens of seconds, never the
robot, a person or the bed (`guard.py`), and never from night frames.  The mean-shift static map
is built from the recorded reference, then rebuilt from the maintained one when it has learnt
enough, rate-limited and in a worker thread (`rebuild.py`); the frame is compared with the
reference that map was built from until the new pair is swapped in, so the blocked grid never
loses what was absorbed in between.  Without a camera model the robot cannot be kept out, so
the reference is then not maintained.  Each maintained reference swapped in is handed to the
caller (`Perception.learnt`) to keep across a restart, and `restore` starts from one: the files
are the caller's (the room gateway's host/room/learnt.py), this takes and gives arrays.

Nothing is learnt while the robot is unaccounted for: no pose this frame, no hold on its last
outline, and no pose at all since the start or the last `set_reference` (its marker covered from
the start: a magazine on its top).  Its body would otherwise be learnt as furniture where it
stands, and it would stay "not seen" for good (its outline no longer differs from the
background).  The clocks are held then, as at night.  With a configured `dock` zone a robot not
yet seen is taken to be docked while the difference fills the dock (the dock is kept out, so
learning goes on elsewhere).

A failed static map rebuild never raises from `process()`: the old map and its reference are
kept, `rebuild.last_error` / `rebuild.failures` (and each Perception's `rebuild_error`) say
why, and the rebuild is retried after an exponential back-off (`rebuild.py`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from .background import NIGHT_GAIN, Reference, foreground
from .calibration import FloorCalibration, FloorMarkerSpec
from .floorgrid import FloorWarp, GridSpec
from .guard import HOLD_FILL, AbsorbGuard, parallax_zone, zone_cells
from .guard import ROBOT_MARGIN as GUARD_ROBOT_MARGIN
from .person import PersonSighting, find_people, largest
from .rebuild import StaticRebuild
from .robot import NotSeen, RobotLocator, RobotPose, RobotSpec
from .static_map import static_blocked_half
from .upkeep import BackgroundUpkeep, UpkeepConfig

ROBOT_MARGIN = 0.06  # m round the robot's boxes: the anti-aliased edge and a frame of motion
BED_REACH = 0.30  # m round the bed: the legs of someone sitting on its edge, a blanket hanging
# m: the highest a keep-out zone's occupant reaches (someone sitting up in bed, head and shoulders
# ~1.3 m above the floor); the zone is grown by what the camera sees of that height beyond it.
OCCUPANT_HEIGHT = 1.3
DOCK_SLACK = 0.05  # m round the dock zone: the robot parks within a few cm of its spot
# s: how long a robot whose marker is lost (a hand over the top, a frame the detector misses) is
# still taken out of the obstacles where it was last seen, while the difference still fills
# that outline.  The room plans from its last fix for as long as it is fresh ([camera]
# fix_max_age_s, which the gateway passes as `hold_s`), so for that long the map it plans on
# must not have the robot in it.
HOLD_S = 1.0
HOLD_TURNS = 18  # headings tried over half a turn for a robot held unseen: 10 degree steps
HOLD_TIE = 0.01  # a fill no better than this keeps the heading nearer the last one


@dataclass(frozen=True)
class Perception:
    t: float
    robot: RobotPose | NotSeen
    blocked: np.ndarray  # bool grid for host.planning: static | dynamic
    static: np.ndarray
    dynamic: np.ndarray  # what is new since the (maintained) background, robot and furniture out
    person: PersonSighting | None
    gain: float  # scene brightness against the reference
    night: bool
    learning: bool = False  # did this frame teach the maintained background?
    rebuild_error: str | None = None  # the last static map rebuild's failure, until one succeeds
    # The marker was lost this frame, and the robot where it was last seen is what was taken out
    # of the obstacles (it still stands there: the difference fills its outline; see HOLD_S).
    robot_held: bool = False
    # The maintained background swapped in this frame, with the static map built from it (half
    # resolution, the reference's light): for the caller to keep across a restart (`restore`).
    learnt: np.ndarray | None = None


class RoomPerception:
    def __init__(
        self,
        calib: FloorCalibration,
        grid: GridSpec,
        reference: Reference,
        floor_markers: list[FloorMarkerSpec],
        robot: RobotSpec | None = None,
        keep_out: Sequence[Sequence[tuple[float, float]]] = (),
        upkeep: UpkeepConfig | None = None,
        threaded_rebuild: bool = True,
        keep_out_height: float = OCCUPANT_HEIGHT,
        dock: Sequence[tuple[float, float]] | None = None,
        hold_s: float = HOLD_S,
    ) -> None:
        """`keep_out`: floor polygons (metres) the background never learns, the bed's footprint
        above all, grown by its parallax up to `keep_out_height` (someone sitting up in it) and
        by BED_REACH; `upkeep`: the maintained background's settings; `dock`: the floor polygon
        the robot's footprint stands in at its home or charger, never learnt either (grown by
        the robot's parallax up to its top); `hold_s`: how long a robot whose marker is lost is
        still taken out of the obstacles at its last outline (HOLD_S)."""
        if not hold_s >= 0:
            raise ValueError(f"hold_s {hold_s} s: how long a lost robot is held cannot be < 0")
        self.hold_s = hold_s
        self.calib = calib
        self.grid = grid
        self.markers = floor_markers
        self.warp = FloorWarp(calib.H, grid)
        self.locator = RobotLocator(calib, grid, robot)
        zones = [parallax_zone(calib.camera, poly, keep_out_height) for poly in keep_out]
        keep = zone_cells(grid, zones, BED_REACH)
        self.dock: np.ndarray | None = None
        if dock is not None:
            top = self.locator.spec.top_height
            zone = parallax_zone(calib.camera, dock, top)
            self.dock = zone_cells(grid, [zone], DOCK_SLACK + GUARD_ROBOT_MARGIN)
            keep |= self.dock
            self._dock_floor = zone_cells(grid, [dock])  # what the base itself covers
        self.guard = AbsorbGuard(grid, keep)
        self._robot_seen = False  # a pose since the start or the last set_reference
        self._last_pose: tuple[float, float, float, float] | None = None  # t, x, y, theta seen
        self.rebuild = StaticRebuild(self._build_static, threaded_rebuild)
        self._upkeep_config = upkeep
        self.upkeep: BackgroundUpkeep | None = None
        self.set_reference(reference)

    def _build_static(self, small: np.ndarray) -> np.ndarray:
        return static_blocked_half(small, self.calib, self.grid, self.markers)

    def set_reference(self, reference: Reference, static: np.ndarray | None = None) -> None:
        """A new recorded reference: the static map is rebuilt now (unless it is given, built
        from this very picture), and upkeep starts over."""
        self.rebuild.cancel()  # a rebuild of the old picture, running or waiting, is dropped
        self._robot_seen = False
        self._last_pose = None
        self.guard.reset()
        self.reference = reference
        self.static = self._build_static(reference.small) if static is None else static
        if not self.calib.has_camera:
            self.upkeep = None  # the robot could not be kept out: it would be learnt
            return
        h, w = reference.small.shape[:2]
        room_px = self.warp.to_image(np.ones(self.grid.shape, bool), (w, h), 0.5)
        m2_per_px = self.grid.width_m * self.grid.height_m / max(int(room_px.sum()), 1)
        if self.upkeep is None:
            self.upkeep = BackgroundUpkeep(reference, room_px, m2_per_px, self._upkeep_config)
        else:
            self.upkeep.reset(reference)

    def restore(self, small: np.ndarray) -> None:
        """Start from a maintained background learnt before a restart (what a `Perception.learnt`
        held): the static map is built from it now, and upkeep goes on from it.  The caller
        checks it belongs to this calibration and recorded reference; a picture of another shape
        is refused (ValueError), and so is one the static map cannot be built from (whatever the
        build raises): either way the recorded reference is left in place."""
        want = self.reference.small.shape
        if small.shape != want or small.dtype != np.uint8:
            raise ValueError(f"learnt background {small.dtype} {small.shape}, not uint8 {want}")
        reference = Reference.from_half(np.ascontiguousarray(small))
        static = self._build_static(reference.small)  # first: a failure changes nothing
        self.set_reference(reference, static)

    def wait_rebuild(self, timeout: float = 10.0) -> bool:
        """Block until a running static map rebuild is done; the next frame installs it."""
        return self.rebuild.wait(timeout)

    def process(self, image: np.ndarray, t: float = 0.0) -> Perception:
        failed = self.rebuild.failed_total
        rebuilt = self.rebuild.poll(t)  # never raises: a failure keeps the old pair
        learnt = None
        if rebuilt is not None:  # the maintained reference and its map, swapped in together
            self.reference, self.static = rebuilt.reference, rebuilt.static
            learnt = rebuilt.reference.small
        elif self.rebuild.failed_total != failed and self.upkeep is not None:
            self.upkeep.owe()  # hand the maintained picture on again once the back-off is over
        small = cv2.pyrDown(image)
        gain = self.reference.gain(small)
        night = gain < NIGHT_GAIN
        fg_px = foreground(self.reference.difference(small, gain), gain)
        fg = self.warp.to_grid(fg_px, 0.5)
        robot = self.locator.locate(image, fg, t, night)
        if isinstance(robot, RobotPose):
            self._robot_seen = True
        changed = fg & ~self.static
        outline: np.ndarray | None = None
        if isinstance(robot, RobotPose):
            outline = self._zone(robot.x, robot.y, robot.theta, night)
            changed &= ~outline
            self._last_pose = (t, robot.x, robot.y, robot.theta)
        held = None if outline is not None else self._held(fg, t, night)
        if held is not None:
            changed &= ~held
        # Isolated cells are noise; a real obstacle is many cells wide.
        kernel = np.ones((3, 3), np.uint8)
        dynamic = cv2.morphologyEx(changed.astype(np.uint8), cv2.MORPH_OPEN, kernel).astype(bool)
        people = find_people(dynamic, self.grid, t, self.calib.camera)
        learning = False
        if self.upkeep is not None:
            moving = fg if outline is None else fg & ~outline
            moving = cv2.morphologyEx(moving.astype(np.uint8), cv2.MORPH_OPEN, kernel).astype(bool)
            learning = self._learn(small, gain, fg_px, fg, outline, people, moving, t)
        err = self.rebuild.last_error
        return Perception(t, robot, self.static | dynamic, self.static, dynamic, largest(people),
                          gain, night, learning, None if err is None else str(err),
                          held is not None, learnt)  # fmt: skip

    def _zone(self, x: float, y: float, th: float, night: bool) -> np.ndarray:
        """What is taken out of the obstacles for the robot at (x, y, th): its boxes as the
        camera sees them, not just its footprint (the cabinet's sides and top land on the floor
        grid beyond the footprint, away from the nadir), and at night its light ring."""
        zone = self.locator.outline(x, y, th, grow=ROBOT_MARGIN)
        if night:  # its light ring brightens the floor round it
            disc = np.zeros(self.grid.shape, np.uint8)
            k = 1.0 / self.grid.cell
            centre = (int(x * k), int(y * k))
            cv2.circle(disc, centre, int(round(self.locator.spec.light_radius * k)), 1, -1)
            zone |= disc.astype(bool)
        return zone

    def _held(self, fg: np.ndarray, t: float, night: bool) -> np.ndarray | None:
        """The marker is lost: the robot's outline where it was last seen (at most `hold_s`
        ago), turned to the heading that best matches the difference there, when the difference
        fills it (the guard's test: it still stands there); else None.  Its body would otherwise
        be an obstacle round the very pose the room still plans from.

        It may have turned on its spot since (it turns onto its heading at the base and the
        bedside): a box turned by 30 degrees already shows its corners outside the old outline,
        0.3 m from its centre, inside its own radius.  The box looks the same turned by half a
        turn, so HOLD_TURNS headings over half a turn, from the last one outwards (a tie keeps
        the nearer), cover every heading to within half a step, less than ROBOT_MARGIN at its
        corners."""
        if self._last_pose is None:
            return None
        seen_t, x, y, th = self._last_pose
        if not 0.0 <= t - seen_t <= self.hold_s:
            self._last_pose = None  # lost too long: the room has no fresh fix to plan from
            return None
        step = math.pi / HOLD_TURNS
        turns = sorted(range(-(HOLD_TURNS // 2), (HOLD_TURNS + 1) // 2), key=abs)
        zones = [self._zone(x, y, th + k * step, night) for k in turns]
        # Against the difference inside all of them (the robot, whatever its heading): an
        # outline the body merely contains fills as well as the right one, so the overlap is
        # taken over the union, not over the outline alone.
        body = fg & np.logical_or.reduce(zones)
        best, best_score = zones[0], -1.0
        for zone in zones:
            both = int(np.count_nonzero(zone & body))
            score = both / max(1, int(np.count_nonzero(zone | body)))
            if score > best_score + HOLD_TIE:
                best, best_score = zone, score
        if float(fg[best].mean()) < HOLD_FILL:
            self._last_pose = None  # it drove off unseen, or was carried out
            return None
        return best

    def robot_accounted(self, fg: np.ndarray) -> bool:
        """Is it known where the robot is (so it can be kept out of what is learnt)?  Seen since
        the reference was set (then its outline is held while it stands unseen, or it visibly
        drove off), or, not yet seen, docked: the difference fills its dock."""
        if self._robot_seen or self.guard.robot_held:
            return True
        if self.dock is None:
            return False
        return float(fg[self._dock_floor].mean()) >= HOLD_FILL

    def _learn(self, small: np.ndarray, gain: float, fg_px: np.ndarray, fg: np.ndarray,
               outline: np.ndarray | None, people: list[PersonSighting], moving: np.ndarray,
               t: float) -> bool:  # fmt: skip
        """Teach the maintained background from this frame, and start a rebuild when due; did it
        learn (day light, the robot accounted for)?"""
        assert self.upkeep is not None
        # By night too: it follows the holds and what moves.
        guard = self.guard.update(fg, outline, people, moving, t)
        if not self.upkeep.learns_at(gain) or not self.robot_accounted(fg):
            # Night, or the robot could be anywhere (and would be learnt there): keep the clock,
            # learn nothing.
            self.upkeep.update(small, gain, fg_px, None, t, held=True)
            return False
        h, w = small.shape[:2]
        guard_px = self.warp.to_image(guard, (w, h), 0.5)
        busy = not self.rebuild.ready(t)  # running, or backing off after a failure
        due = self.upkeep.update(small, gain, fg_px, guard_px, t, busy)
        if due is not None:
            self.rebuild.start(due)
        return True

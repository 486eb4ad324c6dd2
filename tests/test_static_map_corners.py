"""The static map of a room whose four floor markers all sit in its corners (nothing near a
corner to move them off): half the seeds beside the markers then fall off the floor, and those
must not decide what the floor looks like.  Found by random:2 (issue 11's random nights): the
median of floor and off-floor colours matched neither, every seed was refused, and the whole
floor became an obstacle ("the start is inside an obstacle", the robot never left its base)."""

from __future__ import annotations

from host.vision.calibration import FloorCalibration, FloorMarkerSpec
from host.vision.floorgrid import FloorWarp, GridSpec
from host.vision.static_map import floor_seeds, static_blocked
from sim_devices.camera.render import Renderer, Scene, default_floor_markers
from sim_devices.world import scenario

CELL = 0.02


def test_markers_in_every_corner_still_give_the_floor():
    room = scenario.load("random:2").room
    specs = [FloorMarkerSpec(m.id, m.x, m.y, m.size) for m in default_floor_markers(room)]
    seeds = floor_seeds(specs)
    off = (
        (seeds[:, 0] < 0)
        | (seeds[:, 0] > room.width)
        | (seeds[:, 1] < 0)
        | (seeds[:, 1] > room.height)
    )
    assert off.sum() * 2 == len(seeds)  # the case: exactly half of the seeds beyond the walls
    r = Renderer(room, seed=2)
    frames = [r.render(Scene(t=0.0, robot=None, person=None)) for _ in range(4)]
    calib = FloorCalibration.from_markers(frames, specs)
    grid = GridSpec(room.width, room.height, CELL)
    blocked = static_blocked(frames[0], calib, grid, specs)
    truth = FloorWarp(r.H, grid).to_grid(r.obstacle_mask(None))
    iou = (blocked & truth).sum() / max(1, (blocked | truth).sum())
    assert iou >= 0.9, f"static map IoU {iou:.2f} against the renderer's furniture"
    gx, gy = grid.centres()
    at_base = (gx - room.base.x) ** 2 + (gy - room.base.y) ** 2 < 0.35**2
    assert not blocked[at_base].any()  # the robot's base is floor

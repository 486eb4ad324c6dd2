"""`python -m bench web`: what the live view costs per picture, next to what perception already
spends per frame in the same run.

The live view's publisher (host/room/web.py) draws the overlay on a camera frame and encodes it
as JPEG at most [web] fps times a second (2 by default), and rebuilds the roadmap it draws at
most every ROADMAP_EVERY_S; the gateway's perception runs on every camera frame (12 a second from
the emulated camera).  Both on the same 640x480 frames, the robot moving, one chair on the floor.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bench import results
from bench.vision import per_frame_ms
from host.room.web import ROADMAP_EVERY_S
from host.room.web_draw import Overlay, Scene, encode_jpeg, roadmap_cells
from host.vision.background import Reference
from host.vision.calibration import FloorCalibration, FloorMarkerSpec
from host.vision.floorgrid import GridSpec
from host.vision.perception import RoomPerception
from sim_devices.camera.render import Renderer, default_floor_markers
from sim_devices.camera.render import Scene as RenderScene
from sim_devices.world.geometry import Rect
from sim_devices.world.room import default_room

FRAMES = 30
CAMERA_FPS = 12.0
WEB_FPS = 2.0
CLEARANCE_M = 0.40  # robot radius + margin, the room template's


def median_ms(fn: Callable[[int], object], n: int) -> float:
    """Median over n calls fn(0..n-1) of the best of three each (the vision bench's timing)."""
    return per_frame_ms(fn, list(range(n)))


def main() -> None:
    room = default_room()
    r = Renderer(room, seed=3)
    markers = [FloorMarkerSpec(m.id, m.x, m.y, m.size) for m in default_floor_markers(room)]
    empty = [r.render(RenderScene(t=0.0, robot=None, person=None)) for _ in range(4)]
    calib = FloorCalibration.from_markers(empty, markers)
    grid = GridSpec(room.width, room.height, 0.02)
    chair = {"chair": Rect(2.4, 1.1, 0.5, 0.5)}
    frames = [r.render(RenderScene(t=k / 12, robot=(1.5 + 0.02 * k, 1.6, 0.01 * k), person=None,
                                   obstacles=chair)) for k in range(FRAMES)]  # fmt: skip
    p = RoomPerception(calib, grid, Reference(empty), markers,
                       keep_out=[room.bed.rect.corners()])  # fmt: skip
    p.process(frames[0], 0.0)
    seen = [p.process(f, (k + 1) / CAMERA_FPS) for k, f in enumerate(frames)]
    perceive = median_ms(lambda k: p.process(frames[k], 10 + k / CAMERA_FPS), FRAMES)

    blocked = seen[-1].blocked
    # a path's drawing costs the same planned or not: a polyline of a typical trip's length
    path = np.array([[1.3, 1.35], [1.7, 1.9], [2.1, 2.4], [2.45, 3.0]])
    roadmap = roadmap_cells(blocked, CLEARANCE_M / grid.cell)
    overlay = Overlay(calib.H, grid)
    bed = room.bed.rect.corners()

    def picture(k: int) -> bytes:
        s = seen[k]
        robot = (s.robot.x, s.robot.y, s.robot.theta) if hasattr(s.robot, "x") else None
        scene = Scene(s.blocked, roadmap, path, robot, True, None, bed, ())
        return encode_jpeg(overlay.draw(frames[k], scene, 800), 70)

    draw = median_ms(picture, FRAMES)
    rm = median_ms(lambda k: roadmap_cells(seen[k].blocked, CLEARANCE_M / grid.cell), 5)
    jpeg_kb = len(picture(0)) / 1024
    web_share = (draw * WEB_FPS + rm / ROADMAP_EVERY_S) / (perceive * CAMERA_FPS)
    wb = {"perception_ms": perceive, "camera_fps": CAMERA_FPS, "web_fps": WEB_FPS}
    results.figure("web.picture_ms", draw, "ms", wb, "overlay + JPEG q70, 640x480")
    results.figure("web.roadmap_ms", rm, "ms", wb, f"at most every {ROADMAP_EVERY_S:g} s")
    results.figure("web.perception_ms", perceive, "ms", wb, "baseline: perception a frame")
    results.figure("web.jpeg_kb", jpeg_kb, "KB", wb)
    results.figure("web.share_of_perception_pct", 100 * web_share, "%", wb)
    print(
        f"web picture (overlay + JPEG q70, 640x480): {draw:6.2f} ms, {jpeg_kb:.0f} KB; "
        f"roadmap for it {rm:6.2f} ms (at most every {ROADMAP_EVERY_S:g} s); baseline "
        f"perception {perceive:6.2f} ms a frame -> the view at {WEB_FPS:g} fps costs "
        f"{100 * web_share:.1f} % of perception at {CAMERA_FPS:g} fps (off the loop)"
    )


if __name__ == "__main__":
    main()

"""`python -m bench.vision`: per-frame perception time at 640x480 next to a baseline from this run.

- Per-frame path (RoomPerception.process: pyrDown, gain, colour difference, warp to the floor
  grid, marker detection, robot footprint, dynamic obstacles, person), tracking a moving robot
  (marker search in a window) and cold (whole-frame search each frame), by day and by night.
- Baselines: cv2.cvtColor + cv2.absdiff on the same frames (the least any background subtraction
  can cost) and one plain whole-frame cv2.aruco detectMarkers (the least any marker pose costs).
- The mean-shift static map: its build time alone, and the maintained background's rebuild
  (in its worker thread, after a chair has been moved and left), with the frame that learns the
  move and the frames processed while the rebuild runs.
- The calibration: the camera it recovers against the renderer's true one, and how far the
  nightstand's top would be misplaced through the floor homography alone (the parallax that
  the camera model corrects).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Iterator
from typing import Any

import cv2
import numpy as np

from bench import results
from host.vision.background import Reference
from host.vision.calibration import FloorCalibration, FloorMarkerSpec
from host.vision.floorgrid import GridSpec
from host.vision.perception import RoomPerception
from host.vision.static_map import static_blocked, static_blocked_half
from host.vision.upkeep import UpkeepConfig
from sim_devices.camera.render import Renderer, Scene, default_floor_markers
from sim_devices.world.geometry import Rect
from sim_devices.world.room import Room, default_room

FRAMES = 60


def per_frame_ms(fn: Callable[[Any], object], frames: list) -> float:
    """Median over the frames of the best of three runs each (a busy machine shows up less)."""
    times = []
    for f in frames:
        best = math.inf
        for _ in range(3):
            t0 = time.perf_counter()
            fn(f)
            best = min(best, time.perf_counter() - t0)
        times.append(best)
    return statistics.median(times) * 1000


def main() -> None:
    room = default_room()
    r = Renderer(room, seed=3)
    markers = [FloorMarkerSpec(m.id, m.x, m.y, m.size) for m in default_floor_markers(room)]
    empty = [r.render(Scene(t=0.0, robot=None, person=None)) for _ in range(4)]
    t0 = time.perf_counter()
    calib = FloorCalibration.from_markers(empty, markers)
    calib_ms = (time.perf_counter() - t0) * 1000
    grid = GridSpec(room.width, room.height, 0.02)
    ref = Reference(empty)
    chair = {"chair": Rect(2.4, 1.1, 0.5, 0.5)}
    for night in (False, True):
        frames = [
            r.render(Scene(t=k / 12, robot=(1.5 + 0.02 * k, 1.6, 0.01 * k), person=None,
                           obstacles=chair, night=night, light=0.8 if night else 0.0))
            for k in range(FRAMES)
        ]  # fmt: skip
        ref_gray = cv2.cvtColor(ref.full, cv2.COLOR_BGR2GRAY)

        def baseline(f: np.ndarray, ref_gray: np.ndarray = ref_gray) -> object:
            return cv2.absdiff(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY), ref_gray)

        base = per_frame_ms(baseline, frames)
        detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
        aruco = per_frame_ms(detector.detectMarkers, frames)
        p = RoomPerception(calib, grid, ref, markers, keep_out=[room.bed.rect.corners()])
        clock = iter(np.arange(0.0, 1e6, 1 / 12))  # the maintained background runs as in use

        def tracking(f: np.ndarray, p: RoomPerception = p, clock: Iterator = clock) -> object:
            return p.process(f, next(clock))

        tracking(frames[0])  # start the tracking window
        tracked = per_frame_ms(tracking, frames)

        def cold(f: np.ndarray, p: RoomPerception = p, clock: Iterator = clock) -> object:
            p.locator.last = None
            return p.process(f, next(clock))

        full = per_frame_ms(cold, frames)
        name = "night" if night else "day  "
        k = "night" if night else "day"
        vb = {"cvtcolor_absdiff_ms": base, "plain_aruco_ms": aruco}
        results.figure(f"vision.{k}_tracking_ms", tracked, "ms", vb, f"per frame, {k}, tracking")
        results.figure(f"vision.{k}_cold_ms", full, "ms", vb, f"per frame, {k}, no pose before")
        results.figure(f"vision.{k}_baseline_absdiff_ms", base, "ms", vb)
        results.figure(f"vision.{k}_baseline_aruco_ms", aruco, "ms", vb)
        print(
            f"vision {name}: per frame {tracked:6.2f} ms tracking, {full:6.2f} ms cold "
            f"(whole-frame marker search); baseline cvtColor+absdiff {base:5.2f} ms "
            f"-> {tracked / base:5.1f}x / {full / base:5.1f}x; baseline plain aruco "
            f"{aruco:5.2f} ms -> {tracked / aruco:4.2f}x / {full / aruco:4.2f}x; target <= 10 ms"
        )
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        static_blocked(ref.full, calib, grid, markers)
        times.append(time.perf_counter() - t0)
    results.figure("vision.static_map_ms", min(times) * 1000, "ms")
    print(f"vision static map (pyrMeanShiftFiltering at 320x240 + fill + warp): "
          f"{min(times) * 1000:.1f} ms, for the recorded reference and on change only")  # fmt: skip
    upkeep_report(room, calib, grid, ref, markers)
    parallax_report(calib, r, calib_ms)


def upkeep_report(room: Room, calib: FloorCalibration, grid: GridSpec, ref: Reference,
                  markers: list[FloorMarkerSpec]) -> None:  # fmt: skip
    """The room's chair moved for good, frames a second apart until it is learnt."""
    moved = Room(room.width, room.height, [
        f if f.name != "chair" else type(f)(f.name, f.kind, Rect(2.9, 2.7, 0.5, 0.5, 0.3),
                                            f.height_m, f.obstacle)
        for f in room.furniture], room.base, room.bedside)  # fmt: skip
    r = Renderer(moved, seed=4)
    absorb = UpkeepConfig().absorb_s
    frames = [r.render(Scene(t=float(k), robot=(0.5, 0.5, 0.0), person=None))
              for k in range(int(absorb) + 3)]  # fmt: skip
    p = RoomPerception(calib, grid, ref, markers, keep_out=[room.bed.rect.corners()])
    ms, during = [], []
    for k, f in enumerate(frames):
        t0 = time.perf_counter()
        p.process(f, float(k))
        ms.append((time.perf_counter() - t0) * 1000)
        if p.rebuild.busy:
            break
    learnt = ms[-1]  # the frame that learnt the move and handed it to the worker
    steady = statistics.median(ms[5:-1])
    while p.rebuild.busy:  # frames go on while the worker rebuilds
        t0 = time.perf_counter()
        p.process(frames[-1], float(len(ms)))
        during.append((time.perf_counter() - t0) * 1000)
    p.wait_rebuild()
    p.process(frames[-1], float(len(ms) + len(during)))
    assert p.upkeep is not None and p.rebuild.last_ms is not None
    alone = []
    for _ in range(5):
        t0 = time.perf_counter()
        static_blocked_half(p.reference.small, calib, grid, markers)
        alone.append((time.perf_counter() - t0) * 1000)
    results.figure("vision.upkeep_steady_ms", steady, "ms")
    results.figure("vision.upkeep_rebuild_worker_ms", p.rebuild.last_ms, "ms",
                   {"alone_ms": min(alone)})  # fmt: skip
    print(
        f"vision upkeep (chair moved, learnt after {absorb:.0f} s): per frame {steady:.2f} ms "
        f"while it waits, {learnt:.2f} ms on the frame that learns {p.upkeep.absorbed_m2:.2f} m2; "
        f"static map rebuild {p.rebuild.last_ms:.1f} ms in the worker ({min(alone):.1f} ms alone), "
        f"{len(during)} frame(s) meanwhile at {statistics.median(during) if during else 0:.2f} ms"
    )


def parallax_report(calib: FloorCalibration, r: Renderer, calib_ms: float) -> None:
    cam, truth = calib.camera, r.camera
    z = r.top_height
    xs, ys = np.meshgrid(np.linspace(0.42, r.room.width - 0.42, 25),
                         np.linspace(0.42, r.room.height - 0.42, 21))  # fmt: skip
    pts = np.column_stack([xs.ravel(), ys.ravel()])  # where the robot's centre can be
    seen = r.to_px(pts, z)
    naive = np.hypot(*(calib.to_floor(seen) - pts).T)  # the top taken to be on the floor
    ours = np.hypot(*(calib.to_floor(seen, z) - pts).T)
    results.figure("vision.top_off_naive_median_cm", float(np.median(naive)) * 100, "cm")
    results.figure("vision.top_off_naive_max_cm", float(naive.max()) * 100, "cm")
    results.figure("vision.calibration_ms", calib_ms, "ms")
    results.figure("vision.top_off_plane_max_cm", float(ours.max()) * 100, "cm",
                   {"naive_median_cm": float(np.median(naive)) * 100})  # fmt: skip
    results.figure("vision.focal_error_pct", abs(cam.intrinsics.f / truth.f - 1) * 100, "%")
    results.figure("vision.height_error_pct", abs(cam.height / truth.height - 1) * 100, "%")
    print(
        f"vision calibration ({len(r.markers)} floor markers, 4 frames, {calib_ms:.0f} ms): "
        f"f {cam.intrinsics.f:.1f} px (true {truth.f:.0f}), camera {cam.height:.3f} m up (true "
        f"{truth.height:.2f}), tilt {cam.tilt_deg:.1f} deg (true {truth.tilt_deg:.1f}); top at "
        f"{z} m through the floor homography: {np.median(naive) * 100:.0f} cm off (median), "
        f"{naive.max() * 100:.0f} cm (max); through its own plane: {ours.max() * 100:.2f} cm (max)"
    )


if __name__ == "__main__":
    main()

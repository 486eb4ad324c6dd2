"""The room as the gateway sees it, as messages of the topics in host/room/schemas.py: one
definition for the MCAP recorder and the live Foxglove server.

`RoomView` runs on a tap's own thread (host/room/tap_thread.py): each method takes what a RoomTap
was told and emits (topic, message, log_time_ns).  Times are wall-clock (`offset` + the gateway's
monotonic `now`), so a caregiver's "3 am" is where Foxglove puts it.  The map is sent when it
changes (at most every `map_interval_s`, and again every `map_refresh_s`), the mission and the
bed's pose when they change (and every second), the whole status once a second.
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from host.radio.endpoint import RadioMessage
from host.room import boundary
from host.room.schemas import FRAME_ID

Emit = Callable[[str, dict, int], None]
LEVELS = {10: "debug", 20: "info", 30: "warning", 40: "error", 50: "critical"}
FOX_LEVEL = {10: 1, 20: 2, 30: 3, 40: 4, 50: 5}  # foxglove.Log levels
STATUS_EVERY_S = 1.0
ROBOT_HALF_M = 0.26  # the P3-AT's footprint, drawn round the camera's fix
BLOCKED = 100  # the map's value for a blocked cell (0: free)
SCENE_EVERY_S = 0.2  # the robot's fix and the person (scene, time series) at most this often


def stamp(wall: float) -> dict:
    sec = math.floor(wall)
    return {"sec": int(sec), "nsec": min(int(round((wall - sec) * 1e9)), 999_999_999)}


def _quat(theta: float) -> dict:
    return {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2), "w": math.cos(theta / 2)}


def _pose(x: float, y: float, z: float = 0.0, theta: float = 0.0) -> dict:
    return {"position": {"x": float(x), "y": float(y), "z": z}, "orientation": _quat(theta)}


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict:
    return {"r": r, "g": g, "b": b, "a": a}


def _entity(ts: dict, eid: str, **prims: list) -> dict:
    e = {"timestamp": ts, "frame_id": FRAME_ID, "id": eid, "lifetime": {"sec": 0, "nsec": 0},
         "frame_locked": False, "metadata": []}  # fmt: skip
    for k in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        e[k] = prims.get(k, [])
    return e


def _line(points: np.ndarray, color: dict, kind: int = 0, thickness: float = 0.03) -> dict:
    return {"type": kind, "pose": _pose(0, 0), "thickness": thickness, "scale_invariant": False,
            "points": [{"x": float(x), "y": float(y), "z": 0.01} for x, y in points],
            "color": color, "colors": [], "indices": []}  # fmt: skip


def _text(x: float, y: float, text: str) -> dict:
    return {"pose": _pose(x, y, 0.3), "billboard": True, "font_size": 14.0,
            "scale_invariant": True, "color": _color(1, 1, 1), "text": text}  # fmt: skip


def _jsonable(v: Any) -> Any:
    """Radio fields and status values as plain JSON (bytes as hex)."""
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (bytes, bytearray)):
        return bytes(v).hex()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"{type(v).__name__} is not JSON")


def to_json(msg: dict) -> bytes:
    """A message as the topics carry it (compact JSON; a numpy scalar as its number)."""
    return json.dumps(msg, separators=(",", ":"), default=_plain).encode()


def encode_jpeg(image: np.ndarray, scale: float, quality: int) -> bytes | None:
    """A camera frame as the topics carry it: scaled (INTER_AREA), JPEG."""
    import cv2

    if scale < 1.0:
        h, w = image.shape[:2]
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    return jpeg.tobytes() if ok else None


def roadmap_segments(keeper: Any) -> np.ndarray | None:
    """The roadmap the planner searches, as (N, 2, 2) segments in metres, or None before the
    first plan: its query index's live edges (host/planning/index.py), each as the polyline the
    searches measure it by: the Voronoi edges, the bridges between pieces, and what patches for
    small map changes (an obstacle pushed in) cut and added since the last build.  Called on the
    loop between plan jobs (the keeper is the worker's only while a job runs)."""
    planner = getattr(keeper, "planner", None)
    if planner is None:
        return None
    ix, frame = planner.grid.index, keeper.frame  # RoomPlanner -> its GridPlanner's index
    segs = []
    for k in np.flatnonzero(ix.active[: ix.n_edges]).tolist():
        pts = ix.poly[k]  # cell units
        if len(pts) > 1:
            pts = frame.to_world(pts)
            segs.append(np.stack([pts[:-1], pts[1:]], axis=1))
    return np.concatenate(segs) if segs else np.zeros((0, 2, 2))


class RoomView:
    def __init__(self, emit: Emit, offset: float, cell_m: float, map_interval_s: float = 1.0,
                 map_refresh_s: float = 10.0) -> None:  # fmt: skip
        self.emit = emit
        self.offset = offset  # wall-clock time minus the gateway's monotonic clock
        self.cell_m = cell_m
        self.map_interval_s = map_interval_s
        self.map_refresh_s = map_refresh_s  # sent again, unchanged: a viewer that seeks finds one
        self._map_at = -math.inf
        self._map: np.ndarray | None = None
        self._map_checked = -math.inf
        self._scene_at = -math.inf
        self._last: dict[str, tuple[float, Any]] = {}
        self._encoder = boundary.Encoder()
        self._calls: list[dict] = []
        self._calls_now = 0.0

    def _out(self, topic: str, now: float, msg: dict) -> None:
        wall = now + self.offset
        msg["timestamp"] = stamp(wall)
        self.emit(topic, msg, int(round(wall * 1e9)))

    # -- the scene's fixed parts ------------------------------------------------------------------
    def layout(self, settings: Any, now: float) -> None:
        """The bed and the service points (from the config), once at the start."""
        ts = stamp(now + self.offset)
        b = settings.bed
        bed = _entity(ts, "bed", cubes=[{"pose": _pose(b.centre_x, b.centre_y, 0.25,
                                                       math.radians(b.theta_deg)),
                                         "size": {"x": b.length_m, "y": b.width_m, "z": 0.5},
                                         "color": _color(0.4, 0.5, 0.9, 0.5)}],
                      texts=[_text(b.centre_x, b.centre_y, "bed")])  # fmt: skip
        places = []
        for name, p in (("bedside left", settings.service_left),
                        ("bedside right", settings.service_right),
                        ("base", settings.base_point)):  # fmt: skip
            places.append(_entity(ts, f"place/{name}", arrows=[{
                "pose": _pose(p.x, p.y, 0.02, p.theta), "shaft_length": 0.25,
                "shaft_diameter": 0.04, "head_length": 0.1, "head_diameter": 0.1,
                "color": _color(0.2, 0.9, 0.3)}], texts=[_text(p.x, p.y, name)]))  # fmt: skip
        self._out("/scene", now, {"deletions": [], "entities": [bed, *places]})

    # -- what the gateway saw ---------------------------------------------------------------------
    def frame(self, t: float, jpeg: bytes) -> None:
        self._out("/camera/image", t, {"frame_id": "camera", "format": "jpeg",
                                       "data": base64.b64encode(jpeg).decode()})  # fmt: skip

    def perceived(self, t: float, robot: tuple | None, blocked: np.ndarray | None,
                  person: tuple | None, now: float) -> None:  # fmt: skip
        ts = stamp(t + self.offset)
        entities = []
        scene = now - self._scene_at >= SCENE_EVERY_S
        if scene:
            self._scene_at = now
        if robot is not None and scene:
            x, y, th, conf = (float(v) for v in robot)
            self._out("/robot/pose", t, {"x": x, "y": y, "theta": th, "confidence": conf})
            h = ROBOT_HALF_M
            entities.append(_entity(ts, "robot", cubes=[{
                "pose": _pose(x, y, 0.15, th), "size": {"x": 2 * h, "y": 2 * h, "z": 0.3},
                "color": _color(0.9, 0.6, 0.1, 0.6)}], arrows=[{
                "pose": _pose(x, y, 0.32, th), "shaft_length": 0.3, "shaft_diameter": 0.05,
                "head_length": 0.12, "head_diameter": 0.12,
                "color": _color(1.0, 0.3, 0.1)}]))  # fmt: skip
        if person is not None and scene:
            entities.append(_entity(ts, "person", spheres=[{
                "pose": _pose(person[0], person[1], 0.9), "size": {"x": 0.4, "y": 0.4, "z": 1.7},
                "color": _color(0.9, 0.2, 0.6, 0.6)}]))  # fmt: skip
        if entities:
            self._out("/scene", t, {"deletions": [], "entities": entities})
        if blocked is not None and now - self._map_checked >= self.map_interval_s:
            self._map_checked = now
            stale = now - self._map_at >= self.map_refresh_s
            if stale or self._map is None or not np.array_equal(self._map, blocked):
                self._map, self._map_at = blocked, now
                self._grid(t, blocked)

    def _grid(self, t: float, blocked: np.ndarray) -> None:
        rows, cols = blocked.shape
        data = np.where(blocked, BLOCKED, 0).astype(np.uint8).tobytes()
        self._out("/map", t, {
            "frame_id": FRAME_ID, "pose": _pose(0, 0), "column_count": cols,
            "cell_size": {"x": self.cell_m, "y": self.cell_m}, "row_stride": cols,
            "cell_stride": 1, "fields": [{"name": "blocked", "offset": 0, "type": 1}],
            "data": base64.b64encode(data).decode()})  # fmt: skip

    def bed_sample(self, seq: int, t: float, kg: np.ndarray, now: float) -> None:
        kg = [float(v) for v in kg]  # repr of a float64: the same double back (the replay's)
        self._out("/bed/loads", now, {"seq": seq, "now": now, "t": t, "kg": kg,
                                      "total_kg": sum(kg)})  # fmt: skip

    def radio(self, ev: Any, now: float) -> None:
        kind = type(ev).__name__
        msg = {"kind": kind, "name": getattr(ev, "name", "") or "", "seq": -1, "command": False,
               "fields": {}, "src64": "", "rx_lost": 0, "detail": ""}  # fmt: skip
        if isinstance(ev, RadioMessage):
            msg.update(seq=ev.seq, command=bool(ev.command), fields=_jsonable(ev.fields),
                       src64=bytes(ev.src64).hex() if ev.src64 else "",
                       rx_lost=ev.rx_lost)  # fmt: skip
        else:
            msg["detail"] = repr(ev)
            msg["name"] = str(getattr(ev, "reason", msg["name"]) or "")
        self._out("/radio/rx", now, msg)

    def plan(self, r: Any, now: float, roadmap: np.ndarray | None) -> None:
        pts = np.asarray(r.points, float).reshape(-1, 2) if r.points is not None else None
        self._out("/plan", now, {
            "seq": r.seq, "kind": r.kind, "found": bool(r.found), "changed": bool(r.changed),
            "reason": r.reason, "length_m": float(r.length), "clearance_m": float(r.clearance),
            "message": r.message, "took_s": float(r.took_s),
            "points": [] if pts is None else pts.tolist()})  # fmt: skip
        ts = stamp(now + self.offset)
        entities = []
        if pts is not None and r.found and len(pts) > 1:
            entities.append(_entity(ts, "path", lines=[_line(pts, _color(0.1, 0.9, 0.9), 0,
                                                             0.05)]))  # fmt: skip
        if roadmap is not None and len(roadmap):
            entities.append(_entity(ts, "roadmap", lines=[_line(
                roadmap.reshape(-1, 2), _color(0.6, 0.6, 0.6, 0.8), 2, 0.015)]))  # fmt: skip
        if entities:
            self._out("/scene", now, {"deletions": [], "entities": entities})

    def decision(self, log: Any, now: float) -> None:
        level = LEVELS.get(log.level, str(log.level))
        fields = _jsonable(log.fields)
        self._out("/decisions", now, {"event": log.event, "reason": log.reason, "level": level,
                                      "fields": fields})  # fmt: skip
        shown = " ".join(f"{k}={v}" for k, v in fields.items())
        self._out("/log", now, {"level": FOX_LEVEL.get(log.level, 0), "name": "room",
                                "message": f"{log.event}: {log.reason} {shown}".rstrip(),
                                "file": "", "line": 0})  # fmt: skip

    def status(self, sections: dict[str, dict], now: float) -> None:
        m = sections.get("mission")
        if m is not None:
            self._changed("/mission", now, {
                "state": str(m.get("state", "")), "why": str(m.get("why", "")),
                "target": str(m.get("target", "")), "side": str(m.get("side", "")),
                "path_id": m.get("path_id"), "plans": int(m.get("plans", 0)),
                "replans": int(m.get("replans", 0))})  # fmt: skip
        b = sections.get("bed")
        if b is not None:
            self._changed(
                "/bed/pose",
                now,
                {
                    "pose": str(b.get("pose", "")),
                    "in_bed": bool(b.get("in_bed", False)),
                    "side": str(b.get("side", "")),
                    "last_event": str(b.get("last_event", "")),
                },
            )
        self._changed("/status", now, {"sections": _jsonable(sections)}, only_every=True)

    def _changed(self, topic: str, now: float, msg: dict, only_every: bool = False) -> None:
        at, last = self._last.get(topic, (-math.inf, None))
        if now - at >= STATUS_EVERY_S or (not only_every and msg != last):
            self._last[topic] = (now, dict(msg))
            self._out(topic, now, msg)

    # -- the core's boundary (recorded, for the replay) ------------------------------------------
    def core_input(self, seq: int, method: str, args: tuple, now: float) -> None:
        self._calls.append({"seq": seq, "now": now, "call": method,
                            "args": self._encoder.encode(args)})  # fmt: skip
        self._calls_now = now

    def core_output(self, seq: int, items: list, now: float) -> None:
        self._calls.append({"seq": seq, "now": now, "call": "drain",
                            "args": [self._encoder.encode(o) for o in items]})  # fmt: skip
        self._calls_now = now

    def flush_core(self) -> None:
        """The calls since the last flush as one /core message (the tap's batch: fewer, larger
        messages cost the recorder less than one for each of the 50 calls a second)."""
        if self._calls:
            calls, self._calls = self._calls, []
            self._out("/core", self._calls_now, {"calls": calls})

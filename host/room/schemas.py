"""What each topic of the room gateway's recording and live Foxglove server carries: the topic
names and their JSON schemas (message encoding "json", schema encoding "jsonschema").

The map, the scene and the camera use Foxglove's well-known schemas by name (foxglove.Grid,
foxglove.SceneUpdate, foxglove.CompressedImage, foxglove.Log), so Foxglove and Lichtblick draw
them in their 3D, Image and Log panels; bytes are base64 strings and times {sec, nsec}, as those
tools read JSON.  The gateway's own records (nightstand.*) are plain objects a Plot or Raw
Messages panel shows.  The core's boundary (/core) holds host/room/boundary.py documents: what
`nightstand room replay` feeds a fresh core.
"""

from __future__ import annotations

import json
from typing import Any

FRAME_ID = "room"  # the camera's floor frame: x, y in metres on the floor, z up

_NUM = {"type": "number"}
_INT = {"type": "integer"}
_STR = {"type": "string"}
_BOOL = {"type": "boolean"}
_ANY: dict = {}


def _obj(props: dict[str, Any], **extra: Any) -> dict:
    return {"type": "object", "properties": props, **extra}


def _arr(items: dict) -> dict:
    return {"type": "array", "items": items}


TIME = _obj({"sec": _INT, "nsec": _INT})
VEC3 = _obj({"x": _NUM, "y": _NUM, "z": _NUM})
QUAT = _obj({"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM})
POSE = _obj({"position": VEC3, "orientation": QUAT})
COLOR = _obj({"r": _NUM, "g": _NUM, "b": _NUM, "a": _NUM})
BYTES = {"type": "string", "contentEncoding": "base64"}

_LINE = _obj({"type": _INT, "pose": POSE, "thickness": _NUM, "scale_invariant": _BOOL,
              "points": _arr(VEC3), "color": COLOR, "colors": _arr(COLOR),
              "indices": _arr(_INT)})  # fmt: skip
_ARROW = _obj({"pose": POSE, "shaft_length": _NUM, "shaft_diameter": _NUM, "head_length": _NUM,
               "head_diameter": _NUM, "color": COLOR})  # fmt: skip
_SHAPE = _obj({"pose": POSE, "size": VEC3, "color": COLOR})
_TEXT = _obj({"pose": POSE, "billboard": _BOOL, "font_size": _NUM, "scale_invariant": _BOOL,
              "color": COLOR, "text": _STR})  # fmt: skip
_ENTITY = _obj({
    "timestamp": TIME, "frame_id": _STR, "id": _STR, "lifetime": TIME, "frame_locked": _BOOL,
    "metadata": _arr(_obj({"key": _STR, "value": _STR})), "arrows": _arr(_ARROW),
    "cubes": _arr(_SHAPE), "spheres": _arr(_SHAPE), "cylinders": _arr(_ANY),
    "lines": _arr(_LINE), "triangles": _arr(_ANY), "texts": _arr(_TEXT),
    "models": _arr(_ANY)})  # fmt: skip

SCHEMAS: dict[str, dict] = {
    "foxglove.CompressedImage": _obj(
        {"timestamp": TIME, "frame_id": _STR, "data": BYTES, "format": _STR}
    ),
    "foxglove.Grid": _obj(
        {
            "timestamp": TIME,
            "frame_id": _STR,
            "pose": POSE,
            "column_count": _INT,
            "cell_size": _obj({"x": _NUM, "y": _NUM}),
            "row_stride": _INT,
            "cell_stride": _INT,
            "fields": _arr(_obj({"name": _STR, "offset": _INT, "type": _INT})),
            "data": BYTES,
        }
    ),  # fmt: skip
    "foxglove.SceneUpdate": _obj(
        {
            "deletions": _arr(_obj({"timestamp": TIME, "type": _INT, "id": _STR})),
            "entities": _arr(_ENTITY),
        }
    ),  # fmt: skip
    "foxglove.Log": _obj(
        {
            "timestamp": TIME,
            "level": _INT,
            "message": _STR,
            "name": _STR,
            "file": _STR,
            "line": _INT,
        }
    ),  # fmt: skip
    "nightstand.Decision": _obj(
        {"timestamp": TIME, "event": _STR, "reason": _STR, "level": _STR, "fields": _obj({})}
    ),  # fmt: skip
    "nightstand.Mission": _obj(
        {
            "timestamp": TIME,
            "state": _STR,
            "why": _STR,
            "target": _STR,
            "side": _STR,
            "path_id": {"type": ["integer", "null"]},
            "plans": _INT,
            "replans": _INT,
        }
    ),  # fmt: skip
    "nightstand.BedLoads": _obj(
        {"timestamp": TIME, "seq": _INT, "now": _NUM, "t": _NUM, "kg": _arr(_NUM), "total_kg": _NUM}
    ),  # fmt: skip
    "nightstand.BedPose": _obj(
        {"timestamp": TIME, "pose": _STR, "in_bed": _BOOL, "side": _STR, "last_event": _STR}
    ),  # fmt: skip
    "nightstand.RobotPose": _obj(
        {"timestamp": TIME, "x": _NUM, "y": _NUM, "theta": _NUM, "confidence": _NUM}
    ),  # fmt: skip
    "nightstand.Plan": _obj(
        {
            "timestamp": TIME,
            "seq": _INT,
            "kind": _STR,
            "found": _BOOL,
            "changed": _BOOL,
            "reason": _STR,
            "length_m": _NUM,
            "clearance_m": _NUM,
            "message": _STR,
            "took_s": _NUM,
            "points": _arr(_arr(_NUM)),
        }
    ),  # fmt: skip
    "nightstand.RadioEvent": _obj(
        {
            "timestamp": TIME,
            "kind": _STR,
            "name": _STR,
            "seq": _INT,
            "command": _BOOL,
            "fields": _obj({}),
            "src64": _STR,
            "rx_lost": _INT,
            "detail": _STR,
        }
    ),  # fmt: skip
    "nightstand.Status": _obj({"timestamp": TIME, "sections": _obj({})}),
    # calls into the core ("call": the method, "args": its arguments) and its drains ("call":
    # "drain", "args": what it returned), a batch a message, each with its place in the order
    "nightstand.CoreCalls": _obj(
        {
            "timestamp": TIME,
            "calls": _arr(_obj({"seq": _INT, "now": _NUM, "call": _STR, "args": _ANY})),
        }
    ),
}

# topic -> schema name; one definition for the recorder, the replay and the live server
TOPICS: dict[str, str] = {
    "/camera/image": "foxglove.CompressedImage",
    "/map": "foxglove.Grid",
    "/scene": "foxglove.SceneUpdate",
    "/log": "foxglove.Log",
    "/decisions": "nightstand.Decision",
    "/mission": "nightstand.Mission",
    "/bed/loads": "nightstand.BedLoads",
    "/bed/pose": "nightstand.BedPose",
    "/robot/pose": "nightstand.RobotPose",
    "/plan": "nightstand.Plan",
    "/radio/rx": "nightstand.RadioEvent",
    "/status": "nightstand.Status",
    "/core": "nightstand.CoreCalls",
}
BOUNDARY_TOPICS = ("/core", "/bed/loads")  # what a replay reads


def schema_bytes(name: str) -> bytes:
    """The schema as it is stored in an MCAP Schema record / advertised by the server."""
    return json.dumps({"title": name, **SCHEMAS[name]}, separators=(",", ":")).encode()

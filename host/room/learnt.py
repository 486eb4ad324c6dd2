"""The learnt background in the state directory: what the maintained background (host/vision/
upkeep.py) has absorbed, kept across a restart of the room gateway.

Without it a restart goes back to the recorded empty room, and a chair moved for good hours ago
is an obstacle twice over (at its new place and, as a ghost, at its old one) until it is learnt
again.  With it the gateway starts from the picture its static map was last built from.

`background.json` holds that picture (half resolution, in the reference's light, as a PNG:
lossless, so the static map rebuilt from it is the same), what it belongs to and when it was
learnt.  It is written whenever the perception swaps a new maintained reference in, on change
only (rare), through the state directory's atomic write (host/statedir.py: temporary file,
fsync, rename), off the loop.

What it belongs to: a hash over the recorded reference's picture, the floor calibration and the
floor markers (`identity`), and the picture's shape.  A learnt background is used only if both
match the installation the gateway starts from: `nightstand room calibrate camera` run again
(a moved camera, a new empty-room reference) makes it another installation, and the
calibration deletes the file too (`drop`).  Anything else (a damaged file, a PNG that does not
decode, a hash that does not match its picture) is refused with its reason, and the gateway
starts from the recorded reference: the safe start it had before this file existed.

This is the I/O only; the perception's core takes and gives arrays (`RoomPerception.restore`,
`Perception.learnt`).
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import time
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from host.statedir import StateDir, StateError, fsync_dir

BACKGROUND_FILE = "background.json"
BACKGROUND_FORMAT = "nightstand-background"


class BackgroundRefused(StateError):
    """The learnt background cannot be used; `reason` says why (the recorded one is used)."""


@dataclass(frozen=True)
class Learnt:
    small: np.ndarray  # half resolution BGR, the reference's light
    learnt_at: str  # UTC, ISO 8601: when it was learnt
    # floor learnt since the recorded reference, over every run since the calibration (a place
    # learnt twice, a chair moved and moved back, counts twice)
    absorbed_m2: float


def identity(reference_small: np.ndarray, calibration: dict[str, Any],
             markers: list[dict[str, Any]]) -> str:  # fmt: skip
    """What a learnt background belongs to: the recorded reference (its half-resolution picture,
    which is what the maintained one starts from), the calibration and the floor markers."""
    h = hashlib.sha256()
    h.update(repr((reference_small.shape, str(reference_small.dtype))).encode())
    h.update(np.ascontiguousarray(reference_small).tobytes())
    h.update(json.dumps([calibration, markers], sort_keys=True, allow_nan=True).encode())
    return h.hexdigest()


def document(small: np.ndarray, ident: str, absorbed_m2: float,
             now: float | None = None) -> dict[str, Any]:  # fmt: skip
    """The state file for a maintained background (PNG-encoded: a few ms, off the loop)."""
    if small.ndim != 3 or small.shape[2] != 3 or small.dtype != np.uint8:
        raise ValueError(f"a learnt background is uint8 BGR, not {small.dtype} {small.shape}")
    ok, png = cv2.imencode(".png", small)
    if not ok:
        raise ValueError("could not encode the learnt background as PNG")
    data = png.tobytes()
    return {
        "format": BACKGROUND_FORMAT, "belongs_to": ident, "shape": list(small.shape),
        "absorbed_m2": round(float(absorbed_m2), 4), "png_sha256": hashlib.sha256(data).hexdigest(),
        "learnt": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(now)),
        "png": base64.b64encode(data).decode("ascii"),
    }  # fmt: skip


def load(state: StateDir, ident: str, shape: tuple[int, ...]) -> Learnt | None:
    """The learnt background for this installation (`ident`, the reference's half-resolution
    `shape`), None if there is none; BackgroundRefused (with the reason) if it cannot be used."""
    path = state.file(BACKGROUND_FILE)
    try:
        doc = state.read_json(BACKGROUND_FILE)
    except StateError as e:
        raise BackgroundRefused(e.reason) from None
    if doc is None:
        return None
    if doc.get("format") != BACKGROUND_FORMAT:
        raise BackgroundRefused(f"{path} is not a {BACKGROUND_FORMAT} file "
                                f"(format {doc.get('format')!r})")  # fmt: skip
    if doc.get("belongs_to") != ident:
        raise BackgroundRefused(f"{path} was learnt for another camera calibration or empty-room "
                                "reference (`calibrate camera` was run since)")  # fmt: skip
    if doc.get("shape") != list(shape):
        raise BackgroundRefused(f"{path} holds a {doc.get('shape')} picture; the reference is "
                                f"{list(shape)}")  # fmt: skip
    try:
        data = base64.b64decode(doc["png"], validate=True)
    except (KeyError, TypeError, ValueError, binascii.Error) as e:
        raise BackgroundRefused(f"{path}: its picture is not base64 ({e})") from None
    if hashlib.sha256(data).hexdigest() != doc.get("png_sha256"):
        raise BackgroundRefused(f"{path}: its picture does not match its checksum (damaged)")
    try:
        small = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    except cv2.error as e:
        raise BackgroundRefused(f"{path}: its picture does not decode ({e.msg})") from None
    if small is None or small.shape != tuple(shape):
        got = None if small is None else small.shape
        raise BackgroundRefused(f"{path}: its picture does not decode to {list(shape)} ({got})")
    learnt_at = doc.get("learnt")
    absorbed = doc.get("absorbed_m2")
    return Learnt(small, learnt_at if isinstance(learnt_at, str) else "unknown",
                  float(absorbed) if isinstance(absorbed, (int, float)) else 0.0)  # fmt: skip


def drop(state: StateDir) -> bool:
    """Forget the learnt background (a new calibration: it belongs to the old one); was there
    one?"""
    path = state.file(BACKGROUND_FILE)
    try:
        path.unlink()
    except FileNotFoundError:
        return False
    fsync_dir(path.parent)  # gone for good, even after a power cut
    return True

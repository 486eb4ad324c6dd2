"""The room core's boundary as JSON, losslessly: what a recording keeps of every call into
RoomCore and of every drain(), so that a replay can feed a fresh core the very same values.

JSON alone would lose what the core is given: a tuple would come back a list, a numpy array or
scalar a list or a float, a dataclass a dict, an infinity would not be JSON at all.  So those are
tagged objects:

    {"$tuple": [...]}                            a tuple
    {"$float": "inf" | "-inf" | "nan"}           a non-finite float
    {"$bytes": "<base64>"}                       bytes
    {"$ndarray": {"dtype": "bool", "shape": [h, w], "packed": true, "data": "<base64>"}}
    {"$scalar": {"dtype": "float64", "value": 1.5}}   a numpy scalar
    {"$dataclass": "BedEvent", "fields": {...}}  one of the types in DATACLASSES
    {"$dict": [[key, value], ...]}               a dict whose keys are not all plain strings

A float is written by Python's repr, which reads back to the same double.  Bool arrays are packed
8 cells to a byte (the obstacle map: 50 000 cells in 6 kB).  Only the dataclasses named here are
built back (a recording is input: it never names a class to import).

An `Encoder` writes an array equal to the last one of its dtype and shape as
{"$ndarray": {"same": n}} (n: the number of that earlier array, counted in encoding order): the
obstacle map goes in with every camera frame and mostly does not change.  A `Decoder` fed the
same documents in the same order builds it back.
"""

from __future__ import annotations

import base64
import dataclasses
import math
from typing import Any

import numpy as np

from host.pose.events import BedEvent
from host.room.app import (
    Command,
    Log,
    PlanGoal,
    PlanResult,
    PlanUpdate,
    Send,
    SendPath,
    StagePath,
)


class BoundaryError(ValueError):
    """A value the codec cannot carry (on encode) or a document it does not know (on decode)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


DATACLASSES: dict[str, type] = {
    c.__name__: c
    for c in (BedEvent, PlanResult, Send, Command, SendPath, StagePath, PlanGoal, PlanUpdate, Log)
}
_TAGS = ("$tuple", "$float", "$bytes", "$ndarray", "$scalar", "$dataclass", "$dict")


def encode(v: Any) -> Any:
    """A JSON-able document for v (see the module doc), every array written out in full."""
    return Encoder(dedupe=False).encode(v)


def decode(d: Any) -> Any:
    """The value encode() was given."""
    return Decoder().decode(d)


class Encoder:
    def __init__(self, dedupe: bool = True) -> None:
        self.dedupe = dedupe
        self._n = 0  # arrays encoded so far
        self._last: dict[tuple, tuple[bytes, int]] = {}  # (dtype, shape) -> (data, its number)

    def encode(self, v: Any) -> Any:
        if v is None or isinstance(v, (bool, str)):
            return v
        if isinstance(v, np.generic):  # before int/float: np.float64 is a float
            return {"$scalar": {"dtype": v.dtype.str, "value": self.encode(v.item())}}
        if isinstance(v, int):
            return v
        if isinstance(v, float):
            return v if math.isfinite(v) else {"$float": repr(v)}
        if isinstance(v, tuple):
            return {"$tuple": [self.encode(x) for x in v]}
        if isinstance(v, list):
            return [self.encode(x) for x in v]
        if isinstance(v, dict):
            if all(isinstance(k, str) and not k.startswith("$") for k in v):
                return {k: self.encode(x) for k, x in v.items()}
            return {"$dict": [[self.encode(k), self.encode(x)] for k, x in v.items()]}
        if isinstance(v, (bytes, bytearray)):
            return {"$bytes": base64.b64encode(bytes(v)).decode()}
        if isinstance(v, np.ndarray):
            return {"$ndarray": self._array(v)}
        if dataclasses.is_dataclass(v) and type(v).__name__ in DATACLASSES:
            fields = {f.name: self.encode(getattr(v, f.name)) for f in dataclasses.fields(v)}
            return {"$dataclass": type(v).__name__, "fields": fields}
        raise BoundaryError(f"cannot record a {type(v).__name__} ({v!r:.60}) at the core's "
                            "boundary")  # fmt: skip

    def _array(self, a: np.ndarray) -> dict:
        if a.dtype == object:
            raise BoundaryError("cannot record an object array at the core's boundary")
        a = np.ascontiguousarray(a)
        packed = a.dtype == np.bool_
        data = np.packbits(a.ravel()).tobytes() if packed else a.tobytes()
        key = (a.dtype.str, a.shape)
        n, self._n = self._n, self._n + 1
        if self.dedupe:
            last = self._last.get(key)
            if last is not None and last[0] == data:
                return {"same": last[1]}
            self._last[key] = (data, n)
        return {"n": n, "dtype": a.dtype.str, "shape": list(a.shape), "packed": packed,
                "data": base64.b64encode(data).decode()}  # fmt: skip


class Decoder:
    def __init__(self) -> None:
        self._arrays: dict[int, np.ndarray] = {}  # number -> the last array of its kind

    def decode(self, d: Any) -> Any:
        if isinstance(d, list):
            return [self.decode(x) for x in d]
        if not isinstance(d, dict):
            return d
        tag = next((k for k in d if k in _TAGS), None)
        if tag is None:
            return {k: self.decode(x) for k, x in d.items()}
        body = d[tag]
        try:
            if tag == "$tuple":
                return tuple(self.decode(x) for x in body)
            if tag == "$float":
                return float(body)
            if tag == "$bytes":
                return base64.b64decode(body)
            if tag == "$scalar":
                return np.dtype(body["dtype"]).type(self.decode(body["value"]))
            if tag == "$dict":
                return {self.decode(k): self.decode(x) for k, x in body}
            if tag == "$ndarray":
                return self._unarray(body)
            cls = DATACLASSES.get(body)
            if cls is None:
                raise BoundaryError(f"unknown type {body!r} in the recording: a newer nightstand?")
            return cls(**{k: self.decode(x) for k, x in d["fields"].items()})
        except (KeyError, TypeError, ValueError) as e:
            if isinstance(e, BoundaryError):
                raise
            raise BoundaryError(f"a damaged {tag} in the recording: {e!r}") from None

    def _unarray(self, b: dict) -> np.ndarray:
        if "same" in b:
            prev = self._arrays.get(b["same"])
            if prev is None:
                raise BoundaryError(f"array #{b['same']} is not in the recording (cut short?)")
            return prev.copy()
        dtype, shape = np.dtype(b["dtype"]), tuple(b["shape"])
        raw = base64.b64decode(b["data"])
        count = math.prod(shape)
        if b["packed"]:
            flat = np.unpackbits(np.frombuffer(raw, np.uint8), count=count).astype(bool)
        else:
            flat = np.frombuffer(raw, dtype, count=count).copy()
        a = flat.reshape(shape)
        if "n" in b:
            # only the last of each kind can be referred to again
            key = (dtype.str, shape)
            for n in [n for n, x in self._arrays.items() if (x.dtype.str, x.shape) == key]:
                del self._arrays[n]
            self._arrays[b["n"]] = a
        return a.copy() if "n" in b else a

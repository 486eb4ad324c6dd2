"""`[record]` / `nightstand room run --record FILE.mcap`: the room gateway's night as an MCAP file.

What goes in (the topics and schemas of host/room/schemas.py, written by host/room/views.py):
every radio event and bed sample with its receive time, the camera's frames (one every
`frame_interval_s`, JPEG), the obstacle map when it changes, the roadmap, path and robot as scene
entities, every decision with its reason, the mission state; and the core's boundary (every call
into RoomCore with its arguments, every drain()), which `nightstand room replay` feeds a fresh
core.  A metadata record "nightstand.room" holds what the core and the bed tracker were built
from (the settings, the mission restored at start, the lying baseline, the pose model).

The file is written on the tap's own thread (host/room/tap_thread.py), a chunk at least every
second: after a SIGKILL it reads up to the last whole chunk; close() (SIGTERM, SIGINT) finishes
it with its index.  The mcap package writes it, and reads it back in the replay.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from typing import Any

from host import logs
from host.room.schemas import SCHEMAS, TOPICS, schema_bytes
from host.room.tap_thread import ViewTap
from host.room.views import RoomView, encode_jpeg, to_json

FLUSH_S = 1.0  # a chunk at least this often: what a SIGKILL may lose
META = "nightstand.room"
FORMAT = 1
PROFILE = "nightstand"


@dataclass(frozen=True)
class RecordSettings:
    path: str  # may hold strftime fields: room-%Y%m%d-%H%M%S.mcap
    frame_interval_s: float = 1.0  # one camera frame kept every this often (0: every frame)
    jpeg_quality: int = 75
    frame_scale: float = 0.5  # frames kept at this share of their size (half: 320x240)


def read_settings(sec: Any) -> RecordSettings:
    return RecordSettings(
        path=sec.getpath("path"),
        frame_interval_s=sec.getfloat("frame_interval_s", 1.0, minval=0.0, maxval=3600.0),
        jpeg_quality=sec.getint("jpeg_quality", 75, minval=10, maxval=100),
        frame_scale=sec.getfloat("frame_scale", 0.5, minval=0.1, maxval=1.0),
    )


def with_path(path: str, settings: RecordSettings | None) -> RecordSettings:
    """`--record FILE`: the config's [record] settings (or the defaults) with this path."""
    s = settings or RecordSettings(path)
    return RecordSettings(os.path.abspath(path), s.frame_interval_s, s.jpeg_quality,
                          s.frame_scale)  # fmt: skip


def make_tap(settings: RecordSettings, gateway: Any) -> RecordTap:
    return RecordTap(settings, gateway.log)


def resolve_path(pattern: str) -> str:
    """The pattern's strftime fields filled in; a file already there is never overwritten (a
    restarted service keeps last night's): -1, -2, ... is added before the extension."""
    path = time.strftime(pattern)
    base, ext = os.path.splitext(path)
    n = 0
    while os.path.exists(path):
        n += 1
        path = f"{base}-{n}{ext}"
    return path


class RecordTap(ViewTap):
    name = "record"
    wants_frames = True

    def __init__(self, settings: RecordSettings, log: Any) -> None:
        super().__init__(log)
        from mcap.writer import CompressionType, Writer

        self.settings = settings
        self.path = resolve_path(settings.path)
        os.makedirs(os.path.dirname(self.path) or ".", exist_ok=True)
        self._file = open(self.path, "xb")  # noqa: SIM115 (closed in finish(), on the thread)
        self.writer = Writer(self._file, chunk_size=1 << 20, compression=CompressionType.ZSTD)
        self.writer.start(profile=PROFILE, library="nightstand")
        self.channels: dict[str, int] = {}
        ids = {n: self.writer.register_schema(n, "jsonschema", schema_bytes(n)) for n in SCHEMAS}
        for topic, schema in TOPICS.items():
            self.channels[topic] = self.writer.register_channel(topic, "json", ids[schema])
        self.view: RoomView | None = None
        self.gateway: Any = None
        self._flushed = time.monotonic()
        self._cur_seq = 0
        self.messages = 0

    # -- on the loop: queue, and return ----------------------------------------------------------
    def start(self, gateway: Any) -> None:
        self.gateway = gateway
        now = gateway.clock()
        offset = time.time() - now
        s = gateway.settings
        self.view = RoomView(self._emit, offset, s.camera.cell_m,
                             max(self.settings.frame_interval_s, 0.1))  # fmt: skip
        self.writer.add_metadata(META, describe_start(gateway, offset))
        self.view.layout(s, now)
        self.start_thread()
        logs.event(self.log, "recording", reason="the night is recorded for replay",
                   path=self.path, frame_interval_s=self.settings.frame_interval_s)  # fmt: skip

    def core_input(self, method: str, args: tuple, now: float) -> None:
        self.put("core_input", (method, args, now))

    def core_output(self, items: list, now: float) -> None:
        self.put("core_output", (list(items), now))

    # -- on the tap's thread ----------------------------------------------------------------------
    def _emit(self, topic: str, msg: dict, log_ns: int) -> None:
        data = to_json(msg)
        self.writer.add_message(self.channels[topic], log_ns, data, log_ns, self._cur_seq)
        self.messages += 1

    def handle(self, seq: int, kind: str, args: tuple) -> None:
        self._cur_seq = seq
        v = self.view
        if kind == "frame":
            t, image = args
            jpeg = encode_jpeg(image, self.settings.frame_scale, self.settings.jpeg_quality)
            if jpeg is not None:
                v.frame(t, jpeg)
        elif kind == "bed_sample":
            v.bed_sample(seq, *args)
        elif kind == "core_input":
            v.core_input(seq, *args)
        elif kind == "core_output":
            v.core_output(seq, *args)
        else:
            getattr(v, kind)(*args)

    def idle(self, now: float) -> None:
        self.view.flush_core()
        if now - self._flushed >= FLUSH_S:
            self._flushed = now
            self.writer.flush()

    def finish(self) -> None:
        try:
            if self.failed is None and self.view is not None:
                self.view.flush_core()
            self.writer.finish()
        finally:
            self._file.close()
        logs.event(self.log, "recording_closed", reason=self.failed or "the gateway stopped",
                   path=self.path, messages=self.messages, frames_dropped=self.frames_dropped,
                   thread_cpu_s=round(self.thread_cpu_s, 3))  # fmt: skip


def describe_start(gateway: Any, offset: float) -> dict[str, str]:
    """What the replay builds its core and bed tracker from (MCAP metadata: strings)."""
    s = gateway.settings.as_dict()
    s.pop("extras", None)
    tracker = gateway.tracker
    base = tracker.baseline
    return {
        "format": str(FORMAT),
        "settings": json.dumps(s, default=str),
        "restored": json.dumps(getattr(gateway, "restored", None)),
        "baseline": json.dumps(None if base is None else [base.load, base.u, base.v]),
        "model": json.dumps(tracker.model.to_dict()),
        "bed_sample_rate_hz": repr(tracker.fs),
        "clock_offset": repr(offset),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(offset + gateway.clock())),
    }

"""`[foxglove]`: the room gateway's state live over the Foxglove WebSocket protocol
(foxglove.websocket.v1, served by the foxglove-sdk package), for Foxglove or Lichtblick:
"Open connection" -> ws://HOST:PORT.

The same topics and schemas as the recording (host/room/schemas.py, written by
host/room/views.py): the obstacle map as a foxglove.Grid, the roadmap, path, robot, person, bed
and service points as foxglove.SceneUpdate entities, the camera's frames (one every
`frame_interval_s`, JPEG), the bed's loads and pose and the robot's fixes as time series, the
mission state, every decision.  The core's boundary (/core/*) is the recording's only.

Read-only: the server offers no services and takes no client publishing, so nothing a client
sends can move the robot.  It has no authentication either, so it binds to 127.0.0.1 unless the
config names another address and says `allow_remote = true`.  The messages are built and sent
on the tap's own thread (host/room/tap_thread.py); the server runs on the SDK's own threads.
"""

from __future__ import annotations

import ipaddress
import json
import time
from dataclasses import dataclass
from typing import Any

from host import logs
from host.config import ConfigError
from host.room.schemas import TOPICS, schema_bytes
from host.room.tap_thread import ViewTap
from host.room.views import RoomView, encode_jpeg, to_json

LIVE_TOPICS = tuple(t for t in TOPICS if not t.startswith("/core/"))
LAYOUT_EVERY_S = 5.0  # the bed, the places and the map again: a client that joins late sees them


@dataclass(frozen=True)
class FoxgloveSettings:
    host: str = "127.0.0.1"
    port: int = 8765  # 0: any free port (the log line "foxglove_server" says which)
    frame_interval_s: float = 0.2
    jpeg_quality: int = 70
    frame_scale: float = 1.0  # the frames' share of their size
    allow_remote: bool = False


def read_settings(sec: Any) -> FoxgloveSettings:
    s = FoxgloveSettings(
        host=sec.get("host", "127.0.0.1"),
        port=sec.getint("port", 8765, minval=0, maxval=65535),
        frame_interval_s=sec.getfloat("frame_interval_s", 0.2, minval=0.0, maxval=3600.0),
        jpeg_quality=sec.getint("jpeg_quality", 70, minval=10, maxval=100),
        frame_scale=sec.getfloat("frame_scale", 1.0, minval=0.1, maxval=1.0),
        allow_remote=sec.getboolean("allow_remote", False),
    )
    if not _loopback(s.host) and not s.allow_remote:
        raise ConfigError(f"{sec.config.origin(sec.name, 'host')}: foxglove.host = "
                          f"{json.dumps(s.host)}: the Foxglove server has no authentication; "
                          "bind it to 127.0.0.1 (and reach it through ssh -L), or say "
                          "allow_remote = true")  # fmt: skip
    return s


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def make_tap(settings: FoxgloveSettings, gateway: Any) -> FoxgloveTap:
    return FoxgloveTap(settings, gateway.log)


class FoxgloveTap(ViewTap):
    name = "foxglove"
    wants_frames = True

    def __init__(self, settings: FoxgloveSettings, log: Any) -> None:
        super().__init__(log)
        import foxglove

        self.settings = settings
        self.context = foxglove.Context()  # its own: a recording in the same process is apart
        self.channels = {}
        for topic in LIVE_TOPICS:
            name = TOPICS[topic]
            schema = foxglove.Schema(name=name, encoding="jsonschema", data=schema_bytes(name))
            self.channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="json",
                                                    context=self.context)  # fmt: skip
        try:
            self.server = foxglove.start_server(name="nightstand room gateway",
                                                host=settings.host, port=settings.port,
                                                context=self.context)  # fmt: skip
        except RuntimeError as e:  # the SDK's FoxgloveError: a port in use, say
            raise OSError(f"[foxglove] cannot serve on {settings.host}:{settings.port} ({e}): "
                          "another port, or stop what holds it") from None  # fmt: skip
        self.view: RoomView | None = None
        self.gateway: Any = None

    # -- on the loop ------------------------------------------------------------------------------
    def start(self, gateway: Any) -> None:
        self.gateway = gateway
        s = gateway.settings
        now = gateway.clock()
        self.view = RoomView(self._emit, time.time() - now, s.camera.cell_m,
                             max(self.settings.frame_interval_s, 0.1), LAYOUT_EVERY_S)  # fmt: skip
        self.view.layout(s, now)
        self._layout_at = time.monotonic()
        self.start_thread()
        logs.event(self.log, "foxglove_server", reason="the room served live to Foxglove",
                   url=f"ws://{self.settings.host}:{self.server.port}",
                   port=self.server.port)  # fmt: skip

    # -- on the tap's thread ----------------------------------------------------------------------
    def _emit(self, topic: str, msg: dict, log_ns: int) -> None:
        data = to_json(msg)
        self.channels[topic].log(data, log_time=log_ns)

    def handle(self, seq: int, kind: str, args: tuple) -> None:
        v = self.view
        if kind == "frame":
            if not self.channels["/camera/image"].has_sinks():
                return  # nobody watching: no JPEG
            t, image = args
            jpeg = encode_jpeg(image, self.settings.frame_scale, self.settings.jpeg_quality)
            if jpeg is not None:
                v.frame(t, jpeg)
        elif kind == "bed_sample":
            v.bed_sample(seq, *args)
        else:
            getattr(v, kind)(*args)

    def idle(self, now: float) -> None:
        if now - self._layout_at >= LAYOUT_EVERY_S:
            self._layout_at = now
            self.view.layout(self.gateway.settings, self.gateway.clock())

    def finish(self) -> None:
        self.server.stop()

"""`[foxglove]`: the running room gateway (`nightstand room run` on the emulated home) serves its
state over the Foxglove WebSocket protocol; a client (the `websockets` package, speaking
foxglove.websocket.v1 / foxglove.sdk.v1 as Foxglove does) reads the advertised channels,
subscribes, and decodes what arrives: the bed's loads, a camera frame, the obstacle map, the
scene, the mission.
"""

from __future__ import annotations

import base64
import json
import struct
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from bench.room_rig import Gateway, RobotRadio, make_config
from host.config import ConfigError, loads
from host.gateway.settings import read_room
from host.gateway.templates import ROOM_TOML
from host.room.foxglove import LIVE_TOPICS
from host.room.replay import read

QUIET = 'name = "quiet"\nseed = 3\nduration_s = 900\n[[person.timeline]]\nat = 0\ndo = "lie"\n'
# The Foxglove WebSocket protocol: foxglove.websocket.v1, named foxglove.sdk.v1 by foxglove-sdk's
# server (the same messages); a client offers both, as Foxglove and Lichtblick do.
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
WANT = ("/bed/loads", "/camera/image", "/map", "/scene", "/mission")


def _recv(ws, end: float):  # noqa: ANN001, ANN202
    return ws.recv(timeout=max(0.05, end - time.monotonic()))


def test_a_foxglove_client_sees_the_room_live(tmp_path: Path) -> None:
    from websockets.sync.client import connect

    from sim_devices.home import Home

    (tmp_path / "quiet.toml").write_text(QUIET)
    with Home(str(tmp_path / "quiet.toml")) as home:
        # recording at the same time: the two taps each on their own thread and SDK context
        cfg = make_config(home, tmp_path / "room",
                          '\n[foxglove]\nport = 0\n\n[record]\npath = "night.mcap"\n')  # fmt: skip
        robot = RobotRadio(home, tmp_path / "room" / "radio.key")
        gw = Gateway(cfg)
        try:
            robot.run_until(lambda: gw.events("foxglove_server"), 30, "the Foxglove server")
            (started,) = gw.events("foxglove_server")
            assert started["url"].startswith("ws://127.0.0.1:")
            uri = f"ws://127.0.0.1:{started['port']}"
            with connect(uri, subprotocols=SUBPROTOCOLS, open_timeout=10) as ws:
                assert ws.subprotocol in SUBPROTOCOLS
                info = json.loads(ws.recv(timeout=10))
                assert info["op"] == "serverInfo"
                # read-only: nothing a client sends can reach the gateway
                assert not {"clientPublish", "services"} & set(info.get("capabilities", []))
                channels: dict[str, dict] = {}
                end = time.monotonic() + 10
                while set(LIVE_TOPICS) - set(channels) and time.monotonic() < end:
                    m = _recv(ws, end)
                    if isinstance(m, str) and json.loads(m)["op"] == "advertise":
                        for c in json.loads(m)["channels"]:
                            channels[c["topic"]] = c
                assert set(LIVE_TOPICS) <= set(channels), sorted(channels)
                assert not any(t.startswith("/core/") for t in channels)  # the recording's only
                grid = channels["/map"]
                assert grid["schemaName"] == "foxglove.Grid" and grid["encoding"] == "json"
                assert grid["schemaEncoding"] == "jsonschema"
                assert json.loads(grid["schema"])["properties"]["column_count"]
                assert channels["/scene"]["schemaName"] == "foxglove.SceneUpdate"
                assert channels["/camera/image"]["schemaName"] == "foxglove.CompressedImage"
                subs = {i + 1: channels[t] for i, t in enumerate(WANT)}
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": i, "channelId": c["id"]} for i, c in subs.items()]}))  # fmt: skip
                got: dict[str, list] = {}
                end = time.monotonic() + 30
                while set(WANT) - set(got) and time.monotonic() < end:
                    robot.step()  # the robot's radio keeps the link up meanwhile
                    try:
                        m = _recv(ws, min(end, time.monotonic() + 0.2))
                    except TimeoutError:
                        continue
                    if isinstance(m, bytes) and m[0] == 0x01:  # Message Data
                        sub, log_ns = struct.unpack_from("<IQ", m, 1)
                        got.setdefault(subs[sub]["topic"], []).append((log_ns, json.loads(m[13:])))
                assert set(WANT) <= set(got), sorted(got)
        finally:
            gw.stop()
            robot.close()
    log_ns, loads_ = got["/bed/loads"][-1]
    assert abs(log_ns / 1e9 - time.time()) < 60  # wall-clock time, as Foxglove shows it
    assert len(loads_["kg"]) == 4 and loads_["total_kg"] > 20  # the person in bed
    import cv2

    _, img = got["/camera/image"][-1]
    assert img["format"] == "jpeg"
    frame = cv2.imdecode(np.frombuffer(base64.b64decode(img["data"]), np.uint8), cv2.IMREAD_COLOR)
    assert frame is not None and frame.ndim == 3
    _, g = got["/map"][-1]
    n = len(base64.b64decode(g["data"]))
    assert n % g["column_count"] == 0 and n // g["column_count"] > 10
    assert g["cell_size"]["x"] == pytest.approx(0.02)
    ids = {e["id"] for _, s in got["/scene"] for e in s["entities"]}
    assert ids & {"robot", "bed", "place/base"}, ids
    assert got["/mission"][-1][1]["state"] == "AT_BASE"
    rec = read(str(tmp_path / "room" / "night.mcap"))
    assert rec.complete and {t for t, *_ in rec.messages} >= {"/core", "/bed/loads", "/map"}


def test_foxglove_beyond_localhost_must_be_said() -> None:
    base = ROOM_TOML + '\n[foxglove]\nhost = "0.0.0.0"\n'
    with pytest.raises(ConfigError, match="no authentication.*allow_remote"):
        read_room(loads(base, "room.toml", tempfile.gettempdir()))
    s = read_room(loads(base + "allow_remote = true\n", "room.toml", tempfile.gettempdir()))
    assert s.extras["foxglove"].host == "0.0.0.0"
    typo = loads(ROOM_TOML + "\n[foxglove]\nprot = 1\n", "room.toml", tempfile.gettempdir())
    read_room(typo)
    with pytest.raises(ConfigError, match="foxglove.prot.*allowed there: .*port"):
        typo.check_unused()  # as `room check` and `room run` do


def test_a_port_in_use_is_one_clear_error() -> None:
    import logging
    import socket

    from host.room.foxglove import FoxgloveSettings, FoxgloveTap

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(OSError, match=rf"\[foxglove\] cannot serve on 127.0.0.1:{port}"):
            FoxgloveTap(FoxgloveSettings(port=port), logging.getLogger("test"))

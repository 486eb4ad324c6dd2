"""host.radio pure cores (no ports, made-up time): chunking, CRC-32, the receiver's state
machine, the sender's recovery and bounds, and the endpoint's rules (NP, commands vs telemetry,
drops), through the in-memory radio shim of tests/mpy/check_radio.py."""

from __future__ import annotations

import sys
import zlib
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "mpy"))
import check_radio as C  # noqa: E402

from host.radio.endpoint import AtResponse, MessageTooLargeError, RadioEndpoint  # noqa: E402
from host.radio.paths import (  # noqa: E402
    CHUNK_POINTS,
    PathDelivered,
    PathFailed,
    PathReceiver,
    next_path_id,
    pack_points,
    path_crc,
    split_chunks,
    to_mm,
)
from protocol import catalog  # noqa: E402
from protocol.wire import messages as M  # noqa: E402
from protocol.wire import xbee as X  # noqa: E402


def test_chunk_size_matches_the_catalog_and_fits_np():
    assert catalog.MAX_PATH_CHUNK_POINTS == CHUNK_POINTS
    full = M.encode("PATH_CHUNK", {"path_id": 1, "index": 0,
                                   "points": [{"x_mm": 0, "y_mm": 0}] * CHUNK_POINTS})  # fmt: skip
    assert 13 + 3 + len(full) <= 84


def test_chunking_and_crc():
    pts = to_mm([(i * 0.1, -i * 0.2) for i in range(60)])
    chunks = split_chunks(pts)
    assert [len(c) for c in chunks] == [13, 13, 13, 13, 8]
    assert [p for c in chunks for p in c] == pts
    assert path_crc(pts) == zlib.crc32(b"".join(x.to_bytes(2, "little", signed=True)
                                                 + y.to_bytes(2, "little", signed=True)
                                                 for x, y in pts))  # fmt: skip
    assert pack_points([(1, -1)]) == b"\x01\x00\xff\xff"
    assert to_mm([(0.0014, -0.0016)]) == [(1, -2)]
    with pytest.raises(ValueError, match="outside"):
        to_mm([(0, 0), (40.0, 0)])
    assert next_path_id(65535) == 1  # 0 means "no path"


def test_receiver_state_machine():
    out = C.scenario_receiver()
    statuses = [row[1] for row in out if isinstance(row, list) and isinstance(row[0], int)]
    S = M
    assert statuses == [
        S.PATH_STATUS_MISSING_CHUNK, S.PATH_STATUS_MISSING_CHUNK, S.PATH_STATUS_BAD_CHECKSUM,
        S.PATH_STATUS_MISSING_CHUNK, S.PATH_STATUS_ACCEPTED, S.PATH_STATUS_ACCEPTED,
        S.PATH_STATUS_STALE, S.PATH_STATUS_TOO_LONG, S.PATH_STATUS_REFUSED,
        S.PATH_STATUS_MISSING_CHUNK,
    ]  # fmt: skip
    handed_out = [row[3] for row in out if isinstance(row, list) and isinstance(row[0], int)]
    # Exactly one path handed out, and it is the original (never the corrupted chunk).
    assert [h for h in handed_out if h is not None] == [to_mm(C.path_points(30))]
    assert out[1][2] == 1  # the first missing chunk is reported


def test_receiver_never_hands_out_a_partial_or_mixed_path():
    r = PathReceiver()
    a = to_mm(C.path_points(26))
    b = [(x, y + 1) for x, y in a]
    ca, cb = split_chunks(a), split_chunks(b)
    r.on_chunk({"path_id": 3, "index": 0, "points": [{"x_mm": x, "y_mm": y} for x, y in ca[0]]})
    r.on_chunk({"path_id": 3, "index": 1, "points": [{"x_mm": x, "y_mm": y} for x, y in cb[1]]})
    commit = {"path_id": 3, "n_points": 26, "n_chunks": 2, "crc32": path_crc(a),
              "max_speed_mm_s": 300, "goal_theta_mrad": 0, "flags": 0}  # fmt: skip
    assert r.on_commit(commit)[0] == M.PATH_STATUS_BAD_CHECKSUM
    assert r.on_commit(dict(commit, n_points=25))[0] == M.PATH_STATUS_MISSING_CHUNK
    assert r.current_path_id is None


def test_sender_recovers_from_loss_in_both_directions():
    for drop in (C.lossy(33), C.lossy(50, "robot"), C.lossy(25, seed=3)):
        res = C.scenario_transfer(drop)
        ready = [e for e in res["log"] if e[:2] == ["robot", "ready"]]
        assert len(ready) == 1 and ready[0][3] == to_mm(C.path_points(60))
        assert res["log"][-1][:2] == ["room", "delivered"] or ["room", "delivered"] in [
            e[:2] for e in res["log"]
        ]


def test_sender_gives_up_after_bounded_rounds_with_a_clear_reason():
    # Every chunk is lost, commits and statuses go through: MISSING_CHUNK 0 forever.
    w = C.World(drop=lambda side, n: False)
    real = w.room.send
    w.room.send = lambda name, fields=None: None if name == "PATH_CHUNK" else real(name, fields)
    w.sender.max_rounds = 3
    w.sender.send(C.path_points(20), w.now)
    w.run(200)
    fails = [e for e in w.log if e[1] == "pathfail"]
    assert fails == [["room", "pathfail", 1, False, ["MISSING_CHUNK"] * 3]]
    assert not [e for e in w.log if e[1] == "ready"]


def test_newer_path_supersedes_an_older_one():
    w = C.World()
    first = w.sender.send(C.path_points(30), w.now)
    second = w.sender.send(C.path_points(40), w.now)
    evs = w.sender.events()
    assert len(evs) == 1 and isinstance(evs[0], PathFailed) and evs[0].superseded
    assert evs[0].path_id == first and f"superseded by path {second}" in evs[0].reason
    w.run(100)
    ready = [e for e in w.log if e[1] == "ready"]
    # The robot may accept the first one before the second (it was whole), but ends on the second.
    assert ready[-1][2] == second and ready[-1][3] == to_mm(C.path_points(40))
    assert w.receiver.current_path_id == second


def _outage(w: C.World, on: bool) -> None:
    w.shim.drop = (lambda side, n: True) if on else (lambda side, n: False)


def test_a_stop_still_in_flight_is_superseded_by_a_newer_path_commit():
    """A STOP sent in an outage is retransmitted until acknowledged; once the link is back the
    room decides to go on and commits a path: the STOP must not reach the robot after it (it
    stopped the resumed trip in the end-to-end radio cut).  And the other way: a STOP cancels
    a PATH_COMMIT in flight."""
    w = C.World()
    w.run(50)  # the session is up
    _outage(w, True)
    w.room.command("STOP", {"reason": M.ENUMS["StopReason"]["LINK_LOST"]}, w.now, w.now + 30.0)
    w.run(30)
    _outage(w, False)  # the link is back, and the room goes on
    path = w.sender.send(C.path_points(5), w.now)
    w.run(300)
    assert any(e[:3] == ["room", "failed", "STOP"] for e in w.log), w.log  # cancelled
    assert w.stops == 0, "the old STOP reached the robot after the path"
    assert w.receiver.current_path_id == path
    w = C.World()
    w.run(50)
    _outage(w, True)
    w.sender.send(C.path_points(5), w.now)
    w.run(30)
    _outage(w, False)
    w.room.command("STOP", {"reason": M.ENUMS["StopReason"]["HOST"]}, w.now)
    w.run(300)
    assert w.stops == 1 and w.receiver.current_path_id is None, w.log


def test_endpoint_refuses_too_large_and_misused_messages():
    ep = RadioEndpoint(C.K_ROOM, 1, {2: C.K_ROBOT}, C.ROBOT64, np=66)
    with pytest.raises(MessageTooLargeError, match="above the radio's NP of 66"):
        ep.send("LOG", {"level": 1, "text": "y" * 57})
    # Nothing was queued: the only frame out is the session handshake (a SYN, no session yet).
    (syn,) = X.XBeeDecoder().feed(ep.poll(1.0))
    assert syn.fields["data"][1:7] == bytes(6) and ep.stats.held == 0
    with pytest.raises(ValueError, match="is a command"):
        ep.send("STOP", {"reason": 0})
    with pytest.raises(ValueError, match="not a command"):
        ep.command("ROBOT_POSE", {}, 1.0)
    with pytest.raises(ValueError, match="dest64"):
        RadioEndpoint(C.K_ROOM, 1, {}, b"\x01\x02")


def test_endpoint_learns_np_from_the_radio():
    ep = RadioEndpoint(C.K_ROOM, 1, {2: C.K_ROBOT}, C.ROBOT64)
    ep.at("NP")
    f, syn = X.XBeeDecoder().feed(ep.poll(0.0))
    assert syn.name == "tx_request"  # the handshake, after the local AT command
    assert f.name == "at_command" and f.fields["command"] == "NP"
    ep.feed(X.encode_frame(X.at_response(f.fields["frame_id"], "NP", 0, b"\x00\x42")), 0.1)
    (ev,) = ep.events()
    assert isinstance(ev, AtResponse) and ev.ok and ep.np == 0x42
    with pytest.raises(MessageTooLargeError):
        ep.send("LOG", {"level": 1, "text": "y" * 57})


def test_delivered_event_reports_rounds():
    clean = C.scenario_transfer(None)
    (d,) = [e for e in clean["log"] if e[1] == "delivered"]
    assert d[3] == 1 and d[4] == ["ACCEPTED"]  # one round when nothing is lost
    lossy = C.scenario_transfer(C.lossy(33))
    (d,) = [e for e in lossy["log"] if e[1] == "delivered"]
    # Every round ends in a status (or NO_STATUS): as many rounds as statuses, the last ACCEPTED.
    assert d[3] >= 2 and d[3] == len(d[4]) and d[4][-1] == "ACCEPTED"
    assert d[4][:-1] and all(h in ("MISSING_CHUNK", "NO_STATUS") for h in d[4][:-1])


def test_delivered_event_is_a_path_delivered_with_its_figures():
    w = C.World(C.lossy(33))
    w.run(3)
    sent_at = w.now
    pid = w.sender.send(C.path_points(60), w.now)
    seen = []
    real = w.sender.events
    w.sender.events = lambda: [seen.append(e) or e for e in real()]
    w.run(150)
    (ev,) = [e for e in seen if not isinstance(e, PathFailed)]
    assert isinstance(ev, PathDelivered) and ev.path_id == pid
    assert ev.rounds == len(ev.history) >= 2 and ev.history[-1] == "ACCEPTED"
    assert 0 < ev.elapsed_s <= w.now - sent_at

"""host.radio over the REAL emulated XBee pair (sim_devices.xbee_radio.RadioPair on ptys, pyserial):
path transfer clean, lossy, corrupted and stale; forged and replayed frames; STOP under loss;
NP; the robot's radio unplugged.  Every wait is bounded."""

from __future__ import annotations

import time

import pytest

from host.radio.endpoint import (
    CommandDone,
    CommandFailed,
    Dropped,
    MessageTooLargeError,
    RadioEndpoint,
    RadioMessage,
)
from host.radio.paths import PathDelivered, PathFailed, PathReady, PathReceiver, PathSender
from host.radio.serial_io import RadioSerial
from protocol.wire import envelope as E
from protocol.wire import messages as M
from protocol.wire import xbee as X
from sim_devices.rf_channel import LatencyModel
from sim_devices.xbee_radio import ROBOT, ROBOT_ADDR64, ROOM, ROOM_ADDR64, RadioPair

K_ROOM = bytes(range(32))
K_ROBOT = bytes(range(100, 132))
FAST = LatencyModel(mean_s=0.004, sigma=0.3, tail_p=0.0)


def polyline(n):
    return [(i * 0.05, ((i * 37) % 101 - 50) / 1000.0) for i in range(n)]


def mm(points):
    return [(round(x * 1000) / 1000.0, round(y * 1000) / 1000.0) for x, y in points]


class Gateways:
    """Both gateways' radio parts, stepped alternately in the test thread."""

    def __init__(self, pair, room_key=K_ROOM):
        self.pair = pair
        self.room_ep = RadioEndpoint(room_key, 1, {2: K_ROBOT}, ROBOT_ADDR64, peer="robot gateway")
        self.robot_ep = RadioEndpoint(K_ROBOT, 2, {1: K_ROOM}, ROOM_ADDR64, peer="room gateway")
        self.room = RadioSerial(pair.paths[ROOM], self.room_ep, record=True)
        self.robot = RadioSerial(pair.paths[ROBOT], self.robot_ep)
        self.sender = PathSender(self.room_ep, max_rounds=10)
        self.receiver = PathReceiver(self.robot_ep)
        self.room_events, self.robot_events, self.paths, self.stops = [], [], [], []

    def step(self):
        now = time.monotonic()
        for ev in self.room.step():
            if not self.sender.handle(ev, now):
                self.room_events.append(ev)
        self.sender.poll(now)
        self.room_events += self.sender.events()
        for ev in self.robot.step():
            if self.receiver.handle(ev, now):
                continue
            if isinstance(ev, RadioMessage) and ev.name == "STOP":
                self.stops.append(ev)
                self.robot_ep.ack(ev)
            self.robot_events.append(ev)
        for ev in self.receiver.events():
            (self.paths if isinstance(ev, PathReady) else self.robot_events).append(ev)

    def run_until(self, cond, timeout, what):
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"{what}: not within {timeout} s; room {self.room_events[-5:]} "
                    f"robot {self.robot_events[-5:]} stats {self.room_ep.all_stats()}"
                )
            self.step()

    def room_of(self, cls):
        return [e for e in self.room_events if isinstance(e, cls)]

    def close(self):
        self.room.close()
        self.robot.close()


@pytest.fixture
def gw(tmp_path, request):
    kw = getattr(request, "param", {})
    with RadioPair(tmp_path, seed=kw.get("seed", 1), latency=FAST, retries=kw.get("rr", 3)) as p:
        g = Gateways(p)
        g.run_until(lambda: g.room_ep.session_up and g.robot_ep.session_up, 2, "sessions")
        yield g
        g.close()


def deliver(gw, points, timeout, **kw):
    t0 = time.monotonic()
    pid = gw.sender.send(points, t0, **kw)
    outcomes = (PathDelivered, PathFailed)
    gw.run_until(
        lambda: any(e.path_id == pid for e in gw.room_of(outcomes)), timeout, f"path {pid}"
    )
    return pid, time.monotonic() - t0


def test_60_point_path_arrives_whole_and_identical(gw):
    pid, dt = deliver(gw, polyline(60), 3.0, max_speed=0.25, goal_theta=1.5)
    (done,) = gw.room_of(PathDelivered)
    assert done.path_id == pid and done.history == ["ACCEPTED"]
    (path,) = gw.paths
    assert path.path_id == pid and path.points == mm(polyline(60))
    assert path.max_speed == 0.25 and path.goal_theta == 1.5 and path.turn_at_end
    print(f"60-point path, 0 % loss: {dt * 1000:.0f} ms")


@pytest.mark.parametrize("gw", [{"rr": 0, "seed": 4}], indirect=True)
def test_path_arrives_whole_under_20_percent_loss(gw):
    # RR=0: the radio does not retry, so 20 % of the frames really are lost end to end.
    gw.pair.set_loss(0.2)
    pid, dt = deliver(gw, polyline(60), 10.0)
    (done,) = gw.room_of(PathDelivered)
    assert done.path_id == pid
    assert gw.paths[-1].points == mm(polyline(60)) and len(gw.paths) == 1
    print(f"60-point path, 20 % frame loss: {dt * 1000:.0f} ms, history {done.history}")
    assert gw.room_ep.stats.tx_failed > 0  # the loss was real


def test_corrupted_chunk_is_rejected_then_recovered(gw):
    real = gw.room_ep.send
    hit = []

    def corrupting(name, fields=None):
        if name == "PATH_CHUNK" and fields["index"] == 3 and not hit:
            hit.append(fields["index"])
            pts = [dict(p) for p in fields["points"]]
            pts[5]["y_mm"] ^= 0x40
            fields = dict(fields, points=pts)
        real(name, fields)

    gw.room_ep.send = corrupting
    deliver(gw, polyline(60), 3.0)
    (done,) = gw.room_of(PathDelivered)
    assert done.history == ["BAD_CHECKSUM", "ACCEPTED"]
    (path,) = gw.paths  # the corrupted version was never handed out
    assert path.points == mm(polyline(60))


def test_stale_path_id_is_refused(gw):
    gw.sender = PathSender(gw.room_ep, first_path_id=50)
    deliver(gw, polyline(20), 3.0)
    gw.sender = PathSender(gw.room_ep, first_path_id=49)  # e.g. a room gateway that forgot its id
    deliver(gw, polyline(10), 3.0)
    (fail,) = gw.room_of(PathFailed)
    assert fail.path_id == 49 and fail.history == ["STALE"] and "STALE" in fail.reason
    assert [p.path_id for p in gw.paths] == [50] and gw.receiver.current_path_id == 50


def test_forged_and_replayed_frames_are_dropped_and_counted(gw):
    h = gw.room_ep.command("STOP", {"reason": M.STOP_REASON_OPERATOR}, time.monotonic())
    gw.run_until(lambda: any(e.handle == h for e in gw.room_of(CommandDone)), 3, "STOP")
    assert len(gw.stops) == 1
    # Replay the STOP exactly as it went to the room's radio (a captured RF payload, re-sent).
    stop_wire = [w for w in gw.room.written if w][-1]
    gw.room.write(stop_wire)
    # Forge: someone with the wrong key, claiming the room's link id.
    mallory = RadioEndpoint(bytes([7] * 32), 1, {2: K_ROBOT}, ROBOT_ADDR64)
    mallory.command("STOP", {"reason": M.STOP_REASON_HOST}, time.monotonic() + 100)
    gw.room.write(mallory.poll(time.monotonic() + 100))
    # Unsigned: a bare payload.
    gw.room.write(X.encode_frame(X.tx_request(0, ROBOT_ADDR64, b"\x10\x00\x65\x00")))
    st = gw.robot_ep.stats
    gw.run_until(lambda: st.dropped >= 3, 3, "drops")
    assert (st.replayed, st.forged, st.unsigned, st.dropped) == (1, 1, 1, 3)
    assert sorted(e.reason for e in gw.robot_events if isinstance(e, Dropped)) == [
        "forged", "replayed", "unsigned"]  # fmt: skip
    assert len(gw.stops) == 1  # none of them was executed


@pytest.mark.parametrize("gw", [{"rr": 0, "seed": 9}], indirect=True)
def test_stop_is_acked_and_retried_under_loss(gw):
    gw.pair.set_loss(0.4)
    handles = []
    for i in range(5):  # one after the other: a newer STOP would supersede one in flight
        handles.append(
            gw.room_ep.command("STOP", {"reason": M.STOP_REASON_OBSTACLE}, time.monotonic())
        )
        n = i + 1
        gw.run_until(
            lambda n=n: len(gw.room_of(CommandDone)) + len(gw.room_of(CommandFailed)) >= n, 5,
            f"STOP {n}",
        )  # fmt: skip
    done = gw.room_of(CommandDone)
    assert sorted(e.handle for e in done) == handles  # each one acknowledged in the end
    assert gw.room_ep.link.stats.retransmissions > 0
    assert max(e.tries for e in done) > 1
    # Retransmissions were recognised, not executed twice.
    assert len(gw.stops) == 5
    assert all(s.fields == {"reason": M.STOP_REASON_OBSTACLE} for s in gw.stops)


def test_too_large_for_np_is_refused_with_a_clear_error(gw):
    gw.room_ep.at("NP")
    gw.run_until(lambda: any(getattr(e, "command", None) == "NP" for e in gw.room_events), 2, "NP")
    assert gw.room_ep.np == 84
    gw.room_ep.np = 66  # as with EE=1 (encryption)
    with pytest.raises(MessageTooLargeError, match=r"83-byte RF payload .* NP of 66"):
        gw.room_ep.send("LOG", {"level": M.LOG_LEVEL_INFO, "text": "z" * 57})
    assert gw.room_ep.stats.too_large == 1


def test_robot_unplugged_command_fails_clearly_then_works_again(gw):
    gw.pair.disconnect(ROBOT, 2.5)
    h = gw.room_ep.command("STOP", {"reason": M.STOP_REASON_HOST}, time.monotonic())
    gw.run_until(lambda: gw.room_of(CommandFailed), 4, "CommandFailed")
    (fail,) = gw.room_of(CommandFailed)
    assert fail.handle == h and fail.status is None
    assert "not acknowledged after 6 tries" in fail.reason and "robot gateway" in fail.reason
    # What the radio said, in the same sentence (the robot's radio is off; the route to it was
    # known from the session handshake, so the next hop's MAC ACK is what is missing).
    assert "the radio last reported: mac_ack_failure" in fail.reason
    # Back: the radio reboots, the robot's port reopens, the next command goes through.
    gw.run_until(lambda: gw.robot.connected and gw.robot.opens >= 2, 4, "robot port back")
    h2 = gw.room_ep.command("STOP", {"reason": M.STOP_REASON_HOST}, time.monotonic())
    gw.run_until(lambda: any(e.handle == h2 for e in gw.room_of(CommandDone)), 3, "STOP again")
    assert len(gw.stops) == 1


def _syn_wires(written: list[bytes]) -> list[bytes]:
    """The written API frames that carry a SYN of the room (a handshake request)."""
    out = []
    for wire in written:
        for f in X.XBeeDecoder().feed(wire):
            if f.name != "tx_request":
                continue
            o = E.open_signed(f.fields["data"], {1: E.Mac(K_ROOM)})
            if o.control and E.parse_control(o.body)[0] == E.SYN:
                out.append(wire)
    return out


def test_a_handshake_captured_in_the_rooms_previous_run_does_not_end_the_live_session(gw):
    old_syn = _syn_wires(gw.room.written)[0]  # captured off the air in the room's first run
    # The room restarts (a new boot from its persisted state) and makes the live session.
    state = gw.room_ep.to_persist()
    gw.room.close()
    gw.room_ep = RadioEndpoint(K_ROOM, 1, {2: K_ROBOT}, ROBOT_ADDR64, peer="robot gateway",
                               state=state)  # fmt: skip
    gw.room = RadioSerial(gw.pair.paths[ROOM], gw.room_ep, record=True)
    gw.sender = PathSender(gw.room_ep, max_rounds=10)
    gw.run_until(lambda: gw.room_ep.session_up, 3, "the new room's session")
    sessions = gw.robot_ep.sessions
    live, made = sessions._in[1].sid, sessions.stats.sessions_made
    handshakes = gw.room_ep.sessions.stats.handshakes
    h = gw.room_ep.command("STOP", {"reason": M.STOP_REASON_HOST}, time.monotonic())
    gw.run_until(lambda: any(e.handle == h for e in gw.room_of(CommandDone)), 3, "STOP")
    # The old run's SYN, put back on the air at the robot (twice: a retry is no different).
    for _ in range(2):
        gw.room.write(old_syn)
    gw.run_until(lambda: sessions.stats.stale_syn >= 2, 3, "the old SYN refused")
    h = gw.room_ep.command("STOP", {"reason": M.STOP_REASON_OBSTACLE}, time.monotonic())
    gw.run_until(lambda: any(e.handle == h for e in gw.room_of(CommandDone)), 3, "STOP 2")
    # The live session carried on: no new session, no NOSESSION, no new handshake of the room.
    assert sessions._in[1].sid == live and sessions.stats.sessions_made == made
    assert sessions.stats.nosession_sent == 0 and gw.robot_ep.stats.stale_session == 0
    assert gw.room_ep.sessions.stats.handshakes == handshakes
    assert [s.fields["reason"] for s in gw.stops] == [M.STOP_REASON_HOST, M.STOP_REASON_OBSTACLE]

"""Nothing stale, nothing forged: the radio's findings, each a test (through the endpoint API and
the in-memory radio pair of tests/mpy/check_radio.py; time is made up, so hours pass at once).

Restarts are new RadioEndpoint objects built from the state the old ones asked to persist, with
old captured RF payloads replayed at them afterwards."""

from __future__ import annotations

import hashlib
import hmac
import random
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "mpy"))
import check_radio as C  # noqa: E402

from host.radio.endpoint import (  # noqa: E402
    Dropped,
    ForgeryAlarm,
    PeerRestarted,
    RadioEndpoint,
    RadioMessage,
)
from host.radio.paths import PathReady, PathReceiver, PathSender  # noqa: E402
from protocol.wire import envelope as E  # noqa: E402
from protocol.wire import messages as M  # noqa: E402
from protocol.wire import xbee as X  # noqa: E402


def rx_frame(payload: bytes, src=C.ROOM64) -> bytes:
    return X.encode_frame(X.rx_packet(src, b"\xff\xfe", 1, payload))


class Pair(C.World):
    """check_radio's World with restartable sides that persist their state."""

    def __init__(self, drop=None):
        super().__init__(drop)
        self.saved = {"room": self.room.to_persist(), "robot": self.robot.to_persist()}
        self.robot_tap: list[bytes] = []
        self.ready: list[PathReady] = []
        self.stop_events: list[RadioMessage] = []
        real = self.shim.carry

        def carry(side, data):
            out = real(side, data)
            if side == "robot":
                for f in X.XBeeDecoder().feed(data):
                    if f.name == "tx_request":
                        self.robot_tap.append(f.fields["data"])
            return out

        self.shim.carry = carry

    def step(self, dt=0.01):
        super().step(dt)
        for side in ("room", "robot"):
            p = getattr(self, side).to_persist()
            if p is not None:
                self.saved[side] = p

    def restart_robot(self):
        self.robot = RadioEndpoint(C.K_ROBOT, 2, {1: C.K_ROOM}, C.ROOM64, peer="room gateway",
                                   state=self.saved["robot"], rng=C.rng(9))  # fmt: skip
        self.saved["robot"] = self.robot.to_persist()
        self.receiver = PathReceiver(self.robot)
        self.shim.dec["robot"] = X.XBeeDecoder(True)

    def restart_room(self):
        self.room = RadioEndpoint(C.K_ROOM, 1, {2: C.K_ROBOT}, C.ROBOT64, peer="robot gateway",
                                  state=self.saved["room"], rng=C.rng(8))  # fmt: skip
        self.saved["room"] = self.room.to_persist()
        self.sender = PathSender(self.room, max_rounds=8)  # ids from 1 again
        self.shim.dec["room"] = X.XBeeDecoder(True)

    def robot_events_of(self, kind):
        return [e for e in self.log if e[0] == "robot" and e[1] == kind]

    def until(self, cond, max_steps=500):
        for _ in range(max_steps):
            if cond():
                return True
            self.step()
        return cond()


def _deliver_path_and_stop(w: Pair) -> None:
    w.run(5)
    w.sender.send(C.path_points(30), w.now)
    w.run(40)
    w.room.command("STOP", {"reason": M.STOP_REASON_OPERATOR}, w.now)
    w.run(20)
    assert len(w.robot_events_of("ready")) == 1 and w.stops == 1


def test_robot_restart_old_path_and_stop_replayed_are_refused():
    w = Pair()
    _deliver_path_and_stop(w)
    captured = list(w.shim.tap)  # every RF payload the room sent: chunks, commit, STOP
    w.restart_robot()
    assert w.until(lambda: w.room.session_up and w.robot.session_up)
    n_log = len(w.log)
    for payload in captured:
        w.robot.feed(rx_frame(payload), w.now)
    w.run(10)
    after = w.log[n_log:]
    assert not [e for e in after if e[1] in ("ready", "rx")], after  # no path, no STOP
    assert w.stops == 1 and w.receiver.current_path_id is None
    # Handshake frames are refused as handled (no new session from a replayed SYN of the old
    # nonce); every data frame as a session that is not live.
    assert w.robot.stats.stale_session >= len(captured) - 2


def test_room_restart_is_not_locked_out():
    w = Pair()
    _deliver_path_and_stop(w)
    w.now += 3600.0  # the room has been up for an hour
    w.run(5)
    t_restart = w.now
    w.restart_room()
    w.sender.send(C.path_points(20), w.now)  # the first thing the new room does
    assert w.until(lambda: len(w.robot_events_of("ready")) == 2, 300)
    lockout = w.now - t_restart
    assert lockout < 1.0, lockout  # a handshake, not the hour it had been up
    # Path ids started again at 1 and were not refused as STALE: the robot saw the room restart.
    assert w.receiver.current_path_id == 1 and w.robot_events_of("PeerRestarted")


def test_both_restart_and_resume():
    w = Pair()
    _deliver_path_and_stop(w)
    old = list(w.shim.tap)
    w.restart_robot()
    w.restart_room()
    t0 = w.now
    w.sender.send(C.path_points(20), w.now)
    assert w.until(lambda: len(w.robot_events_of("ready")) == 2, 300)
    assert w.now - t0 < 1.0
    for payload in old:
        w.robot.feed(rx_frame(payload), w.now)
    w.run(5)
    assert len(w.robot_events_of("ready")) == 2 and w.stops == 1


def _robot_session(w: Pair) -> tuple[bytes, float]:
    """The session the robot made for the room and the robot's time at which its clock read 0."""
    s = w.robot.sessions._in[1]
    return s.sid, s.created


def test_far_future_timestamp_is_refused_and_does_not_block_later_frames():
    w = Pair()
    w.run(5)
    sid, created = _robot_session(w)
    body = bytes((0x10, 200, M.HEARTBEAT)) + M.encode("HEARTBEAT", {"t_ms": 1, "mission": 0})
    far = int((w.now - created + 10 * 365 * 86400) * E.TICKS_PER_SECOND)  # ten years ahead
    w.robot.feed(rx_frame(E.seal(E.Mac(C.K_ROOM), 1, sid, far, 1000, body)), w.now)
    w.step()
    assert w.robot.stats.future == 1
    w.room.send("HEARTBEAT", {"t_ms": 2, "mission": 0})
    w.run(3)
    rx = [e for e in w.robot_events_of("rx") if e[2] == "HEARTBEAT"]
    assert len(rx) == 1  # the honest frame after it went through


def _hold_a_stop(w: Pair) -> bytes:
    """The room sends a STOP that an attacker captures off the air and jams (every try) until
    the room gives up on it; returns the first transmission."""
    n = len(w.shim.tap)
    w.shim.drop = lambda side, k: side == "room"
    w.room.command("STOP", {"reason": M.STOP_REASON_HOST}, w.now)
    w.run(300)
    assert w.stops == 0 and [e for e in w.log if e[:3] == ["room", "failed", "STOP"]]
    w.shim.drop = lambda side, k: False
    return w.shim.tap[n]


def test_command_held_back_3_hours_is_refused_on_the_receivers_clock():
    w = Pair()
    for ep in (w.room, w.robot):
        ep.sessions.rekey_s = 1e9  # the same session all along: only the ttl can refuse it
    w.run(5)
    held = _hold_a_stop(w)
    w.now += 3 * 3600.0  # nothing on the air for three hours
    w.run(2)
    before = w.robot.stats.expired
    w.robot.feed(rx_frame(held), w.now)
    w.step()
    assert w.robot.stats.expired == before + 1 and w.stops == 0
    (d,) = [e for e in w.log[-3:] if e[1] == "dropped"]
    assert d == ["robot", "dropped", "expired"]


def test_command_held_back_past_its_deadline_is_refused_and_its_session_ends_anyway():
    w = Pair()
    w.run(5)
    held = _hold_a_stop(w)  # 3 s later: the STOP's 2.5 s deadline has passed
    w.robot.feed(rx_frame(held), w.now)
    w.step()
    assert w.robot.stats.expired == 1 and w.stops == 0
    w.now += 3 * 3600.0  # three hours, with rekeys: its session is dead as well
    w.run(20)
    w.robot.feed(rx_frame(held), w.now)
    w.step()
    assert w.stops == 0 and w.robot.stats.stale_session == 1


@pytest.mark.parametrize("bad", [b"", b"short key", "a str key of 32 characters......"])
def test_short_or_str_keys_are_refused_with_a_clear_error(bad):
    with pytest.raises(ValueError, match=r"at least 16|keys are bytes"):
        RadioEndpoint(bad, 1, {2: C.K_ROBOT}, C.ROBOT64)
    with pytest.raises(ValueError, match=r"peer key for link 2 .*(at least 16|keys are bytes)"):
        RadioEndpoint(C.K_ROOM, 1, {2: bad}, C.ROBOT64)


def test_a_stop_signed_with_an_empty_key_is_not_a_command():
    w = Pair()
    w.run(5)
    sid, created = _robot_session(w)
    body = bytes((0x11, 77, M.STOP)) + M.encode("STOP", {"reason": "HOST"})
    ts = int((w.now - created) * E.TICKS_PER_SECOND)
    w.robot.feed(rx_frame(E.seal(E.Mac(b""), 1, sid, ts, 1000, body)), w.now)
    w.step()
    assert w.robot.stats.forged == 1 and w.stops == 0


def test_hmac_is_rfc_2104_as_cpython_computes_it():
    rng = random.Random(5)
    for n in (0, 1, 16, 32, 63, 64, 65, 200):
        key, msg = rng.randbytes(n), rng.randbytes(rng.randrange(0, 300))
        assert E.hmac_sha256(key, msg) == hmac.new(key, msg, hashlib.sha256).digest()
    env = E.seal(E.Mac(C.K_ROOM), 1, bytes(range(6)), 5, 100, b"\x10\x00\x65\x00")
    assert env[-6:] == hmac.new(C.K_ROOM, env[:-6], hashlib.sha256).digest()[:6]
    assert env[-6:] != hashlib.sha256(C.K_ROOM + env[:-6]).digest()[:6]  # not key || message


def test_forged_flood_raises_one_alarm_and_is_rate_limited():
    w = Pair()
    w.run(5)
    mallory = E.Mac(bytes([7] * 32))
    n_log = len(w.log)
    alarms = []
    for i in range(50):
        fake = E.seal(mallory, 1, bytes(6), 0, 0, E.syn(bytes(8)))
        w.robot.feed(rx_frame(fake), w.now + i * 0.01)
        alarms += [e for e in w.robot.events() if isinstance(e, (ForgeryAlarm, Dropped))]
    assert w.robot.stats.forged == 50  # every one counted
    kinds = [type(e).__name__ for e in alarms]
    assert kinds.count("ForgeryAlarm") == 1 and kinds.count("Dropped") <= 5
    (alarm,) = [e for e in alarms if isinstance(e, ForgeryAlarm)]
    assert alarm.count >= 5 and alarm.reason == "forged"
    assert w.robot.stats.events_suppressed >= 45 and len(w.log) == n_log
    # The honest link is unharmed.
    w.room.send("HEARTBEAT", {"t_ms": 2, "mission": 0})
    w.run(3)
    assert [e for e in w.robot_events_of("rx") if e[2] == "HEARTBEAT"]


def test_replayed_syn_does_not_open_a_session_or_accept_old_frames():
    w = Pair()
    w.run(5)
    syns = [p for p in w.shim.tap if p[1:7] == bytes(6)]
    w.room.command("STOP", {"reason": M.STOP_REASON_HOST}, w.now)
    w.run(10)
    stop = w.shim.tap[-1]
    made = w.robot.sessions.stats.sessions_made
    w.robot.feed(rx_frame(syns[0]), w.now)  # the same SYN again: the same session re-announced
    w.robot.feed(rx_frame(stop), w.now)
    w.run(5)
    assert w.robot.sessions.stats.sessions_made == made and w.stops == 1


def test_peer_restart_is_reported_and_seqs_start_again():
    w = Pair()
    w.run(5)
    w.room.command("STOP", {"reason": M.STOP_REASON_HOST}, w.now)
    w.run(10)
    w.restart_room()
    w.run(10)
    restarted = []
    # The robot saw a handshake from a new boot of the room: a new seq 0 STOP is a new command.
    w.room.command("STOP", {"reason": M.STOP_REASON_HOST}, w.now)
    w.run(10)
    restarted = [e for e in w.log if e[:2] == ["robot", "PeerRestarted"]]
    assert restarted and w.stops == 2
    assert PeerRestarted


def test_boot_counter_is_persisted_and_moves_forward():
    w = Pair()
    b0 = w.saved["room"]["boot"]
    w.restart_room()
    assert w.saved["room"] == {"boot": b0 + 1}
    with pytest.raises(ValueError, match="boot counter"):
        RadioEndpoint(C.K_ROOM, 1, {2: C.K_ROBOT}, C.ROBOT64, state={"boot": "x"})


def test_an_older_syn_of_the_same_run_does_not_end_the_live_session():
    w = Pair()
    w.run(5)
    first_syn = [p for p in w.shim.tap if p[1:7] == bytes(6)][0]
    w.room.sessions.handshake(w.now)  # a rekey: a newer SYN, a new session
    w.run(5)
    live = w.robot.sessions._in[1].sid
    w.robot.feed(rx_frame(first_syn), w.now)  # the first SYN, replayed
    w.step()
    assert w.robot.sessions._in[1].sid == live and w.robot.sessions.stats.stale_syn == 1


def test_rekey_every_ten_minutes_keeps_the_link_going():
    w = Pair()
    w.run(5)
    sid = w.robot.sessions._in[1].sid
    for k in range(3):
        w.now += 601.0  # past REKEY_S: the next poll asks for a new session
        w.room.command("STOP", {"reason": M.STOP_REASON_HOST}, w.now)
        w.run(30)
        assert w.stops == k + 1  # the command waited for the handshake, then went through
        assert w.robot.sessions._in[1].sid != sid
        sid = w.robot.sessions._in[1].sid
    assert w.room.sessions.stats.handshakes == 4 and w.robot.stats.dropped == 0


def test_a_room_that_lost_its_state_file_is_locked_out_only_until_its_old_session_is_quiet():
    from host.radio.session import PEER_QUIET_S, SYN_RTO_MAX_S

    w = Pair()
    w.run(5)
    w.room.command("STOP", {"reason": M.STOP_REASON_HOST}, w.now)
    w.run(10)  # the old run's last frame: its session falls quiet from here
    t_restart = w.now
    w.saved["room"] = {"boot": w.saved["room"]["boot"] - 10}  # a lower boot, as after a lost file
    w.restart_room()
    w.room.command("STOP", {"reason": M.STOP_REASON_OBSTACLE}, w.now)
    assert w.until(lambda: w.robot.sessions.stats.stale_syn >= 1, 100)  # not honoured at once
    assert w.until(lambda: w.room.session_up, 400)
    lockout = w.now - t_restart
    assert PEER_QUIET_S - 0.2 < lockout < PEER_QUIET_S + SYN_RTO_MAX_S + 0.2, lockout
    w.run(10)
    assert w.stops == 2  # the new run's STOP waited for the session, inside its 2.5 s deadline

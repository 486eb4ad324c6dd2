"""Emulated XBee radio pair: the pure channel core, the radio's AT/API behaviour, the contract seen
through the ptys with pyserial, and acceptance by an independent client (digi-xbee)."""

from __future__ import annotations

import os
import statistics
import threading
import time

import pytest
import serial

from protocol.wire import xbee as X
from sim_devices.faults import ByteFaults, LinkFaults
from sim_devices.rf_channel import (
    IEEE802,
    LatencyModel,
    Node,
    RfChannel,
    Transmission,
    TxResult,
)
from sim_devices.xbee_radio import (
    ROBOT,
    ROBOT_ADDR64,
    ROOM,
    ROOM_ADDR64,
    RadioPair,
    XBeeRadio,
)

ROOM64 = ROOM_ADDR64.to_bytes(8, "big")
ROBOT64 = ROBOT_ADDR64.to_bytes(8, "big")
STRANGER64 = bytes.fromhex("0013A20040DEAD01")
FAST = LatencyModel(mean_s=0.002, sigma=0.3, tail_p=0.0)


# -- pure channel core (no threads, no clock) ------------------------------------------------------
def _core(seed=0, loss=0.0, latency=None, protocol="zigbee", **kw):
    ch = RfChannel(seed=seed, loss=loss, latency=latency or LatencyModel(), **kw)
    a = ch.add_node(Node("a", ROOM64, b"\x00\x00", protocol, coordinator=True))
    b = ch.add_node(Node("b", ROBOT64, b"\x12\x34", protocol))
    return ch, a, b


def _run(ch, until=1e9):
    return ch.poll(until)


def _tx(src="a", dest=ROBOT64, data=b"hi", frame_id=1, api="tx_request", **kw):
    return Transmission(src, api, frame_id, data, dest64=dest, **kw)


def test_core_same_seed_same_events_other_seed_other_events():
    def events(seed):
        ch, _, _ = _core(seed=seed, loss=0.3)
        for i in range(50):
            ch.transmit(i * 0.1, _tx(frame_id=i % 255 + 1))
        return [(type(e).__name__, round(e.at, 9), vars(e)) for e in _run(ch)]

    assert events(7) == events(7)
    assert events(7) != events(8)


def test_core_delivery_and_tx_status_at_the_same_moment():
    ch, _, _ = _core()
    ch.transmit(10.0, _tx(data=b"payload"))
    assert ch.next_deadline() > 10.0
    assert ch.poll(10.0) == []  # nothing before the latency has passed
    rx, st = _run(ch)
    assert rx.dst == "b" and rx.src64 == ROOM64 and rx.src16 == b"\x00\x00" and rx.acked
    assert rx.data == b"payload" and not rx.broadcast
    assert isinstance(st, TxResult) and st.status == 0 and st.retries == 0
    assert st.dest16 == b"\x12\x34" and st.discovery == 0x01  # first time: address discovery
    assert rx.at == st.at
    ch.transmit(20.0, _tx())
    assert _run(ch)[1].discovery == 0x00  # learnt


def test_core_all_attempts_lost_is_mac_ack_failure_after_retries():
    ch, a, _ = _core(loss=1.0)
    ch.transmit(0.0, _tx(dest16=b"\x12\x34"))  # 16-bit address given: no discovery first
    (st,) = _run(ch)
    assert (st.status, st.retries, st.dest16, st.discovery) == (0x01, 3, b"\xff\xfe", 0)
    s = ch.stats("a")
    assert (s["attempts"], s["lost"], s["retries"], s["failed"], s["delivered"]) == (4, 4, 3, 1, 0)
    assert ch.stats("b")["received"] == 0
    a.retries = 6  # the radio's RR
    ch.transmit(1.0, _tx(dest16=b"\x12\x34"))
    assert _run(ch)[0].retries == 6


def test_core_retry_count_matches_lost_attempts():
    ch, _, _ = _core(seed=3, loss=0.5)
    outcomes = {}
    for i in range(200):
        ch.transmit(i * 1.0, _tx(frame_id=i % 255 + 1, dest16=b"\x12\x34"))
        evs = _run(ch)
        st = evs[-1]
        delivered = [e for e in evs if not isinstance(e, TxResult)]
        assert len(delivered) == (1 if st.status == 0 else 0)
        outcomes.setdefault((st.status, st.retries), 0)
        outcomes[(st.status, st.retries)] += 1
    # Geometric: success after k losses for k = 0..3, failure after 4 losses.
    assert set(outcomes) == {(0, 0), (0, 1), (0, 2), (0, 3), (1, 3)}
    assert outcomes[(0, 0)] > outcomes[(0, 3)] and 0 < outcomes[(1, 3)] < 40
    s = ch.stats("a")
    assert s["lost"] == s["retries"] + s["failed"]


def test_core_a_fade_loses_the_frame_whatever_the_retries():
    ch, _, _ = _core(seed=5, fade=0.2)
    n, failed = 2000, 0
    for i in range(n):
        ch.transmit(i * 1.0, _tx(frame_id=i % 255 + 1, dest16=b"\x12\x34"))
        st = _run(ch)[-1]
        if st.status != 0:
            assert (st.status, st.retries) == (0x01, 3)  # every attempt lost in the fade
            failed += 1
        else:
            assert st.retries == 0  # no loss per attempt: outside a fade, the first gets through
    assert 0.17 * n < failed < 0.23 * n, failed
    assert ch.stats("b")["received"] == n - failed
    # broadcasts fade too
    ch.set_fade(1.0)
    ch.transmit(1e6, _tx(dest=b"\x00\x00\x00\x00\x00\x00\xff\xff"))
    assert [e for e in _run(ch) if not isinstance(e, TxResult)] == []
    with pytest.raises(ValueError, match="fade probability"):
        ch.set_fade(1.5)


def test_core_no_fade_keeps_the_rng_stream():
    """A night without fades draws nothing for them: seeded nights keep their streams."""

    def events(**kw):
        ch, _, _ = _core(seed=11, loss=0.3, **kw)
        for i in range(50):
            ch.transmit(i * 0.1, _tx(frame_id=i % 255 + 1))
        return [(type(e).__name__, round(e.at, 9), vars(e)) for e in _run(ch)]

    assert events() == events(fade=0.0)
    assert events() != events(fade=0.5)


def test_core_no_retries_option_allows_a_single_attempt():
    ch, _, _ = _core(loss=1.0)
    ch.transmit(0.0, _tx(options=0x01, dest16=b"\x12\x34"))
    assert (_run(ch)[0].status, ch.stats("a")["attempts"]) == (0x01, 1)


def test_core_latency_model_mean_and_tail():
    m = LatencyModel()
    import random

    rng = random.Random(1)
    xs = sorted(m.sample(rng) for _ in range(40000))
    assert abs(statistics.fmean(xs) - 0.008) < 0.0008
    median = xs[len(xs) // 2]
    assert xs[int(0.995 * len(xs))] > 5 * median  # the spikes
    assert xs[-1] > 0.05
    with pytest.raises(ValueError, match="too small"):
        LatencyModel(mean_s=0.001, tail_p=0.1)


def test_core_queued_frames_wait_for_the_previous_one():
    ch, _, _ = _core(latency=LatencyModel(mean_s=0.01, sigma=0.0, tail_p=0.0))
    for i in range(5):
        ch.transmit(0.0, _tx(frame_id=i + 1))
    done = [e.at for e in _run(ch) if isinstance(e, TxResult)]
    assert done == pytest.approx([0.01, 0.02, 0.03, 0.04, 0.05])


def test_core_broadcast_has_no_ack_and_no_retries():
    ch, _, _ = _core(loss=0.0)
    ch.transmit(0.0, _tx(dest=X.ADDR64_BROADCAST))
    rx, st = _run(ch)
    assert rx.broadcast and not rx.acked and rx.dst == "b"
    assert (st.status, st.retries, st.dest16) == (0, 0, b"\xff\xfe")
    ch.set_loss(1.0)
    ch.transmit(1.0, _tx(dest=X.ADDR64_BROADCAST))
    (st,) = _run(ch)
    assert st.status == 0 and ch.stats("a")["attempts"] == 2  # still success, nobody heard it


def test_core_zigbee_addressing_statuses():
    ch, a, b = _core(discovery_timeout_s=0.25)
    ch.transmit(0.0, _tx(dest=STRANGER64))
    (st,) = _run(ch)
    assert (st.status, st.discovery, st.at) == (0x24, 0x01, 0.25)
    ch.transmit(1.0, _tx(dest=ROOM64))
    assert _run(ch)[0].status == 0x23  # self-addressed
    ch.transmit(2.0, _tx(src="b", dest=b"\x00" * 8))  # 0 = the coordinator
    rx, st = _run(ch)
    assert rx.dst == "a" and st.status == 0 and st.dest16 == b"\x00\x00"
    ch.transmit(3.0, _tx(dest=b"\xff" * 8, dest16=b"\x12\x34"))  # by 16-bit address
    assert _run(ch)[0].dst == "b"
    b.pan_id = 99  # another network: not found
    ch.transmit(4.0, _tx(dest=STRANGER64))
    assert _run(ch)[-1].status == 0x24
    b.pan_id, b.up = a.pan_id, False  # powered off, never discovered by this sender
    ch.nodes["b"].addr16 = b"\x12\x35"
    ch.transmit(5.0, _tx(dest=b"\xff" * 8, dest16=b"\x12\x35"))
    st = _run(ch)[-1]
    assert (st.status, st.retries) == (0x01, 3)  # 16-bit address given: tried, never ACKed


def test_core_jam_gives_cca_failure():
    ch, _, _ = _core()
    ch.jam(0.0, 1.0)
    ch.transmit(0.1, _tx(dest16=b"\x12\x34"))
    (st,) = _run(ch)
    assert (st.status, st.retries) == (0x02, 3) and ch.stats("a")["cca_failures"] == 4
    ch.transmit(2.0, _tx())  # the jam is over
    assert _run(ch)[-1].status == 0


def test_core_802_15_4_addressing():
    ch, a, b = _core(protocol=IEEE802)
    a.addr16 = b.addr16 = b"\xff\xfe"  # 64-bit source addressing
    ch.transmit(0.0, _tx(api="tx64"))
    rx, st = _run(ch)
    assert rx.src16 is None and rx.src64 == ROOM64 and st.status == 0
    a.addr16 = b"\x00\x07"
    ch.transmit(1.0, _tx(api="tx64"))
    assert _run(ch)[0].src16 == b"\x00\x07"  # the receiver will see an RX16
    ch.transmit(2.0, _tx(api="tx64", dest=STRANGER64))
    st = _run(ch)[0]
    assert (st.status, st.retries) == (0x01, 3)  # no discovery in 802.15.4: just no ACK


# -- one radio, sans-I/O ---------------------------------------------------------------------------
@pytest.fixture
def radio():
    ch = RfChannel(seed=0)
    r = XBeeRadio("r", ch, ROOM_ADDR64, node_id="ROOM", coordinator=True)
    r.take_output()  # the power-up modem statuses
    return r


def _frames(radio, escaped=True):
    return X.XBeeDecoder(escaped).feed(radio.take_output())


def _at(radio, cmd, param=b"", frame_id=1, queued=False, escaped=True):
    build = X.at_queue if queued else X.at_command
    radio.receive_serial(X.encode_frame(build(frame_id, cmd, param), escaped), 0.0)
    return _frames(radio, escaped)


def test_radio_at_statuses(radio):
    assert _at(radio, "ZZ")[0].fields["status"] == 2
    assert _at(radio, "SH", b"\x00\x00\x00\x01")[0].fields["status"] == 3  # read-only
    assert _at(radio, "NP", b"\x00\x10")[0].fields["status"] == 3
    assert _at(radio, "AP", b"\x04")[0].fields["status"] == 3  # MicroPython mode: not emulated
    for cmd in ("AC", "WR", "NR"):
        assert _at(radio, cmd)[0].fields["status"] == 0
    assert _at(radio, "NI", b"x" * 21)[0].fields["status"] == 3


def test_radio_queued_write_applies_on_ac(radio):
    assert _at(radio, "NI", b"DESK", queued=True)[0].fields["status"] == 0
    assert radio.values["NI"] == b"ROOM"
    assert _at(radio, "NI", queued=True)[0].fields["data"] == b"DESK"  # reads the pending value
    _at(radio, "AC")
    assert radio.values["NI"] == b"DESK"


def test_radio_queued_ap_switches_after_the_ac_response(radio):
    assert _at(radio, "AP", b"\x01", queued=True)[0].fields["status"] == 0
    assert radio.escaped  # only queued
    radio.receive_serial(X.encode_frame(X.at_command(0x11, "AC")), 0.0)
    out = radio.take_output()
    assert out == X.encode_frame(X.at_response(0x11, "AC", 0), escaped=True)  # 0x11 escaped
    radio.receive_serial(X.encode_frame(X.at_command(0x11, "AP"), escaped=False), 0.0)
    out = radio.take_output()
    assert out == X.encode_frame(X.at_response(0x11, "AP", 0, b"\x01"), escaped=False)


def test_radio_frame_id_zero_gets_no_response_but_is_applied(radio):
    assert _at(radio, "NI", b"QUIET", frame_id=0) == []
    assert radio.values["NI"] == b"QUIET"


def test_radio_fr_reboots_to_the_saved_settings(radio):
    _at(radio, "NI", b"SAVED")
    _at(radio, "WR")
    _at(radio, "NI", b"LOST")
    out = _at(radio, "FR")
    assert [f.name for f in out] == ["at_response", "modem_status", "modem_status"]
    assert [f.fields["status"] for f in out[1:]] == [0x01, 0x06]  # watchdog reset, coord started
    assert radio.values["NI"] == b"SAVED"


# -- through the ptys ------------------------------------------------------------------------------
class Host:
    """A test's end of one emulated radio's serial port: pyserial + our XBee codec."""

    def __init__(self, path, escaped=True):
        self.ser = serial.Serial(path, 115200, timeout=0.02)
        self.escaped = escaped
        self.dec = X.XBeeDecoder(escaped)
        self.backlog: list[X.Decoded] = []

    def close(self):
        self.ser.close()

    def set_escaped(self, escaped):
        self.escaped = self.dec.escaped = escaped

    def send(self, frame_data):
        self.ser.write(X.encode_frame(frame_data, self.escaped))

    def _pull(self):
        self.backlog += self.dec.feed(self.ser.read(self.ser.in_waiting or 1))

    def expect(self, name, timeout=2.0, **fields):
        deadline = time.monotonic() + timeout
        while True:
            for i, f in enumerate(self.backlog):
                if f.name == name and all(f.fields.get(k) == v for k, v in fields.items()):
                    return self.backlog.pop(i)
            if time.monotonic() > deadline:
                raise AssertionError(f"no {name} {fields} within {timeout} s; got {self.backlog}")
            self._pull()

    def quiet(self, name, wait):
        """Assert that no frame called `name` arrives within `wait` seconds."""
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            self._pull()
        assert [f for f in self.backlog if f.name == name] == []

    def at(self, cmd, param=b"", frame_id=0x52):
        self.send(X.at_command(frame_id, cmd, param))
        return self.expect("at_response", frame_id=frame_id)


@pytest.fixture
def pair(tmp_path):
    p = RadioPair(tmp_path, seed=1, latency=FAST).start()
    yield p
    p.stop()
    assert p.error is None


@pytest.fixture
def hosts(pair):
    room, robot = Host(pair.paths[ROOM]), Host(pair.paths[ROBOT])
    yield room, robot
    room.close()
    robot.close()


def test_at_queries_answer_like_a_zigbee_xbee(hosts, pair):
    room, robot = hosts
    r = room.at("AP")
    assert (r.fields["command"], r.fields["status"], r.fields["data"]) == ("AP", 0, b"\x02")
    assert room.at("NP").fields["data"] == (84).to_bytes(2, "big")
    assert room.at("SH").fields["data"] == bytes.fromhex("0013A200")
    assert room.at("SL").fields["data"] == ROOM64[4:]
    assert robot.at("SL").fields["data"] == ROBOT64[4:]
    assert room.at("ID").fields["data"] == robot.at("ID").fields["data"]  # same network
    assert len(room.at("ID").fields["data"]) == 8  # ZigBee: 64-bit PAN ID
    assert (room.at("NI").fields["data"], robot.at("NI").fields["data"]) == (b"ROOM", b"ROBOT")
    assert room.at("MY").fields["data"] == b"\x00\x00"  # the coordinator
    assert robot.at("MY").fields["data"] not in (b"\x00\x00", b"\xff\xfe")
    assert room.at("CE").fields["data"] == b"\x01" and robot.at("CE").fields["data"] == b"\x00"
    assert room.at("QQ").fields["status"] == 2
    assert room.at("SL", b"\x00\x00\x00\x01").fields["status"] == 3
    assert room.at("WR").fields["status"] == 0 and room.at("AC").fields["status"] == 0


def _robot_my(robot):
    return robot.at("MY").fields["data"]


def test_unicast_arrives_as_rx_packet_and_sender_gets_success(hosts):
    room, robot = hosts
    my = _robot_my(robot)
    data = bytes([0x7E, 0x7D, 0x11, 0x13]) + b"path chunk"  # bytes AP=2 must escape
    room.send(X.tx_request(0x33, ROBOT64, data))
    rx = robot.expect("rx_packet")
    assert rx.fields == {"src64": ROOM64, "src16": b"\x00\x00", "options": 0x01, "data": data}
    st = room.expect("tx_status", frame_id=0x33)
    assert (st.fields["delivery"], st.fields["retries"], st.fields["dest16"]) == (0, 0, my)
    robot.send(X.tx_request(0x34, ROOM64, b"pose"))
    assert room.expect("rx_packet").fields["src64"] == ROBOT64
    assert robot.expect("tx_status", frame_id=0x34).fields["delivery"] == 0


def test_oversize_payload_is_refused_with_0x74_and_not_sent(hosts, pair):
    room, robot = hosts
    room.send(X.tx_request(7, ROBOT64, bytes(85)))
    st = room.expect("tx_status", frame_id=7)
    assert st.fields["delivery"] == 0x74
    robot.quiet("rx_packet", 0.1)
    room.send(X.tx_request(8, ROBOT64, bytes(84)))  # exactly NP still goes
    assert room.expect("tx_status", frame_id=8).fields["delivery"] == 0
    assert len(robot.expect("rx_packet").fields["data"]) == 84
    s = pair.stats()[ROOM]
    assert (s["oversize"], s["sent"], s["delivered"]) == (1, 1, 1)


def test_total_loss_is_mac_ack_failure_after_three_retries(hosts, pair):
    room, robot = hosts
    room.send(X.tx_request(1, ROBOT64, b"learn the address"))
    room.expect("tx_status", frame_id=1)
    robot.expect("rx_packet")
    pair.set_loss(1.0)
    room.send(X.tx_request(2, ROBOT64, b"into the void"))
    st = room.expect("tx_status", frame_id=2)
    assert (st.fields["delivery"], st.fields["retries"]) == (0x01, 3)
    robot.quiet("rx_packet", 0.05)
    s = pair.stats()[ROOM]
    assert (s["lost"], s["retries"], s["failed"]) == (4, 3, 1)
    pair.set_loss(0.0)
    room.send(X.tx_request(3, ROBOT64, b"back"))
    assert room.expect("tx_status", frame_id=3).fields["delivery"] == 0


def test_broadcast_reaches_the_other_radio_without_ack(hosts):
    room, robot = hosts
    room.send(X.tx_request(9, X.ADDR64_BROADCAST, b"hello all", dest16=b"\xff\xfe"))
    rx = robot.expect("rx_packet")
    assert rx.fields["options"] == 0x02 and rx.fields["src64"] == ROOM64
    st = room.expect("tx_status", frame_id=9)
    assert (st.fields["delivery"], st.fields["retries"]) == (0, 0)
    room.send(X.tx_request(10, X.ADDR64_BROADCAST, bytes(93)))  # broadcast limit 92
    assert room.expect("tx_status", frame_id=10).fields["delivery"] == 0x74


def test_unknown_destination_is_address_not_found(hosts):
    room, _ = hosts
    room.send(X.tx_request(5, STRANGER64, b"anyone?"))
    st = room.expect("tx_status", frame_id=5)
    assert (st.fields["delivery"], st.fields["discovery"]) == (0x24, 0x01)


def test_frame_id_zero_sends_but_reports_nothing(hosts):
    room, robot = hosts
    room.send(X.tx_request(0, ROBOT64, b"fire and forget"))
    assert robot.expect("rx_packet").fields["data"] == b"fire and forget"
    room.quiet("tx_status", 0.1)
    room.send(X.at_command(0, "NI", b"ROOM"))
    room.quiet("at_response", 0.05)


def test_ap_switches_after_the_response_and_back(hosts):
    room, robot = hosts
    r = room.at("AP", b"\x01")  # the answer still comes escaped
    assert r.fields["status"] == 0
    room.set_escaped(False)
    assert room.at("AP").fields["data"] == b"\x01"
    data = b"\x7e\x7d\x11\x13 raw in AP=1"
    room.send(X.tx_request(0x7D, ROBOT64, data))  # frame id 0x7D unescaped on the wire
    assert room.expect("tx_status", frame_id=0x7D).fields["delivery"] == 0
    assert robot.expect("rx_packet").fields["data"] == data  # the robot is still AP=2
    robot.send(X.tx_request(1, ROOM64, data))
    assert room.expect("rx_packet").fields["data"] == data  # delivered to the room unescaped
    assert room.at("AP", b"\x02").fields["status"] == 0  # answered in AP=1
    room.set_escaped(True)
    assert room.at("AP").fields["data"] == b"\x02"


def test_ap1_can_be_chosen_at_construction(tmp_path):
    with RadioPair(tmp_path, ap=1, latency=FAST) as p:
        h = Host(p.paths[ROOM], escaped=False)
        try:
            assert h.at("AP", frame_id=0x11).fields["data"] == b"\x01"  # 0x11 unescaped
        finally:
            h.close()


def test_corrupt_frames_from_the_host_are_dropped_and_the_radio_keeps_working(hosts, pair):
    room, _ = hosts
    bad = bytearray(X.encode_frame(X.at_command(1, "NI")))
    bad[-1] ^= 0xFF  # checksum
    room.ser.write(bytes(bad) + b"\x00garbage\x7e\x00" + bytes(bad))
    room.quiet("at_response", 0.1)
    assert room.at("NI").fields["data"] == b"ROOM"
    errors = pair.stats()[ROOM]["serial_errors"]
    assert errors.get("checksum", 0) >= 1


def test_byte_faults_on_the_serial_link(tmp_path):
    faults = LinkFaults(rx=ByteFaults(corrupt=0.02))
    with RadioPair(tmp_path, seed=5, latency=FAST, faults_room=faults) as p:
        h = Host(p.paths[ROOM])
        try:
            answered = 0
            for i in range(60):
                h.send(X.at_command(i + 1, "SL"))
                try:
                    h.expect("at_response", timeout=0.05, frame_id=i + 1)
                    answered += 1
                except AssertionError:
                    pass
            assert 5 < answered < 60
            faults.rx.corrupt = 0.0  # the link heals: the radio answers again
            assert h.at("SL").fields["data"] == ROOM64[4:]
            s = p.stats()[ROOM]
            assert s["port"]["corrupted"] > 0 and s["serial_dropped_bytes"] > 0
        finally:
            h.close()


def test_latency_measured_over_hundreds_of_frames(tmp_path):
    model = LatencyModel(mean_s=0.008, sigma=0.5, tail_p=0.02, tail_s=(0.05, 0.1))
    n = 250
    with RadioPair(tmp_path, seed=11, latency=model) as p:
        room, robot = Host(p.paths[ROOM]), Host(p.paths[ROBOT])
        try:
            room.send(X.tx_request(1, ROBOT64, b"warm up"))  # address discovery out of the way
            room.expect("tx_status", frame_id=1)
            robot.expect("rx_packet")
            lat = []
            payload = b"0123456789"
            rx_wire = len(X.encode_frame(X.rx_packet(ROOM64, b"\x00\x00", 1, payload)))
            serial_s = rx_wire * 10 / 115200
            for i in range(n):
                t0 = time.monotonic()
                room.send(X.tx_request(i % 250 + 2, ROBOT64, payload))
                robot.expect("rx_packet")
                lat.append(time.monotonic() - t0 - serial_s)
                room.expect("tx_status", frame_id=i % 250 + 2)
        finally:
            room.close()
            robot.close()
    mean = statistics.fmean(lat)
    median = statistics.median(lat)
    assert 0.006 < mean < 0.013, f"mean {mean * 1e3:.2f} ms"
    assert max(lat) > 0.045 and max(lat) > 5 * median  # the long tail is there
    assert min(lat) > 0.0005


def test_unplug_powers_the_radio_off_and_the_same_path_works_again(hosts, pair):
    room, robot = hosts
    room.send(X.tx_request(1, ROBOT64, b"before"))
    assert room.expect("tx_status", frame_id=1).fields["delivery"] == 0
    robot.expect("rx_packet")
    path = pair.paths[ROBOT]
    pair.disconnect(ROBOT, 1.5)  # long enough that the send below surely falls inside it
    assert not os.path.lexists(path)
    with pytest.raises(serial.SerialException):
        for _ in range(5):
            robot.ser.read(1)
    robot.close()
    room.send(X.tx_request(2, ROBOT64, b"while off"))
    st = room.expect("tx_status", frame_id=2)
    assert (st.fields["delivery"], st.fields["retries"]) == (0x01, 3)
    deadline = time.monotonic() + 4
    while not os.path.lexists(path) and time.monotonic() < deadline:
        time.sleep(0.01)
    back = Host(path)
    try:
        assert back.at("NI").fields["data"] == b"ROBOT"
        room.send(X.tx_request(3, ROBOT64, b"after"))
        assert back.expect("rx_packet").fields["data"] == b"after"
        assert room.expect("tx_status", frame_id=3).fields["delivery"] == 0
        s = pair.stats()[ROBOT]
        assert s["resets"] == 1 and s["port"]["connects"] == 2
    finally:
        back.close()


def test_a_radio_unplugged_is_off_before_bytes_read_in_the_same_step(hosts, pair):
    # Regression: the unplug call used to run at the top of a loop step that went on to read the
    # room's UART (and transmit) before it noticed the robot's radio had lost power.  Hold the
    # radio thread inside the unplug until the room's frame is waiting, as a GIL switch can.
    room, robot = hosts
    room.send(X.tx_request(1, ROBOT64, b"learn"))
    room.expect("tx_status", frame_id=1)
    robot.expect("rx_packet")
    frame_waiting = threading.Event()

    def unplug_then_stall():
        pair.ports[ROBOT].disconnect(5.0)
        frame_waiting.wait(2)

    pair._calls.append(unplug_then_stall)
    pair._wake()
    room.send(X.tx_request(2, ROBOT64, b"to a radio without power"))
    time.sleep(0.05)  # the bytes are in the room pty's buffer
    frame_waiting.set()
    st = room.expect("tx_status", frame_id=2)
    assert (st.fields["delivery"], st.fields["retries"]) == (0x01, 3)


def test_jam_reports_cca_failure(hosts, pair):
    room, robot = hosts
    room.send(X.tx_request(1, ROBOT64, b"learn"))
    room.expect("tx_status", frame_id=1)
    pair.jam(1.0)
    room.send(X.tx_request(2, ROBOT64, b"jammed"))
    assert room.expect("tx_status", frame_id=2).fields["delivery"] == 0x02
    pair.jam(0)
    room.send(X.tx_request(3, ROBOT64, b"clear"))
    assert room.expect("tx_status", frame_id=3).fields["delivery"] == 0


def test_802_15_4_firmware_tx64_to_rx64(tmp_path):
    with RadioPair(tmp_path, protocol=IEEE802, latency=FAST) as p:
        room, robot = Host(p.paths[ROOM]), Host(p.paths[ROBOT])
        try:
            assert room.at("NP").fields["data"] == (100).to_bytes(2, "big")
            assert room.at("VR").fields["data"][:1] == b"\x20"
            room.send(X.tx64(4, ROBOT64, b"s1 style"))
            rx = robot.expect("rx64")
            assert (rx.fields["src64"], rx.fields["data"]) == (ROOM64, b"s1 style")
            assert room.expect("tx_status_802", frame_id=4).fields["status"] == 0
            assert room.at("MY", b"\x00\x05").fields["status"] == 0  # 16-bit source address
            room.send(X.tx16(5, b"\xff\xff", b"to all"))
            rx = robot.expect("rx16")
            assert (rx.fields["src16"], rx.fields["options"]) == (b"\x00\x05", 0x02)
            room.send(X.tx_request(6, ROBOT64, b"zigbee frame"))  # not this firmware's frame
            room.quiet("tx_status", 0.05)
            assert p.stats()[ROOM]["unsupported"] == 1
        finally:
            room.close()
            robot.close()


def test_stop_cleans_up_everything(tmp_path):
    fds_before = len(os.listdir("/proc/self/fd"))
    p = RadioPair(tmp_path, seed=2).start()
    paths = dict(p.paths)
    assert all(os.path.lexists(x) for x in paths.values())
    h = Host(paths[ROOM])
    h.at("NI")
    h.close()
    p.stop()
    assert not any(os.path.lexists(x) for x in paths.values())
    assert p._thread is None
    assert len(os.listdir("/proc/self/fd")) == fds_before
    p.stop()  # twice is harmless


# -- an independent client: digi-xbee --------------------------------------------------------------
def test_digi_xbee_opens_both_radios_and_exchanges_data(pair):
    from digi.xbee.devices import RemoteXBeeDevice, XBeeDevice
    from digi.xbee.exception import TimeoutException, TransmitException
    from digi.xbee.models.address import XBee64BitAddress
    from digi.xbee.models.protocol import Role, XBeeProtocol
    from digi.xbee.models.status import TransmitStatus

    room = XBeeDevice(pair.paths[ROOM], 115200)
    robot = XBeeDevice(pair.paths[ROBOT], 115200)
    try:
        room.open()
        robot.open()
        assert room.get_protocol() == robot.get_protocol() == XBeeProtocol.ZIGBEE
        assert str(room.get_64bit_addr()) == "0013A2004E530001"
        assert str(robot.get_64bit_addr()) == "0013A2004E530002"
        assert (room.get_node_id(), robot.get_node_id()) == ("ROOM", "ROBOT")
        assert (room.get_role(), robot.get_role()) == (Role.COORDINATOR, Role.ROUTER)

        to_robot = RemoteXBeeDevice(room, XBee64BitAddress.from_hex_string("0013A2004E530002"))
        room.send_data(to_robot, b"go to bed")
        msg = robot.read_data(2)
        assert msg is not None and bytes(msg.data) == b"go to bed" and not msg.is_broadcast
        assert str(msg.remote_device.get_64bit_addr()) == "0013A2004E530001"

        to_room = RemoteXBeeDevice(robot, room.get_64bit_addr())
        robot.send_data(to_room, bytes([0x7E, 0x11]) + b"arrived")
        msg = room.read_data(2)
        assert msg is not None and bytes(msg.data) == b"\x7e\x11arrived"

        with pytest.raises(TransmitException) as e:
            room.send_data(to_robot, bytes(100))
        assert e.value.status == TransmitStatus.PAYLOAD_TOO_LARGE
        with pytest.raises(TimeoutException):
            robot.read_data(0.1)  # nothing went over the air

        nobody = RemoteXBeeDevice(room, XBee64BitAddress.from_hex_string("0013A20040DEAD01"))
        with pytest.raises(TransmitException) as e:
            room.send_data(nobody, b"?")
        assert e.value.status == TransmitStatus.ADDRESS_NOT_FOUND
    finally:
        room.close()
        robot.close()
    assert not room.is_open() and not robot.is_open()

"""The emulated home's fault controls that the end-to-end fault tests use (test_e2e_faults.py):
the radio channel's cut, capture and injection (pure, with made-up times), and the control API's
routes for them, each refusing bad input with one clear error and applying nothing of it."""

from __future__ import annotations

import json
import urllib.error
import urllib.request

import pytest

from sim_devices.home import Home
from sim_devices.rf_channel import (
    CAPTURE_MAX,
    Delivery,
    LatencyModel,
    Node,
    RfChannel,
    Transmission,
    TxResult,
)
from sim_devices.xbee_radio import ROBOT_ADDR64, ROOM_ADDR64

ROOM64 = ROOM_ADDR64.to_bytes(8, "big")
ROBOT64 = ROBOT_ADDR64.to_bytes(8, "big")


def channel() -> RfChannel:
    ch = RfChannel(seed=1, latency=LatencyModel(mean_s=0.002, sigma=0.3, tail_p=0.0))
    ch.add_node(Node("a", ROOM64, b"\x00\x00", coordinator=True))
    ch.add_node(Node("b", ROBOT64, b"\x12\x34"))
    return ch


def tx(data: bytes = b"hi", src: str = "a", dest: bytes = ROBOT64) -> Transmission:
    return Transmission(src, "tx_request", 1, data, dest64=dest, dest16=b"\x12\x34")


def test_a_cut_loses_every_attempt_both_ways_until_it_ends() -> None:
    ch = channel()
    ch.cut(0.0, 1.0)
    ch.transmit(0.1, tx())
    ch.transmit(0.1, tx(src="b", dest=ROOM64))
    out = ch.poll(1e9)
    assert not [e for e in out if isinstance(e, Delivery)]
    assert [e.status for e in out if isinstance(e, TxResult)] == [0x01, 0x01]  # MAC ACK failure
    ch.transmit(2.0, tx())  # the cut is over
    assert [e for e in ch.poll(1e9) if isinstance(e, Delivery)]


def test_capture_keeps_what_went_on_the_air_and_inject_puts_it_back() -> None:
    ch = channel()
    ch.transmit(0.0, tx(b"before"))
    ch.capture(True)
    ch.set_loss(1.0)
    ch.transmit(0.1, tx(b"lost on the way"))  # a sniffer hears what the peer missed
    ch.set_loss(0.0)
    ch.transmit(0.2, tx(b"second", src="b", dest=ROOM64))
    ch.poll(1e9)
    assert [(src, data) for _, src, data in ch.captured()] == [("a", b"lost on the way"),
                                                               ("b", b"second")]  # fmt: skip
    assert ch.inject(5.0, "a", "b", b"replayed") is True
    (d,) = ch.poll(1e9)
    assert (d.dst, d.src64, d.data, d.at) == ("b", ROOM64, b"replayed", 5.0)
    ch.nodes["b"].up = False
    assert ch.inject(6.0, "a", "b", b"x") is False and ch.poll(1e9) == []
    with pytest.raises(ValueError, match="to itself"):
        ch.inject(7.0, "a", "a", b"x")
    with pytest.raises(ValueError, match="no radio 'c'"):
        ch.inject(7.0, "c", "a", b"x")
    ch.capture(False)
    assert ch.captured() == []


def test_a_capture_is_bounded() -> None:
    ch = channel()
    ch.capture(True)
    for i in range(CAPTURE_MAX + 10):
        ch.transmit(i * 0.01, tx(i.to_bytes(4, "big")))
    got = ch.captured()
    assert len(got) == CAPTURE_MAX and got[0][2] == (10).to_bytes(4, "big")


def _post(url: str, route: str, body: object) -> tuple[int, dict]:
    req = urllib.request.Request(url + route, json.dumps(body).encode(),
                                 {"Content-Type": "application/json"})  # fmt: skip
    try:
        with urllib.request.urlopen(req, timeout=15) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


BAD = [
    ("/radio", {}, "POST /radio takes some of"),
    ("/radio", {"loss": 1.5}, "loss 1.5: a probability"),
    ("/radio", {"loss": True}, "loss True: a probability"),
    ("/radio", {"loss": 0.1, "cut": 3}, "got ['cut', 'loss']"),
    ("/radio", {"cut_s": -1}, "cut_s -1: seconds"),
    ("/radio", {"latency_ms": 0}, "latency_ms 0: milliseconds"),
    ("/radio", {"capture": "yes"}, "capture 'yes': true or false"),
    ("/radio/inject", {"to": "xbee_robot"}, 'takes {"to": "xbee_robot", "data": "HEX"}'),
    ("/radio/inject", {"to": "pioneer", "data": "00"}, "to 'pioneer': xbee_room or xbee_robot"),
    ("/radio/inject", {"to": "xbee_room", "data": "0g"}, "data '0g': not hex"),
    ("/radio/inject", {"to": "xbee_room", "data": ""}, "data: 0 bytes"),
    ("/fault", {"device": "all"}, 'POST /fault takes {"device": D, "disconnect": S}'),
    ("/fault", {"device": "all", "corrupt": 2}, "corrupt 2: a probability per byte"),
    ("/fault", {"device": "camera", "drop": 0.1}, "no serial link 'camera'"),
    ("/fault", {"device": "pioneer", "disconnect": 1, "drop": 0.1}, "disconnect goes alone"),
    ("/fault", {"device": "pioneer", "disconnect": 0}, "seconds in (0, 3600]"),
    ("/nightstand", {"do": "dance"}, "do 'dance': one of tilt_left"),
    ("/nightstand", {"do": "hand_near", "duration": 0}, "duration 0: seconds, 0.05..60"),
    ("/nightstand", {"do": "hand_near", "for": 1}, 'takes {"do": ACTION, "duration": S}'),
]


def test_the_control_api_sets_the_faults_and_refuses_bad_ones(tmp_path) -> None:
    with Home("demo", runtime_dir=str(tmp_path / "run")) as home:
        url = home.control.url
        for route, body, why in BAD:
            status, reply = _post(url, route, body)
            assert status == 400 and why in reply["error"], (route, body, reply)
        # nothing of the refused requests was applied
        assert home.faults["pioneer"].rx.corrupt == 0 and home.faults["bedsense"].tx.drop == 0
        status, reply = _post(url, "/radio", {"loss": 0.1, "latency_ms": 12, "capture": True})
        assert status == 200 and reply["result"]["loss"] == 0.1
        assert reply["result"]["latency"]["mean_s"] == pytest.approx(0.012)
        status, reply = _post(url, "/fault", {"device": "all", "corrupt": 0.001})
        assert status == 200
        assert all(f.rx.corrupt == f.tx.corrupt == 0.001 for f in home.faults.values())
        status, reply = _post(url, "/radio/inject", {"to": "xbee_robot", "data": "01020304"})
        assert status == 200 and reply["result"] == {"heard": True}
        status, reply = _post(url, "/nightstand", {"do": "hand_near", "duration": 0.5})
        assert status == 200 and "hand_near for 0.5 s" in reply["result"]
        with urllib.request.urlopen(url + "/truth", timeout=5) as r:
            base = json.loads(r.read())["base"]
        assert base["speed"] == 0.0 and base["watchdog_trips"] == 0
        with urllib.request.urlopen(url + "/radio/captured", timeout=5) as r:
            assert json.loads(r.read()) == []  # nobody has transmitted yet

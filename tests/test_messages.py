"""The generated codec (protocol/wire/messages.py, run by protocol/wire/codec.py) against the
construct catalog, byte for byte."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from strategies import SPECS, fields_of, normalise

from protocol import ProtocolError, catalog
from protocol.codegen.pygen import enum_constant
from protocol.wire import messages as M
from protocol.wire.errors import FieldValueError, PayloadLengthError, UnknownMessageError

VECTORS = json.loads(
    (Path(__file__).resolve().parents[1] / "protocol/vectors/messages.json").read_text()
)


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.name)
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_every_message_round_trips_and_matches_construct(spec, data):
    fields = data.draw(fields_of(spec))
    ours = M.encode(spec.id, fields)
    ref = catalog.BY_ID[spec.id].struct.build(fields)
    assert ours == ref
    assert M.decode(spec.id, ours) == fields
    assert normalise(catalog.BY_ID[spec.id].struct.parse(ours)) == fields
    assert len(ours) <= spec.max_size


def test_shared_vectors_cover_every_message_and_hold_for_both_codecs():
    assert {v["id"] for v in VECTORS} == {s.id for s in SPECS}
    for v in VECTORS:
        payload = bytes.fromhex(v["payload"])
        assert M.encode(v["id"], v["fields"]) == payload, v["name"]
        assert M.decode(v["id"], payload) == v["fields"], v["name"]
        struct = catalog.BY_ID[v["id"]].struct
        assert struct.build(v["fields"]) == payload
        assert normalise(struct.parse(payload)) == v["fields"]


def test_frozen_messages_have_the_design_layout():
    # docs/DESIGN.md §4: these three never change, so any host can identify any firmware.
    assert M.HELLO_REQ == 0x01 and M.FIELDS[0x01] == ()
    assert M.HELLO == 0x02 and M.FIELDS[0x02] == (
        "proto_version", "board_kind", "fw_major", "fw_minor", "fw_patch",
        "schema_hash", "device_id",
    )  # fmt: skip
    hello = dict(
        proto_version=1, board_kind=2, fw_major=3, fw_minor=4, fw_patch=5,
        schema_hash=0x11223344, device_id=0xA1B2C3D4,
    )  # fmt: skip
    assert M.encode("HELLO", hello) == bytes.fromhex("010203040544332211d4c3b2a1")
    assert M.ACK == 0x03 and M.encode("ACK", {"seq": 9, "status": 0}) == b"\x09\x00"
    assert catalog.ENUMS["BoardKind"] == {"NIGHTSTAND": 1, "BEDSENSE": 2}


def test_enum_members_can_be_given_by_name():
    assert M.encode("DOOR_CMD", {"action": "OPEN"}) == bytes([M.DOOR_ACTION_OPEN])
    with pytest.raises(FieldValueError, match="not a member of DoorAction"):
        M.encode("DOOR_CMD", {"action": "AJAR"})


def test_every_enum_member_is_a_constant_as_in_the_c_header():
    # made on first use by the module's __getattr__ (not written out), with the C header's names
    header = (Path(__file__).resolve().parents[1] / "firmware/common/ns_proto.h").read_text()
    for enum, members in catalog.ENUMS.items():
        for member, value in members.items():
            name = enum_constant(enum, member)
            assert getattr(M, name) == value, name
            assert f"#define NS_{name} " in header, name
    from protocol.wire.messages import STOP_REASON_LINK_LOST

    assert STOP_REASON_LINK_LOST == catalog.ENUMS["StopReason"]["LINK_LOST"]
    for missing in ("ACK_STATUS_AJAR", "ACK_STATUS", "NOT_A_CONSTANT", "__wrapped__"):
        with pytest.raises(AttributeError, match=f"has no attribute '{missing}'"):
            getattr(M, missing)


@pytest.mark.parametrize(
    "msg, fields, match",
    [
        ("HELLO", {"proto_version": 1}, "HELLO: missing field 'board_kind'"),
        ("ACK", {"seq": 256, "status": 0}, r"ACK.seq = 256: must be an integer in 0..255"),
        ("ACK", {"seq": -1, "status": 0}, r"ACK.seq = -1"),
        ("ACK", {"seq": "1", "status": 0}, r"ACK.seq = '1'"),
        ("LOAD_SAMPLE", {"t_us": 0, "loads": [1, 2, 3], "status": 0}, "loads has 3 items"),
        ("LOAD_SAMPLE", {"t_us": 0, "loads": [0, 0, 0, 2**31], "status": 0}, r"loads\[3\]"),
        ("LOG", {"level": 0, "text": "x" * 58}, "text has 58 items: must have 0..57"),
        ("LOG", {"level": 0, "text": b"bytes"}, "must be a str"),
        ("PATH_CHUNK", {"path_id": 1, "index": 0, "points": [{"x_mm": 0}]}, "missing field"),
        ("PATH_CHUNK", {"path_id": 1, "index": 0, "points": [1]}, "bad field value"),
        ("PATH_CHUNK", {"path_id": 1, "index": 0, "points": [{"x_mm": 0, "y_mm": 0}] * 14},
         "points has 14 items"),
    ],
)  # fmt: skip
def test_bad_field_values_get_clear_typed_errors(msg, fields, match):
    with pytest.raises(FieldValueError, match=match):
        M.encode(msg, fields)


def test_bad_payloads_get_clear_typed_errors():
    with pytest.raises(PayloadLengthError, match="HELLO payload is 3 bytes, expected 13"):
        M.decode(M.HELLO, b"\x01\x02\x03")
    with pytest.raises(PayloadLengthError, match="says 5 items"):
        M.decode(M.PATH_CHUNK, bytes([1, 0, 0, 5]) + bytes(8))
    with pytest.raises(PayloadLengthError, match="at most 13 allowed"):
        M.decode(M.PATH_CHUNK, bytes([1, 0, 0, 14]) + bytes(56))
    with pytest.raises(FieldValueError, match="not valid UTF-8"):
        M.decode(M.LOG, bytes([0, 2, 0xC3, 0x28]))
    with pytest.raises(UnknownMessageError, match="0xee"):
        M.decode(0xEE, b"")
    with pytest.raises(UnknownMessageError, match="NO_SUCH"):
        M.encode("NO_SUCH", {})


@settings(max_examples=3000, deadline=None)
@given(msg_id=st.integers(0, 255), payload=st.binary(max_size=64))
def test_decoding_random_bytes_raises_only_protocol_errors(msg_id, payload):
    try:
        fields = M.decode(msg_id, payload)
    except ProtocolError:
        return
    assert M.encode(msg_id, fields) == payload  # whatever decodes re-encodes exactly

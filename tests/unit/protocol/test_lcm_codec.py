"""LCM codec: golden bytes, round trips, malformed input, and the committed bindings."""

from __future__ import annotations

import dataclasses
import filecmp
import json
import math
import struct

import pytest
from gesture_teleop.protocol import lcmgen
from gesture_teleop.protocol.authority import Mac
from gesture_teleop.protocol.channels import channel_name
from gesture_teleop.protocol.errors import Malformed, OutOfRange, RejectedMessage, UnknownType
from gesture_teleop.protocol.lcm_codec import BINDINGS, MAC_OFFSET, PAYLOAD_OFFSET, LcmCodec
from gesture_teleop.protocol.messages import (
    ALL_MESSAGE_TYPES,
    ArmTarget,
    BaseVelocity,
    Gripper,
    Heartbeat,
    RejectCounters,
)
from gesture_teleop.protocol.validation import check_message
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.unit.protocol.samples import (
    GOLDEN_KEY,
    GOLDEN_LCM,
    GOLDEN_NONCE,
    GOLDEN_SESSION,
    STRATEGIES,
    encode_goldens,
    golden_messages,
    signed_goldens,
)

CODEC = LcmCodec(GOLDEN_SESSION)


def test_golden_vectors_are_byte_exact() -> None:
    committed = json.loads(GOLDEN_LCM.read_text())
    lcm_now, _ = encode_goldens()
    assert lcm_now == committed
    for name, msg in golden_messages().items():
        decoded, session = CODEC.decode(bytes.fromhex(committed[name]))
        assert decoded == msg and session == GOLDEN_SESSION


@pytest.mark.parametrize("msg_type", ALL_MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_round_trip_is_exact(msg_type: type) -> None:
    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(STRATEGIES[msg_type])
    def check(msg) -> None:
        decoded, session = CODEC.decode(CODEC.encode(msg))
        assert decoded == msg  # doubles on the wire: no loss
        assert session == GOLDEN_SESSION

    check()


def test_regenerated_bindings_match_the_committed_ones(tmp_path) -> None:
    out = lcmgen.generate(tmp_path / "lcmtypes")
    committed = sorted(p.name for p in lcmgen.BINDINGS_DIR.glob("*.py"))
    assert sorted(p.name for p in out.glob("*.py")) == committed
    _, mismatch, errors = filecmp.cmpfiles(out, lcmgen.BINDINGS_DIR, committed, shallow=False)
    assert not mismatch and not errors, f"stale bindings: {mismatch}; run lcmgen.py"


def test_each_message_type_has_its_own_fingerprint() -> None:
    assert len({b.fingerprint for b in BINDINGS.values()}) == len(ALL_MESSAGE_TYPES)


def _good() -> bytes:
    return CODEC.encode(BaseVelocity(v=0.5, omega=0.1, seq=1, stamp_us=10))


@pytest.mark.parametrize(
    ("data", "error"),
    [
        (b"", Malformed),
        (b"\x01\x02\x03", Malformed),
        (_good()[:-1], Malformed),
        (_good() + b"\x00", Malformed),
        (b"\xde\xad\xbe\xef" * 2 + _good()[8:], UnknownType),
    ],
    ids=["empty", "short", "truncated", "oversized", "wrong-fingerprint"],
)
def test_malformed_input_is_rejected(data: bytes, error: type) -> None:
    with pytest.raises(error):
        CODEC.decode(data)


def test_wrong_type_on_a_channel_is_rejected() -> None:
    with pytest.raises(UnknownType):
        CODEC.decode(_good(), expected_type=Gripper)


def _patch_double(data: bytes, field_offset: int, value: float) -> bytes:
    return data[:field_offset] + struct.pack(">d", value) + data[field_offset + 8 :]


# BaseVelocity layout: fingerprint 8 + header (8+8+8+1+8+16) + v at 57, omega at 65
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 5.5, -1e9])
def test_non_finite_or_out_of_range_values_are_rejected(value: float) -> None:
    assert PAYLOAD_OFFSET == 57
    with pytest.raises(OutOfRange):
        CODEC.decode(_patch_double(_good(), PAYLOAD_OFFSET, value))


def test_bad_enum_and_negative_seq_are_rejected() -> None:
    wire = BINDINGS[ArmTarget].wire_type()
    wire.header.mac = bytes(16)
    wire.mode = 9
    with pytest.raises(OutOfRange):
        CODEC.decode(wire.encode())
    good = _good()
    with pytest.raises(OutOfRange):
        CODEC.decode(good[:16] + struct.pack(">q", -1) + good[24:])


def test_encoder_refuses_what_a_receiver_would_reject() -> None:
    with pytest.raises(OutOfRange):
        CODEC.encode(BaseVelocity(v=math.nan))
    with pytest.raises(OutOfRange):
        CODEC.encode(Gripper(opening=1.5))
    with pytest.raises(Malformed):
        CODEC.encode(dataclasses.replace(ArmTarget(), joint_positions=(0.0,) * 8))


def test_the_mac_covers_channel_header_nonce_and_payload() -> None:
    key = bytes(range(32))
    signer = LcmCodec(GOLDEN_SESSION, Mac(key))
    data = signer.encode(BaseVelocity(v=0.5, seq=3, stamp_us=10), nonce=0xC0FFEE)
    frame = LcmCodec.unpack(data)
    assert frame.nonce == 0xC0FFEE and frame.tag == data[MAC_OFFSET:PAYLOAD_OFFSET]
    assert signer.verify(frame, "GT_BASE_VELOCITY")
    assert not signer.verify(frame, "R2_BASE_VELOCITY")  # another robot's channel
    assert not LcmCodec(mac=Mac(bytes(range(1, 33)))).verify(
        frame, "GT_BASE_VELOCITY"
    )  # another key
    assert not LcmCodec().verify(frame, "GT_BASE_VELOCITY")  # no key
    for offset in (9, 20, 28, 33, 40, PAYLOAD_OFFSET, len(data) - 1):  # any byte changed
        tampered = bytearray(data)
        tampered[offset] ^= 0x01
        try:
            forged = LcmCodec.unpack(bytes(tampered))
        except OutOfRange:
            continue  # a payload bit that breaks a range is refused before the MAC
        assert not signer.verify(forged, "GT_BASE_VELOCITY"), offset
    # without a key the MAC is the empty-key HMAC: anyone can compute it (integrity only)
    unkeyed = LcmCodec().encode(BaseVelocity(seq=1), nonce=5)
    assert LcmCodec().verify(LcmCodec.unpack(unkeyed), "GT_BASE_VELOCITY")


def test_a_nonce_outside_uint32_is_refused() -> None:
    with pytest.raises(OutOfRange):
        CODEC.encode(BaseVelocity(), nonce=-1)
    with pytest.raises(OutOfRange):
        CODEC.encode(BaseVelocity(), nonce=2**32)


def test_signed_golden_vectors_verify_with_the_key_only() -> None:
    committed = json.loads(GOLDEN_LCM.read_text())
    keyed, unkeyed = LcmCodec(mac=Mac(GOLDEN_KEY)), LcmCodec()
    for name, msg in signed_goldens().items():
        frame = LcmCodec.unpack(bytes.fromhex(committed[f"signed_{name}"]))
        assert frame.msg == msg and frame.nonce == GOLDEN_NONCE
        assert frame.session == GOLDEN_SESSION
        channel = channel_name(type(msg))
        assert keyed.verify(frame, channel) and not unkeyed.verify(frame, channel)


# heartbeat_t ends with the robot section: robot_heard (1), robot_age_s (8), robot_watchdog
# (1), robot_estop (1), lease_holder (8), holds_lease (1), task_success (1), 8 counters (64)
ROBOT_SECTION = 1 + 8 + 1 + 1 + 8 + 1 + 1 + 8 * 8


def _heartbeat_wire():
    wire = BINDINGS[Heartbeat].wire_type()
    BINDINGS[Heartbeat].encode(golden_messages()["heartbeat"], wire)
    wire.header.mac = bytes(16)
    return wire


@pytest.mark.parametrize(
    "field, value",
    [
        ("robot_age_s", math.nan),
        ("robot_age_s", math.inf),
        ("robot_age_s", -0.5),
        ("robot_age_s", 601.0),
        ("robot_watchdog", 3),
        ("lease_holder", -1),
    ],
)
def test_a_heartbeat_with_a_bad_robot_field_is_refused(field: str, value: float) -> None:
    wire = _heartbeat_wire()
    setattr(wire, field, value)
    with pytest.raises(OutOfRange):
        CODEC.decode(wire.encode())
    with pytest.raises(OutOfRange):  # and the encoder never sends one
        CODEC.encode(dataclasses.replace(golden_messages()["heartbeat"], **{field: value}))


def test_a_negative_robot_reject_counter_is_refused() -> None:
    wire = _heartbeat_wire()
    wire.robot_rejected.bad_mac = -3
    with pytest.raises(OutOfRange):
        CODEC.decode(wire.encode())


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(min_size=ROBOT_SECTION, max_size=ROBOT_SECTION))
def test_fuzzed_robot_section_of_a_heartbeat_decodes_in_range_or_is_refused(
    section: bytes,
) -> None:
    good = CODEC.encode(golden_messages()["heartbeat"])
    try:
        msg, _ = CODEC.decode(good[:-ROBOT_SECTION] + section)
    except RejectedMessage:
        return
    check_message(msg)  # every field within its stated range
    assert isinstance(msg.robot_rejected, RejectCounters)

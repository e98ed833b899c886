"""CAN codec: golden frames, round trips within resolution, E2E CRC, cantools agreement."""

from __future__ import annotations

import dataclasses
import json
import os

import cantools
import pytest
from cantools.autosar.end_to_end import compute_profile2_crc
from gesture_teleop.protocol.authority import Mac
from gesture_teleop.protocol.can_codec import (
    DBC_PATH,
    CanCodec,
    CanReceiver,
    CycleReceiver,
    auth_specs,
    encode_cycle,
)
from gesture_teleop.protocol.crc import crc8h2f_profile2
from gesture_teleop.protocol.errors import (
    BadCrc,
    BadMac,
    Malformed,
    OutOfRange,
    RejectedMessage,
    StaleCounter,
    UnknownType,
)
from gesture_teleop.protocol.messages import (
    ALL_MESSAGE_TYPES,
    BaseVelocity,
    EStop,
    Gripper,
    RejectCounters,
    RobotState,
    WatchdogState,
)
from gesture_teleop.protocol.validation import check_message
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.unit.protocol.samples import (
    GOLDEN_CAN,
    GOLDEN_CAN_SESSION,
    GOLDEN_KEY,
    GOLDEN_NONCE,
    GOLDEN_STAMP_US,
    STRATEGIES,
    encode_goldens,
    golden_messages,
    signed_goldens,
)

CODEC = CanCodec()
DB = cantools.database.load_file(str(DBC_PATH))


def _resolution(msg_type: type) -> float:
    """Largest signal scale of each frame set (the tolerance of a round trip)."""
    return max(s.scale for spec in CODEC.frames[msg_type] for s in spec.db_message.signals)


def _close(a, b, tol: float) -> bool:
    if isinstance(a, float | int) and not isinstance(a, bool):
        return abs(a - b) <= tol / 2 + 1e-9
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_close(x, y, tol) for x, y in zip(a, b, strict=True))
    if isinstance(a, RejectCounters):
        return a == b
    return a == b


def test_golden_frames_are_byte_exact() -> None:
    committed = json.loads(GOLDEN_CAN.read_text())
    _, can_now = encode_goldens()
    assert can_now == committed
    for name, msg in golden_messages().items():
        frames = [(int(fid, 16), bytes.fromhex(data)) for fid, data in committed[name]]
        decoded = CODEC.decode(frames, now_us=GOLDEN_STAMP_US)
        assert decoded.seq == msg.seq % 16 and decoded.stamp_us == msg.stamp_us
        for field in dataclasses.fields(msg):
            if field.name != "seq":
                assert _close(getattr(msg, field.name), getattr(decoded, field.name), 1e-3)


@pytest.mark.parametrize("msg_type", ALL_MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_round_trip_within_resolution(msg_type: type) -> None:
    tol = _resolution(msg_type)

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(STRATEGIES[msg_type])
    def check(msg) -> None:
        decoded = CODEC.decode(CODEC.encode(msg), now_us=msg.stamp_us)
        assert decoded.seq == msg.seq % 16
        assert decoded.stamp_us == msg.stamp_us // 1000 * 1000  # ms on the wire
        for field in dataclasses.fields(msg):
            if field.name not in ("seq", "stamp_us"):
                a, b = getattr(msg, field.name), getattr(decoded, field.name)
                assert _close(a, b, tol), (field.name, a, b)

    check()


@pytest.mark.parametrize("msg_type", ALL_MESSAGE_TYPES, ids=lambda t: t.__name__)
def test_plain_cantools_decodes_our_frames(msg_type: type) -> None:
    """Independent of our codec: cantools with the DBC reads the same values back."""
    msg = golden_messages()[
        {
            "BaseVelocity": "base_velocity",
            "ArmTarget": "arm_target",
            "Gripper": "gripper",
            "HandJoints": "hand_joints",
            "ModeState": "mode_state",
            "EStop": "estop",
            "Heartbeat": "heartbeat",
            "RobotState": "robot_state",
        }[msg_type.__name__]
    ]
    db = cantools.database.load_file(str(DBC_PATH))
    frames = CODEC.encode(msg)
    values = {}
    for frame_id, data in frames:
        decoded = db.decode_message(frame_id, data, decode_choices=False)
        assert decoded["Counter"] == msg.seq % 16
        assert db.get_message_by_frame_id(frame_id).encode(decoded) == data  # same bytes
        name = db.get_message_by_frame_id(frame_id).name
        values.update({f"{name}.{k}": v for k, v in decoded.items()})
    first = db.get_message_by_frame_id(frames[0][0]).name
    assert values[f"{first}.Stamp"] == (msg.stamp_us // 1000) % 65536
    if msg_type is BaseVelocity:
        assert values["BASE_VELOCITY.V"] == pytest.approx(0.75)
        assert values["BASE_VELOCITY.Omega"] == pytest.approx(-1.25)
    if msg_type.__name__ == "ArmTarget":
        joints = [values[f"ARM_TARGET_{(i + 2) // 3}.Joint{i}"] for i in range(7)]
        assert joints == pytest.approx(msg.joint_positions, abs=1e-4)
        assert values["ARM_TARGET_3.EeX"] == pytest.approx(0.45)
    if msg_type.__name__ == "RobotState":
        assert values["ROBOT_STATE_1.BaseX"] == pytest.approx(1.234)
        assert values["ROBOT_STATE_8.RejWrongType"] == 3
    if msg_type.__name__ == "Heartbeat":  # the robot as the daemon sees it
        assert values["HEARTBEAT_3.RobotEStop"] == 1 and values["HEARTBEAT_3.HoldsLease"] == 1
        assert values["HEARTBEAT_3.LeaseHolder"] == GOLDEN_CAN_SESSION
        assert values["HEARTBEAT_3.RobotWatchdog"] == 1  # TRIPPED
        assert values["HEARTBEAT_3.RobotAge"] == pytest.approx(0.25)
        assert values["HEARTBEAT_4.RobotRejBadCrc"] == 8
        assert values["HEARTBEAT_6.RobotRejAwaitingZero"] == 1


def test_crc_matches_cantools_profile2() -> None:
    for _ in range(500):
        data, data_id = os.urandom(8), os.urandom(1)[0]
        assert crc8h2f_profile2(data, data_id) == compute_profile2_crc(data, data_id)
    msg = golden_messages()["arm_target"]
    stamp = (msg.stamp_us // 1000) % 65536
    for frame_id, data in CODEC.encode(msg):
        spec = CODEC.by_id[frame_id]
        data_id = spec.data_id if spec.index == 0 else spec.data_id ^ (stamp & 0xFF) ^ (stamp >> 8)
        assert data[0] == compute_profile2_crc(data, data_id)


def _base_frame(seq: int = 1, stamp_us: int = GOLDEN_STAMP_US) -> tuple[int, bytes]:
    ((frame_id, data),) = CODEC.encode(BaseVelocity(v=0.5, seq=seq, stamp_us=stamp_us))
    return frame_id, data


def test_bad_crc_wrong_length_and_unknown_id_are_rejected() -> None:
    frame_id, data = _base_frame()
    for bit in range(8, 64):  # every single-bit error outside the CRC byte is caught
        corrupted = bytearray(data)
        corrupted[bit // 8] ^= 1 << (bit % 8)
        with pytest.raises(BadCrc):
            CODEC.decode_frame(frame_id, bytes(corrupted))
    with pytest.raises(BadCrc):  # right bytes, but under another frame's data id
        CODEC.decode_frame(CODEC.frame_ids(Gripper)[0], data)
    with pytest.raises(Malformed):
        CODEC.decode_frame(frame_id, data[:7])
    with pytest.raises(Malformed):
        CODEC.decode_frame(frame_id, data + b"\x00")
    with pytest.raises(UnknownType):
        CODEC.decode_frame(0x7FF, data)


def test_out_of_range_raw_value_is_rejected() -> None:
    frame_id, data = _base_frame()
    message = DB.get_message_by_frame_id(frame_id)
    values = message.decode(data, decode_choices=False)
    values["V"] = 20.0  # raw 20000 fits the 16 bits but is outside [-5, 5] m/s
    forged = bytearray(message.encode(values, strict=False))
    forged[0] = compute_profile2_crc(forged, CODEC.by_id[frame_id].data_id)
    with pytest.raises(OutOfRange):
        CODEC.decode_frame(frame_id, bytes(forged))


def test_receiver_completes_only_whole_frame_sets() -> None:
    receiver = CanReceiver(CODEC)
    msg = golden_messages()["arm_target"]
    frames = CODEC.encode(msg)
    assert [receiver.feed(f, d) for f, d in frames[:3]] == [None] * 3
    # the set is broken by a part from another message: nothing is completed
    next_frames = CODEC.encode(
        dataclasses.replace(msg, seq=msg.seq + 1, stamp_us=msg.stamp_us + 1000)
    )
    with pytest.raises(StaleCounter):
        receiver.feed(*next_frames[3])
    # a fresh, complete set goes through; it is applied only when committed
    out = [receiver.feed(f, d) for f, d in next_frames]
    assert out[:3] == [None] * 3 and out[3] is not None
    assert out[3].frames == next_frames
    committed = receiver.commit(out[3], session=7)
    assert committed.joint_positions == pytest.approx(msg.joint_positions, abs=1e-4)
    with pytest.raises(StaleCounter):  # a part out of order
        receiver.feed(*frames[2])
    again = [receiver.feed(f, d) for f, d in next_frames][-1]
    with pytest.raises(StaleCounter):  # the same sender repeating its counter
        receiver.commit(again, session=7)
    receiver.commit(again, session=8)  # another sender has its own counter


def test_a_frame_cannot_join_another_message_with_the_same_counter() -> None:
    """Later frames are bound to their set's stamp: an old frame with a matching counter
    (a replay 16 messages later) fails the CRC instead of mixing into the new message."""
    receiver = CanReceiver(CODEC)
    old = golden_messages()["arm_target"]
    new = dataclasses.replace(old, seq=old.seq + 16, stamp_us=old.stamp_us + 16 * 33_000)
    old_frames, new_frames = CODEC.encode(old), CODEC.encode(new)
    assert receiver.feed(*new_frames[0]) is None
    assert old_frames[1][1][1] & 0xF == new_frames[1][1][1] & 0xF  # same counter
    with pytest.raises(BadCrc):
        receiver.feed(*old_frames[1])
    out = [receiver.feed(f, d) for f, d in new_frames[1:]]
    msg = receiver.commit(out[-1])
    assert msg.joint_positions == pytest.approx(new.joint_positions, abs=1e-4)


def test_authenticator_layout_matches_cantools() -> None:
    specs = auth_specs(CODEC)
    for role, spec in specs.items():
        data = spec.encode(counter=21, nonce_idx=6, session=0xBEEF, n_frames=11, tag=0xABCDEF1)
        decoded = DB.get_message_by_frame_id(spec.frame_id).decode(data)
        assert (decoded["Counter"], decoded["CounterHigh"]) == (21 & 0xF, 1)
        assert (decoded["NonceIdx"], decoded["Session"]) == (6, 0xBEEF)
        assert (decoded["NFrames"], decoded["Mac"]) == (11, 0xABCDEF1), role
        assert data[0] == compute_profile2_crc(data, spec.data_id)
        fields = spec.decode(data)
        assert (fields.counter, fields.nonce_idx, fields.session) == (21, 6, 0xBEEF)
        assert (fields.n_frames, fields.tag) == (11, 0xABCDEF1)
    assert specs["daemon"].frame_id > max(
        CODEC.by_id[i].frame_id
        for i in CODEC.by_id
        if CODEC.by_id[i].db_message.senders == ["DAEMON"]
    )
    robot_ids = [i for i in CODEC.by_id if CODEC.by_id[i].msg_type is RobotState]
    assert specs["robot"].frame_id > max(robot_ids)  # sent after the frames it covers


def _cycle(msgs, *, mac=None, session=0x1234, nonce=0, counter=0, role="daemon"):
    return encode_cycle(
        CODEC,
        msgs,
        mac=mac or Mac(),
        session=session,
        nonce=nonce,
        counter=counter,
        auth=auth_specs(CODEC)[role],
    )


def test_a_cycle_is_applied_only_once_its_authenticator_verifies() -> None:
    key = bytes(range(32))
    rx = CycleReceiver(CODEC, Mac(key), nonces=lambda: [0x1234567A])
    msgs = [BaseVelocity(v=0.5, seq=1, stamp_us=GOLDEN_STAMP_US), golden_messages()["arm_target"]]
    frames = _cycle(msgs, mac=Mac(key), nonce=0x1234567A)
    assert len(frames) == 1 + 4 + 1
    results = [rx.feed(f, d) for f, d in frames]
    assert all(not r.messages for r in results[:-1])  # nothing before the authenticator
    applied = results[-1].messages
    assert [type(m) for m, _ in applied] == [BaseVelocity, type(msgs[1])]
    origin = applied[0][1]
    assert (origin.session, origin.nonce, origin.authentic) == (0x1234, 0x1234567A, True)
    # the same cycle again (a replay inside the nonce window): refused as a used cycle
    for f, d in frames[:-1]:
        assert not rx.feed(f, d).messages
    with pytest.raises(StaleCounter):
        rx.feed(*frames[-1])


def test_forged_cycles_with_a_valid_crc_are_refused() -> None:
    key = bytes(range(32))
    nonce = 0x0BADF00D
    rx = CycleReceiver(CODEC, Mac(key), nonces=lambda: [nonce])
    forged = [BaseVelocity(v=0.8, seq=1, stamp_us=GOLDEN_STAMP_US)]
    for frames in (
        _cycle(forged, nonce=nonce),  # no key (the empty-key MAC)
        _cycle(forged, mac=Mac(bytes(range(1, 33))), nonce=nonce),  # another key
        _cycle(forged, mac=Mac(key), nonce=0x1111111D),  # an old nonce, same low 3 bits
    ):
        assert not rx.feed(*frames[0]).messages
        with pytest.raises(BadMac):
            rx.feed(*frames[1])
    # data frames with no authenticator at all are never applied, and dropped (counted)
    # once a verified cycle passes them
    assert not rx.feed(
        *CODEC.encode(BaseVelocity(v=0.9, seq=2, stamp_us=GOLDEN_STAMP_US))[0]
    ).messages
    good = _cycle([BaseVelocity(v=0.1, seq=3, stamp_us=GOLDEN_STAMP_US)], mac=Mac(key), nonce=nonce)
    rx.feed(*good[0])
    result = rx.feed(*good[1])
    assert [m.v for m, _ in result.messages] == [0.1] and result.dropped >= 1


def test_an_estop_engage_is_released_at_once_when_early_stop() -> None:
    rx = CycleReceiver(CODEC, Mac(bytes(range(1, 33))), early_stop=True)
    frames = CODEC.encode(EStop(engaged=True, seq=1, stamp_us=GOLDEN_STAMP_US))
    ((msg, origin),) = rx.feed(*frames[0]).messages
    assert msg.engaged and not origin.authentic  # anyone may stop the robot
    assert not rx.feed(
        *CODEC.encode(EStop(engaged=False, seq=2, stamp_us=GOLDEN_STAMP_US))[0]
    ).messages


def test_signed_golden_cycles_verify_with_the_key_only() -> None:
    committed = json.loads(GOLDEN_CAN.read_text())
    for name, msg in signed_goldens().items():
        frames = [(int(fid, 16), bytes.fromhex(data)) for fid, data in committed[f"signed_{name}"]]
        for key, verifies in ((GOLDEN_KEY, True), (None, False)):
            rx = CycleReceiver(CODEC, Mac(key), nonces=lambda: [GOLDEN_NONCE])
            for frame in frames[:-1]:
                assert not rx.feed(*frame).messages
            if not verifies:
                with pytest.raises(BadMac):
                    rx.feed(*frames[-1])
                continue
            ((decoded, origin),) = rx.feed(*frames[-1]).messages
            assert type(decoded) is type(msg) and origin.nonce == GOLDEN_NONCE
            assert origin.session == GOLDEN_CAN_SESSION


def test_the_heartbeats_robot_fields_go_through_an_authenticated_cycle() -> None:
    """The 7 heartbeat frames ride one cycle: CRC, set binding, MAC and E2E counter as any
    other message; a counter beyond 16 bits saturates, the rest arrive as sent."""
    key = bytes(range(32))
    beat = dataclasses.replace(
        golden_messages()["heartbeat"],
        robot_rejected=RejectCounters(bad_mac=70_000, not_holder=9),
    )
    frames = _cycle([beat], mac=Mac(key), nonce=GOLDEN_NONCE)
    assert len(frames) == 7 + 1
    rx = CycleReceiver(CODEC, Mac(key), nonces=lambda: [GOLDEN_NONCE])
    results = [rx.feed(f, d) for f, d in frames]
    assert all(not r.messages for r in results[:-1])
    ((got, origin),) = results[-1].messages
    assert origin.authentic
    assert got.robot_heard and got.robot_estop and got.holds_lease and got.task_success
    assert got.lease_holder == GOLDEN_CAN_SESSION and got.robot_age_s == pytest.approx(0.25)
    assert got.robot_watchdog == beat.robot_watchdog
    assert got.robot_rejected == RejectCounters(bad_mac=65535, not_holder=9)
    # the next heartbeat with its robot frame forged (e-stop off) under a good CRC: the
    # set completes, but the authenticator does not verify, so nothing is applied
    later = dataclasses.replace(beat, seq=beat.seq + 1)
    again = _cycle([later], mac=Mac(key), nonce=GOLDEN_NONCE, counter=1)
    again[3] = (again[3][0], _recrc(again, 3, again[3][1][1] & ~0x20, 1))
    assert not CODEC.decode(again[:-1], now_us=later.stamp_us).robot_estop
    assert all(not rx.feed(f, d).messages for f, d in again[:-1])
    with pytest.raises(BadMac):
        rx.feed(*again[-1])


def _recrc(frames: list[tuple[int, bytes]], index: int, value: int, at: int) -> bytes:
    """Frame `index` of a set with byte `at` set to `value` and a CRC that matches."""
    data = bytearray(frames[index][1])
    data[at] = value & 0xFF
    stamp = int(CODEC.by_id[frames[0][0]].decode(frames[0][1])["Stamp"])
    data[0] = crc8h2f_profile2(data, CODEC.by_id[frames[index][0]].set_data_id(stamp))
    return bytes(data)


@settings(max_examples=150, deadline=None)
@given(st.sampled_from((3, 4, 5, 6)), st.binary(min_size=7, max_size=7))
def test_fuzzed_robot_frames_of_the_heartbeat_decode_in_range_or_are_refused(
    index: int, payload: bytes
) -> None:
    """Random bits in a robot frame of the heartbeat (with a CRC that matches): either a
    message whose every field is within its stated range, or a RejectedMessage."""
    beat = golden_messages()["heartbeat"]
    frames = CODEC.encode(beat)
    for at, value in enumerate(payload, start=1):
        if at == 1:  # keep the counter (bits 8..11), fuzz bits 12..15
            value = (frames[index][1][1] & 0x0F) | (value & 0xF0)
        frames[index] = (frames[index][0], _recrc(frames, index, value, at))
    try:
        got = CODEC.decode(frames, now_us=beat.stamp_us)
    except RejectedMessage:
        return
    check_message(got)  # raises if a decoded field left its range
    assert got.robot_watchdog in WatchdogState and 0 <= got.robot_age_s <= 600


def test_an_out_of_range_robot_watchdog_or_age_is_refused() -> None:
    beat = golden_messages()["heartbeat"]
    frames = CODEC.encode(beat)
    frame_id, data = frames[3]
    message = DB.get_message_by_frame_id(frame_id)
    stamp = CODEC.by_id[frames[0][0]].decode(frames[0][1])["Stamp"]
    for signal, raw in (("RobotWatchdog", 3), ("RobotAge", 650.0)):
        values = message.decode(data, decode_choices=False)
        values[signal] = raw
        forged = bytearray(message.encode(values, strict=False))
        forged[0] = crc8h2f_profile2(forged, CODEC.by_id[frame_id].set_data_id(int(stamp)))
        with pytest.raises(OutOfRange):
            CODEC.decode([*frames[:3], (frame_id, bytes(forged)), *frames[4:]])


def test_a_replayed_first_frame_inside_a_set_does_not_break_it() -> None:
    """A replayed HEARTBEAT_0 (another counter and stamp) arriving in the middle of a
    real heartbeat starts a set of its own: the real one still completes, the replay never."""
    receiver = CanReceiver(CODEC)
    old = golden_messages()["heartbeat"]
    new = dataclasses.replace(old, seq=old.seq + 5, stamp_us=old.stamp_us + 500_000)
    old_frames, new_frames = CODEC.encode(old), CODEC.encode(new)
    out = [receiver.feed(*frame) for frame in new_frames[:3]]
    assert receiver.feed(*old_frames[0]) is None  # the replay, mid-set
    out += [receiver.feed(*frame) for frame in new_frames[3:]]
    assert out[:-1] == [None] * 6 and out[-1] is not None and out[-1].frames == new_frames
    assert receiver.commit(out[-1]).robot_estop
    with pytest.raises(StaleCounter):  # the replayed set cannot be completed from the new one
        receiver.feed(*new_frames[1])

"""LCM encoding of the semantic messages, through the lcm-gen bindings in lcmtypes/.

`LcmCodec.encode(msg, nonce=..., channel=...)` validates, signs and returns the LCM bytes
(8-byte fingerprint + big-endian payload; the header carries session, seq, stamp, valid,
the echoed nonce and a 16-byte MAC, see authority.Mac.lcm). `LcmCodec.unpack(data)`
returns an `LcmFrame` (message, session, nonce, tag) or raises a `RejectedMessage`: wrong
fingerprint -> UnknownType, wrong size -> Malformed, NaN/inf/out of range -> OutOfRange.
`verify(frame, channel)` checks the MAC. Freshness and authority are the receiver's job
(`freshness.SessionFreshness`, `authority`).
"""

from __future__ import annotations

import hmac
import secrets
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from gesture_teleop.protocol import lcmtypes as lt
from gesture_teleop.protocol.authority import LCM_MAC_BYTES, Mac
from gesture_teleop.protocol.channels import channel_name
from gesture_teleop.protocol.errors import Malformed, UnknownType
from gesture_teleop.protocol.messages import (
    REJECT_FIELDS,
    ArmMode,
    ArmTarget,
    BaseVelocity,
    DaemonState,
    EStop,
    EStopReason,
    Gripper,
    GripperAction,
    HandJoints,
    Heartbeat,
    LinkStatus,
    Message,
    ModelVariant,
    ModeState,
    ProfileId,
    RejectCounters,
    RobotState,
    TeleopMode,
    WatchdogState,
)
from gesture_teleop.protocol.validation import check_message, check_nonce, enum_member

FINGERPRINT_SIZE = 8
MAC_OFFSET = FINGERPRINT_SIZE + 8 + 8 + 8 + 1 + 8  # fingerprint, session, seq, stamp, valid, nonce
PAYLOAD_OFFSET = MAC_OFFSET + LCM_MAC_BYTES
ZERO_MAC = bytes(LCM_MAC_BYTES)


def new_session_id() -> int:
    """A random, non-zero, positive int64: one per sender run."""
    return secrets.randbits(62) + 1


def _header(msg: Message, session: int, nonce: int) -> lt.header_t:
    header = lt.header_t()
    header.session = session
    header.seq = msg.seq
    header.stamp_us = msg.stamp_us
    header.valid = msg.valid
    header.nonce = nonce
    header.mac = ZERO_MAC
    return header


def _head(wire: Any) -> dict[str, Any]:
    h = wire.header
    return {"valid": h.valid, "seq": h.seq, "stamp_us": h.stamp_us}


# --- semantic -> LCM ---------------------------------------------------------


def _enc_base_velocity(m: BaseVelocity, w: lt.base_velocity_t) -> None:
    w.v, w.omega = m.v, m.omega


def _enc_arm_target(m: ArmTarget, w: lt.arm_target_t) -> None:
    w.mode, w.joint_mask = int(m.mode), m.joint_mask
    w.joint_positions, w.ee_position = m.joint_positions, m.ee_position


def _enc_gripper(m: Gripper, w: lt.gripper_t) -> None:
    w.action, w.opening = int(m.action), m.opening


def _enc_hand_joints(m: HandJoints, w: lt.hand_joints_t) -> None:
    w.n_channels, w.positions = m.n_channels, m.positions


def _enc_mode_state(m: ModeState, w: lt.mode_state_t) -> None:
    w.profile, w.mode = int(m.profile), int(m.mode)
    w.subsystems, w.selected = m.subsystems, m.selected
    w.hover_button, w.dwell_progress = m.hover_button, m.dwell_progress


def _enc_estop(m: EStop, w: lt.estop_t) -> None:
    w.engaged, w.reason = m.engaged, int(m.reason)


def _enc_heartbeat(m: Heartbeat, w: lt.heartbeat_t) -> None:
    w.state, w.profile, w.mode = int(m.state), int(m.profile), int(m.mode)
    w.fps, w.latency_ms, w.track_ms = m.fps, m.latency_ms, m.track_ms
    w.classify_ms, w.policy_ms = m.classify_ms, m.policy_ms
    w.hands_tracked, w.camera_ok = m.hands_tracked, m.camera_ok
    w.dropped_frames, w.errors = m.dropped_frames, m.errors
    w.link, w.keyed, w.model_variant = int(m.link), m.keyed, int(m.model_variant)
    w.robot_heard, w.robot_age_s = m.robot_heard, m.robot_age_s
    w.robot_watchdog, w.robot_estop = int(m.robot_watchdog), m.robot_estop
    w.lease_holder, w.holds_lease = m.lease_holder, m.holds_lease
    w.task_success = m.task_success
    _enc_rejected(m.robot_rejected, w.robot_rejected)


def _enc_rejected(m: RejectCounters, w: lt.reject_counters_t) -> None:
    for name in REJECT_FIELDS:
        setattr(w, name, getattr(m, name))


def _enc_robot_state(m: RobotState, w: lt.robot_state_t) -> None:
    w.base_x, w.base_y, w.base_yaw = m.base_x, m.base_y, m.base_yaw
    w.base_v, w.base_omega = m.base_v, m.base_omega
    w.n_joints, w.joint_positions = m.n_joints, m.joint_positions
    w.gripper_opening, w.hand_positions = m.gripper_opening, m.hand_positions
    w.watchdog, w.estop_engaged = int(m.watchdog), m.estop_engaged
    w.ik_clamped, w.task_success = m.ik_clamped, m.task_success
    _enc_rejected(m.rejected, w.rejected)
    w.nonce, w.lease_holder = m.nonce, m.lease_holder
    w.awaiting_zero, w.keyed = m.awaiting_zero, m.keyed


# --- LCM -> semantic ---------------------------------------------------------


def _dec_base_velocity(w: lt.base_velocity_t) -> BaseVelocity:
    return BaseVelocity(v=w.v, omega=w.omega, **_head(w))


def _dec_arm_target(w: lt.arm_target_t) -> ArmTarget:
    return ArmTarget(
        mode=enum_member(ArmMode, w.mode),
        joint_mask=w.joint_mask,
        joint_positions=tuple(w.joint_positions),
        ee_position=tuple(w.ee_position),
        **_head(w),
    )


def _dec_gripper(w: lt.gripper_t) -> Gripper:
    return Gripper(action=enum_member(GripperAction, w.action), opening=w.opening, **_head(w))


def _dec_hand_joints(w: lt.hand_joints_t) -> HandJoints:
    return HandJoints(n_channels=w.n_channels, positions=tuple(w.positions), **_head(w))


def _dec_mode_state(w: lt.mode_state_t) -> ModeState:
    return ModeState(
        profile=enum_member(ProfileId, w.profile),
        mode=enum_member(TeleopMode, w.mode),
        subsystems=w.subsystems,
        selected=w.selected,
        hover_button=w.hover_button,
        dwell_progress=w.dwell_progress,
        **_head(w),
    )


def _dec_estop(w: lt.estop_t) -> EStop:
    return EStop(engaged=w.engaged, reason=enum_member(EStopReason, w.reason), **_head(w))


def _dec_heartbeat(w: lt.heartbeat_t) -> Heartbeat:
    return Heartbeat(
        state=enum_member(DaemonState, w.state),
        profile=enum_member(ProfileId, w.profile),
        mode=enum_member(TeleopMode, w.mode),
        fps=w.fps,
        latency_ms=w.latency_ms,
        track_ms=w.track_ms,
        classify_ms=w.classify_ms,
        policy_ms=w.policy_ms,
        hands_tracked=w.hands_tracked,
        camera_ok=w.camera_ok,
        dropped_frames=w.dropped_frames,
        errors=w.errors,
        link=enum_member(LinkStatus, w.link),
        keyed=w.keyed,
        model_variant=enum_member(ModelVariant, w.model_variant),
        robot_heard=w.robot_heard,
        robot_age_s=w.robot_age_s,
        robot_watchdog=enum_member(WatchdogState, w.robot_watchdog),
        robot_estop=w.robot_estop,
        lease_holder=w.lease_holder,
        holds_lease=w.holds_lease,
        task_success=w.task_success,
        robot_rejected=_dec_rejected(w.robot_rejected),
        **_head(w),
    )


def _dec_rejected(w: lt.reject_counters_t) -> RejectCounters:
    return RejectCounters(**{name: getattr(w, name) for name in REJECT_FIELDS})


def _dec_robot_state(w: lt.robot_state_t) -> RobotState:
    return RobotState(
        base_x=w.base_x,
        base_y=w.base_y,
        base_yaw=w.base_yaw,
        base_v=w.base_v,
        base_omega=w.base_omega,
        n_joints=w.n_joints,
        joint_positions=tuple(w.joint_positions),
        gripper_opening=w.gripper_opening,
        hand_positions=tuple(w.hand_positions),
        watchdog=enum_member(WatchdogState, w.watchdog),
        estop_engaged=w.estop_engaged,
        ik_clamped=w.ik_clamped,
        task_success=w.task_success,
        rejected=_dec_rejected(w.rejected),
        nonce=w.nonce,
        lease_holder=w.lease_holder,
        awaiting_zero=w.awaiting_zero,
        keyed=w.keyed,
        **_head(w),
    )


class _Binding:
    __slots__ = ("decode", "encode", "fingerprint", "msg_type", "size", "wire_type")

    def __init__(
        self,
        msg_type: type,
        wire_type: Any,  # the lcm-gen class (protocol/lcmtypes)
        encode: Callable[[Any, Any], None],
        decode: Callable[[Any], Message],
    ) -> None:
        self.msg_type = msg_type
        self.wire_type = wire_type
        self.encode = encode
        self.decode = decode
        self.fingerprint = wire_type._get_packed_fingerprint()
        sample = wire_type()
        sample.header.mac = ZERO_MAC
        self.size = len(sample.encode())  # every type is fixed-size


BINDINGS: dict[type, _Binding] = {
    b.msg_type: b
    for b in (
        _Binding(BaseVelocity, lt.base_velocity_t, _enc_base_velocity, _dec_base_velocity),
        _Binding(ArmTarget, lt.arm_target_t, _enc_arm_target, _dec_arm_target),
        _Binding(Gripper, lt.gripper_t, _enc_gripper, _dec_gripper),
        _Binding(HandJoints, lt.hand_joints_t, _enc_hand_joints, _dec_hand_joints),
        _Binding(ModeState, lt.mode_state_t, _enc_mode_state, _dec_mode_state),
        _Binding(EStop, lt.estop_t, _enc_estop, _dec_estop),
        _Binding(Heartbeat, lt.heartbeat_t, _enc_heartbeat, _dec_heartbeat),
        _Binding(RobotState, lt.robot_state_t, _enc_robot_state, _dec_robot_state),
    )
}
BY_FINGERPRINT: dict[bytes, _Binding] = {b.fingerprint: b for b in BINDINGS.values()}


@dataclass(frozen=True, slots=True)
class LcmFrame:
    """One decoded LCM message with what its header says about its sender."""

    msg: Message
    session: int
    nonce: int
    tag: bytes  # the MAC as received
    data: bytes  # the raw message (for the MAC check)


class LcmCodec:
    """Semantic message <-> LCM bytes. One instance per sender run: it holds the session id
    and the MAC key (`authority.Mac`; none: the empty-key MAC, integrity only)."""

    def __init__(self, session: int | None = None, mac: Mac | None = None) -> None:
        self.session = new_session_id() if session is None else session
        self.mac = mac or Mac()

    def encode(self, msg: Message, *, nonce: int = 0, channel: str | None = None) -> bytes:
        """Validate, encode and sign. `channel` defaults to the type's default channel."""
        data = self.encode_unsigned(msg, nonce=nonce)
        tag = self.mac.lcm(channel or channel_name(type(msg)), data)
        return data[:MAC_OFFSET] + tag + data[PAYLOAD_OFFSET:]

    def encode_unsigned(self, msg: Message, *, nonce: int = 0) -> bytes:
        """Validate and encode with the mac field zeroed (what the MAC is computed over)."""
        binding = BINDINGS.get(type(msg))
        if binding is None:
            raise TypeError(f"not a protocol message: {type(msg).__name__}")
        check_message(msg)
        check_nonce(nonce)
        wire = binding.wire_type()
        wire.header = _header(msg, self.session, nonce)
        binding.encode(msg, wire)
        return bytes(wire.encode())

    @staticmethod
    def unpack(data: bytes, expected_type: type | None = None) -> LcmFrame:
        """Decode one LCM message and its header (the MAC is not checked here)."""
        data = bytes(data)
        if len(data) < FINGERPRINT_SIZE:
            raise Malformed(f"{len(data)} bytes: shorter than an LCM fingerprint")
        binding = BY_FINGERPRINT.get(data[:FINGERPRINT_SIZE])
        if binding is None:
            raise UnknownType(f"unknown LCM fingerprint {data[:8].hex()}")
        if expected_type is not None and binding.msg_type is not expected_type:
            raise UnknownType(
                f"{binding.msg_type.__name__} on the channel of {expected_type.__name__}"
            )
        if len(data) != binding.size:
            raise Malformed(f"{binding.msg_type.__name__}: {len(data)} bytes, not {binding.size}")
        try:
            wire = binding.wire_type.decode(data)
        except (ValueError, struct.error) as error:
            raise Malformed(f"undecodable {binding.msg_type.__name__}: {error}") from None
        msg = binding.decode(wire)
        check_message(msg)
        header = wire.header
        check_nonce(header.nonce)
        return LcmFrame(msg, header.session, header.nonce, header.mac, data)

    @staticmethod
    def decode(data: bytes, expected_type: type | None = None) -> tuple[Message, int]:
        """Decode one LCM message; returns (message, sender session). No MAC check."""
        frame = LcmCodec.unpack(data, expected_type)
        return frame.msg, frame.session

    def verify(self, frame: LcmFrame, channel: str) -> bool:
        """Does the frame's MAC verify with this codec's key, on this channel?"""
        data = frame.data
        tag = self.mac.lcm_spliced(channel, data[:MAC_OFFSET], data[PAYLOAD_OFFSET:])
        return hmac.compare_digest(tag, frame.tag)

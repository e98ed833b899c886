"""CAN encoding of the semantic messages, driven by teleop.dbc through cantools.

Every frame is a classic 8-byte frame laid out by the DBC: byte 0 `Crc`
(AUTOSAR E2E profile 2: CRC-8H2F over bytes 1..7 plus the frame's `E2EDataId`),
bits 8..11 `Counter` (seq mod 16). The first frame of each message also carries
`Valid` and `Stamp` (ms mod 65536). Messages wider than one frame are sent as a
set of frames (e.g. ARM_TARGET_0..3) that share one counter; `CanReceiver`
completes a set only when all of its frames arrived, in order, with that counter.

Protocol version 2 authenticates cycles, not frames (SecOC style; docs/PROTOCOL.md): a
sender sends a cycle's frames and then one authenticator frame (DAEMON_AUTH or
ROBOT_AUTH) carrying its 16-bit session, the low 3 bits of the robot nonce it echoes, a
5-bit cycle counter (used once per nonce), the number of frames covered and a 28-bit
truncated HMAC-SHA256 over all of them (`encode_cycle`). `CycleReceiver` applies nothing
before that frame verified.

`CanCodec.encode(msg)` -> [(frame id, 8 bytes)]; `CycleReceiver.feed(id, data)` ->
`Received` (messages with their `Origin`), raising a `RejectedMessage` for anything refused.
"""

from __future__ import annotations

import secrets
import time
from collections import OrderedDict, deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import cantools
from cantools.database.can import Database as DbcDatabase
from cantools.database.can import Message as DbcMessage
from cantools.database.can import Signal as DbcSignal
from cantools.database.utils import create_encode_decode_formats
from gesture_teleop.protocol.authority import (
    CYCLES_PER_NONCE,
    NONCE_INDEX_MASK,
    UNAUTHENTICATED,
    Mac,
    Origin,
    UsedCycles,
    stops_the_robot,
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
from gesture_teleop.protocol.freshness import COUNTER_MODULUS, E2EReceiver
from gesture_teleop.protocol.messages import (
    MAX_HAND_CHANNELS,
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
from gesture_teleop.protocol.validation import ROBOT_AGE_S, check_message, enum_member

DBC_PATH = Path(__file__).resolve().with_name("teleop.dbc")
FRAME_LENGTH = 8
SEQ_MODULUS = 2**32
STAMP_MODULUS = 2**16  # CAN stamps: milliseconds mod 65536, for latency only
STAMP_REFERENCE_LEAD_MS = 1000  # sender clocks may run up to 1 s ahead of the receiver's

Signals = dict[str, float]

# Frames of each message type, in send order (names in teleop.dbc).
FRAME_NAMES: dict[type, tuple[str, ...]] = {
    EStop: ("ESTOP",),
    BaseVelocity: ("BASE_VELOCITY",),
    ArmTarget: ("ARM_TARGET_0", "ARM_TARGET_1", "ARM_TARGET_2", "ARM_TARGET_3"),
    Gripper: ("GRIPPER",),
    HandJoints: ("HAND_JOINTS_0", "HAND_JOINTS_1", "HAND_JOINTS_2"),
    ModeState: ("MODE_STATE",),
    RobotState: tuple(f"ROBOT_STATE_{i}" for i in range(12)),
    Heartbeat: tuple(f"HEARTBEAT_{i}" for i in range(7)),
}
HAND_SIGNALS = ("Thumb", "Index", "Middle", "Ring", "Little", "WristPitch", "WristYaw")
REJECT_SIGNALS = {
    "bad_crc": "RejBadCrc",
    "stale_counter": "RejStaleCounter",
    "wrong_type": "RejWrongType",
    "malformed": "RejMalformed",
    "out_of_range": "RejOutOfRange",
    "bad_mac": "RejBadMac",
    "not_holder": "RejNotHolder",
    "awaiting_zero": "RejAwaitingZero",
}
# the same counters as the daemon's Heartbeat relays them (HEARTBEAT_4..6)
HEARTBEAT_REJECT_SIGNALS = {name: f"Robot{signal}" for name, signal in REJECT_SIGNALS.items()}


def _saturate(value: int, bits: int) -> int:
    return min(value, (1 << bits) - 1)


# --- semantic -> signals (one dict per frame; Crc/Counter/Valid/Stamp added later) ---


def _enc_estop(m: EStop) -> list[Signals]:
    return [{"Engaged": int(m.engaged), "Reason": int(m.reason)}]


def _enc_base_velocity(m: BaseVelocity) -> list[Signals]:
    return [{"V": m.v, "Omega": m.omega}]


def _enc_arm_target(m: ArmTarget) -> list[Signals]:
    j = m.joint_positions
    x, y, z = m.ee_position
    return [
        {"Mode": int(m.mode), "JointMask": m.joint_mask, "Joint0": j[0]},
        {"Joint1": j[1], "Joint2": j[2], "Joint3": j[3]},
        {"Joint4": j[4], "Joint5": j[5], "Joint6": j[6]},
        {"EeX": x, "EeY": y, "EeZ": z},
    ]


def _enc_gripper(m: Gripper) -> list[Signals]:
    return [{"Action": int(m.action), "Opening": m.opening}]


def _enc_hand_joints(m: HandJoints) -> list[Signals]:
    p = dict(zip(HAND_SIGNALS, m.positions, strict=True))
    return [
        {"NChannels": m.n_channels, "Thumb": p["Thumb"]},
        {k: p[k] for k in ("Index", "Middle", "Ring")},
        {k: p[k] for k in ("Little", "WristPitch", "WristYaw")},
    ]


def _enc_mode_state(m: ModeState) -> list[Signals]:
    return [
        {
            "Profile": int(m.profile),
            "Mode": int(m.mode),
            "Subsystems": m.subsystems,
            "Selected": m.selected,
            "HoverButton": m.hover_button,
            "DwellProgress": m.dwell_progress,
        }
    ]


def _enc_robot_state(m: RobotState) -> list[Signals]:
    j, h = m.joint_positions, m.hand_positions
    rejected = _enc_rejected(m.rejected, REJECT_SIGNALS, (3, 3, 2))  # frames 8, 9 and 11
    return [
        {
            "EStopEngaged": int(m.estop_engaged),
            "IkClamped": int(m.ik_clamped),
            "TaskSuccess": int(m.task_success),
            "Watchdog": int(m.watchdog),
            "NJoints": m.n_joints,
            "GripperOpening": m.gripper_opening,
            "AwaitingZero": int(m.awaiting_zero),
            "Keyed": int(m.keyed),
        },
        {"BaseX": m.base_x, "BaseY": m.base_y},
        {"BaseYaw": m.base_yaw, "BaseV": m.base_v, "BaseOmega": m.base_omega},
        {"Joint0": j[0], "Joint1": j[1], "Joint2": j[2]},
        {"Joint3": j[3], "Joint4": j[4], "Joint5": j[5]},
        {"Joint6": j[6], "Joint7": j[7], "HandWristYaw": h[6]},
        {"HandThumb": h[0], "HandIndex": h[1], "HandMiddle": h[2]},
        {"HandRing": h[3], "HandLittle": h[4], "HandWristPitch": h[5]},
        rejected[0],
        rejected[1],
        {"Nonce": m.nonce, "LeaseHolder": m.lease_holder},
        rejected[2],
    ]


def _enc_heartbeat(m: Heartbeat) -> list[Signals]:
    return [
        {
            "CameraOk": int(m.camera_ok),
            "State": int(m.state),
            "Profile": int(m.profile),
            "Mode": int(m.mode),
            "HandsTracked": m.hands_tracked,
            "Fps": m.fps,
            "Link": int(m.link),
            "ModelVariant": int(m.model_variant),
            "Keyed": int(m.keyed),
        },
        {
            "LatencyMs": m.latency_ms,
            "TrackMs": m.track_ms,
            "ClassifyMs": m.classify_ms,
            "PolicyMs": m.policy_ms,
        },
        {
            "DroppedFrames": _saturate(m.dropped_frames, 24),
            "Errors": _saturate(m.errors, 24),
        },
        {
            "RobotHeard": int(m.robot_heard),
            "RobotEStop": int(m.robot_estop),
            "HoldsLease": int(m.holds_lease),
            "TaskSuccess": int(m.task_success),
            "LeaseHolder": m.lease_holder & 0xFFFF,  # CAN sessions are 16 bits
            "RobotAge": min(m.robot_age_s, ROBOT_AGE_S[1]),
            "RobotWatchdog": int(m.robot_watchdog),
        },
        *_enc_rejected(m.robot_rejected, HEARTBEAT_REJECT_SIGNALS, (3, 3, 2)),
    ]


def _enc_rejected(
    r: RejectCounters, signals: dict[str, str], per_frame: Sequence[int]
) -> list[Signals]:
    """The 8 counters, 16 bits each (saturating), `per_frame` of them to a frame."""
    values: list[tuple[str, float]] = [
        (signals[name], _saturate(getattr(r, name), 16)) for name in REJECT_FIELDS
    ]
    frames: list[Signals] = []
    start = 0
    for n in per_frame:
        frames.append(dict(values[start : start + n]))
        start += n
    return frames


# --- signals -> semantic (header fields passed in) ------------------------------


def _dec_estop(f: Sequence[Signals], valid: bool, seq: int, stamp_us: int) -> EStop:
    (a,) = f
    return EStop(
        engaged=bool(a["Engaged"]),
        reason=enum_member(EStopReason, a["Reason"]),
        valid=valid,
        seq=seq,
        stamp_us=stamp_us,
    )


def _dec_base_velocity(f: Sequence[Signals], valid: bool, seq: int, stamp_us: int) -> BaseVelocity:
    (a,) = f
    return BaseVelocity(
        v=float(a["V"]), omega=float(a["Omega"]), valid=valid, seq=seq, stamp_us=stamp_us
    )


def _dec_arm_target(f: Sequence[Signals], valid: bool, seq: int, stamp_us: int) -> ArmTarget:
    a, b, c, d = f
    joints = (
        *(a["Joint0"], b["Joint1"], b["Joint2"], b["Joint3"]),
        *(c["Joint4"], c["Joint5"], c["Joint6"]),
    )
    return ArmTarget(
        mode=enum_member(ArmMode, a["Mode"]),
        joint_mask=int(a["JointMask"]),
        joint_positions=tuple(float(v) for v in joints),
        ee_position=(float(d["EeX"]), float(d["EeY"]), float(d["EeZ"])),
        valid=valid,
        seq=seq,
        stamp_us=stamp_us,
    )


def _dec_gripper(f: Sequence[Signals], valid: bool, seq: int, stamp_us: int) -> Gripper:
    (a,) = f
    return Gripper(
        action=enum_member(GripperAction, a["Action"]),
        opening=float(a["Opening"]),
        valid=valid,
        seq=seq,
        stamp_us=stamp_us,
    )


def _dec_hand_joints(f: Sequence[Signals], valid: bool, seq: int, stamp_us: int) -> HandJoints:
    merged = {**f[0], **f[1], **f[2]}
    return HandJoints(
        n_channels=int(merged["NChannels"]),
        positions=tuple(float(merged[k]) for k in HAND_SIGNALS),
        valid=valid,
        seq=seq,
        stamp_us=stamp_us,
    )


def _dec_mode_state(f: Sequence[Signals], valid: bool, seq: int, stamp_us: int) -> ModeState:
    (a,) = f
    return ModeState(
        profile=enum_member(ProfileId, a["Profile"]),
        mode=enum_member(TeleopMode, a["Mode"]),
        subsystems=int(a["Subsystems"]),
        selected=int(a["Selected"]),
        hover_button=int(a["HoverButton"]),
        dwell_progress=float(a["DwellProgress"]),
        valid=valid,
        seq=seq,
        stamp_us=stamp_us,
    )


def _dec_robot_state(f: Sequence[Signals], valid: bool, seq: int, stamp_us: int) -> RobotState:
    s: Signals = {}
    for frame in f:
        s.update(frame)
    hand = (
        *("HandThumb", "HandIndex", "HandMiddle", "HandRing", "HandLittle"),
        *("HandWristPitch", "HandWristYaw"),
    )
    return RobotState(
        base_x=float(s["BaseX"]),
        base_y=float(s["BaseY"]),
        base_yaw=float(s["BaseYaw"]),
        base_v=float(s["BaseV"]),
        base_omega=float(s["BaseOmega"]),
        n_joints=int(s["NJoints"]),
        joint_positions=tuple(float(s[f"Joint{i}"]) for i in range(8)),
        gripper_opening=float(s["GripperOpening"]),
        hand_positions=tuple(float(s[k]) for k in hand),
        watchdog=enum_member(WatchdogState, s["Watchdog"]),
        estop_engaged=bool(s["EStopEngaged"]),
        ik_clamped=bool(s["IkClamped"]),
        task_success=bool(s["TaskSuccess"]),
        rejected=RejectCounters(**{k: int(s[v]) for k, v in REJECT_SIGNALS.items()}),
        nonce=int(s["Nonce"]),
        lease_holder=int(s["LeaseHolder"]),
        awaiting_zero=bool(s["AwaitingZero"]),
        keyed=bool(s["Keyed"]),
        valid=valid,
        seq=seq,
        stamp_us=stamp_us,
    )


def _dec_heartbeat(f: Sequence[Signals], valid: bool, seq: int, stamp_us: int) -> Heartbeat:
    a, b, c, d = f[:4]
    rejected: Signals = {**f[4], **f[5], **f[6]}
    return Heartbeat(
        state=enum_member(DaemonState, a["State"]),
        profile=enum_member(ProfileId, a["Profile"]),
        mode=enum_member(TeleopMode, a["Mode"]),
        fps=float(a["Fps"]),
        latency_ms=float(b["LatencyMs"]),
        track_ms=float(b["TrackMs"]),
        classify_ms=float(b["ClassifyMs"]),
        policy_ms=float(b["PolicyMs"]),
        hands_tracked=int(a["HandsTracked"]),
        camera_ok=bool(a["CameraOk"]),
        dropped_frames=int(c["DroppedFrames"]),
        errors=int(c["Errors"]),
        link=enum_member(LinkStatus, a["Link"]),
        keyed=bool(a["Keyed"]),
        model_variant=enum_member(ModelVariant, a["ModelVariant"]),
        robot_heard=bool(d["RobotHeard"]),
        robot_age_s=float(d["RobotAge"]),
        robot_watchdog=enum_member(WatchdogState, d["RobotWatchdog"]),
        robot_estop=bool(d["RobotEStop"]),
        lease_holder=int(d["LeaseHolder"]),
        holds_lease=bool(d["HoldsLease"]),
        task_success=bool(d["TaskSuccess"]),
        robot_rejected=RejectCounters(
            **{k: int(rejected[v]) for k, v in HEARTBEAT_REJECT_SIGNALS.items()}
        ),
        valid=valid,
        seq=seq,
        stamp_us=stamp_us,
    )


# keyed by the message type each one takes (and returns)
ENCODERS: dict[type, Callable[[Any], list[Signals]]] = {
    EStop: _enc_estop,
    BaseVelocity: _enc_base_velocity,
    ArmTarget: _enc_arm_target,
    Gripper: _enc_gripper,
    HandJoints: _enc_hand_joints,
    ModeState: _enc_mode_state,
    RobotState: _enc_robot_state,
    Heartbeat: _enc_heartbeat,
}
DECODERS: dict[type, Callable[..., Message]] = {
    EStop: _dec_estop,
    BaseVelocity: _dec_base_velocity,
    ArmTarget: _dec_arm_target,
    Gripper: _dec_gripper,
    HandJoints: _dec_hand_joints,
    ModeState: _dec_mode_state,
    RobotState: _dec_robot_state,
    Heartbeat: _dec_heartbeat,
}
assert len(HAND_SIGNALS) == MAX_HAND_CHANNELS


def _limits(signal: DbcSignal) -> tuple[float, float]:
    """A signal's physical [min, max] (teleop.dbc gives every signal both)."""
    if signal.minimum is None or signal.maximum is None:
        raise ValueError(f"{signal.name}: teleop.dbc must give every signal a [min, max]")
    return signal.minimum, signal.maximum


def _raw_limits(signal: DbcSignal) -> tuple[int, int]:
    minimum, maximum = _limits(signal)
    return (
        round((minimum - signal.offset) / signal.scale),
        round((maximum - signal.offset) / signal.scale),
    )


def _data_id(db_message: DbcMessage) -> int:
    """The frame's E2E data id, the DBC attribute ``E2EDataId``."""
    if db_message.dbc is None or "E2EDataId" not in db_message.dbc.attributes:
        raise ValueError(f"{db_message.name}: teleop.dbc must give every frame an E2EDataId")
    return int(db_message.dbc.attributes["E2EDataId"].value)


def _bit_limits(signal: DbcSignal) -> tuple[int, int]:
    if signal.is_signed:
        return -(2 ** (signal.length - 1)), 2 ** (signal.length - 1) - 1
    return 0, 2**signal.length - 1


class FrameSpec:
    """One DBC frame, compiled once: everything the hot path needs, no per-call lookups.

    Bit layout and scaling come from cantools: the bitstruct format of the frame that
    `cantools.database.utils.create_encode_decode_formats` compiles (what cantools'
    `Message.encode/decode` run inside; one call per frame instead of cantools' generic
    path, bench/protocol_codec.py) and each signal's scale/offset/min/max.
    tests/unit/protocol/test_can_codec.py and test_cantools_formats.py check byte equality
    with `cantools.database.Message.encode` and `decode`.
    """

    __slots__ = (
        "checked",
        "data_id",
        "db_message",
        "frame_id",
        "index",
        "msg_type",
        "n_frames",
        "name",
        "pack",
        "scaled",
        "scaled_encode",
        "unpack",
        "unscaled_names",
    )

    def __init__(self, db_message: DbcMessage, msg_type: type, index: int) -> None:
        self.db_message = db_message
        self.frame_id: int = db_message.frame_id
        self.name: str = db_message.name
        self.msg_type = msg_type
        self.index = index
        self.n_frames = len(FRAME_NAMES[msg_type])
        self.data_id = _data_id(db_message)
        if any(s.byte_order != "little_endian" for s in db_message.signals):
            raise ValueError(f"{self.name}: teleop.dbc uses Intel (little-endian) signals only")
        if db_message.is_multiplexed():
            raise ValueError(f"{self.name}: teleop.dbc has no multiplexed frames")
        formats = create_encode_decode_formats(db_message.signals, db_message.length)
        self.pack: Callable[[Signals], bytes] = formats.little_endian.pack
        self.unpack: Callable[[bytes], Signals] = formats.little_endian.unpack
        integral = [s for s in db_message.signals if s.scale == 1 and s.offset == 0]
        scaled = [s for s in db_message.signals if not (s.scale == 1 and s.offset == 0)]
        self.unscaled_names = tuple(s.name for s in integral)
        # integer signals whose [min, max] is narrower than their bits: checked on decode
        self.checked = tuple(
            (s.name, *_raw_limits(s)) for s in integral if _raw_limits(s) != _bit_limits(s)
        )
        self.scaled = tuple(
            (s.name, s.scale, s.offset, *_raw_limits(s), *_limits(s)) for s in scaled
        )
        self.scaled_encode = tuple((s.name, s.scale, s.offset) for s in scaled)

    def set_data_id(self, set_stamp: int | None) -> int:
        """E2E data id: `E2EDataId` for a first frame; for the later frames of a set,
        folded with the set's 16-bit Stamp (binds them to that one message)."""
        if not self.index or set_stamp is None:
            return self.data_id
        return self.data_id ^ (set_stamp & 0xFF) ^ (set_stamp >> 8)

    def encode(self, values: Signals) -> bytearray:
        """Physical values -> 8 bytes (same rounding as cantools: round((v - offset) / scale))."""
        raw = {name: values[name] for name in self.unscaled_names}
        for name, scale, offset in self.scaled_encode:
            raw[name] = round((values[name] - offset) / scale)
        return bytearray(self.pack(raw)[::-1])

    def decode(self, data: bytes) -> Signals:
        """8 bytes -> physical values; a raw value outside the DBC's [min, max] -> OutOfRange."""
        values = self.unpack(data[::-1])
        for name, raw_min, raw_max in self.checked:
            if not raw_min <= values[name] <= raw_max:
                raise OutOfRange(
                    f"{self.name}.{name}={values[name]} outside [{raw_min}, {raw_max}]"
                )
        for name, scale, offset, raw_min, raw_max, minimum, maximum in self.scaled:
            r = values[name]
            if not raw_min <= r <= raw_max:
                raise OutOfRange(
                    f"{self.name}.{name}={r * scale + offset} outside [{minimum}, {maximum}]"
                )
            value = r * scale + offset
            values[name] = minimum if value < minimum else maximum if value > maximum else value
        return values


class CanCodec:
    """Semantic message <-> CAN frames. Stateless apart from the compiled DBC."""

    def __init__(self, dbc_path: Path | str = DBC_PATH) -> None:
        self.database = load_database(str(dbc_path))
        self.frames: dict[type, tuple[FrameSpec, ...]] = {}
        self.by_id: dict[int, FrameSpec] = {}
        for msg_type, names in FRAME_NAMES.items():
            specs = tuple(
                FrameSpec(self.database.get_message_by_name(name), msg_type, i)
                for i, name in enumerate(names)
            )
            self.frames[msg_type] = specs
            self.by_id.update((s.frame_id, s) for s in specs)

    def frame_ids(self, msg_type: type) -> tuple[int, ...]:
        return tuple(s.frame_id for s in self.frames[msg_type])

    def encode(self, msg: Message) -> list[tuple[int, bytes]]:
        """Validate and encode; all frames carry counter = seq mod 16."""
        specs = self.frames.get(type(msg))
        if specs is None:
            raise TypeError(f"not a protocol message: {type(msg).__name__}")
        check_message(msg)
        counter = msg.seq % COUNTER_MODULUS
        frames = ENCODERS[type(msg)](msg)
        set_stamp = (msg.stamp_us // 1000) % STAMP_MODULUS
        frames[0].update(Valid=int(msg.valid), Stamp=set_stamp, Crc=0, Counter=counter)
        if len(specs) == 1:  # the common single-frame case
            spec = specs[0]
            data = spec.encode(frames[0])
            data[0] = crc8h2f_profile2(data, spec.data_id)
            return [(spec.frame_id, bytes(data))]
        out = []
        for spec, signals in zip(specs, frames, strict=True):
            signals["Crc"] = 0
            signals["Counter"] = counter
            data = spec.encode(signals)
            data[0] = crc8h2f_profile2(data, spec.set_data_id(set_stamp))
            out.append((spec.frame_id, bytes(data)))
        return out

    def decode_frame(
        self, frame_id: int, data: bytes, set_stamp: int | None = None
    ) -> tuple[FrameSpec, Signals]:
        """Check id, length, CRC and signal ranges of one frame; return its signals.

        Frames after the first of a set need `set_stamp` (the first frame's Stamp):
        it is folded into their E2E data id, so a frame cannot join another set.
        """
        spec = self.by_id.get(frame_id)
        if spec is None:
            raise UnknownType(f"unknown CAN id {frame_id:#x}")
        if len(data) != FRAME_LENGTH:
            raise Malformed(f"{spec.name}: {len(data)} bytes, not {FRAME_LENGTH}")
        if spec.index and set_stamp is None:
            raise StaleCounter(f"{spec.name}: not part of a frame set in progress")
        if crc8h2f_profile2(data, spec.set_data_id(set_stamp)) != data[0]:
            raise BadCrc(f"{spec.name}: CRC mismatch")
        return spec, spec.decode(data)

    def assemble(
        self, msg_type: type, frames: Sequence[Signals], seq: int, stamp_us: int
    ) -> Message:
        # Every field was range-checked against the DBC in decode_frame (the DBC ranges
        # equal validation.py's, see test_dbc.py), so no second check_message here.
        return DECODERS[msg_type](frames, frames[0]["Valid"] == 1, seq, stamp_us)

    def decode(self, frames: Sequence[tuple[int, bytes]], now_us: int | None = None) -> Message:
        """Stateless decode of one complete set of frames (no freshness check).

        seq is the 4-bit counter; stamp_us is rebuilt from the ms stamp against `now_us`.
        """
        first_spec, first = self.decode_frame(*frames[0])
        if first_spec.index != 0:
            raise Malformed(f"{first_spec.name} does not start a frame set")
        if len(frames) == 1 and first_spec.n_frames == 1:  # the common single-frame case
            stamp_us = full_stamp_us(int(first["Stamp"]), now_us)
            return self.assemble(first_spec.msg_type, (first,), int(first["Counter"]), stamp_us)
        decoded = [(first_spec, first)]
        decoded += [self.decode_frame(fid, data, int(first["Stamp"])) for fid, data in frames[1:]]
        msg_type = first_spec.msg_type
        if [s.index for s, _ in decoded] != list(range(len(self.frames[msg_type]))):
            raise Malformed(f"incomplete or misordered frame set for {msg_type.__name__}")
        signals = [sig for _, sig in decoded]
        counters = {int(sig["Counter"]) for sig in signals}
        if len(counters) != 1:
            raise Malformed("frames of one message carry different counters")
        stamp_us = full_stamp_us(int(signals[0]["Stamp"]), now_us)
        return self.assemble(msg_type, signals, counters.pop(), stamp_us)


@cache
def load_database(path: str) -> DbcDatabase:
    database = cantools.database.load_file(path)
    if not isinstance(database, DbcDatabase):
        raise ValueError(f"{path} is not a CAN database")
    return database


def full_stamp_us(stamp_ms16: int, now_us: int | None = None) -> int:
    """The latest time (us) at most 1 s after `now_us` whose ms value mod 65536 is the stamp."""
    now_ms = (time.time_ns() // 1000 if now_us is None else now_us) // 1000
    reference = now_ms + STAMP_REFERENCE_LEAD_MS
    return max(0, (reference - (reference - stamp_ms16) % STAMP_MODULUS) * 1000)


@dataclass(slots=True)
class Completed:
    """A frame set that arrived whole, not yet authenticated."""

    msg_type: type
    signals: list[Signals]
    counter: int
    stamp: int  # the set's 16-bit ms stamp
    frames: list[tuple[int, bytes]]
    now_us: int | None


class _Pending:
    __slots__ = ("counter", "frames", "signals", "stamp")

    def __init__(self) -> None:
        self.signals: list[Signals] = []
        self.frames: list[tuple[int, bytes]] = []
        self.counter = -1
        self.stamp = 0


class _Stream:
    __slots__ = ("e2e", "seq")

    def __init__(self) -> None:
        self.e2e = E2EReceiver()
        self.seq = -1  # unwrapped seq of the last committed message


SESSIONS_KEPT = 64  # senders whose E2E counters are remembered (least recently heard out)


SETS_IN_PROGRESS = 4  # per message type: sets whose first frame arrived, not yet complete


class CanReceiver:
    """Receive side: frame-set reassembly per message type, E2E counters per sender.

    `feed` returns a `Completed` set once its last frame arrived (None while a set is
    incomplete) and raises a RejectedMessage for a refused frame. Nothing is applied yet:
    `commit(completed, session)` (called once the cycle's authenticator verified, so the
    sender is known) checks and advances that sender's E2E counter and returns the
    message; its seq is unwrapped from the 4-bit counter.

    Up to SETS_IN_PROGRESS sets of one type are assembled side by side: a later frame
    joins the set whose counter and next index it has and whose stamp its CRC is bound
    to. So a replayed or foreign first frame that arrives in the middle of a real set
    starts a set of its own instead of breaking the real one (the oldest set in progress
    is given up when a fifth starts).
    """

    def __init__(self, codec: CanCodec | None = None) -> None:
        self.codec = codec or CanCodec()
        self._pending: dict[type, deque[_Pending]] = {}
        self._streams: OrderedDict[tuple[int, type], _Stream] = OrderedDict()

    def feed(self, frame_id: int, data: bytes, now_us: int | None = None) -> Completed | None:
        spec = self.codec.by_id.get(frame_id)
        if spec is None:
            raise UnknownType(f"unknown CAN id {frame_id:#x}")
        msg_type = spec.msg_type
        sets = self._pending.get(msg_type)
        if sets is None:
            sets = self._pending[msg_type] = deque(maxlen=SETS_IN_PROGRESS)
        if spec.index == 0:
            spec, signals = self.codec.decode_frame(frame_id, data)
            pending = _Pending()
            pending.signals = [signals]
            pending.frames = [(frame_id, bytes(data))]
            pending.counter = int(signals["Counter"])
            pending.stamp = int(signals["Stamp"])
            if spec.n_frames > 1:
                sets.append(pending)
        else:
            if len(data) != FRAME_LENGTH:
                raise Malformed(f"{spec.name}: {len(data)} bytes, not {FRAME_LENGTH}")
            pending, signals = self._continue(sets, spec, frame_id, data)
            pending.signals.append(signals)
            pending.frames.append((frame_id, bytes(data)))
        if len(pending.signals) < spec.n_frames:
            return None
        if spec.n_frames > 1:
            sets.remove(pending)
        return Completed(
            msg_type, pending.signals, pending.counter, pending.stamp, pending.frames, now_us
        )

    def _continue(
        self, sets: deque[_Pending], spec: FrameSpec, frame_id: int, data: bytes
    ) -> tuple[_Pending, Signals]:
        """The set in progress this later frame continues, and its signals."""
        counter = data[1] & 0x0F
        error: RejectedMessage | None = None
        for pending in reversed(sets):  # the newest set first
            if pending.counter != counter or len(pending.signals) != spec.index:
                continue
            try:
                return pending, self.codec.decode_frame(frame_id, data, pending.stamp)[1]
            except BadCrc as bad:  # bound to another set's stamp: try the next one
                error = bad
        if error is not None:
            raise error
        raise StaleCounter(f"{spec.name}: counter {counter} does not continue a set")

    def peek(self, done: Completed) -> Message:
        """The message of a completed set, without committing it (seq = the counter)."""
        stamp_us = full_stamp_us(done.stamp, done.now_us)
        return self.codec.assemble(done.msg_type, done.signals, done.counter, stamp_us)

    def commit(self, done: Completed, session: int = 0) -> Message:
        """Apply a set of `session`: StaleCounter if it repeats that sender's last counter."""
        key = (session, done.msg_type)
        stream = self._streams.get(key)
        if stream is None:
            stream = self._streams[key] = _Stream()
            if len(self._streams) > SESSIONS_KEPT * len(FRAME_NAMES):
                self._streams.popitem(last=False)
        self._streams.move_to_end(key)
        stream.e2e.check(done.counter)
        delta = stream.e2e.delta(done.counter)
        seq = done.counter if stream.seq < 0 else (stream.seq + delta) % SEQ_MODULUS
        stream.e2e.commit(done.counter)
        stream.seq = seq
        stamp_us = full_stamp_us(done.stamp, done.now_us)
        return self.codec.assemble(done.msg_type, done.signals, seq, stamp_us)


# --- authenticated cycles ------------------------------------------------------------------

NONCE_FRAME = FRAME_NAMES[RobotState].index("ROBOT_STATE_10")
AUTH_FRAME_NAMES = {"daemon": "DAEMON_AUTH", "robot": "ROBOT_AUTH"}
MAX_CYCLE_FRAMES = 15  # NFrames is 4 bits
PENDING_FRAMES_KEPT = 48  # completed sets waiting for their authenticator, in frames


def new_can_session() -> int:
    """A random, non-zero 16-bit session id: one per sender run (the authenticator's)."""
    return secrets.randbits(16) or 1


@dataclass(frozen=True, slots=True)
class AuthFields:
    frame_id: int
    counter: int
    nonce_idx: int
    session: int
    n_frames: int
    tag: int


class AuthSpec:
    """One authenticator frame of the DBC (DAEMON_AUTH or ROBOT_AUTH): packing and its CRC.

    Layout (Intel): Crc 0..7, Counter 8..11 and CounterHigh 12 (the 5-bit cycle counter),
    NonceIdx 13..15, Session 16..31, NFrames 32..35, Mac 36..63 (checked against cantools
    in the tests)."""

    __slots__ = ("data_id", "frame_id", "name")

    def __init__(self, db_message: DbcMessage) -> None:
        self.frame_id: int = db_message.frame_id
        self.name: str = db_message.name
        self.data_id = _data_id(db_message)

    def encode(self, counter: int, nonce_idx: int, session: int, n_frames: int, tag: int) -> bytes:
        if not 0 <= counter < CYCLES_PER_NONCE:
            raise ValueError(f"cycle counter {counter} outside 0..{CYCLES_PER_NONCE - 1}")
        value = counter << 8 | nonce_idx << 13 | session << 16 | n_frames << 32 | tag << 36
        data = bytearray(value.to_bytes(FRAME_LENGTH, "little"))
        data[0] = crc8h2f_profile2(data, self.data_id)
        return bytes(data)

    def decode(self, data: bytes) -> AuthFields:
        if len(data) != FRAME_LENGTH:
            raise Malformed(f"{self.name}: {len(data)} bytes, not {FRAME_LENGTH}")
        if crc8h2f_profile2(data, self.data_id) != data[0]:
            raise BadCrc(f"{self.name}: CRC mismatch")
        value = int.from_bytes(data, "little")
        return AuthFields(
            self.frame_id,
            value >> 8 & 0x1F,
            value >> 13 & 0x7,
            value >> 16 & 0xFFFF,
            value >> 32 & 0xF,
            value >> 36,
        )


def auth_specs(codec: CanCodec) -> dict[str, AuthSpec]:
    return {
        role: AuthSpec(codec.database.get_message_by_name(name))
        for role, name in AUTH_FRAME_NAMES.items()
    }


def encode_cycle(
    codec: CanCodec,
    msgs: Sequence[Message],
    *,
    mac: Mac,
    session: int,
    nonce: int,
    counter: int,
    auth: AuthSpec,
) -> list[tuple[int, bytes]]:
    """The frames of `msgs` in send order, then the authenticator frame that covers them."""
    frames: list[tuple[int, bytes]] = []
    for msg in msgs:
        frames.extend(codec.encode(msg))
    if not 0 < len(frames) <= MAX_CYCLE_FRAMES:
        raise ValueError(f"a CAN cycle covers 1..{MAX_CYCLE_FRAMES} frames, not {len(frames)}")
    tag = mac.can(session, nonce, counter, frames)
    index = nonce & NONCE_INDEX_MASK
    frames.append((auth.frame_id, auth.encode(counter, index, session, len(frames), tag)))
    return frames


@dataclass(slots=True)
class Received:
    """What one frame produced: messages to hand to the gate (with where they came from),
    how many waiting messages were dropped unauthenticated (counted as bad_mac), and the
    covered messages refused on their own (a repeated E2E counter)."""

    messages: list[tuple[Message, Origin]]
    dropped: int = 0
    refused: list[RejectedMessage] = field(default_factory=list)


NOTHING = Received([])


class CycleReceiver:
    """Receive side of the CAN encoding with authenticator frames (used by CanTransport).

    Data frames go through `CanReceiver` (CRC, ranges, sets). Completed sets
    wait until an authenticator frame arrives; it names the session, the nonce (by its
    low 3 bits: the robot's nonces, or the nonce a RobotState in the cycle carries) and
    how many of the frames just before it it covers. If its MAC verifies and its cycle
    counter was not used before with that (session, nonce), the covered sets are
    committed (E2E counter per session and type) and returned; older waiting sets are
    dropped and counted. Nothing is applied
    without a verified authenticator, except an e-stop engage when `early_stop` (the
    robot: anyone may stop it), which is returned at once as unauthenticated.
    """

    def __init__(
        self,
        codec: CanCodec,
        mac: Mac,
        nonces: Callable[[], Iterable[int]] = tuple,
        *,
        early_stop: bool = False,
    ) -> None:
        self.codec = codec
        self.mac = mac
        self.sets = CanReceiver(codec)
        self.auth_by_id = {spec.frame_id: spec for spec in auth_specs(codec).values()}
        self._nonces = nonces
        self._heard: deque[int] = deque(maxlen=16)  # nonces seen lately in RobotState
        self._pending: deque[Completed] = deque()
        self._pending_frames = 0
        self._used = UsedCycles()
        self.early_stop = early_stop

    def feed(self, frame_id: int, data: bytes, now_us: int | None = None) -> Received:
        auth = self.auth_by_id.get(frame_id)
        if auth is not None:
            return self._authenticate(auth.decode(data))
        done = self.sets.feed(frame_id, data, now_us)
        if done is None:
            return NOTHING
        dropped = self._queue(done)
        if self.early_stop and done.msg_type is EStop:
            msg = self.sets.peek(done)
            if stops_the_robot(msg):
                return Received([(msg, UNAUTHENTICATED)], dropped)
        return Received([], dropped) if dropped else NOTHING

    def _queue(self, done: Completed) -> int:
        self._pending.append(done)
        self._pending_frames += len(done.frames)
        dropped = 0
        while self._pending_frames > PENDING_FRAMES_KEPT:
            old = self._pending.popleft()
            self._pending_frames -= len(old.frames)
            dropped += 1
        return dropped

    def _covered(self, n_frames: int) -> list[Completed] | None:
        covered: list[Completed] = []
        count = 0
        for done in reversed(self._pending):
            if count >= n_frames:
                break
            covered.append(done)
            count += len(done.frames)
        if count != n_frames:
            return None
        covered.reverse()
        return covered

    def _candidates(self, nonce_idx: int, covered: Sequence[Completed]) -> Iterator[int]:
        """Nonces whose low bits are `nonce_idx`: carried by a RobotState in the cycle, the
        gate's own (the robot's), heard lately, and 0 (none)."""
        tried: list[int] = []
        for done in covered:
            if done.msg_type is RobotState:
                nonce = int(done.signals[NONCE_FRAME]["Nonce"])
                if (nonce & NONCE_INDEX_MASK) == nonce_idx:
                    tried.append(nonce)
                    yield nonce
        for source in (self._nonces(), self._heard, (0,)):
            for nonce in source:
                if (nonce & NONCE_INDEX_MASK) == nonce_idx and nonce not in tried:
                    tried.append(nonce)
                    yield nonce

    def _authenticate(self, auth: AuthFields) -> Received:
        covered = self._covered(auth.n_frames) if auth.n_frames else None
        if covered is None:
            raise BadMac(f"authenticator covers {auth.n_frames} frames that did not arrive")
        if len(covered) == 1:  # the common case: one message
            frames = covered[0].frames
        else:
            frames = [frame for done in covered for frame in done.frames]
        session, counter, tag = auth.session, auth.counter, auth.tag
        for nonce in self._candidates(auth.nonce_idx, covered):
            if self.mac.can(session, nonce, counter, frames) == tag:
                break
        else:
            raise BadMac(f"cycle of session {session:#06x}: MAC does not verify")
        if nonce:  # a cycle without a nonce (no robot heard) relies on the E2E counters
            self._used.take(session, nonce, counter)
        pending = self._pending
        dropped = 0
        while pending[0] is not covered[0]:
            self._pending_frames -= len(pending.popleft().frames)
            dropped += 1
        for _ in covered:
            self._pending_frames -= len(pending.popleft().frames)
        origin = Origin(session=session, nonce=nonce, authentic=True)
        received = Received([], dropped)
        for done in covered:
            try:
                msg = self.sets.commit(done, session)
            except RejectedMessage as error:
                received.refused.append(error)
                continue
            if isinstance(msg, RobotState) and msg.nonce and msg.nonce not in self._heard:
                self._heard.append(msg.nonce)
            received.messages.append((msg, origin))
        return received

"""The stated range of every field, checked by both codecs on encode and on decode.

The CAN database (teleop.dbc) declares the same ranges as signal min/max
(tests/unit/protocol/test_dbc.py keeps the two in step). A value outside its
range, NaN or inf raises `OutOfRange`; a wrongly sized tuple raises `Malformed`.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import IntEnum
from typing import Any, TypeVar

from gesture_teleop.protocol.errors import Malformed, OutOfRange
from gesture_teleop.protocol.messages import (
    MAX_ARM_JOINTS,
    MAX_HAND_CHANNELS,
    MAX_STATE_JOINTS,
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

UINT32_MAX = 2**32 - 1
INT64_MAX = 2**63 - 1
NONCE = (0, UINT32_MAX)  # 0: no nonce (heard none / a robot message)
SESSION = (0, INT64_MAX)  # LCM: 62-bit random per run; CAN: 16 bits; 0: nobody

# Physical ranges (SI). Margins above the fastest seed robot, below the wire's raw range.
LINEAR_SPEED = (-5.0, 5.0)  # m/s
ANGULAR_SPEED = (-10.0, 10.0)  # rad/s
JOINT = (-3.2, 3.2)  # rad (revolute, wrapped to +-pi) or m (prismatic)
EE_POSITION = (-3.0, 3.0)  # m, robot base frame
UNIT = (0.0, 1.0)  # gripper opening, finger closure, dwell progress
ODOMETRY = (-8000.0, 8000.0)  # m
YAW = (-3.2, 3.2)  # rad
FPS = (0.0, 200.0)
DURATION_MS = (0.0, 400.0)
ROBOT_AGE_S = (0.0, 600.0)  # Heartbeat.robot_age_s: since the latest RobotState (saturates)
HAND_CHANNEL_RANGES = (UNIT,) * 5 + (JOINT,) * 2  # 5 finger closures, 2 wrist angles
SUBSYSTEM_BITS = (0, 63)
HOVER_BUTTON = (-1, 15)
HANDS_TRACKED = (0, 3)
JOINT_MASK = (0, 2**MAX_ARM_JOINTS - 1)


def check_real(name: str, value: float, limits: tuple[float, float]) -> None:
    """Finite, a real number (not a bool), within limits. NaN and inf fail the comparison."""
    try:
        inside = limits[0] <= value <= limits[1]
    except TypeError:
        inside = False
    if not inside or value.__class__ is bool:
        raise OutOfRange(f"{name}={value!r} outside [{limits[0]}, {limits[1]}]")


def check_int(name: str, value: int, low: int, high: int) -> None:
    if value.__class__ is bool or not isinstance(value, int) or not low <= value <= high:
        raise OutOfRange(f"{name}={value!r} outside [{low}, {high}]")


def check_bool(name: str, value: object) -> None:
    if value.__class__ is not bool:
        raise OutOfRange(f"{name}={value!r} is not a bool")


def check_enum(name: str, value: object, enum: type[IntEnum]) -> None:
    if value.__class__ is enum:
        return
    if isinstance(value, bool) or not isinstance(value, int):
        raise OutOfRange(f"{name}={value!r} is not a {enum.__name__}")
    try:
        enum(value)
    except ValueError:
        raise OutOfRange(f"{name}={value!r} is not a {enum.__name__}") from None


Limits = tuple[float, float]


E = TypeVar("E", bound=IntEnum)


def enum_member(enum: type[E], value: float) -> E:
    """The member of ``enum`` with this wire value; OutOfRange if there is none."""
    try:
        member: E = enum(int(value))
    except ValueError:
        raise OutOfRange(f"{value!r} is not a {enum.__name__}") from None
    return member


def check_tuple(
    name: str, values: tuple[float, ...], length: int, limits: Limits | tuple[Limits, ...]
) -> None:
    """`limits`: one (low, high) for every entry, or a tuple of them, one per entry."""
    if len(values) != length:
        raise Malformed(f"{name} has {len(values)} entries, expected {length}")
    per_entry = _per_entry(limits, length)
    for i, value in enumerate(values):
        check_real(f"{name}[{i}]", value, per_entry[i])


def _per_entry(limits: Limits | tuple[Limits, ...], length: int) -> tuple[Limits, ...]:
    if isinstance(limits[0], tuple):
        return limits
    return (limits,) * length


def _check_header(msg: Message) -> None:
    check_bool("valid", msg.valid)
    check_int("seq", msg.seq, 0, UINT32_MAX)
    check_int("stamp_us", msg.stamp_us, 0, INT64_MAX)


def check_nonce(nonce: int) -> None:
    check_int("nonce", nonce, *NONCE)


def _base_velocity(m: BaseVelocity) -> None:
    check_real("v", m.v, LINEAR_SPEED)
    check_real("omega", m.omega, ANGULAR_SPEED)


def _arm_target(m: ArmTarget) -> None:
    check_enum("mode", m.mode, ArmMode)
    check_int("joint_mask", m.joint_mask, *JOINT_MASK)
    check_tuple("joint_positions", m.joint_positions, MAX_ARM_JOINTS, JOINT)
    check_tuple("ee_position", m.ee_position, 3, EE_POSITION)


def _gripper(m: Gripper) -> None:
    check_enum("action", m.action, GripperAction)
    check_real("opening", m.opening, UNIT)


def _hand_joints(m: HandJoints) -> None:
    check_int("n_channels", m.n_channels, 1, MAX_HAND_CHANNELS)
    check_tuple("positions", m.positions, MAX_HAND_CHANNELS, HAND_CHANNEL_RANGES)


def _mode_state(m: ModeState) -> None:
    check_enum("profile", m.profile, ProfileId)
    check_enum("mode", m.mode, TeleopMode)
    check_int("subsystems", m.subsystems, *SUBSYSTEM_BITS)
    check_int("selected", m.selected, *SUBSYSTEM_BITS)
    check_int("hover_button", m.hover_button, *HOVER_BUTTON)
    check_real("dwell_progress", m.dwell_progress, UNIT)


def _estop(m: EStop) -> None:
    check_bool("engaged", m.engaged)
    check_enum("reason", m.reason, EStopReason)


def _heartbeat(m: Heartbeat) -> None:
    check_enum("state", m.state, DaemonState)
    check_enum("profile", m.profile, ProfileId)
    check_enum("mode", m.mode, TeleopMode)
    check_real("fps", m.fps, FPS)
    for name in ("latency_ms", "track_ms", "classify_ms", "policy_ms"):
        check_real(name, getattr(m, name), DURATION_MS)
    check_int("hands_tracked", m.hands_tracked, *HANDS_TRACKED)
    check_bool("camera_ok", m.camera_ok)
    check_int("dropped_frames", m.dropped_frames, 0, UINT32_MAX)
    check_int("errors", m.errors, 0, UINT32_MAX)
    check_enum("link", m.link, LinkStatus)
    check_bool("keyed", m.keyed)
    check_enum("model_variant", m.model_variant, ModelVariant)
    for name in ("robot_heard", "robot_estop", "holds_lease", "task_success"):
        check_bool(name, getattr(m, name))
    check_real("robot_age_s", m.robot_age_s, ROBOT_AGE_S)
    check_enum("robot_watchdog", m.robot_watchdog, WatchdogState)
    check_int("lease_holder", m.lease_holder, *SESSION)
    _rejected("robot_rejected", m.robot_rejected)


def _rejected(name: str, counters: RejectCounters) -> None:
    if counters.__class__ is not RejectCounters:
        raise OutOfRange(f"{name}={counters!r} is not a RejectCounters")
    for field in REJECT_FIELDS:
        check_int(f"{name}.{field}", getattr(counters, field), 0, INT64_MAX)


def _robot_state(m: RobotState) -> None:
    check_real("base_x", m.base_x, ODOMETRY)
    check_real("base_y", m.base_y, ODOMETRY)
    check_real("base_yaw", m.base_yaw, YAW)
    check_real("base_v", m.base_v, LINEAR_SPEED)
    check_real("base_omega", m.base_omega, ANGULAR_SPEED)
    check_int("n_joints", m.n_joints, 0, MAX_STATE_JOINTS)
    check_tuple("joint_positions", m.joint_positions, MAX_STATE_JOINTS, JOINT)
    check_real("gripper_opening", m.gripper_opening, UNIT)
    check_tuple("hand_positions", m.hand_positions, MAX_HAND_CHANNELS, HAND_CHANNEL_RANGES)
    check_enum("watchdog", m.watchdog, WatchdogState)
    for name in ("estop_engaged", "ik_clamped", "task_success", "awaiting_zero", "keyed"):
        check_bool(name, getattr(m, name))
    _rejected("rejected", m.rejected)
    check_int("nonce", m.nonce, *NONCE)
    check_int("lease_holder", m.lease_holder, *SESSION)


# keyed by the message type each one checks
_CHECKS: dict[type, Callable[[Any], None]] = {
    BaseVelocity: _base_velocity,
    ArmTarget: _arm_target,
    Gripper: _gripper,
    HandJoints: _hand_joints,
    ModeState: _mode_state,
    EStop: _estop,
    Heartbeat: _heartbeat,
    RobotState: _robot_state,
}


def check_message(msg: Message) -> None:
    """Raise OutOfRange / Malformed unless every field of `msg` is within its stated range."""
    check = _CHECKS.get(type(msg))
    if check is None:
        raise TypeError(f"not a protocol message: {type(msg).__name__}")
    _check_header(msg)
    check(msg)

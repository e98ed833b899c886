"""The teleop vocabulary: one semantic set of messages, encoded by both codecs.

Units are SI in this API: metres, seconds, radians, m/s, rad/s. Normalized
quantities (gripper opening, finger closure) are dimensionless in [0, 1].

Every message carries three header fields:

* ``seq``: the sender's sequence counter for that message type (uint32, wraps).
  On CAN it is reduced to the E2E alive counter (see ``docs/PROTOCOL.md``).
* ``stamp_us``: the source timestamp in microseconds since the Unix epoch.
  For daemon commands this is the *capture* time of the camera frame the
  command came from, so frame->wire latency can be measured end to end.
* ``valid``: an explicit flag. ``valid=False`` means "the sender has no
  information": receivers must not act on the payload. An all-zero payload
  with ``valid=True`` is a real command (a stopped base, a flat hand).

The publisher (not the policy) fills ``seq`` and ``stamp_us``; policies build
messages with the defaults and the loop stamps them with ``dataclasses.replace``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

#: Wire protocol version: LCM fingerprints and the DBC's VERSION string change with it.
#: 2: nonce, MAC, lease holder and authority counters (docs/PROTOCOL.md, "Authority").
#: 3: the Heartbeat carries the robot's state as the daemon sees it (robot_* fields).
PROTOCOL_VERSION = 3

MAX_ARM_JOINTS = 7
HAND_CHANNELS = ("thumb", "index", "middle", "ring", "little", "wrist_pitch", "wrist_yaw")
MAX_HAND_CHANNELS = len(HAND_CHANNELS)
MAX_STATE_JOINTS = 8

# Joint order of ArmTarget.joint_positions / RobotState.joint_positions per robot
# (SI: rad for revolute, m for prismatic). Daemon profiles and sim robots both use these.
ARM_JOINT_ORDER: dict[str, tuple[str, ...]] = {
    # Interbotix ViperX 300 (5 DOF): theta1..theta5 of seed 000.
    "husky_vx300": ("waist", "shoulder", "elbow", "wrist_angle", "wrist_rotate"),
    # Kinova Gen3 7-DOF: joint_1..joint_7.
    "kinova_gen3": ("joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6", "joint_7"),
    # Hello Robot Stretch 3: lift (m), telescoping arm extension (m), wrist yaw (rad).
    "stretch": ("lift", "arm_extension", "wrist_yaw"),
}


class ArmMode(IntEnum):
    """Which part of an ``ArmTarget`` is commanded."""

    JOINT = 1  # joint_positions, for the joints set in joint_mask
    CARTESIAN = 2  # ee_position (robot base frame), solved by the receiver's IK


class GripperAction(IntEnum):
    POSITION = 0  # go to `opening`
    OPEN = 1  # fully open (opening is ignored)
    CLOSE = 2  # close until contact/limit (opening is ignored)


class TeleopMode(IntEnum):
    IDLE = 0  # no gesture control; velocities zero, targets held
    MENU = 1  # hover menu shown (stretch)
    ACTIVE = 2  # gesture control engaged
    ESTOP = 3  # e-stop latched until an explicit reset


class ProfileId(IntEnum):
    NONE = 0
    HUSKY_VX300 = 1
    KINOVA_RH8D = 2
    KINOVA_SOFTHAND = 3
    STRETCH = 4


class Subsystem(IntEnum):
    """Bits of ``ModeState.subsystems``: what the operator is driving right now."""

    BASE = 1 << 0
    LIFT = 1 << 1  # arm up/down (stretch lift, husky theta1)
    ARM = 1 << 2  # arm stretch/retract, arm joints or end effector
    GRIPPER = 1 << 3
    HAND = 1 << 4  # dexterous hand fingers
    WRIST = 1 << 5


class DaemonState(IntEnum):
    STARTING = 0
    RUNNING = 1
    DEGRADED = 2  # running, but the camera or tracking has a fault: commands are stop/hold
    STOPPING = 3


class EStopReason(IntEnum):
    NONE = 0
    OPERATOR = 1  # e-stop gesture
    SIGNAL = 2  # daemon shutdown / signal handler
    FAULT = 3  # internal fault
    EXTERNAL = 4  # another node on the bus


class LinkStatus(IntEnum):
    """The daemon's view of its command authority (Heartbeat.link; daemon/robotlink.py)."""

    NO_ROBOT = 0  # no RobotState (so no nonce) heard recently: the daemon sends holds only
    HOLDER = 1  # this session holds the control lease and the robot is armed
    FREE = 2  # the robot is heard and nobody holds the lease: the next command takes it
    OTHER_OPERATOR = 3  # another session holds the lease: holds only
    AWAITING_ZERO = 4  # this session holds the lease; the robot waits for a zero/hold command


class ModelVariant(IntEnum):
    """The hand landmarker the daemon runs (Heartbeat.model_variant)."""

    UNKNOWN = 0
    FULL = 1
    LITE = 2


class WatchdogState(IntEnum):
    OK = 0
    TRIPPED = 1  # no valid base command within the timeout: base ramps to zero, arms hold
    NEVER_COMMANDED = 2


@dataclass(frozen=True, slots=True)
class BaseVelocity:
    """Planar base twist: forward speed v (m/s, +forward) and yaw rate omega (rad/s, +CCW)."""

    v: float = 0.0
    omega: float = 0.0
    valid: bool = True
    seq: int = 0
    stamp_us: int = 0


@dataclass(frozen=True, slots=True)
class ArmTarget:
    """An arm target: joint positions (rad) for the joints in ``joint_mask``, or an
    end-effector position (m, robot base frame) when ``mode`` is CARTESIAN."""

    mode: ArmMode = ArmMode.JOINT
    joint_mask: int = 0  # bit i set: joint_positions[i] is commanded
    joint_positions: tuple[float, ...] = (0.0,) * MAX_ARM_JOINTS
    ee_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    valid: bool = True
    seq: int = 0
    stamp_us: int = 0


@dataclass(frozen=True, slots=True)
class Gripper:
    """Parallel gripper: ``opening`` 0 = closed, 1 = fully open."""

    action: GripperAction = GripperAction.POSITION
    opening: float = 0.0
    valid: bool = True
    seq: int = 0
    stamp_us: int = 0


@dataclass(frozen=True, slots=True)
class HandJoints:
    """Dexterous hand: ``n_channels`` commands in ``HAND_CHANNELS`` order.

    Finger channels are closure fractions in [0, 1] (0 open, 1 fully flexed);
    wrist channels are radians. A 1-DoF synergy hand (SoftHand) uses
    ``n_channels=1`` with channel 0 the synergy closure.
    """

    n_channels: int = MAX_HAND_CHANNELS
    positions: tuple[float, ...] = (0.0,) * MAX_HAND_CHANNELS
    valid: bool = True
    seq: int = 0
    stamp_us: int = 0


@dataclass(frozen=True, slots=True)
class ModeState:
    """What the operator side is doing: mode, active subsystems, menu hover and dwell."""

    profile: ProfileId = ProfileId.NONE
    mode: TeleopMode = TeleopMode.IDLE
    subsystems: int = 0  # Subsystem bits currently driven
    selected: int = 0  # Subsystem bits selected in the menu (not yet continued)
    hover_button: int = -1  # index of the hovered menu button, -1 none
    dwell_progress: float = 0.0  # 0..1 of the dwell time on hover_button
    valid: bool = True
    seq: int = 0
    stamp_us: int = 0


@dataclass(frozen=True, slots=True)
class EStop:
    """E-stop. ``engaged=True`` latches a stop on the receiver; only an explicit
    ``engaged=False`` message (a reset) releases it."""

    engaged: bool = True
    reason: EStopReason = EStopReason.OPERATOR
    valid: bool = True
    seq: int = 0
    stamp_us: int = 0


@dataclass(frozen=True, slots=True)
class Heartbeat:
    """Daemon status, published at a fixed rate (the liveness signal of the edge side)."""

    state: DaemonState = DaemonState.STARTING
    profile: ProfileId = ProfileId.NONE
    mode: TeleopMode = TeleopMode.IDLE
    fps: float = 0.0
    latency_ms: float = 0.0  # frame capture -> command on the wire, recent median
    track_ms: float = 0.0
    classify_ms: float = 0.0
    policy_ms: float = 0.0
    hands_tracked: int = 0
    camera_ok: bool = False
    dropped_frames: int = 0
    errors: int = 0
    link: LinkStatus = LinkStatus.NO_ROBOT  # the command authority as this daemon sees it
    keyed: bool = False  # the daemon signs with a configured key (False: integrity only)
    model_variant: ModelVariant = ModelVariant.UNKNOWN
    # The robot as this daemon sees it (its latest RobotState, daemon/robotlink.py). Until a
    # RobotState was heard (robot_heard False) these keep their defaults and say nothing.
    robot_heard: bool = False  # a RobotState arrived at least once
    robot_age_s: float = 0.0  # since the latest RobotState (saturates at 600 s)
    robot_watchdog: WatchdogState = WatchdogState.NEVER_COMMANDED
    robot_estop: bool = False  # the robot's e-stop is latched
    lease_holder: int = 0  # session holding the robot's control lease, 0 nobody
    holds_lease: bool = False  # this daemon's session holds it
    task_success: bool = False  # the robot's task check
    robot_rejected: RejectCounters = field(default_factory=lambda: RejectCounters())
    valid: bool = True
    seq: int = 0
    stamp_us: int = 0

    @property
    def robot_silent(self) -> bool:
        """A robot was heard but nothing recent: the daemon sends holds only."""
        return self.robot_heard and self.link is LinkStatus.NO_ROBOT


@dataclass(frozen=True, slots=True)
class RejectCounters:
    """Messages the receiver refused, by reason. Nothing rejected is ever applied."""

    bad_crc: int = 0
    stale_counter: int = 0  # repeated, replayed or out-of-order counter / timestamp
    wrong_type: int = 0  # unknown id / channel type / LCM fingerprint
    malformed: int = 0  # wrong length, truncated, oversized
    out_of_range: int = 0  # NaN, inf, or a value outside the signal's range
    bad_mac: int = 0  # no/wrong MAC, or a nonce that is not one of the robot's current ones
    not_holder: int = 0  # a command from a session that does not hold the control lease
    awaiting_zero: int = 0  # motion refused until the holder has sent a zero/hold command

    @property
    def total(self) -> int:
        return sum(getattr(self, name) for name in REJECT_FIELDS)


@dataclass(frozen=True, slots=True)
class RobotState:
    """Feedback from the robot (or its emulation), published at a fixed rate."""

    base_x: float = 0.0  # m, odometry frame
    base_y: float = 0.0
    base_yaw: float = 0.0  # rad
    base_v: float = 0.0  # m/s, measured
    base_omega: float = 0.0  # rad/s, measured
    n_joints: int = 0
    joint_positions: tuple[float, ...] = (0.0,) * MAX_STATE_JOINTS  # rad (or m for prismatic)
    gripper_opening: float = 0.0  # 0..1
    hand_positions: tuple[float, ...] = (0.0,) * MAX_HAND_CHANNELS
    watchdog: WatchdogState = WatchdogState.NEVER_COMMANDED
    estop_engaged: bool = False
    ik_clamped: bool = False  # the last Cartesian target was out of reach and clamped
    task_success: bool = False  # the scene's success check
    rejected: RejectCounters = field(default_factory=RejectCounters)
    nonce: int = 0  # the robot's current nonce (uint32, 0: none); commands echo it
    lease_holder: int = 0  # session that holds the control lease, 0: nobody
    awaiting_zero: bool = False  # motion is refused until the holder sends a zero/hold
    keyed: bool = False  # the robot verifies MACs with a configured key
    valid: bool = True
    seq: int = 0
    stamp_us: int = 0


REJECT_FIELDS = (
    "bad_crc",
    "stale_counter",
    "wrong_type",
    "malformed",
    "out_of_range",
    "bad_mac",
    "not_holder",
    "awaiting_zero",
)
COMMAND_TYPES = (BaseVelocity, ArmTarget, Gripper, HandJoints, ModeState, EStop)
ALL_MESSAGE_TYPES = (*COMMAND_TYPES, Heartbeat, RobotState)
Message = (
    BaseVelocity | ArmTarget | Gripper | HandJoints | ModeState | EStop | Heartbeat | RobotState
)

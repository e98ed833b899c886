"""kinova_rh8d / kinova_softhand: seed 001 (wrist displacement -> Cartesian EE, angle-mapped
fingers).

Each hand engages on its own when it may engage showing ``engage_gesture`` (default
OpenPalm: "show an open hand to take control", policy/clutch.py); once it is settled that
captures its wrist start position and the end-effector origin of the axes it drives (the
held target, ee_home at first). After that any finger shape keeps it engaged until it is
lost. The primary hand also drives the robot hand (fingers, wrist angles from the engage
orientation).

``arm.axis_map`` says which hand motion drives which end-effector axis, in the operator's
frame (+x = the operator's own right, daemon/perception/operator_frame.py): inputs
``primary.right``, ``primary.up``, ``second.right``, ``second.up``, a leading ``-``
reverses one, ``none`` leaves an axis held. The default is the natural mapping (your
hand right -> the robot's right, up -> up; the other hand's up -> forward); the seed's
literal mapping (horizontal -> z, vertical -> x, second horizontal -> y) is the ``paper``
preset in the profile TOML.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from gesture_teleop.common.config import ConfigError, check, check_positive, check_range
from gesture_teleop.daemon.perception.types import Gesture, Handedness, HandObservation, Observation
from gesture_teleop.daemon.policy.clutch import Anchor, JumpGuard
from gesture_teleop.daemon.policy.engine import ProfilePolicy, SafetyConfig
from gesture_teleop.daemon.policy.fk_gen3 import GEN3_JOINTS, tool_position
from gesture_teleop.daemon.policy.geometry import aspect_scaled
from gesture_teleop.daemon.policy.limits import clamp, slew, slew_vector
from gesture_teleop.daemon.policy.retarget import (
    Calibration,
    finger_closures,
    hand_points,
    synergy_closure,
    wrist_angles,
)
from gesture_teleop.protocol.messages import (
    MAX_HAND_CHANNELS,
    ArmMode,
    ArmTarget,
    HandJoints,
    ProfileId,
    RobotState,
    Subsystem,
    TeleopMode,
)
from gesture_teleop.protocol.validation import EE_POSITION, JOINT

Vec3 = tuple[float, float, float]
#: Kinova Gen3 maximum Cartesian tool speed, m/s (the endpoint's cartesian_speed bound).
GEN3_TOOL_SPEED = 0.5


AXES = ("x", "y", "z")
HANDS = ("primary", "second")
MOTIONS = ("right", "up")


@dataclass(frozen=True, slots=True)
class AxisSource:
    """One end-effector axis driven by one hand's motion: ``sign * (right | up)``."""

    hand: str  # "primary" | "second"
    motion: int  # 0: right (+x of the operator's frame), 1: up (-y)
    sign: float

    @classmethod
    def parse(cls, text: str) -> AxisSource | None:
        """``"-primary.right"`` -> AxisSource("primary", 0, -1.0); ``"none"`` -> None."""
        text = text.strip()
        if text == "none":
            return None
        sign = -1.0 if text.startswith("-") else 1.0
        hand, _, motion = text.lstrip("+-").partition(".")
        if hand not in HANDS or motion not in MOTIONS:
            raise ValueError(text)
        return cls(hand, MOTIONS.index(motion), sign)


@dataclass
class KinovaArmConfig:
    ee_home: Vec3 = (0.45, 0.0, 0.30)
    # robot axis (arm base frame: x forward, y left, z up) -> hand motion (operator's frame)
    axis_map: dict[str, str] = field(
        default_factory=lambda: {"x": "second.up", "y": "-primary.right", "z": "primary.up"}
    )
    gain: Vec3 = (1.0, 1.0, 1.0)  # m of end effector per image-height unit, per axis x, y, z
    workspace_min: Vec3 = (0.25, -0.35, 0.05)
    workspace_max: Vec3 = (0.70, 0.35, 0.60)
    ee_speed: float = 0.25  # m/s

    def __post_init__(self) -> None:
        check(set(self.axis_map) == set(AXES), "axis_map", f"must map exactly {list(AXES)}")
        used: set[tuple[str, int]] = set()
        for axis in AXES:
            try:
                source = AxisSource.parse(self.axis_map[axis])
            except ValueError:
                choices = [f"{h}.{m}" for h in HANDS for m in MOTIONS]
                raise ConfigError(
                    f"axis_map.{axis}",
                    f"must be one of {choices}, optionally with a leading '-', or 'none'; "
                    f"got {self.axis_map[axis]!r}",
                ) from None
            if source is not None:
                key = (source.hand, source.motion)
                check(key not in used, f"axis_map.{axis}", "drives a second axis with one motion")
                used.add(key)
        for i in range(3):
            check_range(self.gain[i], f"gain[{i}]", 0.0, 5.0)
        check_positive(self.ee_speed, "ee_speed")
        limit = GEN3_TOOL_SPEED
        check(self.ee_speed <= limit, "ee_speed", f"must be <= {limit} m/s (Gen3 tool speed)")
        for i in range(3):
            lo, hi = self.workspace_min[i], self.workspace_max[i]
            check(lo < hi, f"workspace_min[{i}]", f"must be below workspace_max[{i}]")
            check_range(lo, f"workspace_min[{i}]", *EE_POSITION)  # what ArmTarget carries
            check_range(hi, f"workspace_max[{i}]", *EE_POSITION)
            check(lo <= self.ee_home[i] <= hi, f"ee_home[{i}]", "must lie inside the workspace")

    def sources(self) -> tuple[AxisSource | None, AxisSource | None, AxisSource | None]:
        return tuple(AxisSource.parse(self.axis_map[axis]) for axis in AXES)  # type: ignore[return-value]


@dataclass
class KinovaHandConfig:
    closure_rate: float = 3.0  # 1/s, finger closure speed limit
    wrist_pitch_gain: float = 1.0  # robot wrist rad per operator wrist rad
    wrist_yaw_gain: float = 1.0
    wrist_pitch_limit: float = 0.7  # rad (conservative default, not a datasheet figure)
    wrist_yaw_limit: float = 0.7
    wrist_speed: float = 1.5  # rad/s

    def __post_init__(self) -> None:
        for key in ("closure_rate", "wrist_pitch_limit", "wrist_yaw_limit", "wrist_speed"):
            check_positive(getattr(self, key), key)
        for key in ("wrist_pitch_limit", "wrist_yaw_limit"):
            check_range(getattr(self, key), key, hi=JOINT[1])  # what HandJoints carries
        check_range(self.wrist_pitch_gain, "wrist_pitch_gain", -5.0, 5.0)
        check_range(self.wrist_yaw_gain, "wrist_yaw_gain", -5.0, 5.0)


@dataclass
class KinovaToolConfig:
    """Where the commanded end effector (the hand's grasp centre) sits beyond the Gen3's
    tool flange (daemon/policy/fk_gen3.py): what seeds the held target from the measured
    joints. The defaults are the endpoint's RH8D (docs/ROBOT_KINOVA.md)."""

    wrist_offset: float = 0.08  # m, flange -> the hand's wrist joints (or its palm), along z
    wrist_joints: bool = True  # the hand has wrist yaw (z) then pitch (y) joints there
    tool_point: Vec3 = (0.045, 0.0, 0.16)  # m, the grasp centre in the palm frame

    def __post_init__(self) -> None:
        check_range(self.wrist_offset, "wrist_offset", 0.0, 0.5)
        for i in range(3):
            check_range(self.tool_point[i], f"tool_point[{i}]", -0.5, 0.5)


@dataclass
class KinovaConfig:
    profile: Literal["kinova_rh8d", "kinova_softhand"] = "kinova_rh8d"
    hand: Literal["rh8d", "softhand"] = "rh8d"
    primary_hand: Literal["Left", "Right"] = "Right"
    engage_gesture: Gesture = Gesture.OPEN_PALM
    arm: KinovaArmConfig = field(default_factory=KinovaArmConfig)
    fingers: KinovaHandConfig = field(default_factory=KinovaHandConfig)
    tool: KinovaToolConfig = field(default_factory=KinovaToolConfig)
    calibration: Calibration = field(default_factory=Calibration)
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        check(self.engage_gesture != Gesture.NONE, "engage_gesture", "must be a real gesture")

    def build(self) -> KinovaPolicy:
        return KinovaPolicy(self)


class KinovaPolicy(ProfilePolicy):
    needs_pose = False

    def __init__(self, config: KinovaConfig) -> None:
        self.config = config
        self.profile_id = (
            ProfileId.KINOVA_RH8D if config.hand == "rh8d" else ProfileId.KINOVA_SOFTHAND
        )
        self.n_channels = MAX_HAND_CHANNELS if config.hand == "rh8d" else 1
        self.sides: dict[str, Handedness] = {
            "primary": config.primary_hand,
            "second": "Left" if config.primary_hand == "Right" else "Right",
        }
        self.primary: Handedness = self.sides["primary"]
        self.second: Handedness = self.sides["second"]
        self.sources = config.arm.sources()
        self.ee = np.array(config.arm.ee_home, dtype=float)  # held EE target
        self.channels = np.zeros(MAX_HAND_CHANNELS)  # held hand command
        self.engaged_hands: dict[str, bool] = dict.fromkeys(HANDS, False)
        self.origin_hand: dict[str, np.ndarray] = {h: np.zeros(2) for h in HANDS}
        self.anchors = {h: Anchor() for h in HANDS}
        self.origin_ee = self.ee.copy()  # per axis: the EE when its hand engaged
        self.origin_wrist = (0.0, 0.0)
        self.origin_channels = np.zeros(2)
        guard = (config.safety.jump_threshold, config.safety.jump_max_rejections)
        self.guards = {"Left": JumpGuard(*guard), "Right": JumpGuard(*guard)}
        super().__init__(config.safety)

    @property
    def engaged(self) -> bool:
        return self.engaged_hands["primary"]

    @property
    def second_engaged(self) -> bool:
        return self.engaged_hands["second"]

    def _initial_arm(self) -> ArmTarget:
        return ArmTarget(mode=ArmMode.CARTESIAN, ee_position=tuple(self.ee), valid=False)

    def _initial_hand(self) -> HandJoints:
        return HandJoints(n_channels=self.n_channels, valid=False)

    def _seed(self, state: RobotState) -> bool:
        """The end effector the measured joints put the hand's grasp centre at (and the
        RH8D's measured wrist angles) becomes the held target, the measured hand the held
        closures; the arm and hand outputs go back to "no information"."""
        n_arm = len(GEN3_JOINTS)
        if state.n_joints != n_arm:
            return False
        joints = state.joint_positions[:n_arm]
        hand = np.array(state.hand_positions[: self.n_channels], dtype=float)
        if not (np.all(np.isfinite(joints)) and np.all(np.isfinite(hand))):
            return False
        tool = self.config.tool
        wrist = None
        if tool.wrist_joints:
            wrist = (float(state.hand_positions[5]), float(state.hand_positions[6]))
        ee = tool_position(
            joints, wrist_offset=tool.wrist_offset, tool_point=tool.tool_point, wrist=wrist
        )
        if not np.all(np.isfinite(ee)):
            return False
        self.ee = np.array(ee)
        self.origin_ee = self.ee.copy()
        # the fingers' closures as measured; the wrist angles too, even past this profile's
        # limits (the next command slews back inside them at wrist_speed: nothing jumps)
        self.channels[: self.n_channels] = hand
        self.channels[:5] = np.clip(self.channels[:5], 0.0, 1.0)
        for which in HANDS:
            self._release(which)
        self.last_arm = self._initial_arm()
        self.last_hand = self._initial_hand()
        return True

    def _driving_targets(self) -> bool:
        return any(self.engaged_hands.values())

    def _control(
        self, obs: Observation, hands: dict[Handedness, HandObservation | None], dt: float
    ) -> None:
        wrists = {h: self._follow(h, obs, hands[self.sides[h]]) for h in HANDS}
        if any(self.engaged_hands.values()):
            following = {h: w if self.anchors[h].update(self._settled(h)) else None
                         for h, w in wrists.items()}  # fmt: skip
            for h in HANDS:
                if wrists[h] is not None and following[h] is None:
                    self._capture(h, obs, hands[self.sides[h]])  # origins stay at the hand
            self._arm(following, dt)
        primary = hands[self.primary]
        if wrists["primary"] is not None and primary is not None:
            self._fingers(obs, primary, dt)
        self._publish_mode()

    def _settled(self, which: str) -> bool:
        return self.tracks.settled(self.sides[which])

    def _capture(self, which: str, obs: Observation, hand: HandObservation | None) -> None:
        """Take this hand's origins where it is now: its wrist, the EE of its axes and (the
        primary) the wrist orientation the RH8D wrist channels are relative to."""
        if hand is None:
            return
        self.origin_hand[which] = self._wrist(obs, hand)
        for axis, source in enumerate(self.sources):
            if source is not None and source.hand == which:
                self.origin_ee[axis] = self.ee[axis]
        if which == "primary":
            self.origin_wrist = wrist_angles(hand_points(hand, obs.image_size))
            self.origin_channels = self.channels[5:7].copy()

    def _wrist(self, obs: Observation, hand: HandObservation) -> np.ndarray:
        return aspect_scaled(hand.landmarks, obs.image_size)[0, :2]

    def _follow(
        self, which: str, obs: Observation, hand: HandObservation | None
    ) -> np.ndarray | None:
        """This hand's wrist when it drives its axes this frame, else None (they hold).
        Each hand engages, holds and disengages on its own."""
        side = self.sides[which]
        if hand is None:
            self._release(which)
            self.guards[side].reset()
            return None
        wrist = self._wrist(obs, hand)
        guard = self.guards[side]
        if not guard.check(wrist):
            if guard.tripped:  # a persistent jump is a new hand: settle and engage again
                self._release(which)
                self.tracks.forget(side)
            return None
        if not self.engaged_hands[which]:
            if hand.gesture != self.config.engage_gesture or not self.tracks.may_engage(side, hand):
                return None
            if not self.targets_known:  # before the robot's joints, or it does not follow
                return None
            self.engaged_hands[which] = True
            self.anchors[which].reset()
            self._capture(which, obs, hand)
        return wrist

    def _release(self, which: str) -> None:
        self.engaged_hands[which] = False

    def _arm(self, wrists: dict[str, np.ndarray | None], dt: float) -> None:
        arm = self.config.arm
        target = self.ee.copy()  # axes whose hand does not drive this frame hold
        for axis, source in enumerate(self.sources):
            wrist = None if source is None else wrists[source.hand]
            if source is None or wrist is None:
                continue
            delta = wrist - self.origin_hand[source.hand]
            motion = float(delta[0]) if source.motion == 0 else float(-delta[1])
            target[axis] = self.origin_ee[axis] + source.sign * arm.gain[axis] * motion
        # the workspace box, widened to where the arm is (a measured pose outside it):
        # targets may stay there or come back inside, never go further out
        lo = np.minimum(arm.workspace_min, self.ee)
        hi = np.maximum(arm.workspace_max, self.ee)
        target = np.clip(target, lo, hi)
        self.ee = np.array(slew_vector(self.ee, target, arm.ee_speed, dt))
        self.last_arm = ArmTarget(
            mode=ArmMode.CARTESIAN, ee_position=tuple(float(v) for v in self.ee), valid=True
        )

    def _fingers(self, obs: Observation, hand: HandObservation, dt: float) -> None:
        cfg = self.config.fingers
        points = hand_points(hand, obs.image_size)
        desired = self.channels.copy()
        if self.n_channels == 1:
            desired[0] = synergy_closure(points, self.config.calibration)
        else:
            desired[:5] = finger_closures(points, self.config.calibration)
            pitch, yaw = wrist_angles(points)
            desired[5] = clamp(
                self.origin_channels[0]
                + cfg.wrist_pitch_gain * _wrap(pitch - self.origin_wrist[0]),
                -cfg.wrist_pitch_limit,
                cfg.wrist_pitch_limit,
            )
            desired[6] = clamp(
                self.origin_channels[1] + cfg.wrist_yaw_gain * _wrap(yaw - self.origin_wrist[1]),
                -cfg.wrist_yaw_limit,
                cfg.wrist_yaw_limit,
            )
        for i in range(self.n_channels):
            rate = cfg.closure_rate if i < 5 else cfg.wrist_speed
            self.channels[i] = slew(self.channels[i], desired[i], rate, dt)
        positions = tuple(float(v) for v in self.channels[: self.n_channels])
        positions += (0.0,) * (MAX_HAND_CHANNELS - self.n_channels)
        self.last_hand = HandJoints(n_channels=self.n_channels, positions=positions, valid=True)

    def _publish_mode(self) -> None:
        subsystems = 0
        if any(self.engaged_hands.values()):
            subsystems = Subsystem.ARM
        if self.engaged:
            subsystems |= Subsystem.HAND
            if self.n_channels > 1:
                subsystems |= Subsystem.WRIST
        self.mode_state = replace(
            self.mode_state,
            mode=TeleopMode.ACTIVE if subsystems else TeleopMode.IDLE,
            subsystems=int(subsystems),
        )

    def _disengage(self) -> None:
        for which in HANDS:
            self._release(which)
        for guard in self.guards.values():
            guard.reset()


def _wrap(angle: float) -> float:
    return (angle + np.pi) % (2 * np.pi) - np.pi

"""kinova_rh8d / kinova_softhand: seed 001 (wrist displacement -> Cartesian EE, angle-mapped
fingers).

The primary hand engages with an onset of ``engage_gesture`` (default OpenPalm: "show an open
hand to take control"); that captures its wrist start position, the end-effector origin (the
held target, ee_home at first) and the wrist-orientation origin. After that any finger shape
keeps it engaged until the hand is lost. The second hand engages the same way and its
horizontal displacement drives y.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from gesture_teleop.daemon.perception.types import Gesture, Handedness, HandObservation, Observation
from gesture_teleop.daemon.policy.clutch import JumpGuard
from gesture_teleop.daemon.policy.config import check, check_positive, check_range
from gesture_teleop.daemon.policy.engine import ProfilePolicy, SafetyConfig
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
    Subsystem,
    TeleopMode,
)
from gesture_teleop.protocol.validation import EE_POSITION, JOINT

Vec3 = tuple[float, float, float]
#: Kinova Gen3 maximum Cartesian tool speed, m/s (the endpoint's cartesian_speed bound).
GEN3_TOOL_SPEED = 0.5


@dataclass
class KinovaArmConfig:
    ee_home: Vec3 = (0.45, 0.0, 0.30)
    gain_z_from_image_x: float = 0.5  # z = z0 + gain * Δx   (m per height unit)
    gain_x_from_image_y: float = -0.5  # x = x0 + gain * Δy  (hand up, Δy < 0 -> x grows)
    gain_y_from_second_x: float = -0.5  # y = y0 + gain * Δx of the second hand
    workspace_min: Vec3 = (0.25, -0.35, 0.05)
    workspace_max: Vec3 = (0.70, 0.35, 0.60)
    ee_speed: float = 0.25  # m/s

    def __post_init__(self) -> None:
        for key in ("gain_z_from_image_x", "gain_x_from_image_y", "gain_y_from_second_x"):
            check_range(getattr(self, key), key, -5.0, 5.0)
        check_positive(self.ee_speed, "ee_speed")
        limit = GEN3_TOOL_SPEED
        check(self.ee_speed <= limit, "ee_speed", f"must be <= {limit} m/s (Gen3 tool speed)")
        for i in range(3):
            lo, hi = self.workspace_min[i], self.workspace_max[i]
            check(lo < hi, f"workspace_min[{i}]", f"must be below workspace_max[{i}]")
            check_range(lo, f"workspace_min[{i}]", *EE_POSITION)  # what ArmTarget carries
            check_range(hi, f"workspace_max[{i}]", *EE_POSITION)
            check(lo <= self.ee_home[i] <= hi, f"ee_home[{i}]", "must lie inside the workspace")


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
class KinovaConfig:
    profile: str = "kinova_rh8d"
    hand: Literal["rh8d", "softhand"] = "rh8d"
    primary_hand: Literal["Left", "Right"] = "Right"
    engage_gesture: Gesture = Gesture.OPEN_PALM
    arm: KinovaArmConfig = field(default_factory=KinovaArmConfig)
    fingers: KinovaHandConfig = field(default_factory=KinovaHandConfig)
    calibration: Calibration = field(default_factory=Calibration)
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        check(
            self.profile in ("kinova_rh8d", "kinova_softhand"),
            "profile",
            "must be 'kinova_rh8d' or 'kinova_softhand'",
        )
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
        self.primary: Handedness = config.primary_hand
        self.second: Handedness = "Left" if self.primary == "Right" else "Right"
        self.ee = np.array(config.arm.ee_home, dtype=float)  # held EE target
        self.channels = np.zeros(MAX_HAND_CHANNELS)  # held hand command
        self.engaged = False
        self.second_engaged = False
        self.origin_hand = np.zeros(2)
        self.origin_second = 0.0
        self.origin_ee = self.ee.copy()
        self.origin_wrist = (0.0, 0.0)
        self.origin_channels = np.zeros(2)
        guard = (config.safety.jump_threshold, config.safety.jump_max_rejections)
        self.guards = {"Left": JumpGuard(*guard), "Right": JumpGuard(*guard)}
        super().__init__(config.safety)

    def _initial_arm(self) -> ArmTarget:
        return ArmTarget(mode=ArmMode.CARTESIAN, ee_position=tuple(self.ee), valid=False)

    def _initial_hand(self) -> HandJoints:
        return HandJoints(n_channels=self.n_channels, valid=False)

    def _control(
        self, obs: Observation, hands: dict[Handedness, HandObservation | None], dt: float
    ) -> None:
        primary, second = hands[self.primary], hands[self.second]
        wrist = self._wrist(obs, primary)
        if primary is None or (wrist is not None and not self._guard(self.primary, wrist)):
            if primary is None:
                self._disengage()
            self._publish_mode()
            return  # lost (or a rejected jump): arm and hand hold
        if not self.engaged:
            if self.onsets.onset(self.primary, self.config.engage_gesture):
                self.engaged = True
                self.origin_hand = wrist
                self.origin_ee = self.ee.copy()
                points = hand_points(primary, obs.image_size)
                self.origin_wrist = wrist_angles(points)
                self.origin_channels = self.channels[5:7].copy()
            else:
                self._publish_mode()
                return
        self._second_hand(obs, second)
        self._arm(wrist, obs, second, dt)
        self._fingers(obs, primary, dt)
        self._publish_mode()

    def _wrist(self, obs: Observation, hand: HandObservation | None) -> np.ndarray | None:
        if hand is None:
            return None
        return aspect_scaled(hand.landmarks, obs.image_size)[0, :2]

    def _guard(self, side: Handedness, point: np.ndarray) -> bool:
        guard = self.guards[side]
        if guard.check(point):
            return True
        if guard.tripped:
            if side == self.primary:
                self._disengage()
            else:
                self.second_engaged = False
        return False

    def _second_hand(self, obs: Observation, second: HandObservation | None) -> None:
        if second is None:
            self.second_engaged = False
            self.guards[self.second].reset()
            return
        x = self._wrist(obs, second)
        assert x is not None
        if not self._guard(self.second, x):
            return
        if not self.second_engaged and self.onsets.onset(self.second, self.config.engage_gesture):
            self.second_engaged = True
            self.origin_second = float(x[0])
            self.origin_ee[1] = self.ee[1]

    def _arm(
        self, wrist: np.ndarray, obs: Observation, second: HandObservation | None, dt: float
    ) -> None:
        arm = self.config.arm
        dx, dy = wrist - self.origin_hand
        target = self.ee.copy()
        target[0] = self.origin_ee[0] + arm.gain_x_from_image_y * dy
        target[2] = self.origin_ee[2] + arm.gain_z_from_image_x * dx
        if self.second_engaged and second is not None:
            sx = self._wrist(obs, second)
            assert sx is not None
            target[1] = self.origin_ee[1] + arm.gain_y_from_second_x * (sx[0] - self.origin_second)
        target = np.clip(target, arm.workspace_min, arm.workspace_max)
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
        if self.engaged:
            subsystems = Subsystem.ARM | Subsystem.HAND
            if self.n_channels > 1:
                subsystems |= Subsystem.WRIST
        self.mode_state = replace(
            self.mode_state,
            mode=TeleopMode.ACTIVE if self.engaged else TeleopMode.IDLE,
            subsystems=int(subsystems),
        )

    def _disengage(self) -> None:
        self.engaged = False
        self.second_engaged = False
        for guard in self.guards.values():
            guard.reset()


def _wrap(angle: float) -> float:
    return (angle + np.pi) % (2 * np.pi) - np.pi

"""husky_vx300: seed 000's gesture table (left fist drives, right hand runs the arm).

Hand displacements are in the operator's frame (+x = the operator's own right, y down;
daemon/perception/operator_frame.py). A mode engages when its hand may engage and shows
the mode's gesture, and follows the hand from where it is settled (policy/clutch.py); on a
frame where the hand is changing gesture nothing follows it (every output holds), so the
old mode never follows a shape change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import ClassVar, Literal

import numpy as np
from gesture_teleop.common.config import check, check_positive, check_range
from gesture_teleop.daemon.perception.types import Gesture, Handedness, HandObservation, Observation
from gesture_teleop.daemon.policy.clutch import Anchor, JumpGuard, changing
from gesture_teleop.daemon.policy.drive import BaseDriveConfig
from gesture_teleop.daemon.policy.engine import ProfilePolicy, SafetyConfig
from gesture_teleop.daemon.policy.geometry import aspect_scaled, palm_centre
from gesture_teleop.daemon.policy.ik_vx300 import Vx300Planar
from gesture_teleop.daemon.policy.limits import slew, slew_vector
from gesture_teleop.protocol.messages import (
    ARM_JOINT_ORDER,
    MAX_ARM_JOINTS,
    ArmMode,
    ArmTarget,
    BaseVelocity,
    Gripper,
    GripperAction,
    ProfileId,
    RobotState,
    Subsystem,
    TeleopMode,
)
from gesture_teleop.protocol.validation import JOINT

N_JOINTS = len(ARM_JOINT_ORDER["husky_vx300"])
JOINT_MASK = (1 << N_JOINTS) - 1
ARM_GESTURES = (Gesture.POINTING_UP, Gesture.FINGER_GUN, Gesture.THUMB_UP)
GRIPPER_ACTIONS = {Gesture.OPEN_PALM: GripperAction.OPEN, Gesture.CLOSED_FIST: GripperAction.CLOSE}
MODE_SUBSYSTEM = {
    Gesture.POINTING_UP: Subsystem.LIFT,
    Gesture.FINGER_GUN: Subsystem.ARM,
    Gesture.THUMB_UP: Subsystem.WRIST,
}


@dataclass
class HuskyBaseConfig(BaseDriveConfig):
    """Eq. 1, V = Kv (Ht - H0); limits from Clearpath's husky_control/config/control.yaml."""

    gain_v: float = 4.0
    gain_omega: float = 8.0
    deadzone: float = 0.01
    v_max: float = 1.0
    omega_max: float = 2.0
    accel_v: float = 3.0
    accel_omega: float = 6.0

    # Clearpath husky_control/config/control.yaml (the endpoint's HuskyVX300Config too)
    robot_v_max: ClassVar[float] = 1.0
    robot_omega_max: ClassVar[float] = 2.0


#: ViperX 300 joint velocity limit, rad/s (vx300.urdf.xacro: velocity pi on every joint).
VX300_JOINT_SPEED = math.pi


@dataclass
class HuskyArmConfig:
    waist_gain: float = -3.0
    reach_gain: float = 0.5
    height_gain: float = 0.5
    wrist_pitch_gain: float = 3.0
    wrist_roll_gain: float = 3.0
    ee_speed: float = 0.25
    joint_speed: float = 1.0
    start: tuple[float, ...] = (0.0,) * N_JOINTS

    def __post_init__(self) -> None:
        for key in ("waist_gain", "reach_gain", "height_gain", "wrist_pitch_gain"):
            check_range(getattr(self, key), key, -50.0, 50.0)
        check_range(self.wrist_roll_gain, "wrist_roll_gain", -50.0, 50.0)
        check_positive(self.ee_speed, "ee_speed")
        check(self.ee_speed <= 2.0, "ee_speed", "must be <= 2.0 m/s")
        check_positive(self.joint_speed, "joint_speed")
        limit = VX300_JOINT_SPEED
        check(self.joint_speed <= limit, "joint_speed", f"must be <= {limit:.4f} rad/s (URDF)")
        check(len(self.start) == N_JOINTS, "start", f"must have {N_JOINTS} joint values")


@dataclass
class Vx300KinematicsConfig:
    waist_z: float = 0.079
    shoulder_z: float = 0.04805
    elbow_x: float = 0.05955
    elbow_z: float = 0.3
    forearm: float = 0.3
    reach_margin: float = 0.01
    joint_lower: tuple[float, ...] = (-3.14158, -1.85005, -1.76278, -1.86750, -3.14158)
    joint_upper: tuple[float, ...] = (3.14158, 1.25664, 1.60570, 2.23402, 3.14158)

    def __post_init__(self) -> None:
        for key in ("elbow_z", "forearm"):
            check_positive(getattr(self, key), key)
        for key in ("waist_z", "shoulder_z", "elbow_x"):
            check_range(getattr(self, key), key, 0.0, 2.0)
        check_range(self.reach_margin, "reach_margin", 0.0, 0.1)
        check(len(self.joint_lower) == N_JOINTS, "joint_lower", f"must have {N_JOINTS} values")
        check(len(self.joint_upper) == N_JOINTS, "joint_upper", f"must have {N_JOINTS} values")
        for i, (lo, hi) in enumerate(zip(self.joint_lower, self.joint_upper, strict=False)):
            check(lo < hi, f"joint_lower[{i}]", f"must be below joint_upper[{i}]")
            for key, value in ((f"joint_lower[{i}]", lo), (f"joint_upper[{i}]", hi)):
                check_range(value, key, *JOINT)  # what ArmTarget can carry

    def planar(self) -> Vx300Planar:
        return Vx300Planar(
            waist_z=self.waist_z,
            shoulder_z=self.shoulder_z,
            elbow_x=self.elbow_x,
            elbow_z=self.elbow_z,
            forearm=self.forearm,
            shoulder_limits=(self.joint_lower[1], self.joint_upper[1]),
            elbow_limits=(self.joint_lower[2], self.joint_upper[2]),
            reach_margin=self.reach_margin,
        )


@dataclass
class HuskyVx300Config:
    profile: Literal["husky_vx300"] = "husky_vx300"
    base: HuskyBaseConfig = field(default_factory=HuskyBaseConfig)
    arm: HuskyArmConfig = field(default_factory=HuskyArmConfig)
    kinematics: Vx300KinematicsConfig = field(default_factory=Vx300KinematicsConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        for i, q in enumerate(self.arm.start):
            lo, hi = self.kinematics.joint_lower[i], self.kinematics.joint_upper[i]
            check(lo <= q <= hi, f"arm.start[{i}]", f"must be within [{lo}, {hi}]")

    def build(self) -> HuskyVx300Policy:
        return HuskyVx300Policy(self)


class HuskyVx300Policy(ProfilePolicy):
    profile_id = ProfileId.HUSKY_VX300
    needs_pose = False

    def __init__(self, config: HuskyVx300Config) -> None:
        self.config = config
        self.ik = config.kinematics.planar()
        self.lower = np.array(config.kinematics.joint_lower)
        self.upper = np.array(config.kinematics.joint_upper)
        self.q = np.array(config.arm.start, dtype=float)  # the held joint target
        self.drive_engaged = False
        self.drive_origin = np.zeros(2)
        self.drive_anchor = Anchor()
        self.arm_mode: Gesture | None = None
        self.arm_origin = np.zeros(2)
        self.arm_anchor = Anchor()
        self.gripper_hand = False  # the right hand is commanding the gripper this frame
        self.q0 = self.q.copy()
        self.p0 = (0.0, 0.0)
        self.p_cmd = (0.0, 0.0)
        self.ik_clamped = False
        guard = (config.safety.jump_threshold, config.safety.jump_max_rejections)
        self.guards = {"Left": JumpGuard(*guard), "Right": JumpGuard(*guard)}
        super().__init__(config.safety)

    def _initial_base(self) -> BaseVelocity:
        return BaseVelocity(0.0, 0.0, valid=True)

    def _initial_arm(self) -> ArmTarget:
        return ArmTarget(mode=ArmMode.JOINT, joint_mask=JOINT_MASK, valid=False)

    def _initial_gripper(self) -> Gripper:
        return Gripper(action=GripperAction.OPEN, opening=1.0, valid=False)

    def _seed(self, state: RobotState) -> bool:
        """The arm's measured joints become the held joint target (the next arm mode starts
        there); the arm and gripper outputs go back to "no information" (the robot holds
        what it has: a stale OPEN or CLOSE is never sent again)."""
        if state.n_joints != N_JOINTS:
            return False
        q = np.array(state.joint_positions[:N_JOINTS], dtype=float)
        if not np.all(np.isfinite(q)):
            return False
        self.q = np.clip(q, self.lower, self.upper)
        self.arm_mode = None
        self.last_arm = self._initial_arm()
        self.last_gripper = self._initial_gripper()
        return True

    def _driving_targets(self) -> bool:
        return self.arm_mode is not None

    # ----- per frame ----------------------------------------------------------------------------
    def _control(
        self, obs: Observation, hands: dict[Handedness, HandObservation | None], dt: float
    ) -> None:
        self._drive(obs, hands["Left"], dt)
        self._arm(obs, hands["Right"], dt)
        subsystems = 0
        if self.drive_engaged:
            subsystems |= Subsystem.BASE
        if self.arm_mode is not None:
            subsystems |= MODE_SUBSYSTEM[self.arm_mode]
        if self.gripper_hand:
            subsystems |= Subsystem.GRIPPER
        self.mode_state = replace(
            self.mode_state,
            mode=TeleopMode.ACTIVE if subsystems else TeleopMode.IDLE,
            subsystems=int(subsystems),
        )

    def _centre(self, obs: Observation, hand: HandObservation) -> np.ndarray:
        return palm_centre(aspect_scaled(hand.landmarks, obs.image_size))

    def _drive(self, obs: Observation, left: HandObservation | None, dt: float) -> None:
        base = self.config.base
        previous = self.last_base or BaseVelocity()
        if left is None or left.gesture != Gesture.CLOSED_FIST:
            self.drive_engaged = False
            if left is None:
                self.guards["Left"].reset()
            self.last_base = BaseVelocity(0.0, 0.0, valid=True)
            return
        centre = self._centre(obs, left)
        if not self.drive_engaged:
            self.guards["Left"].reset()
            self.guards["Left"].check(centre)
            if self.tracks.may_engage("Left", left):
                self.drive_engaged = True
                self.drive_anchor.reset()
                self.drive_origin = centre
            self.last_base = BaseVelocity(0.0, 0.0, valid=True)
            return
        if changing(left):
            return  # the fist is changing shape: hold the last command, do not follow
        if not self.guards["Left"].check(centre):
            if self.guards["Left"].tripped:
                self.drive_engaged = False
                self.tracks.forget("Left")
                self.last_base = BaseVelocity(0.0, 0.0, valid=True)
            return  # jump rejected: hold the last output
        if not self.drive_anchor.update(self.tracks.settled("Left")):
            self.drive_origin = centre  # H0 stays at the hand until it rests
            self.last_base = BaseVelocity(0.0, 0.0, valid=True)
            return
        dx, dy = centre - self.drive_origin
        self.last_base = base.command(float(dx), float(-dy), previous, dt)

    def _arm(self, obs: Observation, right: HandObservation | None, dt: float) -> None:
        self.gripper_hand = False
        if right is None:
            self.arm_mode = None
            self.guards["Right"].reset()
            return
        centre = self._centre(obs, right)
        guard = self.guards["Right"]
        if not guard.check(centre):
            if guard.tripped:
                self.arm_mode = None
                self.tracks.forget("Right")
            return  # jump rejected: hold every right-hand output
        if changing(right):
            return  # the hand is changing gesture: the old mode stops following it, holds
        gesture = right.gesture
        # nothing the right hand commands engages before the robot's joints are known, or
        # while the robot does not follow this daemon (engine.ProfilePolicy.targets_known)
        ready = self.tracks.may_engage("Right", right) and self.targets_known
        if gesture in GRIPPER_ACTIONS:
            self.arm_mode = None  # OpenPalm (and ClosedFist) also end any arm mode
            action = GRIPPER_ACTIONS[gesture]
            held = self.last_gripper
            self.gripper_hand = ready
            if ready and (held is None or not held.valid or held.action != action):
                opening = 1.0 if action == GripperAction.OPEN else 0.0
                self.last_gripper = Gripper(action=action, opening=opening, valid=True)
            return
        if gesture not in ARM_GESTURES:
            self.arm_mode = None
            return
        if self.arm_mode != gesture:
            if not ready:
                self.arm_mode = None  # not armed yet (or blocked): no engagement
                return
            self.arm_mode = gesture
            self.arm_anchor.reset()
        if not self.arm_anchor.update(self.tracks.settled("Right")):
            self.arm_origin = centre  # origins stay at the hand (and the arm holds) until it rests
            self.q0 = self.q.copy()
            self.p0 = self.ik.forward(self.q0[1], self.q0[2])
            self.p_cmd = self.p0
        self._arm_target(centre - self.arm_origin, dt)

    def _arm_target(self, delta: np.ndarray, dt: float) -> None:
        arm = self.config.arm
        dx, dy = float(delta[0]), float(delta[1])
        desired = self.q.copy()
        if self.arm_mode == Gesture.POINTING_UP:
            desired[0] = self.q0[0] + arm.waist_gain * dx
        elif self.arm_mode == Gesture.THUMB_UP:
            desired[3] = self.q0[3] + arm.wrist_pitch_gain * dy
            desired[4] = self.q0[4] + arm.wrist_roll_gain * dx
        elif self.arm_mode == Gesture.FINGER_GUN:
            target = (self.p0[0] + arm.reach_gain * dx, self.p0[1] - arm.height_gain * dy)
            target, clamped = self.ik.clamp_to_workspace(*target)
            self.p_cmd = slew_vector(self.p_cmd, target, arm.ee_speed, dt)
            theta2, theta3, ik_clamped = self.ik.inverse(*self.p_cmd)
            self.ik_clamped = clamped or ik_clamped
            desired[1], desired[2] = theta2, theta3
        desired = np.clip(desired, self.lower, self.upper)
        self.q = np.array(
            [slew(p, d, arm.joint_speed, dt) for p, d in zip(self.q, desired, strict=False)],
            dtype=float,
        )
        positions = tuple(float(v) for v in self.q) + (0.0,) * (MAX_ARM_JOINTS - N_JOINTS)
        self.last_arm = ArmTarget(
            mode=ArmMode.JOINT, joint_mask=JOINT_MASK, joint_positions=positions, valid=True
        )

    def _disengage(self) -> None:
        self.drive_engaged = False
        self.arm_mode = None
        for guard in self.guards.values():
            guard.reset()


def fk_wrist(config: HuskyVx300Config, theta2: float, theta3: float) -> tuple[float, float]:
    """Wrist (x, z) for shoulder/elbow angles: the check the tests run against Eq. 2."""
    return config.kinematics.planar().forward(theta2, theta3)


__all__ = ["HuskyVx300Config", "HuskyVx300Policy", "fk_wrist"]

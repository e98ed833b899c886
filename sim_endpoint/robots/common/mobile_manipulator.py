"""A wheeled base with a position-controlled arm and a two-finger gripper.

Husky + ViperX 300 and Stretch are both this shape; each robot folder supplies
a `MobileManipulatorSpec` (URDF, joint names, published limits).

Base: the commanded (v, omega) goes through the robot's speed and acceleration
limits (`DiffDrive`), then drives the chassis as a planar twist each physics
step, with the wheel joints turning at the matching wheel speeds. Wheel-ground
slip is not emulated: PyBullet's skid-steer contact is stick-slip unstable
(a commanded 1 rad/s turn oscillates between 0.2 and 1.7 rad/s), which no
real controller would produce, so the wheels are frictionless rollers and the
chassis follows the limited twist; gravity, contacts and pushing objects stay
physical.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pybullet as p
from gesture_teleop.protocol.messages import (
    ArmMode,
    ArmTarget,
    BaseVelocity,
    Gripper,
    GripperAction,
    HandJoints,
)
from gesture_teleop.sim_endpoint.robots.base import RobotController, RobotReadout, RobotTargets
from gesture_teleop.sim_endpoint.robots.common.diff_drive import DiffDrive, TwistLimits
from gesture_teleop.sim_endpoint.robots.common.ik import ShadowIK

Quaternion = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class ServoJoint:
    """A position-controlled joint: limits in rad (or m), speed in rad/s (or m/s), force in
    N·m (or N)."""

    name: str
    lower: float
    upper: float
    max_velocity: float
    max_force: float

    def __post_init__(self) -> None:
        if not self.lower < self.upper or self.max_velocity <= 0 or self.max_force <= 0:
            raise ValueError(f"bad servo joint {self}")

    def clip(self, value: float) -> float:
        return min(self.upper, max(self.lower, value))


@dataclass(frozen=True, slots=True)
class FingerJoint:
    """One gripper finger joint: its position when closed and when fully open."""

    name: str
    closed: float
    open: float
    max_velocity: float
    max_force: float

    def at(self, opening: float) -> float:
        return self.closed + min(1.0, max(0.0, opening)) * (self.open - self.closed)

    def opening_of(self, position: float) -> float:
        return (position - self.closed) / (self.open - self.closed)


@dataclass(frozen=True)
class MobileManipulatorSpec:
    name: str
    urdf_path: Callable[[], Path]  # built lazily (the Husky URDF is grafted at load time)
    left_wheels: tuple[str, ...]
    right_wheels: tuple[str, ...]
    wheel_radius: float  # m
    effective_track: float  # m (geometric track x separation multiplier)
    twist_limits: TwistLimits
    wheel_max_torque: float  # N·m per wheel
    arm: tuple[ServoJoint, ...]  # in ARM_JOINT_ORDER[name]
    fingers: tuple[FingerJoint, ...]
    ee_link: str
    home: tuple[float, ...]  # initial arm joint positions
    initial_opening: float = 1.0
    # IK orientation candidates for a target (robot base frame); None = position only.
    ik_orientations: Callable[[Sequence[float]], Sequence[Quaternion | None]] = field(
        default=lambda target: (None,)
    )
    ik_tolerance_m: float = 0.01
    # The kinematic model IK runs on: (URDF, its root's position in the robot base frame).
    # None: the robot's own URDF at the origin. An arm-only model is several times faster.
    ik_model: Callable[[], tuple[Path, tuple[float, float, float]]] | None = None
    servo_position_gain: float = 0.3

    def __post_init__(self) -> None:
        if len(self.home) != len(self.arm):
            raise ValueError(f"{self.name}: home has {len(self.home)} joints, arm {len(self.arm)}")
        for joint, q in zip(self.arm, self.home, strict=True):
            if joint.clip(q) != q:
                raise ValueError(f"{self.name}: home {q} outside {joint}")


class MobileManipulatorController(RobotController):
    def __init__(self, spec: MobileManipulatorSpec) -> None:
        self.spec = spec
        self.name = spec.name
        self.drive = DiffDrive(spec.wheel_radius, spec.effective_track, spec.twist_limits)
        self.client = -1
        self.body = -1
        self.ik: ShadowIK | None = None
        self.ik_clamped = False
        self.arm_targets = list(spec.home)
        self.finger_targets = [f.at(spec.initial_opening) for f in spec.fingers]
        self._gripper_closing = False
        self._last_ee_target: tuple[float, ...] | None = None
        self._dirty = True
        self._wheel_cmd: tuple[float, float] | None = None

    # -- loading ---------------------------------------------------------------------------

    def load(self, client: int) -> None:
        self.client = client
        urdf = str(self.spec.urdf_path())
        pose = self.base_pose
        self.body = p.loadURDF(
            urdf,
            pose.position,
            pose.quaternion(),
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client,
        )
        index = {
            p.getJointInfo(self.body, j, physicsClientId=client)[1].decode(): j
            for j in range(p.getNumJoints(self.body, physicsClientId=client))
        }
        links = {
            p.getJointInfo(self.body, j, physicsClientId=client)[12].decode(): j
            for j in range(p.getNumJoints(self.body, physicsClientId=client))
        }
        try:
            self.ee_link = links[self.spec.ee_link]
            self.left = [index[n] for n in self.spec.left_wheels]
            self.right = [index[n] for n in self.spec.right_wheels]
            self.arm_idx = [index[j.name] for j in self.spec.arm]
            self.finger_idx = [index[f.name] for f in self.spec.fingers]
        except KeyError as exc:
            raise ValueError(f"{self.name}: URDF {urdf} has no joint or link {exc}") from None
        for j, q in zip(self.arm_idx, self.spec.home, strict=True):
            p.resetJointState(self.body, j, q, physicsClientId=client)
        for j, q in zip(self.finger_idx, self.finger_targets, strict=True):
            p.resetJointState(self.body, j, q, physicsClientId=client)
        ik_urdf, ik_base = (
            (urdf, (0.0, 0.0, 0.0)) if self.spec.ik_model is None else self.spec.ik_model()
        )
        self.ik = ShadowIK(
            str(ik_urdf),
            self.spec.ee_link,
            [j.name for j in self.spec.arm],
            tolerance_m=self.spec.ik_tolerance_m,
            rest_pose=dict(zip((j.name for j in self.spec.arm), self.spec.home, strict=True)),
            base_position=ik_base,
        )
        local = p.getDynamicsInfo(self.body, -1, physicsClientId=client)
        self._com_to_frame = p.invertTransform(local[3], local[4])
        pos, yaw = self._base_frame()
        self._odom_origin = (pos[0], pos[1], yaw)
        for j in self.left + self.right:
            p.changeDynamics(self.body, j, lateralFriction=0.0, physicsClientId=client)
        self._set_wheels(0.0, 0.0)
        self._flush_servos()

    # -- commands --------------------------------------------------------------------------

    def apply_base(self, cmd: BaseVelocity, dt: float) -> None:
        self.drive.update(cmd.v, cmd.omega, dt)
        self._set_wheels(*self.drive.wheel_speeds())

    def apply_arm(self, cmd: ArmTarget) -> None:
        if cmd.mode == ArmMode.JOINT:
            self._last_ee_target = None
            for i, joint in enumerate(self.spec.arm):
                if cmd.joint_mask & (1 << i):
                    self.arm_targets[i] = joint.clip(cmd.joint_positions[i])
        elif cmd.mode == ArmMode.CARTESIAN:
            assert self.ik is not None
            if self._last_ee_target is not None and (
                math.dist(self._last_ee_target, cmd.ee_position) < 1e-4
            ):
                return  # the same target streamed again: already solved
            self._last_ee_target = tuple(cmd.ee_position)
            result = self.ik.solve(
                cmd.ee_position, self.arm_positions(), self.spec.ik_orientations(cmd.ee_position)
            )
            solved = zip(self.spec.arm, result.joint_positions, strict=True)
            self.arm_targets = [j.clip(q) for j, q in solved]
            self.ik_clamped = result.clamped
        self._dirty = True

    def apply_gripper(self, cmd: Gripper) -> None:
        if cmd.action == GripperAction.OPEN:
            opening = 1.0
        elif cmd.action == GripperAction.CLOSE:
            opening = 0.0
        else:
            opening = cmd.opening
        self.finger_targets = [f.at(opening) for f in self.spec.fingers]
        self._gripper_closing = opening < self.gripper_opening()
        self._dirty = True

    def apply_hand(self, cmd: HandJoints) -> None:
        """No dexterous hand on this robot: hand commands have nothing to move."""

    def hold(self) -> None:
        self.arm_targets = list(self.arm_positions())
        self._last_ee_target = None
        if not self._gripper_closing:  # never let go of a grasp, never keep opening
            self.finger_targets = [
                p.getJointState(self.body, j, physicsClientId=self.client)[0]
                for j in self.finger_idx
            ]
        self._dirty = True

    def emergency_stop(self) -> None:
        self.drive.brake()
        self._set_wheels(0.0, 0.0)
        self.hold()
        self._flush_servos()

    def pre_step(self, dt: float) -> None:
        if self._dirty:
            self._flush_servos()
        self._drive_chassis()

    def _frames(self) -> tuple[tuple[float, float, float], tuple[float, float, float], float]:
        """Centre of mass and base-link URDF frame positions and the base yaw, from one
        PyBullet readout (PyBullet reports the centre of mass)."""
        com_pos, com_orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        pos, orn = p.multiplyTransforms(com_pos, com_orn, *self._com_to_frame)
        return com_pos, pos, p.getEulerFromQuaternion(orn)[2]

    def _base_frame(self) -> tuple[tuple[float, float, float], float]:
        """The base link's URDF frame: position, yaw."""
        _, pos, yaw = self._frames()
        return pos, yaw

    def _drive_chassis(self) -> None:
        """Make the base frame move with the limited twist (v along its heading, omega).
        Runs every physics tick: one pose readout, one velocity readout, one reset."""
        com_pos, pos, yaw = self._frames()
        rx, ry = com_pos[0] - pos[0], com_pos[1] - pos[1]
        lin, ang = p.getBaseVelocity(self.body, physicsClientId=self.client)
        v, omega = self.drive.v, self.drive.omega
        p.resetBaseVelocity(
            self.body,
            (v * math.cos(yaw) - omega * ry, v * math.sin(yaw) + omega * rx, lin[2]),
            (ang[0], ang[1], omega),
            physicsClientId=self.client,
        )

    # -- motors ----------------------------------------------------------------------------

    def _set_wheels(self, left: float, right: float) -> None:
        if self._wheel_cmd == (left, right):
            return
        self._wheel_cmd = (left, right)
        for joints, speed in ((self.left, left), (self.right, right)):
            for j in joints:
                p.setJointMotorControl2(
                    self.body,
                    j,
                    p.VELOCITY_CONTROL,
                    targetVelocity=speed,
                    force=self.spec.wheel_max_torque,
                    physicsClientId=self.client,
                )

    def _flush_servos(self) -> None:
        for j, joint, target in zip(self.arm_idx, self.spec.arm, self.arm_targets, strict=True):
            p.setJointMotorControl2(
                self.body,
                j,
                p.POSITION_CONTROL,
                targetPosition=target,
                maxVelocity=joint.max_velocity,
                force=joint.max_force,
                positionGain=self.spec.servo_position_gain,
                physicsClientId=self.client,
            )
        for j, finger, target in zip(
            self.finger_idx, self.spec.fingers, self.finger_targets, strict=True
        ):
            p.setJointMotorControl2(
                self.body,
                j,
                p.POSITION_CONTROL,
                targetPosition=target,
                maxVelocity=finger.max_velocity,
                force=finger.max_force,
                positionGain=self.spec.servo_position_gain,
                physicsClientId=self.client,
            )
        self._dirty = False

    def close(self) -> None:
        if self.ik is not None:
            self.ik.close()
            self.ik = None

    # -- feedback --------------------------------------------------------------------------

    def arm_positions(self) -> tuple[float, ...]:
        return tuple(
            p.getJointState(self.body, j, physicsClientId=self.client)[0] for j in self.arm_idx
        )

    def ee_world_position(self) -> tuple[float, float, float]:
        state = p.getLinkState(
            self.body, self.ee_link, computeForwardKinematics=True, physicsClientId=self.client
        )
        return tuple(state[4])

    def gripper_opening(self) -> float:
        openings = [
            f.opening_of(p.getJointState(self.body, j, physicsClientId=self.client)[0])
            for j, f in zip(self.finger_idx, self.spec.fingers, strict=True)
        ]
        return sum(openings) / len(openings)

    def read_state(self) -> RobotReadout:
        com_pos, pos, yaw = self._frames()  # one readout for the pose and the COM offset
        lin, ang = p.getBaseVelocity(self.body, physicsClientId=self.client)
        rx, ry = com_pos[0] - pos[0], com_pos[1] - pos[1]
        vx, vy = lin[0] + ang[2] * ry, lin[1] - ang[2] * rx  # base-frame origin velocity
        # the arm and finger joints in one readout (as arm_positions / gripper_opening)
        states = p.getJointStates(
            self.body, self.arm_idx + self.finger_idx, physicsClientId=self.client
        )
        arm = tuple(s[0] for s in states[: len(self.arm_idx)])
        openings = [
            f.opening_of(s[0])
            for s, f in zip(states[len(self.arm_idx) :], self.spec.fingers, strict=True)
        ]
        x0, y0, yaw0 = self._odom_origin
        dx, dy = pos[0] - x0, pos[1] - y0
        c, s = math.cos(yaw0), math.sin(yaw0)
        return RobotReadout(
            base_x=c * dx + s * dy,
            base_y=-s * dx + c * dy,
            base_yaw=math.atan2(math.sin(yaw - yaw0), math.cos(yaw - yaw0)),
            base_v=vx * math.cos(yaw) + vy * math.sin(yaw),
            base_omega=ang[2],
            joint_positions=arm,
            gripper_opening=min(1.0, max(0.0, sum(openings) / len(openings))),
            hand_positions=(),
            ik_clamped=self.ik_clamped,
        )

    def targets(self) -> RobotTargets:
        openings = [
            f.opening_of(q) for f, q in zip(self.spec.fingers, self.finger_targets, strict=True)
        ]
        return RobotTargets(
            base_v=self.drive.v,
            base_omega=self.drive.omega,
            joint_targets=tuple(float(q) for q in self.arm_targets),
            gripper_opening=min(1.0, max(0.0, sum(openings) / len(openings))),
            hand_targets=(),
        )

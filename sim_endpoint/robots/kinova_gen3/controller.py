"""The Gen3 + hand controller: what Kinova's and the hand's firmware do, in PyBullet.

Arm: a target (joint, or Cartesian through `GhostIK`) is held until the next one; each
physics tick the joint setpoints move toward it at no more than the published joint
speed limits, and PyBullet position motors (torque-limited to the actuators' ratings)
track the setpoints. Hand: each actuator's command moves at its rate limit and drives
its coupled joints in fixed ratio (see hands.py).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pybullet as p
from gesture_teleop.protocol.messages import (
    ARM_JOINT_ORDER,
    ArmMode,
    ArmTarget,
    BaseVelocity,
    Gripper,
    GripperAction,
    HandJoints,
)
from gesture_teleop.sim_endpoint.robots.base import RobotController, RobotReadout, RobotTargets
from gesture_teleop.sim_endpoint.robots.kinova_gen3 import urdf_builder
from gesture_teleop.sim_endpoint.robots.kinova_gen3.hands import HandModel
from gesture_teleop.sim_endpoint.robots.kinova_gen3.ik import GhostIK, IKResult, as_xyz

if TYPE_CHECKING:
    from gesture_teleop.sim_endpoint.robots.kinova_gen3.config import KinovaGen3Config

ARM_JOINTS = ARM_JOINT_ORDER["kinova_gen3"]
FLANGE_LINK = "end_effector_link"
TOOL_LINK = "tool_point"
# Elbow-up planar posture, hand down: the IK seed of the table-top home pose.
CLAMP_BISECTIONS = 7  # an unreachable goal is clamped to within 1/128 of the way there
IK_SEED = (0.0, -0.35, math.pi, -2.0, 0.0, -0.8, math.pi / 2)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


def _mean(values: list[float]) -> float:
    """``float(np.mean(values))``, bit for bit, without numpy's per-call cost for the few
    values of one hand actuator: below 8 values numpy adds them in order from 0.0."""
    if len(values) >= 8:  # numpy sums pairwise from here on
        return float(np.mean(values))
    total = 0.0
    for value in values:
        total += value
    return total / len(values)


class KinovaGen3Controller(RobotController):
    has_base = False  # fixed to the table: any valid command feeds the endpoint's watchdog

    def __init__(self, name: str, config: KinovaGen3Config, hand: HandModel) -> None:
        self.name = name
        self.config = config
        self.hand = hand
        self.urdf_path = str(urdf_builder.URDF_FILES[hand.name])
        spec = {j.name: j for j in urdf_builder.ARM_JOINTS}
        self.arm_limits = tuple((spec[n].lower, spec[n].upper) for n in ARM_JOINTS)
        self.arm_velocity = np.array([spec[n].velocity * config.speed_scale for n in ARM_JOINTS])
        self.arm_effort = tuple(spec[n].effort for n in ARM_JOINTS)
        self.ik = GhostIK(self.urdf_path, ARM_JOINTS, FLANGE_LINK, TOOL_LINK, self.arm_limits)
        self.home_joints = self._solve_home()
        self.ik_period = 1.0 / config.ik_rate_hz  # s between IK updates along a line
        self.client: int | None = None
        self.body: int | None = None
        self._reset_targets()

    # -- setup -----------------------------------------------------------------------------
    def _solve_home(self) -> tuple[float, ...]:
        result = self.ik.solve(
            self.config.home_ee,
            IK_SEED,
            IK_SEED,
            self._hand_rest(),
            iterations=20,
            inner_iterations=50,
        )
        if result.error > self.config.ik_tolerance:
            raise ValueError(f"home pose {self.config.home_ee} unreachable ({result.error:.3f} m)")
        return result.joints

    def _hand_rest(self) -> dict[str, float]:
        return {j: 0.0 for j in self.hand.joint_names}

    def _reset_targets(self) -> None:
        self.arm_target = np.array(self.home_joints)
        self.arm_setpoint = np.array(self.home_joints)
        self.hand_target = np.array([max(a.lower, 0.0) for a in self.hand.actuators])
        self.hand_setpoint = self.hand_target.copy()
        self.ik_clamped = False
        self.last_cartesian: tuple[float, float, float] | None = None
        self.cart_goal: np.ndarray | None = None  # tool point goal, arm base frame
        self.cart_goal_joints: tuple[float, ...] = self.home_joints
        self.cart_setpoint = np.zeros(3)  # straight-line tool setpoint toward the goal
        self.cart_joints: tuple[float, ...] = self.home_joints  # IK of cart_setpoint
        self._ik_timer = 0.0
        self.cart_speed = 0.0
        # (arm target, hand target, dt) whose step left the setpoints unchanged (pre_step)
        self._settled_for: tuple[bytes, bytes, float] | None = None

    def load(self, client: int) -> None:
        self.client = client
        pos = self.base_pose.position
        self.body = p.loadURDF(
            self.urdf_path,
            basePosition=pos,
            baseOrientation=self.base_pose.quaternion(),
            useFixedBase=True,
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client,
        )
        index: dict[str, int] = {}
        for j in range(p.getNumJoints(self.body, physicsClientId=client)):
            info = p.getJointInfo(self.body, j, physicsClientId=client)
            index[info[1].decode()] = j
            index["link:" + info[12].decode()] = j
        self.index = index
        self.arm_idx = [index[n] for n in ARM_JOINTS]
        self.hand_joint_names = self.hand.joint_names
        self.hand_idx = [index[n] for n in self.hand_joint_names]
        self.tool_idx = index["link:" + TOOL_LINK]
        self.motor_idx = self.arm_idx + self.hand_idx
        hand_effort = []
        for n in self.hand_joint_names:
            info = p.getJointInfo(self.body, index[n], physicsClientId=client)
            hand_effort.append(float(info[10]))
        self.motor_force = list(self.arm_effort) + hand_effort
        self.motor_gain = [self.config.arm_position_gain] * 7 + [
            self.config.hand_position_gain
        ] * len(self.hand_idx)
        for link in range(-1, p.getNumJoints(self.body, physicsClientId=client)):
            p.changeDynamics(self.body, link, lateralFriction=0.8, physicsClientId=client)
        for link in self.hand_links():
            p.changeDynamics(
                self.body,
                link,
                lateralFriction=self.config.finger_friction,
                spinningFriction=0.002,
                physicsClientId=client,
            )
        self._reset_targets()
        for j, q in zip(self.arm_idx, self.home_joints, strict=True):
            p.resetJointState(self.body, j, q, physicsClientId=client)
        for j in self.hand_idx:
            p.resetJointState(self.body, j, 0.0, physicsClientId=client)
        self._drive()

    def hand_links(self) -> list[int]:
        first = self.index["hand_mount_joint"]
        return list(range(first, p.getNumJoints(self.body, physicsClientId=self.client)))

    # -- commands --------------------------------------------------------------------------
    def apply_base(self, cmd: BaseVelocity, dt: float) -> None:
        """The Gen3 is fixed to the table: base commands have nothing to move."""

    def apply_arm(self, cmd: ArmTarget) -> None:
        if not cmd.valid:
            return
        if cmd.mode == ArmMode.CARTESIAN:
            if _finite(cmd.ee_position):
                self._apply_cartesian(as_xyz(cmd.ee_position))
            return
        target = self.arm_target.copy()
        for i in range(7):
            if cmd.joint_mask >> i & 1:
                q = float(cmd.joint_positions[i])
                if not math.isfinite(q):
                    return
                if self.arm_limits[i][0] is None:  # continuous: the nearest equivalent angle
                    q = self.arm_setpoint[i] + _wrap(q - self.arm_setpoint[i])
                target[i] = self.ik._clip(i, q)
        self.arm_target = target
        self.ik_clamped = False
        self.last_cartesian = None
        self.cart_goal = None

    def _apply_cartesian(self, target: tuple[float, float, float]) -> None:
        """A new Cartesian goal: clamp it into reach, then move the tool there in a
        straight line at `cartesian_speed` (as Kinova's Cartesian reach does)."""
        if target == self.last_cartesian:
            return
        self.last_cartesian = target
        x, y, z = target
        cfg = self.config
        boxed = (
            min(max(x, -cfg.workspace_radius), cfg.workspace_radius),
            min(max(y, -cfg.workspace_radius), cfg.workspace_radius),
            min(max(z, cfg.workspace_min_z), cfg.workspace_max_z),
        )
        if self.cart_goal is None:
            self.cart_setpoint = np.array(
                self.ik.tool_position(tuple(self.arm_setpoint), self._hand_angles())
            )
            self.cart_joints = tuple(self.arm_setpoint)
            self.cart_speed = 0.0
        hand = self._hand_angles()
        # A streamed goal is near the current one: a cheap null-space update usually
        # converges; a jump gets PyBullet's full null-space solve.
        result = self.ik.track(boxed, self.cart_joints, self.home_joints, hand)
        if result.error > cfg.ik_tolerance / 5:
            result = self.ik.solve(boxed, self.cart_joints, self.home_joints, hand, iterations=6)
        reachable = result.error <= cfg.ik_tolerance
        self.ik_clamped = boxed != target or not reachable
        if not reachable:
            result = self._farthest_reachable(np.array(boxed), hand)
        self.cart_goal = np.array(result.reached)
        self.cart_goal_joints = result.joints

    def _farthest_reachable(self, target: np.ndarray, hand: dict[str, float]) -> IKResult:
        """Clamp: the farthest point toward `target`, on the straight line from where the
        tool is going now, that the arm reaches with the hand pointing down (bisection)."""
        start = self.cart_setpoint.copy()
        best = IKResult(self.cart_joints, as_xyz(start), 0.0)
        lo, hi = 0.0, 1.0
        for _ in range(CLAMP_BISECTIONS):
            mid = 0.5 * (lo + hi)
            point = start + mid * (target - start)
            trial = self.ik.solve(tuple(point), best.joints, self.home_joints, hand, iterations=3)
            if trial.error <= self.config.ik_tolerance:
                lo, best = mid, trial
            else:
                hi = mid
        return best

    def _track_cartesian(self, goal: np.ndarray, dt: float) -> None:
        delta = goal - self.cart_setpoint
        distance = float(np.linalg.norm(delta))
        accel = self.config.cartesian_acceleration
        # Trapezoidal speed profile: accelerate, cruise, brake to stop on the goal.
        self.cart_speed = min(
            self.cart_speed + accel * dt,
            self.config.cartesian_speed,
            math.sqrt(2.0 * accel * distance),
        )
        step = self.cart_speed * dt
        if distance <= max(step, 1e-5):
            self.cart_setpoint = goal.copy()
            self.cart_speed = 0.0
            self.cart_joints = self.cart_goal_joints
            self.arm_target = np.array(self.cart_goal_joints)
            return
        self.cart_setpoint = self.cart_setpoint + delta * (step / distance)
        self._ik_timer -= dt
        if self._ik_timer > 1e-9:
            return
        self._ik_timer += self.ik_period
        result = self.ik.track(
            tuple(self.cart_setpoint), self.cart_joints, self.home_joints, self._hand_angles()
        )
        self.cart_joints = result.joints
        self.arm_target = np.array(result.joints)

    def _hand_angles(self) -> dict[str, float]:
        """Joint angles of the hand at its current targets (the IK must see the wrist)."""
        angles: dict[str, float] = {}
        for actuator, command in zip(self.hand.actuators, self.hand_target, strict=True):
            angles.update(actuator.joint_targets(float(command)))
        return angles

    def apply_gripper(self, cmd: Gripper) -> None:
        """Gripper messages act on the hand's finger actuators (wrist untouched):
        OPEN = every finger fully open, CLOSE = fully closed, POSITION = closure 1 - opening."""
        if not cmd.valid:
            return
        if cmd.action == GripperAction.OPEN:
            closure = 0.0
        elif cmd.action == GripperAction.CLOSE:
            closure = 1.0
        else:
            if not math.isfinite(cmd.opening):
                return
            closure = 1.0 - min(max(float(cmd.opening), 0.0), 1.0)
        for i, actuator in enumerate(self.hand.actuators):
            if actuator.is_finger():
                self.hand_target[i] = closure

    def apply_hand(self, cmd: HandJoints) -> None:
        """HandJoints channels in HAND_CHANNELS order (n_channels must match the hand)."""
        if not cmd.valid or cmd.n_channels != self.hand.n_channels:
            return
        values = [float(v) for v in cmd.positions[: cmd.n_channels]]
        if not _finite(values):
            return
        for i, (actuator, value) in enumerate(zip(self.hand.actuators, values, strict=True)):
            self.hand_target[i] = min(max(value, actuator.lower), actuator.upper)

    def hold(self) -> None:
        """Freeze every target at the current setpoint (what the motors are commanded to
        now), so the arm stops without sagging and a grasp keeps squeezing."""
        self.arm_target = self.arm_setpoint.copy()
        self.hand_target = self.hand_setpoint.copy()
        self.last_cartesian = None
        self.cart_goal = None

    # -- stepping --------------------------------------------------------------------------
    def pre_step(self, dt: float) -> None:
        if self.cart_goal is not None:
            self._track_cartesian(self.cart_goal, dt)
        targets = (self.arm_target.tobytes(), self.hand_target.tobytes(), dt)
        if targets == self._settled_for:
            return  # the setpoints are at their fixed point for these targets: nothing moves
        before = (self.arm_setpoint.tobytes(), self.hand_setpoint.tobytes())
        step = self.arm_velocity * dt
        self.arm_setpoint += np.clip(self.arm_target - self.arm_setpoint, -step, step)
        for i, actuator in enumerate(self.hand.actuators):
            delta = self.hand_target[i] - self.hand_setpoint[i]
            limit = actuator.rate * dt
            self.hand_setpoint[i] += min(max(delta, -limit), limit)
        if before == (self.arm_setpoint.tobytes(), self.hand_setpoint.tobytes()):
            # Unchanged by a step: unchanged by every later step with the same targets, and
            # the motors already hold these setpoints (PyBullet keeps a motor's last target).
            self._settled_for = targets
            return
        self._settled_for = None
        self._drive()

    def _drive(self) -> None:
        targets = list(self.arm_setpoint)
        for actuator, command in zip(self.hand.actuators, self.hand_setpoint, strict=True):
            targets.extend(q for q in actuator.joint_targets(float(command)).values())
        p.setJointMotorControlArray(
            self.body,
            self.motor_idx,
            p.POSITION_CONTROL,
            targetPositions=targets,
            forces=self.motor_force,
            positionGains=self.motor_gain,
            physicsClientId=self.client,
        )

    # -- feedback --------------------------------------------------------------------------
    def measured_arm(self) -> tuple[float, ...]:
        states = p.getJointStates(self.body, self.arm_idx, physicsClientId=self.client)
        return tuple(s[0] for s in states)

    def measured_hand_joints(self) -> dict[str, float]:
        states = p.getJointStates(self.body, self.hand_idx, physicsClientId=self.client)
        return {n: s[0] for n, s in zip(self.hand_joint_names, states, strict=True)}

    def measured_hand(self, joints: dict[str, float] | None = None) -> tuple[float, ...]:
        """Each actuator's position, recovered from its joints (mean of angle / ratio) and
        clamped to the actuator's range (contact can push a joint a hair past its limit)."""
        joints = self.measured_hand_joints() if joints is None else joints
        out = []
        for actuator in self.hand.actuators:
            value = _mean([joints[j] / r for j, r in actuator.joints])
            out.append(min(max(value, actuator.lower), actuator.upper))
        return tuple(out)

    def tool_position(self) -> tuple[float, float, float]:
        """Measured tool point (hand grasp centre) in the arm base frame."""
        state = p.getLinkState(
            self.body, self.tool_idx, computeForwardKinematics=True, physicsClientId=self.client
        )
        world = np.array(state[4]) - np.array(self.base_pose.position)
        c, s = math.cos(-self.base_pose.yaw), math.sin(-self.base_pose.yaw)
        return (c * world[0] - s * world[1], s * world[0] + c * world[1], float(world[2]))

    def read_state(self) -> RobotReadout:
        # one readout of every motor joint (arm, then hand), as measured_arm/_hand_joints
        states = p.getJointStates(self.body, self.motor_idx, physicsClientId=self.client)
        positions = [s[0] for s in states]
        arm = positions[: len(self.arm_idx)]
        hand = self.measured_hand(
            dict(zip(self.hand_joint_names, positions[len(self.arm_idx) :], strict=True))
        )
        fingers = [v for v, a in zip(hand, self.hand.actuators, strict=True) if a.is_finger()]
        x, y, _ = self.base_pose.position
        return RobotReadout(
            base_x=x,
            base_y=y,
            base_yaw=self.base_pose.yaw,
            base_v=0.0,
            base_omega=0.0,
            # Continuous joints are reported wrapped to [-pi, pi) (the protocol's range).
            joint_positions=tuple(
                _wrap(q) if lim[0] is None else q
                for q, lim in zip(arm, self.arm_limits, strict=True)
            ),
            gripper_opening=float(min(max(1.0 - _mean(fingers), 0.0), 1.0)),
            hand_positions=hand,
            ik_clamped=self.ik_clamped,
        )

    def targets(self) -> RobotTargets:
        """Gripper messages act on the hand's fingers, so the hand targets carry them."""
        return RobotTargets(
            base_v=0.0,
            base_omega=0.0,
            joint_targets=tuple(float(q) for q in self.arm_target),
            gripper_opening=None,
            hand_targets=tuple(float(v) for v in self.hand_target),
        )

    def __del__(self) -> None:
        ik = getattr(self, "ik", None)
        if ik is not None:
            ik.close()

"""The robot interface the endpoint drives. One folder per robot under robots/,
each with its URDF (figures' sources in comments), a config dataclass and a
controller implementing this class.

Data flows one way: Transport -> Codec (reject and count) -> Watchdog ->
RobotController.apply_* -> PyBullet step -> RobotController.read_state().
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Protocol

from gesture_teleop.protocol.messages import ArmTarget, BaseVelocity, Gripper, HandJoints
from gesture_teleop.sim_endpoint.pose import Pose


@dataclass(frozen=True, slots=True)
class RobotReadout:
    """What a controller measures after a physics step (SI units)."""

    base_x: float
    base_y: float
    base_yaw: float
    base_v: float
    base_omega: float
    joint_positions: tuple[float, ...]  # the arm (and lift/telescope) joints, in command order
    gripper_opening: float  # 0..1
    hand_positions: tuple[float, ...]  # hand channels in HAND_CHANNELS order (may be empty)
    ik_clamped: bool


@dataclass(frozen=True, slots=True)
class RobotTargets:
    """What the controller drives toward right now, after its limits: the command set in
    force at this tick (recorded as a dataset's ``action``; SI units like RobotReadout)."""

    base_v: float  # the twist after the speed/acceleration limiter (0 for a fixed base)
    base_omega: float
    joint_targets: tuple[float, ...]  # clipped joint targets (IK solved), in command order
    gripper_opening: float | None  # 0..1 target of a parallel gripper; None: no gripper
    hand_targets: tuple[float, ...]  # hand actuator targets in HAND_CHANNELS order (may be empty)


class RobotController(ABC):
    """Emulates one robot as its real controller would: limits, rates, timeouts."""

    name: str
    # Where load() puts the base (world frame). The world sets it from the scene
    # before calling load(); controllers pass it to loadURDF.
    base_pose: Pose = Pose()
    # False for fixed-base arms: then any valid command (not only BaseVelocity) feeds the
    # endpoint's watchdog (`--watchdog-feed auto`).
    has_base: bool = True

    @abstractmethod
    def load(self, client: int) -> None:
        """Load the URDF(s) into the PyBullet client at `self.base_pose`, initial pose set."""

    @abstractmethod
    def apply_base(self, cmd: BaseVelocity, dt: float) -> None:
        """Track (v, omega) with the robot's acceleration and speed limits."""

    @abstractmethod
    def apply_arm(self, cmd: ArmTarget) -> None:
        """Set a new arm target (joint or Cartesian via IK); held until the next one."""

    @abstractmethod
    def apply_gripper(self, cmd: Gripper) -> None: ...

    @abstractmethod
    def apply_hand(self, cmd: HandJoints) -> None: ...

    @abstractmethod
    def hold(self) -> None:
        """Hold the arm, gripper and hand where they are now (watchdog / e-stop)."""

    @abstractmethod
    def pre_step(self, dt: float) -> None:
        """Called before each physics step: drive motors toward the current targets."""

    @abstractmethod
    def read_state(self) -> RobotReadout: ...

    @abstractmethod
    def targets(self) -> RobotTargets:
        """The current targets after limits (what `--record-dataset` records as the action)."""

    def emergency_stop(self) -> None:
        """E-stop: stop every motor now (wheels braked, arm/gripper/hand held). Called once
        when the e-stop engages; no other command reaches the robot until it is released.
        Default: `hold()`."""
        self.hold()

    def close(self) -> None:  # noqa: B027 (optional hook, deliberately empty)
        """Release what `load()` opened besides the world's bodies (e.g. an IK client)."""


class RobotConfig(Protocol):
    """What a robot's registered config is (robots/<name>/config.py): a validated dataclass,
    default-constructed as the published robot, that builds its controller."""

    def build(self) -> RobotController: ...

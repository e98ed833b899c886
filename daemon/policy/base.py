"""The policy interface: a pure, deterministic state machine per frame.

No I/O happens here and time comes in with the observation, so every seed
behaviour can be tested from landmark traces alone.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

from gesture_teleop.daemon.perception.types import Observation
from gesture_teleop.daemon.policy.menu import MenuButton
from gesture_teleop.protocol.messages import (
    ArmTarget,
    BaseVelocity,
    EStop,
    Gripper,
    HandJoints,
    ModeState,
    ProfileId,
    RobotState,
)


@dataclass(frozen=True, slots=True)
class Commands:
    """What one policy step wants on the wire. ``None`` means "this profile has no
    such actuator" (the loop does not publish it), not "stop": holding is expressed
    by repeating the last target with ``valid=True``."""

    base: BaseVelocity | None
    arm: ArmTarget | None
    gripper: Gripper | None
    hand: HandJoints | None
    mode: ModeState
    estop: EStop | None = None  # set on the step that engages or resets an e-stop


class TeleopPolicy(ABC):
    """One profile's control scheme."""

    #: True when the profile needs body-pose landmarks (the loop runs the pose model only then).
    needs_pose: bool = False
    #: What the Heartbeat says this daemon drives (a profile may set it per instance).
    profile_id: ProfileId = ProfileId.NONE

    @property
    def hold_reason(self) -> str:
        """Why target modes hold (for the operator), "" when they may engage."""
        return ""

    @property
    def menu_buttons(self) -> tuple[MenuButton, ...]:
        """The hover menu's layout, in the order ``ModeState.hover_button`` counts (empty:
        the profile has no menu). The preview draws it."""
        return ()

    @abstractmethod
    def step(self, obs: Observation) -> Commands:
        """Advance the state machine by one frame and return the commands for it."""

    @abstractmethod
    def stop(self, t: float) -> Commands:
        """Commands for a stop without an observation (camera fault, shutdown):
        zero velocity (valid), arm and hand targets held."""

    @abstractmethod
    def engage_estop(self, t: float, reason: int) -> Commands:
        """Latch an e-stop: motion is refused until ``reset_estop``."""

    @abstractmethod
    def reset_estop(self, t: float) -> Commands:
        """Explicitly release a latched e-stop (the policy returns to idle)."""

    @abstractmethod
    def held(self) -> Commands:
        """What holding looks like now, without changing anything: base stopped, the held
        targets, mode idle (the loop sends it while the robot does not take this daemon's
        commands)."""

    @abstractmethod
    def sync_robot_state(self, state: RobotState | None, *, in_control: bool = True) -> None:
        """Robot feedback in: the latest RobotState (None: none heard recently) and whether
        the robot takes this daemon's commands."""

"""The safety shell every profile runs inside.

`ProfilePolicy.step` does what is common to all profiles, in this order:

1. dt from ``obs.t`` (clamped to ``safety.dt_max``; a backwards clock gives 0);
2. hands with non-finite landmarks are dropped (treated as not seen); the rest update
   the hand tracks that decide when a hand may engage (policy/clutch.py);
3. the e-stop gesture (held for its hold time) latches an e-stop;
4. while e-stopped: base zero (valid), arm/gripper/hand held, mode ESTOP;
5. otherwise the profile's ``_control`` runs; its result is checked, and a
   non-finite value anywhere falls back to the stop commands.

Holding means repeating the last target with ``valid=True``. Before a profile
has ever produced a target, the held value is the message with ``valid=False``
("no information"), so nothing is sent home on its own.

Robot feedback is an input like the observation (`sync_robot_state`, called by the loop
with each RobotState it hears): the robot's measured joints seed every held target, so
the first arm command is where the arm is. Until a state has been synced (unless
``safety.assume_start_pose``), and whenever the robot does not follow this daemon (no
lease, or it awaits a zero after a watchdog trip, an e-stop release or a lease change),
no target mode engages and the targets are re-seeded from each state: their outputs go
back to "no information", so nothing the robot did not measure is ever sent.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from gesture_teleop.common.config import check, check_positive, check_range
from gesture_teleop.daemon.perception.types import (
    Gesture,
    Handedness,
    HandObservation,
    Observation,
)
from gesture_teleop.daemon.policy.base import Commands, TeleopPolicy
from gesture_teleop.daemon.policy.clutch import EngageConfig, HandTracks
from gesture_teleop.daemon.policy.geometry import finite
from gesture_teleop.protocol.messages import (
    ArmTarget,
    BaseVelocity,
    EStop,
    EStopReason,
    Gripper,
    HandJoints,
    ModeState,
    RobotState,
    TeleopMode,
)

EStopHands = Literal["both", "left", "right", "either"]


@dataclass
class EStopGestureConfig:
    """The e-stop gesture: ``gesture`` shown by ``hands`` for ``hold_s`` seconds.
    ``gesture = "None"`` disables the gesture (the daemon's signal path still works)."""

    gesture: Gesture = Gesture.THUMB_UP
    hands: EStopHands = "both"
    hold_s: float = 1.0

    def __post_init__(self) -> None:
        check_range(self.hold_s, "hold_s", 0.0, 10.0)

    @property
    def enabled(self) -> bool:
        return self.gesture != Gesture.NONE


@dataclass
class SafetyConfig:
    dt_max: float = 0.1  # s, the largest step any rate limit integrates over
    jump_threshold: float = 0.15  # image height units per frame
    jump_max_rejections: int = 10  # then the hand counts as new: disengage
    min_hand_score: float = 0.5  # tracker handedness confidence to use a hand
    # Before any RobotState: False (default) holds every target (arm modes do not
    # engage); True starts them from the profile's start pose (arm.start, ee_home, ...),
    # for a robot that gives no feedback. A state, once heard, seeds them either way.
    assume_start_pose: bool = False
    estop: EStopGestureConfig = field(default_factory=EStopGestureConfig)
    engage: EngageConfig = field(default_factory=EngageConfig)

    def __post_init__(self) -> None:
        check_positive(self.dt_max, "dt_max")
        check(self.dt_max <= 1.0, "dt_max", "must be <= 1.0 s")
        check_positive(self.jump_threshold, "jump_threshold")
        check(self.jump_max_rejections >= 1, "jump_max_rejections", "must be >= 1")
        check_range(self.min_hand_score, "min_hand_score", 0.0, 1.0)


class EStopDetector:
    """Latches when the configured gesture has been held continuously for hold_s."""

    def __init__(self, config: EStopGestureConfig) -> None:
        self.config = config
        self.since: float | None = None

    def update(self, t: float, hands: dict[Handedness, HandObservation | None]) -> bool:
        if not self.config.enabled:
            return False
        showing = {
            side: hand is not None and hand.gesture == self.config.gesture
            for side, hand in hands.items()
        }
        wanted = {
            "both": showing["Left"] and showing["Right"],
            "left": showing["Left"],
            "right": showing["Right"],
            "either": showing["Left"] or showing["Right"],
        }[self.config.hands]
        if not wanted:
            self.since = None
            return False
        if self.since is None:
            self.since = t
        return t - self.since >= self.config.hold_s

    def reset(self) -> None:
        self.since = None


class ProfilePolicy(TeleopPolicy):
    """Common state and safety semantics; subclasses implement ``_control``."""

    def __init__(self, safety: SafetyConfig) -> None:
        self.safety = safety
        self.tracks = HandTracks(safety.engage)
        self.estop_detector = EStopDetector(safety.estop)
        self.estopped = False
        self.t_last: float | None = None
        self.last_arm: ArmTarget | None = self._initial_arm()
        self.last_gripper: Gripper | None = self._initial_gripper()
        self.last_hand: HandJoints | None = self._initial_hand()
        self.last_base: BaseVelocity | None = self._initial_base()
        self.mode_state = ModeState(profile=self.profile_id, mode=self._idle_mode())
        self.robot: RobotState | None = None  # the latest state synced (None: none yet)
        self.measured = False  # the held targets were seeded from a RobotState
        self.robot_follows = True  # the robot takes this daemon's commands (the loop says)

    # ----- what each profile provides -------------------------------------------------------
    def _initial_base(self) -> BaseVelocity | None:
        return None

    def _initial_arm(self) -> ArmTarget | None:
        return None

    def _initial_gripper(self) -> Gripper | None:
        return None

    def _initial_hand(self) -> HandJoints | None:
        return None

    def _idle_mode(self) -> TeleopMode:
        return TeleopMode.IDLE

    @abstractmethod
    def _control(
        self, obs: Observation, hands: dict[Handedness, HandObservation | None], dt: float
    ) -> None:
        """Update last_base/last_arm/last_gripper/last_hand/mode_state for this frame."""

    @abstractmethod
    def _disengage(self) -> None:
        """Drop every clutch (origins, modes, pickups): the next motion needs a fresh onset."""

    def _seed(self, state: RobotState) -> bool:
        """Set the held targets from the robot's measured state: the values modes start
        from (joints, end effector, hand closures) and every target output back to "no
        information"; drop the target modes. False: the state lacks what this profile
        needs (another robot's), nothing changed."""
        return True

    def _driving_targets(self) -> bool:
        """A target mode (arm, hand) follows a hand right now."""
        return False

    # ----- robot feedback -------------------------------------------------------------------
    def sync_robot_state(self, state: RobotState | None, *, in_control: bool = True) -> None:
        """Robot feedback in: ``state`` the latest RobotState (None: the robot is not heard),
        ``in_control`` whether it takes this daemon's commands (it holds the lease and the
        robot is armed). The first usable state seeds the held targets (one that arrives
        while an assumed start pose is being driven waits until the operator lets go);
        while the robot does not follow, every state re-seeds them (it may have been moved
        by someone else, or it holds where a trip stopped it) and target modes stay off."""
        self.robot_follows = in_control and state is not None
        if state is None and self.measured and self.robot is not None:
            # silent: the robot may move (another operator, a restart) without this daemon
            # hearing it, so what was seeded is stale; re-seeded when it is heard again
            self.measured = False
            self._seed(self.robot)
        if state is None or not state.valid:
            return
        self.robot = state
        if in_control and (self.measured or self._driving_targets()):
            return
        if self._seed(state):
            self.measured = True

    @property
    def targets_known(self) -> bool:
        """Target modes may engage: the held targets are where the robot is (measured, or
        assumed by ``safety.assume_start_pose``) and the robot follows this daemon."""
        known = self.measured or self.safety.assume_start_pose
        return known and self.robot_follows

    @property
    def hold_reason(self) -> str:
        """Why target modes hold (for the operator), "" when they may engage."""
        if not self.robot_follows:
            return "the robot does not follow this daemon"
        if self.measured or self.safety.assume_start_pose:
            return ""
        if self.robot is None:
            return "waiting for the robot's state"
        return "the robot's state does not fit this profile"

    # ----- TeleopPolicy -----------------------------------------------------------------------
    def step(self, obs: Observation) -> Commands:
        dt = self._advance(obs.t)
        hands = self._usable_hands(obs)
        width, height = obs.image_size
        self.tracks.update(hands, width / height if height else 1.0)
        if not self.estopped and self.estop_detector.update(obs.t, hands):
            return self.engage_estop(obs.t, int(EStopReason.OPERATOR))
        if self.estopped:
            return self._estop_commands(None)
        self._control(obs, hands, dt)
        commands = self._commands()
        if not commands_finite(commands):
            return self.stop(obs.t)
        return commands

    def stop(self, t: float) -> Commands:
        self._advance(t)
        self._zero_base()
        self._disengage()
        self.tracks.reset()  # like a loss of every hand: each one settles again
        if not self.estopped:
            self.mode_state = replace(
                self.mode_state, mode=self._idle_mode(), subsystems=0, dwell_progress=0.0
            )
        return self._commands()

    def engage_estop(self, t: float, reason: int = int(EStopReason.SIGNAL)) -> Commands:
        self._advance(t)
        first = not self.estopped
        self.estopped = True
        self._zero_base()
        self._disengage()
        self.tracks.reset()
        self.estop_detector.reset()
        message = EStop(engaged=True, reason=EStopReason(reason)) if first else None
        return self._estop_commands(message)

    def reset_estop(self, t: float) -> Commands:
        self._advance(t)
        self.estopped = False
        self._zero_base()
        self._disengage()
        self.tracks.block()  # a gesture still shown from before must be released first
        self.estop_detector.reset()
        self.mode_state = ModeState(profile=self.profile_id, mode=self._idle_mode())
        if self.robot is not None:
            # the robot braked where it was and holds there: the targets held from before
            # the e-stop are stale, so the reset carries none and the next state re-seeds
            self.measured = False
            self._seed(self.robot)
        commands = self._commands()
        return replace(commands, estop=EStop(engaged=False, reason=EStopReason.NONE))

    def held(self) -> Commands:
        base = None if self.last_base is None else BaseVelocity(0.0, 0.0, valid=True)
        mode = self.mode_state
        if mode.mode != TeleopMode.ESTOP:
            mode = replace(mode, mode=self._idle_mode(), subsystems=0, dwell_progress=0.0)
        return replace(self._commands(), base=base, mode=mode)

    # ----- helpers ----------------------------------------------------------------------------
    def _advance(self, t: float) -> float:
        if self.t_last is None or not math.isfinite(t):
            dt = 0.0
        else:
            dt = t - self.t_last
            dt = 0.0 if not math.isfinite(dt) or dt < 0 else min(dt, self.safety.dt_max)
        if math.isfinite(t) and (self.t_last is None or t > self.t_last):
            self.t_last = t
        return dt

    def _usable_hands(self, obs: Observation) -> dict[Handedness, HandObservation | None]:
        hands: dict[Handedness, HandObservation | None] = {"Left": None, "Right": None}
        for hand in obs.hands:
            if hand.handedness not in hands or hands[hand.handedness] is not None:
                continue
            ok = finite(hand.landmarks) and np.shape(hand.landmarks) == (21, 3)
            if hand.world_landmarks is not None and not finite(hand.world_landmarks):
                hand = replace(hand, world_landmarks=None)
            if ok and hand.score >= self.safety.min_hand_score:
                hands[hand.handedness] = hand
        return hands

    def _zero_base(self) -> None:
        if self.last_base is not None:
            self.last_base = BaseVelocity(0.0, 0.0, valid=True)

    def _estop_commands(self, message: EStop | None) -> Commands:
        self.mode_state = replace(
            self.mode_state,
            mode=TeleopMode.ESTOP,
            subsystems=0,
            hover_button=-1,
            dwell_progress=0.0,
        )
        return replace(self._commands(), estop=message)

    def _commands(self) -> Commands:
        return Commands(
            base=self.last_base,
            arm=self.last_arm,
            gripper=self.last_gripper,
            hand=self.last_hand,
            mode=self.mode_state,
        )


def commands_finite(commands: Commands) -> bool:
    values: list[float] = []
    if commands.base is not None:
        values += [commands.base.v, commands.base.omega]
    if commands.arm is not None:
        values += [*commands.arm.joint_positions, *commands.arm.ee_position]
    if commands.gripper is not None:
        values.append(commands.gripper.opening)
    if commands.hand is not None:
        values += list(commands.hand.positions)
    values.append(commands.mode.dwell_progress)
    return all(math.isfinite(v) for v in values)

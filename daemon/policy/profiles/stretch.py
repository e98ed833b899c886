"""stretch: seed 002's hover menu, base/lift/arm/gripper modes and the two-palms quit.

Absolute mappings (fingertip offset, wrist height, elbow angle, pinch) have no origin to
capture, so they re-engage by *pickup* (soft takeover): after activation or a loss, a mode
only takes control once the operator's measurement agrees with the held output (fingertip
inside the base deadzone, on a settled hand (policy/clutch.py); lift/extension level within
``pickup_levels`` of the held level; pinch state equal to the held gripper state). Nothing
jumps. Coordinates are in the operator's frame (+x = their own right, the preview's mirror
view), so the menu buttons are where the operator sees them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import ClassVar, Literal

import numpy as np
from gesture_teleop.common.config import check, check_positive, check_range
from gesture_teleop.daemon.perception.types import Handedness, HandObservation, Observation
from gesture_teleop.daemon.policy.clutch import JumpGuard
from gesture_teleop.daemon.policy.drive import BaseDriveConfig
from gesture_teleop.daemon.policy.engine import ProfilePolicy, SafetyConfig
from gesture_teleop.daemon.policy.geometry import angle_at, aspect_scaled, hand_size
from gesture_teleop.daemon.policy.limits import clamp, slew
from gesture_teleop.daemon.policy.menu import HoverMenu, MenuButton, Rect
from gesture_teleop.daemon.policy.twopalms import TwoPalmsConfig, TwoPalmsDetector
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

BUTTONS = ("base", "lift", "arm", "gripper", "continue")
BUTTON_SUBSYSTEM = (Subsystem.BASE, Subsystem.LIFT, Subsystem.ARM, Subsystem.GRIPPER)
CONTINUE = 4
LIFT, EXTENSION = 0, 1  # indices in ARM_JOINT_ORDER["stretch"]
N_JOINTS = len(ARM_JOINT_ORDER["stretch"])
# MediaPipe pose indices (person-centric labels): shoulder, elbow, wrist.
POSE_ARM = {"right": (12, 14, 16), "left": (11, 13, 15)}
POSE_SHOULDERS = (11, 12)


DEFAULT_BUTTONS: dict[str, Rect] = {
    "base": (0.02, 0.02, 0.22, 0.17),
    "lift": (0.26, 0.02, 0.46, 0.17),
    "arm": (0.50, 0.02, 0.70, 0.17),
    "gripper": (0.74, 0.02, 0.94, 0.17),
    "continue": (0.74, 0.82, 0.98, 0.98),
}


@dataclass
class MenuConfig:
    dwell_s: float = 2.0
    buttons: dict[str, Rect] = field(default_factory=lambda: dict(DEFAULT_BUTTONS))

    def __post_init__(self) -> None:
        check_positive(self.dwell_s, "dwell_s")
        check(
            set(self.buttons) == set(BUTTONS),
            "buttons",
            f"must define exactly {list(BUTTONS)}, got {sorted(self.buttons)}",
        )
        for name, (x0, y0, x1, y1) in self.buttons.items():
            ok = 0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1
            check(ok, f"buttons.{name}", "must be [x0, y0, x1, y1] with x0<x1, y0<y1 in [0, 1]")

    @property
    def rects(self) -> tuple[Rect, ...]:
        return tuple(self.buttons[name] for name in BUTTONS)


@dataclass
class StretchBaseConfig(BaseDriveConfig):
    """Fingertip offset from the image centre (0.5, 0.5) -> (v, omega), seed 002."""

    gain_v: float = 1.0
    gain_omega: float = 3.0
    deadzone: float = 0.08
    v_max: float = 0.3
    omega_max: float = 1.0
    accel_v: float = 0.5
    accel_omega: float = 1.5

    max_deadzone: ClassVar[float] = 0.45
    # Hello Robot stretch_body base profile for fast moves (the endpoint's StretchConfig)
    robot_v_max: ClassVar[float] = 0.3
    robot_omega_max: ClassVar[float] = 1.0


@dataclass
class LevelConfig:
    """A quantized 0..1 level mapped onto a joint range [lower, upper]."""

    lower: float = 0.0
    upper: float = 1.0
    step: float = 0.1
    hysteresis: float = 0.02  # level units beyond a boundary before the level changes
    speed: float = 0.1  # m/s of the joint target
    pickup_levels: float = 0.15  # re-engage when |measured - held| <= this (level units)
    start: float = 0.0  # joint position assumed (safety.assume_start_pose) until a RobotState

    robot_speed: ClassVar[float] = 1.0  # the joint's speed limit (m/s), set per joint

    def __post_init__(self) -> None:
        check(self.lower < self.upper, "lower", "must be below upper")
        check_range(self.lower, "lower", *JOINT)  # what ArmTarget can carry
        check_range(self.upper, "upper", *JOINT)
        check_range(self.step, "step", 0.01, 1.0)
        check_range(self.hysteresis, "hysteresis", 0.0, 0.5)
        check_positive(self.speed, "speed")
        limit = self.robot_speed
        check(self.speed <= limit, "speed", f"must be <= {limit:g} m/s (the robot's limit)")
        check_range(self.pickup_levels, "pickup_levels", 0.0, 1.0)
        check_range(self.start, "start", self.lower, self.upper)


@dataclass
class LiftConfig(LevelConfig):
    full_scale: float = 1.2  # shoulder widths of wrist height for the whole 0..1 range

    robot_speed: ClassVar[float] = 0.15  # stretch_description lift limit


@dataclass
class ExtensionConfig(LevelConfig):
    angle_min_deg: float = 60.0  # elbow angle (shoulder-elbow-wrist) at level 0 (retracted)
    angle_max_deg: float = 170.0  # at level 1 (fully extended)

    robot_speed: ClassVar[float] = 0.3  # stretch_description arm extension limit

    def __post_init__(self) -> None:
        super().__post_init__()
        check(
            0 <= self.angle_min_deg < self.angle_max_deg <= 180,
            "angle_min_deg",
            "must satisfy 0 <= angle_min_deg < angle_max_deg <= 180",
        )


@dataclass
class StretchGripperConfig:
    close_below: float = 0.35  # thumb-index distance / hand size: below -> close
    open_above: float = 0.5  # above -> open (hysteresis band in between)
    closed: float = 0.0
    opened: float = 0.9

    def __post_init__(self) -> None:
        check_positive(self.close_below, "close_below")
        check(self.open_above > self.close_below, "open_above", "must exceed close_below")
        check_range(self.closed, "closed", 0.0, 1.0)
        check_range(self.opened, "opened", 0.0, 1.0)


@dataclass
class StretchConfig:
    profile: Literal["stretch"] = "stretch"
    pointer_hand: Literal["Left", "Right"] = "Right"
    arm_side: Literal["left", "right"] = "right"
    min_pose_visibility: float = 0.5
    menu: MenuConfig = field(default_factory=MenuConfig)
    base: StretchBaseConfig = field(default_factory=StretchBaseConfig)
    lift: LiftConfig = field(default_factory=lambda: LiftConfig(upper=1.1, start=0.55))
    extension: ExtensionConfig = field(default_factory=lambda: ExtensionConfig(upper=0.52))
    gripper: StretchGripperConfig = field(default_factory=StretchGripperConfig)
    quit: TwoPalmsConfig = field(default_factory=TwoPalmsConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def build(self) -> StretchPolicy:
        return StretchPolicy(self)


def quantize(raw: float, previous: float | None, step: float, hysteresis: float) -> float:
    """Round ``raw`` (0..1) to ``step``; keep ``previous`` until raw is past the boundary
    by ``hysteresis``."""
    raw = clamp(raw, 0.0, 1.0)
    level = round(round(raw / step) * step, 6)
    if previous is not None and level != previous and abs(raw - previous) < step / 2 + hysteresis:
        return previous
    return min(1.0, level)


class StretchPolicy(ProfilePolicy):
    profile_id = ProfileId.STRETCH
    needs_pose = True

    def __init__(self, config: StretchConfig) -> None:
        self.config = config
        self.menu = HoverMenu(config.menu.rects, config.menu.dwell_s)
        self.quit = TwoPalmsDetector(config.quit)
        self.selected = 0
        self.active = 0  # Subsystem bits being driven (0 = menu)
        self.joints = np.array([config.lift.start, config.extension.start, 0.0])
        self.commanded_mask = 0
        self.levels: list[float | None] = [None, None]
        self.picked: dict[int, bool] = {}
        self.gripper_closed: bool | None = None
        self.guard = JumpGuard(config.safety.jump_threshold, config.safety.jump_max_rejections)
        self.pose_guard = JumpGuard(config.safety.jump_threshold, config.safety.jump_max_rejections)
        super().__init__(config.safety)

    @property
    def menu_buttons(self) -> tuple[MenuButton, ...]:
        """The buttons the menu hit-tests, named and with the Subsystem each selects."""
        subsystems = [int(s) for s in BUTTON_SUBSYSTEM] + [0] * (
            len(BUTTONS) - len(BUTTON_SUBSYSTEM)
        )
        return tuple(
            MenuButton(label, *rect, subsystem=subsystem)
            for label, rect, subsystem in zip(BUTTONS, self.menu.buttons, subsystems, strict=True)
        )

    def _idle_mode(self) -> TeleopMode:
        return TeleopMode.MENU

    def _initial_base(self) -> BaseVelocity:
        return BaseVelocity(0.0, 0.0, valid=True)

    def _initial_arm(self) -> ArmTarget:
        return ArmTarget(mode=ArmMode.JOINT, joint_mask=0, valid=False)

    def _initial_gripper(self) -> Gripper:
        return Gripper(action=GripperAction.POSITION, opening=0.0, valid=False)

    def _seed(self, state: RobotState) -> bool:
        """The measured lift and extension become the held joints (the levels the pickup
        compares with), the measured gripper its held state; the arm and gripper outputs
        go back to "no information" and every mode picks up again."""
        if state.n_joints != N_JOINTS:
            return False
        lift, ext = state.joint_positions[LIFT], state.joint_positions[EXTENSION]
        if not (np.isfinite(lift) and np.isfinite(ext) and np.isfinite(state.gripper_opening)):
            return False
        self.joints[LIFT] = clamp(lift, self.config.lift.lower, self.config.lift.upper)
        self.joints[EXTENSION] = clamp(
            ext, self.config.extension.lower, self.config.extension.upper
        )
        self.commanded_mask = 0
        self.levels = [None, None]
        grip = self.config.gripper
        self.gripper_closed = state.gripper_opening < (grip.closed + grip.opened) / 2
        self.picked = {}
        self.last_arm = self._initial_arm()
        self.last_gripper = self._initial_gripper()
        return True

    def _driving_targets(self) -> bool:
        return any(self.picked.get(k) for k in (Subsystem.LIFT, Subsystem.ARM, Subsystem.GRIPPER))

    # ----- per frame ----------------------------------------------------------------------------
    def _pointer_hand(
        self, hands: dict[Handedness, HandObservation | None]
    ) -> HandObservation | None:
        hand = hands[self.config.pointer_hand]
        if hand is None:
            visible = [h for h in hands.values() if h is not None]
            hand = visible[0] if len(visible) == 1 else None
        return hand

    def _control(
        self, obs: Observation, hands: dict[Handedness, HandObservation | None], dt: float
    ) -> None:
        pointer = self._pointer_hand(hands)
        pointer_ok = self._pointer_accepted(obs, pointer)
        if self.active:
            if self.quit.update(obs.t, hands, obs.image_size):
                self._to_menu()
            else:
                self._drive(obs, pointer, pointer_ok, dt)
        else:
            self.last_base = BaseVelocity(0.0, 0.0, valid=True)
            tip = (
                None
                if pointer is None
                else (float(pointer.landmarks[8, 0]), float(pointer.landmarks[8, 1]))
            )
            event = self.menu.update(tip, dt)
            if 0 <= event.fired < CONTINUE:
                self.selected ^= int(BUTTON_SUBSYSTEM[event.fired])
            elif event.fired == CONTINUE and self.selected:
                self.active = self.selected
                self.picked = {}
                self.quit.reset()
        self._publish_mode()

    def _publish_mode(self) -> None:
        self.mode_state = replace(
            self.mode_state,
            mode=TeleopMode.ACTIVE if self.active else TeleopMode.MENU,
            subsystems=self.active,
            selected=self.selected,
            hover_button=-1 if self.active else self.menu.hover,
            dwell_progress=0.0 if self.active else self.menu.progress,
        )

    def _to_menu(self) -> None:
        self.active = 0
        self.last_base = BaseVelocity(0.0, 0.0, valid=True)
        self.menu.reset()
        self.quit.reset()
        self.picked = {}

    def _pointer_accepted(self, obs: Observation, pointer: HandObservation | None) -> bool:
        """Jump rejection for the pointer hand (base, gripper); the menu moves nothing."""
        if pointer is None or not self.active:
            self.guard.reset()
            return True
        if self.guard.check(aspect_scaled(pointer.landmarks, obs.image_size)[8, :2]):
            return True
        if self.guard.tripped:  # a persistent jump is a new hand: pick up again
            self.picked.pop(Subsystem.BASE, None)
            self.picked.pop(Subsystem.GRIPPER, None)
            self.last_base = BaseVelocity(0.0, 0.0, valid=True)
        return False

    def _pose_accepted(self, obs: Observation) -> bool:
        arm = self._arm_points(obs)
        if arm is None:
            self.pose_guard.reset()
            return True
        if self.pose_guard.check(arm[2]):
            return True
        if self.pose_guard.tripped:
            self.picked.pop(Subsystem.LIFT, None)
            self.picked.pop(Subsystem.ARM, None)
        return False

    def _drive(
        self, obs: Observation, pointer: HandObservation | None, pointer_ok: bool, dt: float
    ) -> None:
        if not self.active & Subsystem.BASE:
            self.last_base = BaseVelocity(0.0, 0.0, valid=True)
        elif pointer_ok:
            self._base(pointer, dt)
        # lift, extension and gripper pick up only once the robot's joints are known and
        # while it follows this daemon (engine.ProfilePolicy.targets_known)
        known = self.targets_known
        if known and self.active & (Subsystem.LIFT | Subsystem.ARM) and self._pose_accepted(obs):
            if self.active & Subsystem.LIFT:
                self._level(LIFT, self._lift_raw(obs), dt)
            if self.active & Subsystem.ARM:
                self._level(EXTENSION, self._extension_raw(obs), dt)
        if known and self.active & Subsystem.GRIPPER and pointer_ok:
            self._gripper(obs, pointer)

    def _base(self, pointer: HandObservation | None, dt: float) -> None:
        cfg = self.config.base
        previous = self.last_base or BaseVelocity()
        if pointer is None:
            self.picked[Subsystem.BASE] = False
            self.last_base = BaseVelocity(0.0, 0.0, valid=True)
            return
        dx = float(pointer.landmarks[8, 0]) - 0.5
        up = 0.5 - float(pointer.landmarks[8, 1])
        if not self.picked.get(Subsystem.BASE):
            inside = abs(dx) <= cfg.deadzone and abs(up) <= cfg.deadzone
            # a fingertip passing through the centre on its way elsewhere never picks up
            self.picked[Subsystem.BASE] = inside and self.tracks.settled(pointer.handedness)
            self.last_base = BaseVelocity(0.0, 0.0, valid=True)
            return
        self.last_base = cfg.command(dx, up, previous, dt)

    def _arm_points(self, obs: Observation) -> tuple[np.ndarray, ...] | None:
        if obs.pose is None or np.shape(obs.pose) != (33, 4) or not np.all(np.isfinite(obs.pose)):
            return None
        indices = (*POSE_ARM[self.config.arm_side], *POSE_SHOULDERS)
        if np.any(obs.pose[list(indices), 3] < self.config.min_pose_visibility):
            return None
        points = aspect_scaled(obs.pose[:, :3], obs.image_size)[:, :2]
        return tuple(points[i] for i in indices)

    def _lift_raw(self, obs: Observation) -> float | None:
        arm = self._arm_points(obs)
        if arm is None:
            return None
        shoulder, _, wrist, sh_left, sh_right = arm
        width = float(np.linalg.norm(sh_left - sh_right))
        if width < 1e-3:
            return None
        height = float(shoulder[1] - wrist[1])  # + when the wrist is above the shoulder
        return 0.5 + height / (2.0 * self.config.lift.full_scale * width)

    def _extension_raw(self, obs: Observation) -> float | None:
        arm = self._arm_points(obs)
        if arm is None:
            return None
        shoulder, elbow, wrist = arm[:3]
        cfg = self.config.extension
        angle = np.degrees(angle_at(shoulder, elbow, wrist))
        return (angle - cfg.angle_min_deg) / (cfg.angle_max_deg - cfg.angle_min_deg)

    def _level(self, joint: int, raw: float | None, dt: float) -> None:
        cfg = self.config.lift if joint == LIFT else self.config.extension
        key = Subsystem.LIFT if joint == LIFT else Subsystem.ARM
        if raw is None:
            self.picked[key] = False  # pose lost: hold
            return
        held_level = (self.joints[joint] - cfg.lower) / (cfg.upper - cfg.lower)
        if not self.picked.get(key):
            if abs(clamp(raw, 0.0, 1.0) - held_level) > cfg.pickup_levels:
                return
            self.picked[key] = True
            self.levels[joint] = None
        level = quantize(raw, self.levels[joint], cfg.step, cfg.hysteresis)
        self.levels[joint] = level
        target = cfg.lower + level * (cfg.upper - cfg.lower)
        self.joints[joint] = clamp(
            slew(self.joints[joint], target, cfg.speed, dt), cfg.lower, cfg.upper
        )
        self.commanded_mask |= 1 << joint
        positions = tuple(float(v) for v in self.joints) + (0.0,) * (MAX_ARM_JOINTS - N_JOINTS)
        self.last_arm = ArmTarget(
            mode=ArmMode.JOINT, joint_mask=self.commanded_mask, joint_positions=positions
        )

    def _gripper(self, obs: Observation, hand: HandObservation | None) -> None:
        cfg = self.config.gripper
        if hand is None:
            self.picked[Subsystem.GRIPPER] = False
            return
        points = aspect_scaled(hand.landmarks, obs.image_size)
        size = hand_size(points)
        if size < 1e-6:
            return
        ratio = float(np.linalg.norm(points[4, :2] - points[8, :2])) / size
        if ratio < cfg.close_below:
            measured: bool | None = True
        elif ratio > cfg.open_above:
            measured = False
        else:
            measured = None  # inside the hysteresis band: keep the state
        if not self.picked.get(Subsystem.GRIPPER):
            if self.gripper_closed is not None and measured != self.gripper_closed:
                return
            if self.gripper_closed is None and measured is None:
                return
            self.picked[Subsystem.GRIPPER] = True
        if measured is not None:
            self.gripper_closed = measured
        opening = cfg.closed if self.gripper_closed else cfg.opened
        self.last_gripper = Gripper(action=GripperAction.POSITION, opening=opening)

    def _disengage(self) -> None:
        self.active = 0
        self.guard.reset()
        self.pose_guard.reset()
        self.picked = {}
        self.menu.reset()
        self.quit.reset()

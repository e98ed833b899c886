"""What one recorded frame holds for a robot: the state and action vectors, the cameras.

The layout is fixed per robot (names in the dataset's meta/info.json):

* ``observation.state``: the arm joints (ARM_JOINT_ORDER), the gripper opening (parallel
  grippers), the hand channels (dexterous hands), then the base odometry x, y, yaw and the
  measured v, omega (mobile bases);
* ``action``: the base twist after the limiter (mobile bases), the joint targets after limits
  and IK, the gripper opening target, the hand targets: ``RobotController.targets()``;
* cameras: the scene's fixed camera, plus a wrist camera on the Kinova's bracelet.

protocol/recorded.py turns an action row back into the messages that reproduce it, from
these names, so a recorded episode can be replayed open loop.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from gesture_teleop.protocol.messages import (
    ARM_JOINT_ORDER,
    HAND_CHANNELS,
)
from gesture_teleop.sim_endpoint.robots.base import RobotController, RobotReadout, RobotTargets
from gesture_teleop.sim_endpoint.scenes.base import CameraSpec, Scene

ARM_ORDER_OF = {"kinova_rh8d": "kinova_gen3", "kinova_softhand": "kinova_gen3"}
BASE_STATE = ("base_x", "base_y", "base_yaw", "base_v", "base_omega")


@dataclass(frozen=True, slots=True)
class WristCamera:
    """A camera fixed to a robot link: ``offset`` (m) in the link frame, looking along the
    link's +z, image up along the link's ``up`` axis."""

    link: str
    offset: tuple[float, float, float]
    up: tuple[float, float, float]
    fov_deg: float
    near: float = 0.01
    far: float = 5.0


@dataclass(frozen=True, slots=True)
class Camera:
    key: str  # the dataset feature is observation.images.<key>
    width: int
    height: int
    fixed: CameraSpec | None = None
    wrist: WristCamera | None = None

    @property
    def feature(self) -> str:
        return f"observation.images.{self.key}"


# The Gen3's vision module sits on the bracelet beside the tool axis and looks along it.
KINOVA_WRIST = WristCamera(
    link="end_effector_link", offset=(0.0, 0.075, -0.02), up=(0.0, 1.0, 0.0), fov_deg=70.0
)
WRIST_CAMERAS = {"kinova_rh8d": KINOVA_WRIST, "kinova_softhand": KINOVA_WRIST}


@dataclass(frozen=True, slots=True)
class Layout:
    robot: str
    scene: str
    n_joints: int
    has_base: bool
    has_gripper: bool
    n_hand: int
    cameras: tuple[Camera, ...]

    @property
    def joint_names(self) -> tuple[str, ...]:
        return ARM_JOINT_ORDER[ARM_ORDER_OF.get(self.robot, self.robot)][: self.n_joints]

    @property
    def hand_names(self) -> tuple[str, ...]:
        if self.n_hand == 1:
            return ("synergy",)
        return HAND_CHANNELS[: self.n_hand]

    @property
    def state_names(self) -> tuple[str, ...]:
        names = list(self.joint_names)
        names += ["gripper_opening"] if self.has_gripper else []
        names += [f"hand_{n}" for n in self.hand_names]
        names += list(BASE_STATE) if self.has_base else []
        return tuple(names)

    @property
    def action_names(self) -> tuple[str, ...]:
        names = ["base_v", "base_omega"] if self.has_base else []
        names += [f"{n}_target" for n in self.joint_names]
        names += ["gripper_opening_target"] if self.has_gripper else []
        names += [f"hand_{n}_target" for n in self.hand_names]
        return tuple(names)

    def state(self, readout: RobotReadout) -> list[float]:
        values = list(readout.joint_positions[: self.n_joints])
        values += [readout.gripper_opening] if self.has_gripper else []
        values += list(readout.hand_positions[: self.n_hand])
        if self.has_base:
            values += [readout.base_x, readout.base_y, readout.base_yaw]
            values += [readout.base_v, readout.base_omega]
        return [float(v) for v in values]

    def action(self, targets: RobotTargets) -> list[float]:
        values = [targets.base_v, targets.base_omega] if self.has_base else []
        values += list(targets.joint_targets[: self.n_joints])
        if self.has_gripper:
            values.append(targets.gripper_opening if targets.gripper_opening is not None else 0.0)
        values += list(targets.hand_targets[: self.n_hand])
        return [float(v) for v in values]


def build_layout(
    robot: RobotController, scene: Scene, image_size: tuple[int, int], *, wrist: bool = True
) -> Layout:
    """The layout of a loaded robot in its scene (it reads one state and one target set)."""
    readout = robot.read_state()
    targets = robot.targets()
    width, height = image_size
    cameras = [
        Camera("scene", width, height, fixed=replace(scene.camera(), width=width, height=height))
    ]
    if wrist and robot.name in WRIST_CAMERAS:
        cameras.append(Camera("wrist", width, height, wrist=WRIST_CAMERAS[robot.name]))
    return Layout(
        robot=robot.name,
        scene=scene.name,
        n_joints=len(readout.joint_positions),
        has_base=robot.has_base,
        has_gripper=targets.gripper_opening is not None,
        n_hand=len(targets.hand_targets),
        cameras=tuple(cameras),
    )

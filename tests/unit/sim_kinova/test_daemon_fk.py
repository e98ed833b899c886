"""The daemon's Gen3 forward kinematics (daemon/policy/fk_gen3.py, with each Kinova
profile's ``[tool]`` table) against the endpoint's robot in PyBullet: from what RobotState
reports (continuous joints wrapped, the RH8D's measured wrist angles), the daemon puts the
held end-effector target exactly where the endpoint measures its tool point."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
from gesture_teleop.daemon.policy import build_policy
from gesture_teleop.daemon.policy.fk_gen3 import tool_position
from gesture_teleop.sim_endpoint.robots import make_robot
from gesture_teleop.sim_endpoint.scenes.cubes import CubesScene
from gesture_teleop.sim_endpoint.world import World

# the endpoint's URDFs round every figure to 6 significant digits (pi -> 3.14159)
TOLERANCE_M = 2e-5


@pytest.mark.parametrize("profile", ["kinova_rh8d", "kinova_softhand"])
def test_tool_point_from_the_reported_joints_matches_the_endpoint(profile):
    tool = build_policy(profile).config.tool
    world = World(make_robot(profile), CubesScene())
    robot = world.robot
    rng = np.random.default_rng(14)
    worst = 0.0
    try:
        for _ in range(30):
            q = rng.uniform(-3.0, 3.0, 7) + rng.choice([0.0, 2 * np.pi], 7)  # past +-pi too
            q[[1, 3, 5]] = rng.uniform(-1.9, 1.9, 3)  # the joints with limits
            for j, value in zip(robot.arm_idx, q, strict=True):
                p.resetJointState(robot.body, j, value, physicsClientId=robot.client)
            names = robot.hand_joint_names
            if tool.wrist_joints:
                for name in ("wrist_pitch", "wrist_yaw"):
                    j = robot.hand_idx[names.index(name)]
                    angle = rng.uniform(-0.9, 0.9)
                    p.resetJointState(robot.body, j, angle, physicsClientId=robot.client)
            readout = robot.read_state()
            wrist = None
            if tool.wrist_joints:
                wrist = (readout.hand_positions[5], readout.hand_positions[6])
            ours = tool_position(
                readout.joint_positions,
                wrist_offset=tool.wrist_offset,
                tool_point=tool.tool_point,
                wrist=wrist,
            )
            worst = max(worst, float(np.max(np.abs(np.subtract(ours, robot.tool_position())))))
    finally:
        world.close()
    assert worst < TOLERANCE_M, worst

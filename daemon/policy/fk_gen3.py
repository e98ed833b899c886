"""Kinova Gen3 (7 DOF) forward kinematics: measured joints -> the tool point the Kinova
profiles command (`ArmTarget.ee_position`, arm base frame).

The daemon seeds its held end-effector target from the robot's measured joints
(`RobotState.joint_positions`, and the RH8D's wrist angles from `hand_positions`), so the
first engagement starts where the arm is (docs/POLICIES.md, "Robot feedback"). Pure numpy,
a few 4x4 products: no URDF parser or physics engine in the daemon.

The arm chain is Kinova's public URDF (ros2_kortex, kortex_description/arms/gen3/7dof/
urdf/gen3_macro.xacro; the classic DH table of the Gen3 user guide, EN-UG-014, split per
link): each joint's origin (xyz, rpy) in its parent link, rotation about its own z. The
tool flange (end_effector_link) is 0.061525 m further along the bracelet's -z, turned pi
about x. What the hand adds (flange -> its wrist joints -> the grasp centre) is the
profile's ``[tool]`` table; tests/unit/sim_kinova/test_daemon_fk.py checks the whole
chain against PyBullet on the endpoint's URDFs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Vec3 = tuple[float, float, float]

#: (origin xyz, origin rpy) of joint_1 .. joint_7 (gen3_macro.xacro).
GEN3_JOINTS: tuple[tuple[Vec3, Vec3], ...] = (
    ((0.0, 0.0, 0.15643), (math.pi, 0.0, 0.0)),
    ((0.0, 0.005375, -0.12838), (math.pi / 2, 0.0, 0.0)),
    ((0.0, -0.21038, -0.006375), (-math.pi / 2, 0.0, 0.0)),
    ((0.0, 0.006375, -0.21038), (math.pi / 2, 0.0, 0.0)),
    ((0.0, -0.20843, -0.006375), (-math.pi / 2, 0.0, 0.0)),
    ((0.0, 0.00017505, -0.10593), (math.pi / 2, 0.0, 0.0)),
    ((0.0, -0.10593, -0.00017505), (-math.pi / 2, 0.0, 0.0)),
)
FLANGE = ((0.0, 0.0, -0.061525), (math.pi, 0.0, 0.0))  # bracelet_link -> end_effector_link


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _origin(xyz: Vec3, rpy: Vec3) -> np.ndarray:
    """A URDF <origin>: translate, then R = Rz(yaw) Ry(pitch) Rx(roll)."""
    t = np.eye(4)
    t[:3, :3] = _rot_z(rpy[2]) @ _rot_y(rpy[1]) @ _rot_x(rpy[0])
    t[:3, 3] = xyz
    return t


def _turn(rotation: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rotation
    return t


_JOINT_ORIGINS = tuple(_origin(xyz, rpy) for xyz, rpy in GEN3_JOINTS)
_FLANGE = _origin(*FLANGE)


def flange_pose(joints: Sequence[float]) -> np.ndarray:
    """The tool flange's 4x4 pose in the arm base frame for joint_1 .. joint_7 (rad)."""
    if len(joints) != len(GEN3_JOINTS):
        raise ValueError(f"the Gen3 has {len(GEN3_JOINTS)} joints, got {len(joints)}")
    pose = np.eye(4)
    for origin, q in zip(_JOINT_ORIGINS, joints, strict=True):
        pose = pose @ origin @ _turn(_rot_z(float(q)))
    return pose @ _FLANGE


def tool_position(
    joints: Sequence[float],
    *,
    wrist_offset: float,
    tool_point: Vec3,
    wrist: tuple[float, float] | None = None,
) -> Vec3:
    """The grasp centre in the arm base frame: the flange, ``wrist_offset`` m along its z
    to the hand's wrist, then (a hand with a wrist) yaw about z and pitch about y
    (``wrist = (pitch, yaw)``, rad), then ``tool_point`` in the palm frame."""
    pose = flange_pose(joints) @ _origin((0.0, 0.0, wrist_offset), (0.0, 0.0, 0.0))
    if wrist is not None:
        pitch, yaw = wrist
        pose = pose @ _turn(_rot_z(float(yaw)) @ _rot_y(float(pitch)))
    point = pose @ np.array([*tool_point, 1.0])
    return (float(point[0]), float(point[1]), float(point[2]))

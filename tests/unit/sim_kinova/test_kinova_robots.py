"""Kinova Gen3 + RH8D-like / SoftHand-like hands: kinematics, commands, IK, coupling."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest
from gesture_teleop.protocol.messages import (
    ARM_JOINT_ORDER,
    HAND_CHANNELS,
    ArmMode,
    ArmTarget,
    Gripper,
    GripperAction,
    HandJoints,
)
from gesture_teleop.sim_endpoint.robots import make_robot
from gesture_teleop.sim_endpoint.robots.kinova_gen3 import hands, urdf_builder
from gesture_teleop.sim_endpoint.robots.kinova_gen3.config import (
    KinovaRH8DConfig,
    KinovaSoftHandConfig,
)
from gesture_teleop.sim_endpoint.scenes.cubes import CubesScene
from gesture_teleop.sim_endpoint.scenes.tray import TrayScene
from gesture_teleop.sim_endpoint.world import World

HZ = 240


def make_world(robot_name: str) -> World:
    scene = CubesScene() if robot_name == "kinova_rh8d" else TrayScene()
    return World(make_robot(robot_name), scene)


def run(world: World, seconds: float) -> None:
    for _ in range(round(seconds * HZ)):
        world.step()


def hand_joint_angles(world: World) -> dict[str, float]:
    return world.robot.measured_hand_joints()


@pytest.fixture(params=["kinova_rh8d", "kinova_softhand"])
def world(request):
    w = make_world(request.param)
    yield w
    w.close()


@pytest.fixture
def rh8d():
    w = make_world("kinova_rh8d")
    yield w
    w.close()


# -- model ----------------------------------------------------------------------------------


@pytest.mark.parametrize("hand", ["rh8d", "softhand"])
def test_urdf_files_are_generated_from_the_figures(hand):
    path = urdf_builder.URDF_FILES[hand]
    assert path.read_text() == urdf_builder.build_urdf(urdf_builder.HANDS[hand]), (
        "URDF out of date: run python -m "
        "gesture_teleop.sim_endpoint.robots.kinova_gen3.urdf_builder"
    )


def _dh(alpha, a, d, theta):
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


def _user_guide_fk(q):
    """Classic DH table of the Kinova Gen3 7-DOF user guide (base -> tool flange)."""
    pi = math.pi
    rows = [
        (pi / 2, 0, -(0.1564 + 0.1284), q[0]),
        (pi / 2, 0, -(0.0054 + 0.0064), q[1] + pi),
        (pi / 2, 0, -(0.2104 + 0.2104), q[2] + pi),
        (pi / 2, 0, -(0.0064 + 0.0064), q[3] + pi),
        (pi / 2, 0, -(0.2084 + 0.1059), q[4] + pi),
        (pi / 2, 0, 0, q[5] + pi),
        (pi, 0, -(0.1059 + 0.0615), q[6] + pi),
    ]
    t = _dh(pi, 0, 0, 0)
    for row in rows:
        t = t @ _dh(*row)
    return t


def test_arm_forward_kinematics_match_the_published_dh_table():
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(
            str(urdf_builder.URDF_FILES["rh8d"]), useFixedBase=True, physicsClientId=client
        )
        names = {
            p.getJointInfo(body, j, physicsClientId=client)[12].decode(): j
            for j in range(p.getNumJoints(body, physicsClientId=client))
        }
        flange = names["end_effector_link"]
        rng = np.random.default_rng(7)
        for _ in range(20):
            q = rng.uniform(-2.0, 2.0, 7)
            for j in range(7):
                p.resetJointState(body, j, q[j], physicsClientId=client)
            state = p.getLinkState(
                body, flange, computeForwardKinematics=True, physicsClientId=client
            )
            expected = _user_guide_fk(q)
            # The DH table rounds the offsets to 0.1 mm: 1 mm over the whole chain.
            assert np.allclose(state[4], expected[:3, 3], atol=1e-3)
            rot = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            assert np.allclose(rot, expected[:3, :3], atol=1e-3)
    finally:
        p.disconnect(client)


def test_joint_limits_and_speeds_are_kinovas():
    spec = {j.name: j for j in urdf_builder.ARM_JOINTS}
    assert tuple(spec) == ARM_JOINT_ORDER["kinova_gen3"]
    for name, degrees in (("joint_2", 128.9), ("joint_4", 147.8), ("joint_6", 120.3)):
        assert spec[name].upper == pytest.approx(math.radians(degrees))
        assert spec[name].lower == pytest.approx(-math.radians(degrees))
    for name in ("joint_1", "joint_3", "joint_5", "joint_7"):
        assert spec[name].lower is None  # continuous
    assert [spec[n].velocity for n in ARM_JOINT_ORDER["kinova_gen3"]] == [1.3963] * 4 + [1.2218] * 3
    assert [spec[n].effort for n in ARM_JOINT_ORDER["kinova_gen3"]] == [39.0] * 4 + [9.0] * 3


def test_hand_models_match_the_protocol():
    assert tuple(a.channel for a in hands.rh8d_hand().actuators) == HAND_CHANNELS
    assert hands.softhand_hand().n_channels == 1


@pytest.mark.parametrize(
    "kwargs",
    [
        {"home_ee": (0.45, 0.0, float("nan"))},
        {"speed_scale": 0.0},
        {"speed_scale": 1.5},
        {"cartesian_speed": 2.0},
        {"ik_tolerance": -1.0},
        {"workspace_min_z": 2.0},
        {"finger_friction": -0.1},
    ],
)
def test_bad_config_is_refused(kwargs):
    with pytest.raises(ValueError):
        KinovaRH8DConfig(**kwargs)
    with pytest.raises(ValueError):
        KinovaSoftHandConfig(**kwargs)


def test_unreachable_home_is_refused():
    with pytest.raises(ValueError, match="unreachable"):
        KinovaRH8DConfig(home_ee=(1.5, 0.0, 0.3)).build()


# -- loading and commands -------------------------------------------------------------------


def test_loads_at_home_with_the_hand_pointing_down(world):
    run(world, 1.0)
    robot = world.robot
    assert np.allclose(robot.tool_position(), (0.45, 0.0, 0.30), atol=0.005)
    flange = robot.index["link:end_effector_link"]
    state = p.getLinkState(robot.body, flange, physicsClientId=world.client)
    z_axis = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)[:, 2]
    assert z_axis @ (0, 0, -1) > 0.999
    readout = robot.read_state()
    assert len(readout.joint_positions) == 7
    assert len(readout.hand_positions) == robot.hand.n_channels
    assert readout.gripper_opening == pytest.approx(1.0, abs=0.02)
    assert not readout.ik_clamped


def test_joint_target_moves_only_that_joint(world):
    run(world, 0.2)
    before = np.array(world.robot.measured_arm())
    hand_before = world.robot.measured_hand()
    target = list(before)
    target[2] += 0.3
    world.robot.apply_arm(
        ArmTarget(mode=ArmMode.JOINT, joint_mask=1 << 2, joint_positions=tuple(target))
    )
    run(world, 1.0)
    after = np.array(world.robot.measured_arm())
    assert after[2] == pytest.approx(before[2] + 0.3, abs=0.01)
    others = [i for i in range(7) if i != 2]
    assert np.allclose(after[others], before[others], atol=0.01)
    assert np.allclose(world.robot.measured_hand(), hand_before, atol=0.01)


def test_joint_speed_is_limited_to_the_published_figure(rh8d):
    robot = rh8d.robot
    start = robot.measured_arm()[0]
    robot.apply_arm(
        ArmTarget(mode=ArmMode.JOINT, joint_mask=1, joint_positions=(start + 1.0,) + (0.0,) * 6)
    )
    speeds = []
    for _ in range(HZ):
        rh8d.step()
        speeds.append(
            abs(p.getJointState(robot.body, robot.arm_idx[0], physicsClientId=rh8d.client)[1])
        )
    assert max(speeds) <= 1.3963 * 1.05
    assert max(speeds) > 1.3963 * 0.8  # it did move at (about) full speed
    assert robot.measured_arm()[0] == pytest.approx(start + 1.0, abs=0.01)


def test_finger_command_moves_only_that_finger(rh8d):
    robot = rh8d.robot
    run(rh8d, 0.2)
    arm_before = np.array(robot.measured_arm())
    positions = [0.0] * 7
    positions[HAND_CHANNELS.index("index")] = 0.6
    robot.apply_hand(HandJoints(n_channels=7, positions=tuple(positions)))
    run(rh8d, 1.0)
    angles = hand_joint_angles(rh8d)
    for name, value in angles.items():
        if name.startswith("index_"):
            assert value > 0.3, name
        else:
            assert abs(value) < 0.01, name
    assert np.allclose(robot.measured_arm(), arm_before, atol=0.005)


def test_wrist_command_moves_only_the_wrist_and_the_arm_holds(rh8d):
    robot = rh8d.robot
    run(rh8d, 0.2)
    arm_before = np.array(robot.measured_arm())
    positions = [0.0] * 7
    positions[HAND_CHANNELS.index("wrist_pitch")] = 0.4
    positions[HAND_CHANNELS.index("wrist_yaw")] = -0.5
    robot.apply_hand(HandJoints(n_channels=7, positions=tuple(positions)))
    run(rh8d, 1.0)
    angles = hand_joint_angles(rh8d)
    assert angles["wrist_pitch"] == pytest.approx(0.4, abs=0.01)
    assert angles["wrist_yaw"] == pytest.approx(-0.5, abs=0.01)
    assert all(abs(v) < 0.01 for k, v in angles.items() if not k.startswith("wrist"))
    assert np.allclose(robot.measured_arm(), arm_before, atol=0.005)
    readout = robot.read_state()
    assert readout.hand_positions[5] == pytest.approx(0.4, abs=0.01)
    assert readout.hand_positions[6] == pytest.approx(-0.5, abs=0.01)


def test_finger_phalanges_keep_the_coupling_ratio(rh8d):
    robot = rh8d.robot
    for closure in (0.3, 0.7):
        robot.apply_hand(HandJoints(n_channels=7, positions=(closure,) * 5 + (0.0, 0.0)))
        run(rh8d, 1.0)
        angles = hand_joint_angles(rh8d)
        for finger in ("index", "middle", "ring", "little"):
            proximal = angles[f"{finger}_0_joint"]
            assert proximal == pytest.approx(closure * hands.FINGER_FULL_CLOSURE, rel=0.02)
            for i, ratio in enumerate(hands.FINGER_RATIO):
                assert angles[f"{finger}_{i}_joint"] / proximal == pytest.approx(ratio, rel=0.02)
        thumb = angles["thumb_0_joint"]
        assert angles["thumb_1_joint"] / thumb == pytest.approx(hands.THUMB_RATIO[1], rel=0.02)
        assert robot.read_state().hand_positions[0] == pytest.approx(closure, abs=0.02)


def test_softhand_synergy_closes_every_joint_along_the_synergy():
    w = make_world("kinova_softhand")
    try:
        robot = w.robot
        robot.apply_hand(HandJoints(n_channels=1, positions=(0.6,) + (0.0,) * 6))
        run(w, 1.5)
        angles = hand_joint_angles(w)
        for finger, full in hands.SOFTHAND_SYNERGY.items():
            for i, angle in enumerate(full):
                assert angles[f"{finger}_{i}_joint"] == pytest.approx(0.6 * angle, rel=0.03)
        readout = robot.read_state()
        assert readout.hand_positions == pytest.approx((0.6,), abs=0.02)
        assert readout.gripper_opening == pytest.approx(0.4, abs=0.02)
        # A 7-channel message is the wrong hand: ignored, nothing moves.
        robot.apply_hand(HandJoints(n_channels=7, positions=(0.0,) * 7))
        run(w, 0.5)
        assert robot.read_state().hand_positions == pytest.approx((0.6,), abs=0.02)
    finally:
        w.close()


def test_gripper_maps_to_full_hand_open_and_close(world):
    robot = world.robot
    n = robot.hand.n_channels
    robot.apply_gripper(Gripper(action=GripperAction.CLOSE))
    run(world, 1.5)
    closed = robot.read_state()
    assert closed.gripper_opening == pytest.approx(0.0, abs=0.02)
    fingers = [a.is_finger() for a in robot.hand.actuators]
    assert all(
        v == pytest.approx(1.0, abs=0.02)
        for v, f in zip(closed.hand_positions, fingers, strict=True)
        if f
    )
    assert all(
        abs(v) < 0.01 for v, f in zip(closed.hand_positions, fingers, strict=True) if not f
    )  # wrist
    robot.apply_gripper(Gripper(action=GripperAction.POSITION, opening=0.75))
    run(world, 1.0)
    assert robot.read_state().gripper_opening == pytest.approx(0.75, abs=0.02)
    robot.apply_gripper(Gripper(action=GripperAction.OPEN))
    run(world, 1.5)
    assert robot.read_state().gripper_opening == pytest.approx(1.0, abs=0.02)
    assert len(robot.read_state().hand_positions) == n


def test_invalid_and_non_finite_commands_move_nothing(rh8d):
    robot = rh8d.robot
    run(rh8d, 0.2)
    arm_before = np.array(robot.measured_arm())
    robot.apply_arm(ArmTarget(mode=ArmMode.CARTESIAN, ee_position=(0.3, 0.2, 0.1), valid=False))
    robot.apply_arm(ArmTarget(mode=ArmMode.CARTESIAN, ee_position=(0.3, float("nan"), 0.1)))
    robot.apply_arm(
        ArmTarget(mode=ArmMode.JOINT, joint_mask=1, joint_positions=(float("inf"),) + (0.0,) * 6)
    )
    robot.apply_hand(HandJoints(n_channels=7, positions=(1.0,) * 7, valid=False))
    robot.apply_hand(HandJoints(n_channels=7, positions=(float("nan"),) * 7))
    robot.apply_gripper(Gripper(action=GripperAction.CLOSE, valid=False))
    run(rh8d, 0.5)
    assert np.allclose(robot.measured_arm(), arm_before, atol=0.002)
    assert np.allclose(robot.measured_hand(), 0.0, atol=0.01)


def test_hold_freezes_the_arm_mid_motion_without_sagging(rh8d):
    robot = rh8d.robot
    robot.apply_arm(ArmTarget(mode=ArmMode.CARTESIAN, ee_position=(0.45, 0.25, 0.10)))
    run(rh8d, 0.3)
    robot.hold()
    run(rh8d, 0.1)
    held = np.array(robot.tool_position())
    run(rh8d, 1.5)
    assert np.allclose(robot.tool_position(), held, atol=0.003)
    assert np.linalg.norm(held - (0.45, 0.25, 0.10)) > 0.05  # it really stopped short


# -- Cartesian IK -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "target",
    [(0.55, 0.20, 0.05), (0.30, -0.30, 0.20), (0.50, -0.10, 0.35)],
)
def test_cartesian_targets_are_reached(rh8d, target):
    robot = rh8d.robot
    robot.apply_arm(ArmTarget(mode=ArmMode.CARTESIAN, ee_position=target))
    run(rh8d, 2.0)
    assert np.allclose(robot.tool_position(), target, atol=0.005)
    assert not robot.read_state().ik_clamped


@pytest.mark.parametrize("target", [(1.5, 0.0, 0.30), (0.45, 0.0, -0.20)])
def test_unreachable_targets_clamp_and_are_reported(rh8d, target):
    robot = rh8d.robot
    start = np.array(robot.tool_position())
    robot.apply_arm(ArmTarget(mode=ArmMode.CARTESIAN, ee_position=target))
    run(rh8d, 2.5)
    assert robot.read_state().ik_clamped
    reached = np.array(robot.tool_position())
    assert np.all(np.isfinite(reached))
    assert reached[2] >= robot.config.workspace_min_z - 0.005  # never into the table
    # The arm went as far as it can along the line toward the target, and stays there.
    assert np.allclose(reached, robot.cart_goal, atol=0.005)
    boxed = np.array(target, dtype=float)
    boxed[2] = min(max(boxed[2], robot.config.workspace_min_z), robot.config.workspace_max_z)
    along = boxed - start
    off = reached - start - along * ((reached - start) @ along) / (along @ along)
    assert np.linalg.norm(off) < 0.01
    assert np.linalg.norm(reached - start) > 0.02 or np.allclose(boxed, start, atol=0.02)
    robot.apply_arm(ArmTarget(mode=ArmMode.CARTESIAN, ee_position=(0.45, 0.0, 0.30)))
    run(rh8d, 2.5)
    assert not robot.read_state().ik_clamped
    assert np.allclose(robot.tool_position(), (0.45, 0.0, 0.30), atol=0.005)


def test_cartesian_motion_is_a_straight_line(rh8d):
    robot = rh8d.robot
    start = np.array(robot.tool_position())
    goal = np.array((0.45, 0.0, 0.08))
    robot.apply_arm(ArmTarget(mode=ArmMode.CARTESIAN, ee_position=tuple(goal)))
    worst = 0.0
    for _ in range(2 * HZ):
        rh8d.step()
        pos = np.array(robot.tool_position())
        along = goal - start
        off = pos - start - along * ((pos - start) @ along) / (along @ along)
        worst = max(worst, float(np.linalg.norm(off)))
    assert worst < 0.01
    assert np.allclose(robot.tool_position(), goal, atol=0.005)


def test_readout_stays_inside_the_protocol_ranges(rh8d):
    from gesture_teleop.protocol.validation import HAND_CHANNEL_RANGES, JOINT, UNIT

    robot = rh8d.robot
    robot.apply_gripper(Gripper(action=GripperAction.CLOSE))
    for _ in range(3):
        run(rh8d, 0.3)
        readout = robot.read_state()
        assert all(JOINT[0] <= q <= JOINT[1] for q in readout.joint_positions)
        for value, (lo, hi) in zip(readout.hand_positions, HAND_CHANNEL_RANGES, strict=True):
            assert lo <= value <= hi
        assert UNIT[0] <= readout.gripper_opening <= UNIT[1]


def test_continuous_joint_targets_take_the_short_way_round(rh8d):
    robot = rh8d.robot
    run(rh8d, 0.2)
    q3 = robot.measured_arm()[2]  # ~pi at home
    wrapped = (q3 + 0.2 + math.pi) % (2 * math.pi) - math.pi  # same angle, other side of pi
    robot.apply_arm(
        ArmTarget(
            mode=ArmMode.JOINT, joint_mask=1 << 2, joint_positions=(0.0, 0.0, wrapped) + (0.0,) * 4
        )
    )
    run(rh8d, 0.5)
    assert robot.measured_arm()[2] == pytest.approx(q3 + 0.2, abs=0.01)


def test_base_commands_move_nothing_on_the_table_mounted_arm(rh8d):
    from gesture_teleop.protocol.messages import BaseVelocity

    robot = rh8d.robot
    run(rh8d, 0.2)
    arm_before = np.array(robot.measured_arm())
    for _ in range(120):
        robot.apply_base(BaseVelocity(v=1.0, omega=2.0), 1.0 / HZ)
        rh8d.step()
    readout = robot.read_state()
    assert np.allclose(robot.measured_arm(), arm_before, atol=0.002)
    assert (readout.base_v, readout.base_omega) == (0.0, 0.0)
    assert readout.base_x == 0.0 and readout.base_y == 0.0
    assert not robot.has_base  # the endpoint feeds its watchdog from any command


def test_same_commands_give_the_same_motion_bit_for_bit():
    """Deterministic, and the settled shortcut of pre_step (a step that cannot move a
    setpoint is skipped, motors not re-driven) changes nothing: the run with it defeated
    ends bit for bit the same, in the joints, the readout and the scene."""
    finals = []
    for shortcut in (True, False):
        w = make_world("kinova_rh8d")
        try:

            def go(seconds: float, world: World = w, shortcut: bool = shortcut) -> None:
                for _ in range(round(seconds * HZ)):
                    if not shortcut:
                        world.robot._settled_for = None
                    world.step()

            w.robot.apply_arm(ArmTarget(mode=ArmMode.CARTESIAN, ee_position=(0.40, -0.15, 0.05)))
            w.robot.apply_hand(
                HandJoints(n_channels=7, positions=(0.25,) + (0.16,) * 4 + (0.1, 0.0))
            )
            go(1.0)
            w.robot.hold()
            go(0.2)
            settled = w.robot._settled_for is not None
            w.robot.apply_arm(
                ArmTarget(mode=ArmMode.JOINT, joint_mask=1, joint_positions=(0.3,) + (0.0,) * 6)
            )
            go(0.3)
            cube = w.scene.cubes["red"]
            finals.append(
                (
                    settled,
                    w.robot.measured_arm(),
                    tuple(w.robot.measured_hand_joints().values()),
                    w.robot.read_state(),
                    p.getBasePositionAndOrientation(cube, physicsClientId=w.client),
                )
            )
        finally:
            w.close()
    assert finals[0][0], "the arm and hand never settled: the shortcut was not exercised"
    assert finals[0][1:] == finals[1][1:]


def test_tray_orange_is_done_with_the_orange_alone_in_the_tray():
    """The demo's task (scene tray_orange): the orange resting in the tray is success there,
    while the tray scene still wants all three objects."""
    from gesture_teleop.sim_endpoint.scenes.cubes import to_world
    from gesture_teleop.sim_endpoint.scenes.tray import TRAY_XY, TrayOrangeScene

    for scene, done in ((TrayOrangeScene(), True), (TrayScene(), False)):
        world = World(make_robot("kinova_softhand"), scene)
        try:
            assert not world.task_success()
            inside = to_world((*TRAY_XY, 0.06))
            p.resetBasePositionAndOrientation(
                scene.objects["orange"], inside, (0, 0, 0, 1), physicsClientId=world.client
            )
            run(world, 1.5)  # it drops in and comes to rest
            assert world.task_success() is done, scene.name
        finally:
            world.close()


def test_actuator_mean_is_numpys_bit_for_bit():
    """The readout's mean (numpy-free below 8 values) is float(np.mean) exactly."""
    from gesture_teleop.sim_endpoint.robots.kinova_gen3.controller import _mean

    rng = np.random.default_rng(17)
    for n in range(1, 16):
        for _ in range(30):
            values = list(rng.uniform(-3.0, 3.0, n) * 10.0 ** rng.integers(-5, 3, n))
            assert _mean(values) == float(np.mean(values)), values

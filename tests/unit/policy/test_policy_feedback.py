"""Robot feedback into the policies (`sync_robot_state`): the robot's measured joints seed
every held target, nothing moves before they are known (unless ``assume_start_pose``),
and whenever the robot does not follow this daemon the targets are re-seeded and no
stale target is ever sent again (docs/POLICIES.md, "Robot feedback")."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gesture_teleop.daemon.policy import build_policy
from gesture_teleop.daemon.policy.fk_gen3 import tool_position
from gesture_teleop.protocol.messages import (
    MAX_HAND_CHANNELS,
    MAX_STATE_JOINTS,
    ArmMode,
    GripperAction,
    RobotState,
    Subsystem,
)
from gesture_teleop.tools.tracegen import PoseSpec, Trace

from tests.unit.policy.policy_helpers import G, run, spec
from tests.unit.policy.test_husky_policy import right_mode
from tests.unit.policy.test_kinova_policy import R0, engage
from tests.unit.policy.test_stretch_policy import select, tip

HUSKY_Q = (0.4, -0.3, 0.5, 0.2, -0.1)  # away from arm.start (all zeros)
GEN3_Q = (0.3, 0.5, 3.0, -1.7, 0.2, -0.9, 1.4)  # a table-top pose away from ee_home


def state(joints, hand=(), gripper=1.0, **fields) -> RobotState:
    return RobotState(
        n_joints=len(joints),
        joint_positions=tuple(joints) + (0.0,) * (MAX_STATE_JOINTS - len(joints)),
        hand_positions=tuple(hand) + (0.0,) * (MAX_HAND_CHANNELS - len(hand)),
        gripper_opening=gripper,
        **fields,
    )


def arm_targets(out):
    return [c.arm for _, c in out if c.arm is not None and c.arm.valid]


def test_without_a_robot_state_no_arm_mode_engages_and_nothing_is_commanded():
    policy = build_policy("husky_vx300")
    out = run(policy, right_mode(G.FINGER_GUN, (0.72, 0.42)))
    assert not arm_targets(out)  # the arm target stays "no information": the robot holds
    assert all(not c.mode.subsystems & Subsystem.ARM for _, c in out)
    assert policy.hold_reason == "waiting for the robot's state"
    trace = Trace()
    trace.hold(0.2, right=spec(G.NONE, (0.6, 0.5)))
    trace.hold(0.3, right=spec(G.CLOSED_FIST, (0.6, 0.5)))
    assert all(not c.gripper.valid for _, c in run(policy, trace))  # nor the gripper


@pytest.mark.parametrize("gesture", [G.FINGER_GUN, G.POINTING_UP, G.THUMB_UP])
def test_husky_first_arm_command_is_the_measured_joints_and_nothing_jumps(gesture):
    policy = build_policy("husky_vx300")
    policy.sync_robot_state(state(HUSKY_Q))
    assert policy.hold_reason == ""
    out = run(policy, right_mode(gesture, (0.72, 0.42)))
    targets = arm_targets(out)
    assert targets, "the arm mode never engaged"
    assert targets[0].joint_positions[:5] == pytest.approx(HUSKY_Q, abs=1e-12)
    q = np.array([t.joint_positions[:5] for t in targets])
    speed = policy.config.arm.joint_speed / 30 + 1e-9
    assert np.max(np.abs(np.diff(q, axis=0))) <= speed
    assert np.max(np.abs(q[-1] - HUSKY_Q)) > 0.05  # and then it followed the hand


def test_a_state_while_in_control_does_not_move_the_held_target():
    policy = build_policy("husky_vx300")
    policy.sync_robot_state(state(HUSKY_Q))
    held = arm_targets(run(policy, right_mode(G.POINTING_UP, (0.72, 0.5))))[-1]
    policy.sync_robot_state(state((0.0,) * 5))  # the arm sagged, a sensor glitch: ignored
    assert policy.q == pytest.approx(held.joint_positions[:5])


def test_a_robot_that_stops_following_reseeds_and_the_stale_target_is_never_sent():
    """A watchdog trip (or another operator, an e-stop release): the robot holds where it
    is. The daemon's held target and its gripper CLOSE are stale: they go back to "no
    information", and the next engagement starts from where the robot is now."""
    policy = build_policy("husky_vx300")
    policy.sync_robot_state(state(HUSKY_Q))
    trace = right_mode(G.POINTING_UP, (0.72, 0.5))
    trace.hold(0.3, right=spec(G.CLOSED_FIST, (0.72, 0.5)))
    out = run(policy, trace)
    assert out[-1][1].gripper.action == GripperAction.CLOSE and out[-1][1].gripper.valid
    moved = (0.9, -0.2, 0.4, 0.1, 0.3)
    policy.sync_robot_state(state(moved, awaiting_zero=True), in_control=False)
    assert policy.hold_reason == "the robot does not follow this daemon"
    stop = policy.stop(out[-1][0].t)
    assert not stop.arm.valid and not stop.gripper.valid
    # while it does not follow, a hand that rests in an arm gesture engages nothing
    again = run(policy, right_mode(G.FINGER_GUN, (0.72, 0.42), start=(0.72, 0.5)))
    assert not arm_targets(again)
    policy.sync_robot_state(state(moved), in_control=True)
    out = run(policy, right_mode(G.FINGER_GUN, (0.72, 0.42), start=(0.72, 0.5)))
    assert arm_targets(out)[0].joint_positions[:5] == pytest.approx(moved, abs=1e-12)


def test_the_robot_going_silent_blocks_target_modes():
    policy = build_policy("husky_vx300")
    policy.sync_robot_state(state(HUSKY_Q))
    policy.sync_robot_state(None, in_control=False)  # no RobotState for 0.8 s
    assert not arm_targets(run(policy, right_mode(G.POINTING_UP, (0.72, 0.5))))


def test_a_robot_gone_silent_mid_drive_makes_every_held_target_stale():
    """A frozen daemon or a cut link: while it heard nothing the arm may have been moved.
    The holds it sends then (`held()`, the stop) carry no target from before, and when the
    robot is heard again (not yet following) the next engagement starts from there."""
    policy = build_policy("husky_vx300")
    policy.sync_robot_state(state(HUSKY_Q))
    out = run(policy, right_mode(G.POINTING_UP, (0.72, 0.5)))
    assert policy.held().arm.valid  # in control: the held target is sent as a hold
    policy.sync_robot_state(None, in_control=False)
    assert not policy.held().arm.valid and not policy.stop(out[-1][0].t).arm.valid
    assert policy.held().base is None or policy.held().base.v == 0.0
    moved = (-0.5, -0.25, 0.35, -0.2, 0.4)
    policy.sync_robot_state(state(moved, lease_holder=0), in_control=False)
    assert not policy.held().arm.valid
    policy.sync_robot_state(state(moved), in_control=True)
    out = run(policy, right_mode(G.FINGER_GUN, (0.72, 0.42), start=(0.72, 0.5)))
    assert arm_targets(out)[0].joint_positions[:5] == pytest.approx(moved, abs=1e-12)


def test_held_changes_nothing_and_drives_nothing():
    policy = build_policy("husky_vx300")
    policy.sync_robot_state(state(HUSKY_Q))
    out = run(policy, right_mode(G.POINTING_UP, (0.72, 0.5)))
    last = out[-1][1]
    assert last.mode.subsystems != 0  # an arm mode drives
    held = policy.held()
    assert held.mode.subsystems == 0 and held.base.v == 0.0 and held.base.omega == 0.0
    assert held.arm == last.arm  # the target in force, unchanged
    assert policy.mode_state == last.mode  # the policy itself is untouched


def test_an_estop_reset_sends_no_held_target_and_the_next_state_reseeds():
    policy = build_policy("husky_vx300")
    policy.sync_robot_state(state(HUSKY_Q))
    out = run(policy, right_mode(G.POINTING_UP, (0.72, 0.5)))
    t = out[-1][0].t
    policy.engage_estop(t)
    reset = policy.reset_estop(t + 0.1)
    assert reset.estop is not None and not reset.estop.engaged
    assert not reset.arm.valid  # the robot re-arms on this cycle's zero: no stale target
    braked = (0.5, -0.25, 0.45, 0.2, -0.1)
    policy.sync_robot_state(state(braked))
    assert policy.q == pytest.approx(braked)


def test_assume_start_pose_engages_from_the_toml_start_and_a_late_state_waits():
    policy = build_policy("husky_vx300", {"safety.assume_start_pose": True})
    trace = right_mode(G.POINTING_UP, (0.72, 0.5))
    observations = trace.observations()
    out = [(obs, policy.step(obs)) for obs in observations[:-10]]
    first = arm_targets(out)[0]
    assert first.joint_positions[:5] == pytest.approx(policy.config.arm.start)
    policy.sync_robot_state(state(HUSKY_Q))  # arrives while the waist is being driven
    out += [(obs, policy.step(obs)) for obs in observations[-10:]]
    q = np.array([t.joint_positions[:5] for t in arm_targets(out)])
    assert np.max(np.abs(np.diff(q, axis=0))) <= policy.config.arm.joint_speed / 30 + 1e-9
    policy.step(Trace().nothing(0.1).observations()[0])  # the hand leaves: the mode ends
    policy.sync_robot_state(state(HUSKY_Q))
    assert policy.q == pytest.approx(HUSKY_Q)


def test_a_state_of_another_robot_seeds_nothing():
    policy = build_policy("husky_vx300")
    policy.sync_robot_state(state(GEN3_Q))  # 7 joints: not a ViperX 300
    assert policy.hold_reason == "the robot's state does not fit this profile"
    assert not arm_targets(run(policy, right_mode(G.POINTING_UP, (0.72, 0.5))))


@pytest.mark.parametrize("profile", ["kinova_rh8d", "kinova_softhand"])
def test_kinova_first_target_is_the_measured_tool_point_and_the_hand_starts_as_measured(profile):
    policy = build_policy(profile)
    n = policy.n_channels
    hand = (0.8, 0.7, 0.75, 0.6, 0.65, 0.3, -0.2)[:n]  # a hand closed round something
    policy.sync_robot_state(state(GEN3_Q, hand))
    tool = policy.config.tool
    wrist = (hand[5], hand[6]) if tool.wrist_joints else None
    measured = tool_position(
        GEN3_Q, wrist_offset=tool.wrist_offset, tool_point=tool.tool_point, wrist=wrist
    )
    trace = engage(Trace())
    trace.hold(0.5, right=spec(G.OPEN_PALM, R0))
    out = run(policy, trace)
    targets = arm_targets(out)
    assert targets[0].mode == ArmMode.CARTESIAN
    assert targets[0].ee_position == pytest.approx(measured, abs=1e-12)
    first_hand = next(c.hand for _, c in out if c.hand.valid)
    rate = policy.config.fingers.closure_rate / 30 + 1e-9
    # the open palm asks for closure 0: the fingers open from where they are, rate-limited
    assert all(abs(a - b) <= rate for a, b in zip(first_hand.positions[:5], hand, strict=False))


def test_kinova_without_a_state_never_engages():
    policy = build_policy("kinova_rh8d")
    out = run(policy, engage(Trace()).hold(0.5, right=spec(G.OPEN_PALM, R0)))
    assert not arm_targets(out) and all(not c.hand.valid for _, c in out)


def test_stretch_lift_picks_up_at_the_measured_level():
    """Pickup compares the operator's arm with the held lift: the measured one (0.88 m,
    level 0.8), not the profile's assumed 0.55 m (level 0.5)."""
    at_half = PoseSpec(90.0, 180.0)  # wrist at shoulder height: level 0.5
    at_measured = PoseSpec(145.0, 180.0)  # raised: about level 0.8

    def lift_run(pose):
        policy = build_policy("stretch")
        policy.sync_robot_state(state((0.88, 0.1, 0.0), gripper=0.9))
        trace = select(Trace(), "lift", pose=pose)
        trace.hold(1.0, right=tip((0.5, 0.5)), pose=pose)
        return arm_targets(run(policy, trace))

    assert not lift_run(at_half)  # far from the robot's lift: no pickup, nothing moves
    targets = lift_run(at_measured)
    assert targets and targets[0].joint_mask == 0b001
    assert math.isclose(targets[0].joint_positions[0], 0.88, abs_tol=0.1 / 30 + 1e-9)


def test_kinova_measured_outside_the_workspace_box_does_not_drift_and_only_comes_back():
    policy = build_policy("kinova_rh8d")
    policy.sync_robot_state(state(GEN3_Q, (0.0,) * 7))
    policy.ee[2] = 0.02  # as if measured below the box (z >= 0.05)
    trace = engage(Trace())
    trace.hold(0.5, right=spec(G.OPEN_PALM, R0))  # engaged, resting: nothing moves
    trace.move(0.5, right=spec(G.OPEN_PALM, R0, (R0[0], R0[1] + 0.1)))  # down: further out
    trace.move(1.0, right=spec(G.OPEN_PALM, (R0[0], R0[1] + 0.1), (R0[0], R0[1] - 0.2)))
    z = [t.ee_position[2] for t in arm_targets(run(policy, trace))]
    assert z[0] == pytest.approx(0.02) and min(z) == pytest.approx(0.02)
    assert z[-1] > 0.1  # up: back inside the box

"""husky_vx300 against seed 000's Table I and Eqs. (1)-(2), driven by scripted traces.

Coordinates given to the policy are in the operator's frame (+x = the operator's right);
the daemon turns camera images into it (tests/integration/operator/ drive the daemon)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gesture_teleop.daemon.policy.profiles.husky_vx300 import fk_wrist
from gesture_teleop.protocol.messages import ArmMode, GripperAction, Subsystem, TeleopMode
from gesture_teleop.tools.tracegen import Trace

from tests.unit.policy.policy_helpers import ASPECT, G, fresh, last, run, shrink, spec

START = (0.30, 0.55)


def drive_trace(to, fps=30.0, hold=0.3):
    trace = Trace(fps=fps)
    trace.hold(0.2, left=spec(G.NONE, START))
    trace.hold(0.2, left=spec(G.CLOSED_FIST, START))  # a settled hand: H0 captured
    trace.move(1.0, left=spec(G.CLOSED_FIST, START, to))
    trace.hold(hold, left=spec(G.CLOSED_FIST, to))
    return trace


@pytest.mark.parametrize(
    ("to", "sign_v", "sign_w"),
    [((0.30, 0.45), +1, 0), ((0.30, 0.62), -1, 0), ((0.40, 0.55), 0, -1), ((0.22, 0.50), +1, +1)],
)
def test_left_fist_drives_base_eq1(to, sign_v, sign_w):
    policy = fresh("husky_vx300")
    cfg = policy.config.base
    commands = last(policy, drive_trace(to))
    dx = (to[0] - START[0]) * ASPECT  # image-height units
    dy = to[1] - START[1]
    assert commands.base.valid
    assert commands.base.v == pytest.approx(cfg.gain_v * shrink(-dy, cfg.deadzone), abs=1e-6)
    assert commands.base.omega == pytest.approx(
        -cfg.gain_omega * shrink(dx, cfg.deadzone), abs=1e-6
    )
    assert np.sign(round(commands.base.v, 9)) == sign_v  # up = forward
    assert np.sign(round(commands.base.omega, 9)) == sign_w  # right = clockwise (omega < 0)
    assert commands.mode.mode == TeleopMode.ACTIVE and commands.mode.subsystems & Subsystem.BASE


def test_a_fist_moving_in_never_engages_and_loss_zeroes_next_frame():
    policy = fresh("husky_vx300")
    trace = Trace()
    trace.move(0.5, left=spec(G.CLOSED_FIST, START, (0.3, 0.4)))  # appears closed, moving
    out = run(policy, trace)
    assert all(c.base.v == 0.0 and c.base.omega == 0.0 for _, c in out)
    assert all(c.mode.mode == TeleopMode.IDLE for _, c in out)
    policy = fresh("husky_vx300")
    trace = drive_trace((0.30, 0.45))
    trace.nothing(0.1)  # hand lost
    trace.hold(0.3, left=spec(G.CLOSED_FIST, (0.30, 0.30)))  # back, still a fist, at rest
    trace.move(0.3, left=spec(G.CLOSED_FIST, (0.30, 0.30), (0.30, 0.25)))  # then up a little
    out = run(policy, trace)
    n_drive = len(drive_trace((0.30, 0.45)).observations())
    assert out[n_drive - 1][1].base.v > 0.2
    assert out[n_drive][1].base.v == 0.0 and out[n_drive][1].base.valid  # the very next frame
    back = n_drive + 3
    rest = out[back : back + 9]
    assert all(c.base.v == 0.0 for _, c in rest)  # re-engages where it rests: no drive
    engaged = [i for i, (_, c) in enumerate(rest) if c.mode.subsystems & Subsystem.BASE]
    assert engaged and engaged[0] == policy.config.safety.engage.settle_frames - 1
    cfg = policy.config.base
    assert out[-1][1].base.v == pytest.approx(cfg.gain_v * shrink(0.05 * 8 / 9, cfg.deadzone))


def test_reclutch_captures_a_fresh_origin_without_jump():
    policy = fresh("husky_vx300")
    trace = drive_trace((0.30, 0.45))
    trace.hold(0.2, left=spec(G.NONE, (0.30, 0.45)))  # release: stop
    trace.hold(0.2, left=spec(G.CLOSED_FIST, (0.30, 0.45)))  # re-clutch far from the old H0
    trace.move(0.5, left=spec(G.CLOSED_FIST, (0.30, 0.45), (0.30, 0.40)))
    trace.hold(0.3, left=spec(G.CLOSED_FIST, (0.30, 0.40)))
    out = run(policy, trace)
    k = len(drive_trace((0.30, 0.45)).observations())
    assert all(c.base.v == 0.0 for _, c in out[k : k + 12])  # release and re-clutch: zero
    cfg = policy.config.base
    assert out[-1][1].base.v == pytest.approx(cfg.gain_v * shrink(0.05, cfg.deadzone), abs=1e-6)
    speeds = [c.base.v for _, c in out[k:]]
    assert max(np.abs(np.diff(speeds))) <= cfg.accel_v / 30 + 1e-9  # no jump on re-clutch


def test_base_limits_and_acceleration():
    policy = fresh("husky_vx300")
    cfg = policy.config.base
    trace = Trace()
    trace.hold(0.1, left=spec(G.NONE, START))
    trace.hold(0.1, left=spec(G.CLOSED_FIST, START))
    trace.move(0.2, left=spec(G.CLOSED_FIST, START, (0.05, 0.20)))  # far up-left, fast
    trace.hold(1.0, left=spec(G.CLOSED_FIST, (0.05, 0.20)))
    out = run(policy, trace)
    v = np.array([c.base.v for _, c in out])
    w = np.array([c.base.omega for _, c in out])
    assert v.max() == pytest.approx(cfg.v_max) and w.max() == pytest.approx(cfg.omega_max)
    assert np.all(np.diff(v) <= cfg.accel_v / 30 + 1e-9)
    assert np.all(np.diff(w) <= cfg.accel_omega / 30 + 1e-9)


def right_mode(gesture, to, start=(0.65, 0.5), seconds=1.0):
    trace = Trace()
    trace.hold(0.2, right=spec(G.NONE, start))
    trace.hold(0.1, right=spec(gesture, start))
    trace.move(seconds, right=spec(gesture, start, to))
    trace.hold(0.5, right=spec(gesture, to))
    return trace


def test_right_open_palm_and_fist_drive_the_gripper():
    policy = fresh("husky_vx300")
    trace = Trace()
    trace.hold(0.1, right=spec(G.NONE, (0.6, 0.5)))
    trace.hold(0.2, right=spec(G.CLOSED_FIST, (0.6, 0.5)))
    out = run(policy, trace)
    assert out[0][1].gripper.valid is False  # nothing commanded yet
    assert out[-1][1].gripper.action == GripperAction.CLOSE and out[-1][1].gripper.valid
    trace = Trace()
    trace.hold(0.2, right=spec(G.OPEN_PALM, (0.6, 0.5)))
    trace.nothing(0.2)
    out = run(policy, trace)
    assert all(c.gripper.action == GripperAction.OPEN for _, c in out)  # held while lost
    assert all(c.base.v == 0 for _, c in out)  # the right hand never drives the base


def test_pointing_up_rotates_the_waist_eq2():
    policy = fresh("husky_vx300")
    start, to = (0.65, 0.5), (0.75, 0.5)
    commands = last(policy, right_mode(G.POINTING_UP, to, start))
    q = commands.arm.joint_positions
    expected = (
        policy.config.arm.start[0] + policy.config.arm.waist_gain * (to[0] - start[0]) * ASPECT
    )
    assert commands.arm.mode == ArmMode.JOINT and commands.arm.joint_mask == 0b11111
    assert q[0] == pytest.approx(expected, abs=1e-6) and q[0] < 0  # hand right -> arm right
    assert q[1:5] == pytest.approx(policy.config.arm.start[1:])
    assert commands.mode.subsystems & Subsystem.LIFT


def test_thumb_up_sets_wrist_pitch_and_roll_eq2():
    policy = fresh("husky_vx300")
    start, to = (0.65, 0.5), (0.60, 0.58)
    q = last(policy, right_mode(G.THUMB_UP, to, start)).arm.joint_positions
    arm = policy.config.arm
    assert q[3] == pytest.approx(arm.start[3] + arm.wrist_pitch_gain * (to[1] - start[1]), abs=1e-6)
    assert q[4] == pytest.approx(
        arm.start[4] + arm.wrist_roll_gain * (to[0] - start[0]) * ASPECT, abs=1e-6
    )
    assert q[0] == pytest.approx(arm.start[0])


def test_finger_gun_moves_the_wrist_in_xoz_by_ik_eq2():
    policy = fresh("husky_vx300")
    start, to = (0.65, 0.5), (0.70, 0.40)
    q = last(policy, right_mode(G.FINGER_GUN, to, start, seconds=1.5)).arm.joint_positions
    arm = policy.config.arm
    p0 = fk_wrist(policy.config, arm.start[1], arm.start[2])
    expected = (
        p0[0] + arm.reach_gain * (to[0] - start[0]) * ASPECT,
        p0[1] - arm.height_gain * (to[1] - start[1]),
    )
    assert fk_wrist(policy.config, q[1], q[2]) == pytest.approx(expected, abs=1e-6)
    assert q[0] == pytest.approx(arm.start[0]) and q[3] == pytest.approx(arm.start[3])


def test_finger_gun_out_of_reach_clamps_to_the_workspace_boundary():
    policy = fresh("husky_vx300", **{"arm.reach_gain": 3.0})
    start, to = (0.40, 0.5), (0.95, 0.5)  # asks for ~2 m of reach
    q = last(policy, right_mode(G.FINGER_GUN, to, start, seconds=1.0)).arm.joint_positions
    kin = policy.config.kinematics
    x, z = fk_wrist(policy.config, q[1], q[2])
    reach = math.hypot(x, z - (kin.waist_z + kin.shoulder_z))
    upper = math.hypot(kin.elbow_x, kin.elbow_z)
    # still moving at the end-effector speed limit, but never beyond the boundary
    assert reach <= upper + kin.forearm - kin.reach_margin + 1e-6
    trace = right_mode(G.FINGER_GUN, to, start, seconds=1.0)
    trace.hold(3.0, right=spec(G.FINGER_GUN, to))
    q = last(fresh("husky_vx300", **{"arm.reach_gain": 3.0}), trace).arm.joint_positions
    x, z = fk_wrist(policy.config, q[1], q[2])
    reach = math.hypot(x, z - (kin.waist_z + kin.shoulder_z))
    assert reach == pytest.approx(upper + kin.forearm - kin.reach_margin, abs=1e-4)
    p0 = fk_wrist(policy.config, 0.0, 0.0)
    request = (p0[0] + 3.0 * (to[0] - start[0]) * ASPECT, p0[1])
    shoulder_z = kin.waist_z + kin.shoulder_z
    direction = math.atan2(request[1] - shoulder_z, request[0])
    assert math.atan2(z - shoulder_z, x) == pytest.approx(direction, abs=1e-3)  # radial clamp


def test_mode_change_recaptures_origins_without_jump():
    policy = fresh("husky_vx300")
    trace = right_mode(G.POINTING_UP, (0.75, 0.5), (0.65, 0.5))
    trace.hold(0.3, right=spec(G.THUMB_UP, (0.75, 0.5)))  # new mode at the same spot
    trace.move(0.5, right=spec(G.THUMB_UP, (0.75, 0.5), (0.75, 0.55)))
    out = run(policy, trace)
    q = np.array([c.arm.joint_positions[:5] for _, c in out])
    assert np.max(np.abs(np.diff(q, axis=0))) <= policy.config.arm.joint_speed / 30 + 1e-9
    waist = q[-1, 0]
    assert waist == pytest.approx(q[len(right_mode(G.POINTING_UP, (0.75, 0.5)).observations()), 0])


def test_arm_holds_on_loss_and_joint_speed_is_limited():
    policy = fresh("husky_vx300")
    trace = right_mode(G.POINTING_UP, (0.95, 0.5), (0.55, 0.5), seconds=0.1)  # a fast swipe
    trace.nothing(0.3)
    out = run(policy, trace)
    q0 = np.array([c.arm.joint_positions[0] for _, c in out if c.arm.valid])
    assert np.all(np.abs(np.diff(q0)) <= policy.config.arm.joint_speed / 30 + 1e-9)
    lost = [c for o, c in out if not o.hands]
    assert all(c.arm.valid and c.arm.joint_positions == lost[0].arm.joint_positions for c in lost)
    low, high = policy.config.kinematics.joint_lower, policy.config.kinematics.joint_upper
    assert all(low[0] <= c.arm.joint_positions[0] <= high[0] for _, c in out)


def test_handedness_swap_left_fist_never_moves_the_arm():
    policy = fresh("husky_vx300")
    trace = Trace()
    for gesture in (G.NONE, G.POINTING_UP, G.FINGER_GUN, G.THUMB_UP, G.OPEN_PALM):
        trace.move(0.3, left=spec(gesture, (0.3, 0.5), (0.4, 0.4)))
    trace.hold(0.1, left=spec(G.NONE, (0.4, 0.4)))
    trace.move(0.5, left=spec(G.CLOSED_FIST, (0.4, 0.4), (0.3, 0.3)))
    out = run(policy, trace)
    assert all(not c.arm.valid for _, c in out)  # no arm target was ever produced
    assert all(c.gripper.valid is False for _, c in out)
    policy = fresh("husky_vx300")
    trace = Trace()
    trace.hold(0.1, right=spec(G.NONE, (0.6, 0.5)))
    trace.move(0.5, right=spec(G.CLOSED_FIST, (0.6, 0.5), (0.6, 0.3)))  # right fist: gripper
    out = run(policy, trace)
    assert all(c.base.v == 0.0 and c.base.omega == 0.0 for _, c in out)


def test_jump_is_rejected_by_holding_the_last_output():
    policy = fresh("husky_vx300")
    trace = drive_trace((0.30, 0.45))
    trace.hold(2 / 30, left=spec(G.CLOSED_FIST, (0.30, 0.15)))  # a 0.3 jump for 2 frames
    trace.hold(0.2, left=spec(G.CLOSED_FIST, (0.30, 0.45)))
    out = run(policy, trace)
    k = len(drive_trace((0.30, 0.45)).observations())
    before = out[k - 1][1].base.v
    assert out[k][1].base.v == before and out[k + 1][1].base.v == before
    assert out[-1][1].base.v == pytest.approx(before)
    # a jump that persists is a new hand: the drive disengages and needs a fresh onset
    trace = drive_trace((0.30, 0.45))
    trace.hold(1.0, left=spec(G.CLOSED_FIST, (0.30, 0.15)))
    out = run(fresh("husky_vx300"), trace)
    assert out[-1][1].base.v == 0.0

"""kinova_rh8d / kinova_softhand against seed 001: wrist displacement -> EE, angle mapping.

Coordinates given to the policy are in the operator's frame (+x = the operator's right)."""

from __future__ import annotations

import numpy as np
import pytest
from gesture_teleop.daemon.policy.geometry import N_FINGER_JOINTS
from gesture_teleop.protocol.messages import ArmMode, Subsystem, TeleopMode
from gesture_teleop.tools.tracegen import SHAPES, Trace, blend, real_hand

from tests.unit.policy.policy_helpers import ASPECT, G, fresh, last, run, spec

R0 = (0.60, 0.50)
L0 = (0.35, 0.50)


def engage(trace: Trace, right=R0, left=None) -> Trace:
    trace.hold(0.2, right=spec(G.NONE, right), left=None if left is None else spec(G.NONE, left))
    trace.hold(
        0.2,
        right=spec(G.OPEN_PALM, right),
        left=None if left is None else spec(G.OPEN_PALM, left),
    )
    return trace


def expected_closure(policy, flexions):
    cal = policy.config.calibration
    return np.clip((np.array(flexions) - cal.open) / (np.array(cal.fist) - cal.open), 0, 1)


@pytest.mark.parametrize("closure", [0.0, 0.3, 0.6, 1.0])
@pytest.mark.parametrize("with_world", [True, False])
def test_rh8d_finger_channels_follow_the_joint_angles(closure, with_world):
    policy = fresh("kinova_rh8d")
    shape = blend(closure)
    trace = engage(Trace())
    trace.hold(1.0, right=spec(G.NONE, R0, shape=shape, with_world=with_world))
    commands = last(policy, trace)
    assert commands.hand.n_channels == 7 and commands.hand.valid
    truth = expected_closure(policy, shape.flexions)  # the FK hand's known angles
    assert commands.hand.positions[:5] == pytest.approx(tuple(truth), abs=1e-6)


def test_rh8d_on_real_mediapipe_hands():
    for name, check in (
        ("fist", lambda c: min(c) > 0.85),
        ("pointing_up", lambda c: c[1] < 0.15 and min(c[2:]) > 0.85),
        ("thumb_up", lambda c: c[0] < 0.3 and min(c[1:]) > 0.85),
    ):
        image, world, gesture = real_hand(name)
        policy = fresh("kinova_rh8d")
        trace = Trace()  # engage with the real hand itself (a shape swap is a wrist jump)
        trace.hold(0.2, right=spec(G.NONE, R0, landmarks=image, world=world))
        trace.hold(0.2, right=spec(G.OPEN_PALM, R0, landmarks=image, world=world))
        trace.hold(1.0, right=spec(gesture, R0, landmarks=image, world=world))
        closures = last(policy, trace).hand.positions[:5]
        assert check(closures), (name, closures)


def test_softhand_synergy_is_the_normalized_mean_joint_angle():
    policy = fresh("kinova_softhand")
    shape = blend(0.5)
    trace = engage(Trace())
    trace.hold(1.0, right=spec(G.NONE, R0, shape=shape))
    commands = last(policy, trace)
    cal = policy.config.calibration
    mean = sum(shape.flexions) / N_FINGER_JOINTS
    expected = (mean - sum(cal.open) / 15) / (sum(cal.fist) / 15 - sum(cal.open) / 15)
    assert commands.hand.n_channels == 1
    assert commands.hand.positions[0] == pytest.approx(expected, abs=1e-6)
    assert (
        commands.mode.subsystems & Subsystem.HAND and not commands.mode.subsystems & Subsystem.WRIST
    )


@pytest.mark.parametrize("to", [(0.68, 0.50), (0.60, 0.42), (0.55, 0.56)])
def test_wrist_right_moves_the_ee_right_and_up_moves_it_up(to):
    """The natural mapping (issue 14): your hand to your right -> the robot's right (-y),
    up -> up (+z); x (forward) belongs to the second hand and holds."""
    policy = fresh("kinova_rh8d")
    trace = engage(Trace())
    trace.move(1.0, right=spec(G.CLOSED_FIST, R0, to))  # any gesture once engaged
    trace.hold(0.3, right=spec(G.CLOSED_FIST, to))
    commands = last(policy, trace)
    arm = policy.config.arm
    right, up = (to[0] - R0[0]) * ASPECT, -(to[1] - R0[1])
    assert commands.arm.mode == ArmMode.CARTESIAN and commands.arm.valid
    x, y, z = commands.arm.ee_position
    assert y == pytest.approx(arm.ee_home[1] - arm.gain[1] * right, abs=1e-6)
    assert z == pytest.approx(arm.ee_home[2] + arm.gain[2] * up, abs=1e-6)
    assert x == pytest.approx(arm.ee_home[0])


@pytest.mark.parametrize("to", [(0.68, 0.50), (0.60, 0.42)])
def test_paper_preset_maps_horizontal_to_z_and_vertical_to_x(to):
    """Seed 001's wording, as this profile did before issue 14 on an unmirrored camera
    facing the operator: image-right (the operator's left, -x here) -> z up, up -> x."""
    policy = fresh("kinova_rh8d", preset="paper")
    trace = engage(Trace())
    trace.move(1.0, right=spec(G.CLOSED_FIST, R0, to))
    trace.hold(0.3, right=spec(G.CLOSED_FIST, to))
    x, y, z = last(policy, trace).arm.ee_position
    arm = policy.config.arm
    right, up = (to[0] - R0[0]) * ASPECT, -(to[1] - R0[1])
    assert z == pytest.approx(arm.ee_home[2] - arm.gain[2] * right, abs=1e-6)
    assert x == pytest.approx(arm.ee_home[0] + arm.gain[0] * up, abs=1e-6)
    assert y == pytest.approx(arm.ee_home[1])


@pytest.mark.parametrize(
    ("preset", "axis", "motion"), [("natural", 0, "up"), ("paper", 1, "right")]
)
def test_second_hand_drives_its_axis(preset, axis, motion):
    policy = fresh("kinova_softhand", preset=preset)
    to = (0.35, 0.40) if motion == "up" else (0.45, 0.50)
    trace = engage(Trace(), R0, L0)
    trace.move(1.0, right=spec(G.OPEN_PALM, R0), left=spec(G.OPEN_PALM, L0, to))
    trace.hold(0.3, right=spec(G.OPEN_PALM, R0), left=spec(G.OPEN_PALM, to))
    trace.nothing(0.2)  # both lost: hold
    out = run(policy, trace)
    arm = policy.config.arm
    delta = (to[0] - L0[0]) * ASPECT if motion == "right" else -(to[1] - L0[1])
    expected = arm.ee_home[axis] + arm.gain[axis] * delta
    k = -int(0.2 * 30) - 1
    assert out[k][1].arm.ee_position[axis] == pytest.approx(expected, abs=1e-6)
    assert expected > arm.ee_home[axis]  # up -> forward (+x); paper: right -> +y
    others = [i for i in range(3) if i != axis]
    assert all(out[k][1].arm.ee_position[i] == pytest.approx(arm.ee_home[i]) for i in others)
    assert all(c.arm.ee_position == out[k][1].arm.ee_position for _, c in out[k:])
    assert out[-1][1].mode.mode == TeleopMode.IDLE


def test_second_hand_engages_and_steers_without_the_primary():
    """Issue 14: the second hand steered its axis only while the first was engaged. Now it
    engages on its own, and keeps steering while the primary is lost, disengaged or never
    there; it never drives the robot hand or the primary's axes."""
    policy = fresh("kinova_rh8d", preset="paper")  # the second hand drives y
    arm = policy.config.arm
    trace = Trace()
    trace.hold(0.2, left=spec(G.NONE, L0))
    trace.hold(0.2, left=spec(G.OPEN_PALM, L0))  # the second hand alone engages
    trace.move(1.0, left=spec(G.NONE, L0, (0.50, 0.50)))
    trace.hold(0.3, left=spec(G.NONE, (0.50, 0.50)))
    out = run(policy, trace)
    x, y, z = out[-1][1].arm.ee_position
    assert out[-1][1].arm.valid and not out[-1][1].hand.valid
    assert y == pytest.approx(arm.ee_home[1] + arm.gain[1] * (0.50 - L0[0]) * ASPECT, abs=1e-6)
    assert (x, z) == pytest.approx((arm.ee_home[0], arm.ee_home[2]))
    assert out[-1][1].mode.mode == TeleopMode.ACTIVE
    assert out[-1][1].mode.subsystems == Subsystem.ARM  # not HAND: fingers stay
    # both engaged, then the primary is lost: the second hand keeps steering y
    policy = fresh("kinova_rh8d", preset="paper")
    trace = engage(Trace(), R0, L0)
    trace.move(0.5, right=spec(G.OPEN_PALM, R0, (0.60, 0.40)), left=spec(G.OPEN_PALM, L0))
    trace.move(1.0, left=spec(G.NONE, L0, (0.45, 0.50)))  # primary gone
    out = run(policy, trace)
    n = len(engage(Trace(), R0, L0).observations()) + 15
    x_held = out[n - 1][1].arm.ee_position[0]
    assert x_held > arm.ee_home[0] + 0.08  # the primary moved up: x forward (paper)
    assert all(c.arm.ee_position[0] == x_held for _, c in out[n:])  # its axes hold
    assert out[-1][1].arm.ee_position[1] > arm.ee_home[1] + 0.1  # the second still steers
    hand = [c.hand for _, c in out[n:]]
    assert all(h == hand[0] for h in hand)  # the fingers hold


def test_tray_span_of_y_in_one_stroke():
    """Seed 001's tray task: the orange at y = -0.22 m, the tray's inside from y = +0.22 m.
    One engagement covers it (it took three re-clutches of the second hand at the old
    gain), with either mapping."""
    for preset, side, start in (("natural", "right", R0), ("paper", "left", L0)):
        policy = fresh("kinova_softhand", preset=preset)
        arm = policy.config.arm
        to_orange = 0.22 / arm.gain[1] / ASPECT  # normalized image width of hand travel
        sign = 1.0 if preset == "natural" else -1.0  # natural: right -> -y; paper: right -> +y
        a = (start[0] + sign * to_orange, start[1])
        b = (start[0] - sign * 0.25 / arm.gain[1] / ASPECT, start[1])
        assert min(a[0], b[0]) > 0.0 and max(a[0], b[0]) < 1.0  # both inside the picture
        trace = engage(Trace(), right=R0, left=L0)
        moving = {side: spec(G.OPEN_PALM, start, a)}
        still = {"right": spec(G.OPEN_PALM, R0), "left": spec(G.OPEN_PALM, L0)}
        trace.move(1.5, **{**still, **moving})
        trace.hold(0.5, **{**still, side: spec(G.OPEN_PALM, a)})
        trace.move(3.0, **{**still, side: spec(G.OPEN_PALM, a, b)})
        trace.hold(0.5, **{**still, side: spec(G.OPEN_PALM, b)})
        out = run(policy, trace)
        ys = [c.arm.ee_position[1] for _, c in out]
        assert min(ys) == pytest.approx(-0.22, abs=1e-3), preset
        assert max(ys) == pytest.approx(0.25, abs=1e-3), preset
        assert all(c.mode.mode == TeleopMode.ACTIVE for _, c in out[-120:])


def test_loss_holds_and_reengage_needs_a_settled_palm_with_fresh_origin():
    policy = fresh("kinova_rh8d")
    trace = engage(Trace())
    trace.move(1.0, right=spec(G.NONE, R0, (0.66, 0.45)))
    trace.nothing(0.2)
    trace.move(0.5, right=spec(G.NONE, (0.50, 0.60), (0.45, 0.60)))  # back elsewhere: no palm
    trace.hold(0.2, right=spec(G.OPEN_PALM, (0.45, 0.60)))  # a settled palm here: fresh origin
    trace.hold(0.3, right=spec(G.OPEN_PALM, (0.45, 0.60)))
    out = run(policy, trace)
    held = out[int(1.4 * 30) - 1][1].arm.ee_position
    after = [c.arm.ee_position for _, c in out[int(1.4 * 30) :]]
    assert all(p == held for p in after)  # no jump: same target after re-engaging in place
    assert out[-1][1].mode.mode == TeleopMode.ACTIVE


def test_ee_speed_and_workspace_limits():
    policy = fresh("kinova_rh8d", **{"arm.gain": [1.0, 1.0, 4.0]})
    trace = engage(Trace())
    trace.move(0.1, right=spec(G.NONE, R0, (0.60, 0.35)))  # fast, far up
    trace.hold(3.0, right=spec(G.NONE, (0.60, 0.35)))
    out = run(policy, trace)
    ee = np.array([c.arm.ee_position for _, c in out if c.arm.valid])
    steps = np.linalg.norm(np.diff(ee, axis=0), axis=1)
    assert steps.max() <= policy.config.arm.ee_speed / 30 + 1e-9
    assert ee[-1, 2] == pytest.approx(policy.config.arm.workspace_max[2])


def test_wrist_channels_relative_to_engage_orientation():
    policy = fresh("kinova_rh8d")
    trace = engage(Trace())
    trace.hold(1.0, right=spec(G.NONE, R0, shape=SHAPES[G.OPEN_PALM], roll=0.3))
    commands = last(policy, trace)
    assert commands.hand.positions[6] == pytest.approx(0.3, abs=1e-6)  # yaw: tilted right
    assert commands.hand.positions[5] == pytest.approx(0.0, abs=1e-6)


def test_wrist_jump_is_rejected_and_the_second_hand_never_drives_the_hand():
    policy = fresh("kinova_rh8d")
    trace = engage(Trace())
    trace.move(0.5, right=spec(G.NONE, R0, (0.64, 0.5)))
    trace.hold(2 / 30, right=spec(G.NONE, (0.95, 0.2)))  # a tracking glitch: 2 frames away
    trace.hold(0.3, right=spec(G.NONE, (0.64, 0.5)))
    out = run(policy, trace)
    k = len(engage(Trace()).move(0.5, right=spec(G.NONE, R0)).observations())
    held = out[k - 1][1].arm.ee_position
    assert out[k][1].arm.ee_position == held and out[k + 1][1].arm.ee_position == held
    assert np.allclose(out[-1][1].arm.ee_position, held, atol=0.02)
    policy = fresh("kinova_rh8d")
    trace = Trace()
    trace.hold(0.2, left=spec(G.NONE, L0))
    trace.move(1.0, left=spec(G.OPEN_PALM, L0, (0.2, 0.3)))  # only the second (Left) hand:
    out = run(policy, trace)  # it steers its own axis (x) but never the robot hand
    assert all(not c.hand.valid for _, c in out) and out[-1][1].arm.valid

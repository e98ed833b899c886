"""stretch against seed 002: hover menu, base/lift/arm/gripper modes, two-palms quit."""

from __future__ import annotations

import numpy as np
import pytest
from gesture_teleop.daemon.policy.profiles.stretch import quantize
from gesture_teleop.protocol.messages import GripperAction, Subsystem, TeleopMode
from gesture_teleop.tools.tracegen import HandSpec, PoseSpec, Trace, make_hand

from tests.unit.policy.policy_helpers import G, fresh, run, shrink

BUTTON_CENTRES = {
    "base": (0.12, 0.095),
    "lift": (0.36, 0.095),
    "arm": (0.60, 0.095),
    "gripper": (0.84, 0.095),
    "continue": (0.86, 0.90),
}
OUTSIDE = (0.5, 0.5)


def tip(at, to=None, gesture=G.POINTING_UP, **kw) -> HandSpec:
    return HandSpec(gesture, at, to, anchor=8, **kw)


def select(trace: Trace, *buttons: str, pose=None) -> Trace:
    for name in buttons:
        trace.hold(0.2, right=tip(OUTSIDE), pose=pose)
        trace.hold(2.1, right=tip(BUTTON_CENTRES[name]), pose=pose)
    trace.hold(0.2, right=tip(OUTSIDE), pose=pose)
    trace.hold(2.1, right=tip(BUTTON_CENTRES["continue"]), pose=pose)
    return trace


def test_dwell_selects_only_after_the_full_dwell():
    policy = fresh("stretch")
    trace = Trace()
    trace.hold(0.2, right=tip(OUTSIDE))
    trace.hold(2.2, right=tip(BUTTON_CENTRES["lift"]))
    out = run(policy, trace)
    t_enter = 0.2
    for obs, commands in out:
        assert commands.mode.mode == TeleopMode.MENU
        assert commands.base.v == 0.0 and commands.base.valid
        if obs.t < t_enter:
            assert commands.mode.hover_button == -1
            continue
        assert commands.mode.hover_button == 1
        dwell = obs.t - t_enter
        if dwell < 2.0 - 1e-6:
            assert commands.mode.selected == 0
            assert commands.mode.dwell_progress == pytest.approx(dwell / 2.0, abs=1e-6)
        else:
            assert commands.mode.selected == Subsystem.LIFT
    assert out[-1][1].mode.dwell_progress == 1.0


def test_moving_out_resets_the_dwell():
    policy = fresh("stretch")
    trace = Trace()
    trace.hold(0.2, right=tip(OUTSIDE))
    trace.hold(1.5, right=tip(BUTTON_CENTRES["base"]))
    trace.hold(0.1, right=tip(OUTSIDE))
    trace.hold(1.5, right=tip(BUTTON_CENTRES["base"]))
    trace.nothing(0.1)  # pointer lost also resets
    trace.hold(1.5, right=tip(BUTTON_CENTRES["base"]))
    out = run(policy, trace)
    assert all(c.mode.selected == 0 for _, c in out)
    assert max(c.mode.dwell_progress for _, c in out) < 0.76
    outside = [c for o, c in out if 1.7 <= o.t < 1.8]
    assert outside and all(c.mode.dwell_progress == 0.0 for c in outside)


def test_toggle_continue_and_nothing_selected():
    policy = fresh("stretch")
    trace = Trace()
    trace.hold(0.2, right=tip(OUTSIDE))
    trace.hold(2.1, right=tip(BUTTON_CENTRES["continue"]))  # nothing selected: stays in menu
    out = run(policy, trace)
    assert out[-1][1].mode.mode == TeleopMode.MENU
    policy = fresh("stretch")
    trace = Trace()
    for _ in range(2):  # select, then deselect the base
        trace.hold(0.2, right=tip(OUTSIDE))
        trace.hold(2.1, right=tip(BUTTON_CENTRES["base"]))
    trace.hold(5.0, right=tip(BUTTON_CENTRES["base"]))  # staying does not toggle again
    out = run(policy, trace)
    assert out[-1][1].mode.selected == 0
    commands = run(policy, select(Trace(t0=20.0), "gripper", "arm"))[-1][1]
    assert commands.mode.mode == TeleopMode.ACTIVE
    assert commands.mode.subsystems == Subsystem.GRIPPER | Subsystem.ARM


def active_base_trace() -> Trace:
    trace = select(Trace(), "base")
    trace.move(0.5, right=tip(BUTTON_CENTRES["continue"], OUTSIDE))  # to the centre ...
    trace.hold(0.2, right=tip(OUTSIDE))  # ... and rest there: the base picks up (settled)
    return trace


def test_a_fingertip_passing_through_the_centre_does_not_pick_up():
    """Issue 14: the base took over from a fingertip sweeping through its deadzone, so the
    sweep went on driving. It picks up only a hand at rest inside the deadzone."""
    policy = fresh("stretch")
    trace = select(Trace(), "base")
    trace.move(0.5, right=tip(BUTTON_CENTRES["continue"], OUTSIDE))
    trace.move(0.5, right=tip(OUTSIDE, (0.5, 0.2)))  # straight on, up: would drive forward
    trace.hold(0.5, right=tip((0.5, 0.2)))
    assert all(c.base.v == 0.0 and c.base.omega == 0.0 for _, c in run(policy, trace))


@pytest.mark.parametrize("to", [(0.5, 0.25), (0.5, 0.8), (0.75, 0.5), (0.3, 0.4)])
def test_base_fingertip_offset_with_deadzone(to):
    policy = fresh("stretch")
    cfg = policy.config.base
    trace = active_base_trace()
    trace.move(1.0, right=tip(OUTSIDE, to))
    trace.hold(1.0, right=tip(to))
    out = run(policy, trace)
    commands = out[-1][1]
    v = cfg.gain_v * shrink(0.5 - to[1], cfg.deadzone)
    w = -cfg.gain_omega * shrink(to[0] - 0.5, cfg.deadzone)
    assert commands.base.v == pytest.approx(np.clip(v, -cfg.v_max, cfg.v_max), abs=1e-6)
    assert commands.base.omega == pytest.approx(np.clip(w, -cfg.omega_max, cfg.omega_max), abs=1e-6)
    assert commands.mode.subsystems == Subsystem.BASE
    # continuing left the fingertip on "continue" (bottom right): no drive before the pickup
    n_select = len(select(Trace(), "base").observations())
    assert out[n_select - 1][1].base.v == 0.0 and out[n_select - 1][1].base.omega == 0.0


def test_base_hand_loss_zero_next_frame_and_pickup_again():
    policy = fresh("stretch")
    trace = active_base_trace()
    trace.move(0.5, right=tip(OUTSIDE, (0.5, 0.25)))
    trace.hold(0.5, right=tip((0.5, 0.25)))
    trace.nothing(0.1)
    trace.hold(0.5, right=tip((0.5, 0.25)))  # back, off-centre: stays zero until centred
    out = run(policy, trace)
    k = len(active_base_trace().observations()) + 30
    assert out[k - 1][1].base.v > 0.1
    assert all(c.base.v == 0.0 and c.base.valid for _, c in out[k:])


def pose_level(policy, pose: np.ndarray) -> float:
    aspect = 640 / 480
    s, w = pose[12, :2] * (aspect, 1), pose[16, :2] * (aspect, 1)
    width = np.linalg.norm((pose[11, :2] - pose[12, :2]) * (aspect, 1))
    return 0.5 + (s[1] - w[1]) / (2 * policy.config.lift.full_scale * width)


@pytest.mark.parametrize("raise_to", [30.0, 120.0, 170.0])
def test_lift_follows_wrist_height_in_tenths(raise_to):
    policy = fresh("stretch")
    start = PoseSpec(90.0, 180.0)  # wrist at shoulder height: level 0.5 = the held lift
    trace = select(Trace(), "lift", pose=start)
    trace.move(1.0, right=tip(OUTSIDE), pose=PoseSpec(90.0, 180.0, raise_to=raise_to))
    trace.hold(8.0, right=tip(OUTSIDE), pose=PoseSpec(raise_to, 180.0))
    out = run(policy, trace)
    obs, commands = out[-1]
    raw = min(1.0, max(0.0, pose_level(policy, obs.pose)))
    level = commands.arm.joint_positions[0] / 1.1
    assert commands.arm.joint_mask == 0b001
    assert level == pytest.approx(round(level, 1), abs=1e-9)  # 0.0 .. 1.0 in tenths
    assert abs(level - raw) <= 0.05 + policy.config.lift.hysteresis + 1e-9
    lifts = np.array([c.arm.joint_positions[0] for _, c in out if c.arm.valid])
    assert np.all(np.abs(np.diff(lifts)) <= policy.config.lift.speed / 30 + 1e-9)


@pytest.mark.parametrize("elbow_to", [104.0, 137.0, 175.0])  # levels 0.4, 0.7, 1.0
def test_extension_follows_the_elbow_angle(elbow_to):
    policy = fresh("stretch")
    trace = select(Trace(), "arm", pose=PoseSpec(60.0, 65.0))  # bent: level 0 = retracted
    trace.move(1.0, right=tip(OUTSIDE), pose=PoseSpec(60.0, 65.0, elbow_to=elbow_to))
    trace.hold(7.0, right=tip(OUTSIDE), pose=PoseSpec(60.0, elbow_to))
    commands = run(policy, trace)[-1][1]
    cfg = policy.config.extension
    level = quantize((elbow_to - cfg.angle_min_deg) / (cfg.angle_max_deg - cfg.angle_min_deg),
                     None, 0.1, 0.0)  # fmt: skip
    assert commands.arm.joint_mask == 0b010
    assert commands.arm.joint_positions[1] == pytest.approx(level * 0.52, abs=1e-6)


def test_arm_mode_holds_without_pose_and_needs_pickup():
    policy = fresh("stretch")
    trace = select(Trace(), "arm", pose=PoseSpec(60.0, 170.0))  # straight arm: far from held 0
    trace.hold(2.0, right=tip(OUTSIDE), pose=PoseSpec(60.0, 170.0))
    out = run(policy, trace)
    assert all(not c.arm.valid for _, c in out)  # never picked up: nothing commanded


def pinch_spec(gap: float, at=(0.5, 0.5)) -> HandSpec:
    hand = make_hand("Right", HandSpec(G.OPEN_PALM, at), 0.0, (640, 480))
    lm = hand.landmarks.copy()
    size = np.linalg.norm((lm[9, :2] - lm[0, :2]) * (640 / 480, 1))
    direction = np.array([1.0 / (640 / 480), 0.0])
    lm[4, :2] = lm[8, :2] + direction * gap * size
    return HandSpec(G.NONE, at, landmarks=lm)


def test_gripper_pinch_with_hysteresis():
    policy = fresh("stretch")
    trace = select(Trace(), "gripper")
    trace.nothing(0.1)  # the hand leaves and comes back in the pinch shape
    for gap in (0.8, 0.42, 0.2, 0.42, 0.8):
        trace.hold(0.3, right=pinch_spec(gap))
    out = run(policy, trace)
    n = len(select(Trace(), "gripper").nothing(0.1).observations())
    openings = [c.gripper.opening for _, c in out[n:]]
    assert all(c.gripper.action == GripperAction.POSITION for _, c in out[n:])
    per = 9
    assert openings[per - 1] == 0.9  # wide: open
    assert openings[2 * per - 1] == 0.9  # in the band: still open
    assert openings[3 * per - 1] == 0.0  # pinched: closed
    assert openings[4 * per - 1] == 0.0  # band: still closed
    assert openings[5 * per - 1] == 0.9


def palms(left_at=(0.72, 0.5), right_at=(0.28, 0.5), left=G.OPEN_PALM, right=G.OPEN_PALM, **kw):
    return {"left": HandSpec(left, left_at, **kw), "right": HandSpec(right, right_at)}


def test_two_palms_quit_after_the_hold_time():
    policy = fresh("stretch")
    trace = active_base_trace()
    trace.move(0.5, right=tip(OUTSIDE, (0.5, 0.3)))
    n = len(trace.observations())
    trace.hold(0.7, **palms())
    out = run(policy, trace)
    assert out[n - 1][1].base.v > 0
    t_start = out[n][0].t
    hold_s = policy.config.quit.hold_s
    assert hold_s == pytest.approx(0.2)  # seed 002 quits in 0.29 s (issue 14)
    for obs, commands in out[n:]:
        if obs.t - t_start < hold_s - 1e-6:
            assert commands.mode.mode == TeleopMode.ACTIVE
        else:
            assert commands.mode.mode == TeleopMode.MENU
            assert commands.base.v == 0.0 and commands.base.omega == 0.0 and commands.base.valid
            assert commands.mode.subsystems == 0 and commands.mode.selected == Subsystem.BASE


@pytest.mark.parametrize(
    "case",
    ["single_spread_hand", "half_visible_second", "second_not_open", "too_close", "fist_labelled"],
)
def test_no_quit_on_lookalikes(case):
    policy = fresh("stretch")
    trace = active_base_trace()
    hands = {
        "single_spread_hand": {"right": HandSpec(G.OPEN_PALM, (0.5, 0.5))},
        "half_visible_second": palms(left_at=(0.99, 0.5)),
        "second_not_open": palms(left=G.NONE),
        "too_close": palms(left_at=(0.30, 0.5)),
        "fist_labelled": palms(right=G.CLOSED_FIST),
    }[case]
    trace.hold(2.0, **hands)
    out = run(policy, trace)
    assert out[-1][1].mode.mode == TeleopMode.ACTIVE


def test_quantize_hysteresis():
    assert quantize(0.54, None, 0.1, 0.02) == pytest.approx(0.5)
    assert quantize(0.56, 0.5, 0.1, 0.02) == pytest.approx(0.5)  # inside the hysteresis
    assert quantize(0.58, 0.5, 0.1, 0.02) == pytest.approx(0.6)
    assert quantize(1.7, None, 0.1, 0.02) == 1.0 and quantize(-3, None, 0.1, 0.02) == 0.0


def test_default_layout_is_the_shared_contract():
    policy = fresh("stretch")
    assert policy.menu.buttons == (
        (0.02, 0.02, 0.22, 0.17),
        (0.26, 0.02, 0.46, 0.17),
        (0.50, 0.02, 0.70, 0.17),
        (0.74, 0.02, 0.94, 0.17),
        (0.74, 0.82, 0.98, 0.98),
    )
    assert policy.needs_pose
    # what the preview draws: the same rectangles, named, with the Subsystem each selects
    buttons = policy.menu_buttons
    assert [b.label for b in buttons] == ["base", "lift", "arm", "gripper", "continue"]
    assert [(b.x0, b.y0, b.x1, b.y1) for b in buttons] == list(policy.menu.buttons)
    assert [b.subsystem for b in buttons] == [
        Subsystem.BASE, Subsystem.LIFT, Subsystem.ARM, Subsystem.GRIPPER, 0,
    ]  # fmt: skip
    assert fresh("husky_vx300").menu_buttons == ()  # no menu: nothing drawn


def test_pointer_jump_holds_the_base_output():
    policy = fresh("stretch")
    trace = active_base_trace()
    trace.move(0.5, right=tip(OUTSIDE, (0.5, 0.3)))
    trace.hold(0.3, right=tip((0.5, 0.3)))
    n = len(trace.observations())
    trace.hold(2 / 30, right=tip((0.5, 0.9)))  # glitch: would mean full reverse
    trace.hold(0.2, right=tip((0.5, 0.3)))
    out = run(policy, trace)
    held = out[n - 1][1].base.v
    assert held > 0
    assert out[n][1].base.v == held and out[n + 1][1].base.v == held
    assert min(c.base.v for _, c in out[n:]) >= held - 1e-9

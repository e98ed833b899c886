"""Safety semantics common to every profile: e-stop, stop(), bad input, hold semantics."""

from __future__ import annotations

import numpy as np
import pytest
from gesture_teleop.daemon.perception.types import HandObservation, Observation
from gesture_teleop.protocol.messages import EStopReason, TeleopMode
from gesture_teleop.tools.tracegen import Trace

from tests.unit.policy.policy_helpers import G, fresh, run, spec

PROFILES = ("husky_vx300", "kinova_rh8d", "kinova_softhand", "stretch")


def driving(trace: Trace) -> Trace:
    trace.hold(0.2, left=spec(G.NONE, (0.3, 0.5)), right=spec(G.NONE, (0.65, 0.5)))
    trace.hold(0.2, left=spec(G.CLOSED_FIST, (0.3, 0.5)), right=spec(G.NONE, (0.65, 0.5)))
    trace.move(0.5, left=spec(G.CLOSED_FIST, (0.3, 0.5), (0.3, 0.4)),
               right=spec(G.POINTING_UP, (0.65, 0.5)))  # fmt: skip
    return trace


def test_estop_gesture_latches_until_an_explicit_reset():
    policy = fresh("husky_vx300")
    out = run(policy, driving(Trace()))
    assert out[-1][1].base.v > 0
    held_arm = out[-1][1].arm
    trace = Trace(t0=1.0)
    trace.hold(1.2, left=spec(G.THUMB_UP, (0.3, 0.4)), right=spec(G.THUMB_UP, (0.65, 0.5)))
    trace.hold(0.2, left=spec(G.NONE, (0.3, 0.4)))
    trace.move(1.0, left=spec(G.CLOSED_FIST, (0.3, 0.4), (0.3, 0.2)))  # onset while latched
    out = run(policy, trace)
    engaged = [(o.t, c) for o, c in out if c.estop is not None]
    assert len(engaged) == 1 and engaged[0][1].estop.engaged
    assert engaged[0][1].estop.reason == EStopReason.OPERATOR
    assert engaged[0][0] == pytest.approx(1.0 + 1.0, abs=1 / 30 + 1e-9)  # after the hold time
    for obs, commands in out:
        if obs.t >= engaged[0][0]:
            assert commands.mode.mode == TeleopMode.ESTOP
            assert commands.base.v == 0.0 and commands.base.omega == 0.0 and commands.base.valid
    # before the latch a thumbs-up is the wrist mode, so the arm may move; after it, never
    latched = [c.arm for o, c in out if o.t >= engaged[0][0]]
    assert all(a == latched[0] for a in latched)
    reset = policy.reset_estop(5.0)
    assert reset.estop is not None and reset.estop.engaged is False
    assert reset.mode.mode == TeleopMode.IDLE and reset.arm == latched[0]
    trace = Trace(t0=5.1)
    trace.hold(0.5, left=spec(G.CLOSED_FIST, (0.3, 0.2)))  # still the fist, settled: blocked
    trace.move(0.5, left=spec(G.CLOSED_FIST, (0.3, 0.2), (0.3, 0.1)))
    assert all(c.base.v == 0.0 and not c.mode.subsystems for _, c in run(policy, trace))
    assert held_arm.valid
    trace = Trace(t0=6.2)  # released and formed again: engages, drives
    trace.hold(0.2, left=spec(G.NONE, (0.3, 0.1)))
    trace.hold(0.2, left=spec(G.CLOSED_FIST, (0.3, 0.1)))
    trace.move(0.5, left=spec(G.CLOSED_FIST, (0.3, 0.1), (0.3, 0.02)))
    assert run(policy, trace)[-1][1].base.v > 0.1


@pytest.mark.parametrize("profile", PROFILES)
def test_engage_estop_api_and_stop(profile):
    policy = fresh(profile)
    first = policy.engage_estop(0.0, int(EStopReason.SIGNAL))
    assert first.estop.engaged and first.estop.reason == EStopReason.SIGNAL
    assert first.mode.mode == TeleopMode.ESTOP
    again = policy.engage_estop(0.1, int(EStopReason.SIGNAL))
    assert again.estop is None and again.mode.mode == TeleopMode.ESTOP  # already latched
    trace = Trace(t0=0.2)
    trace.hold(1.0, left=spec(G.OPEN_PALM, (0.3, 0.5)), right=spec(G.OPEN_PALM, (0.7, 0.5)))
    for _, commands in run(policy, trace):
        assert commands.mode.mode == TeleopMode.ESTOP
        assert commands.base is None or commands.base.v == 0.0
    assert policy.stop(1.5).mode.mode == TeleopMode.ESTOP  # stop() does not release it
    released = policy.reset_estop(2.0)
    assert released.mode.mode != TeleopMode.ESTOP
    stopped = policy.stop(2.1)
    assert stopped.base is None or (stopped.base.v == 0.0 and stopped.base.valid)


def test_stop_zeroes_the_base_holds_the_arm_and_the_hand_must_settle_again():
    policy = fresh("husky_vx300")
    out = run(policy, driving(Trace()))
    arm = out[-1][1].arm
    stopped = policy.stop(1.0)
    assert stopped.base.v == 0.0 and stopped.base.valid and stopped.arm == arm
    trace = Trace(t0=1.1)
    trace.move(0.5, left=spec(G.CLOSED_FIST, (0.3, 0.4), (0.3, 0.3)))  # moving: never engages
    assert all(c.base.v == 0.0 and not c.mode.subsystems for _, c in run(policy, trace))
    trace = Trace(t0=1.7)  # at rest: engages there, with a fresh origin
    trace.hold(0.3, left=spec(G.CLOSED_FIST, (0.3, 0.3)))
    out = run(policy, trace)
    assert all(c.base.v == 0.0 for _, c in out) and out[-1][1].mode.subsystems


@pytest.mark.parametrize("profile", PROFILES)
def test_disabled_estop_gesture(profile):
    policy = fresh(profile, **{"safety.estop.gesture": "None"})
    trace = Trace()
    trace.hold(2.0, left=spec(G.THUMB_UP, (0.3, 0.5)), right=spec(G.THUMB_UP, (0.7, 0.5)))
    assert all(c.estop is None and c.mode.mode != TeleopMode.ESTOP for _, c in run(policy, trace))


def test_non_finite_landmarks_count_as_no_hand():
    policy = fresh("husky_vx300")
    out = run(policy, driving(Trace()))
    assert out[-1][1].base.v > 0
    hand = out[-1][0].hands[0]
    bad = HandObservation("Left", np.full((21, 3), np.nan), gesture=G.CLOSED_FIST)
    obs = Observation(t=1.0, stamp_us=0, index=99, image_size=(640, 480), hands=[bad])
    commands = policy.step(obs)
    assert commands.base.v == 0.0 and commands.base.valid
    assert hand.handedness == "Left"
    low = HandObservation("Left", hand.landmarks, gesture=G.CLOSED_FIST, score=0.1)
    obs = Observation(t=1.1, stamp_us=0, index=100, image_size=(640, 480), hands=[low])
    assert policy.step(obs).base.v == 0.0  # below min_hand_score


def test_time_going_backwards_never_licenses_a_jump():
    policy = fresh("kinova_rh8d")
    trace = Trace()
    trace.hold(0.2, right=spec(G.NONE, (0.6, 0.5)))
    trace.hold(0.2, right=spec(G.OPEN_PALM, (0.6, 0.5)))
    out = run(policy, trace)
    ee = out[-1][1].arm.ee_position
    back = Trace(t0=-5.0)
    back.move(0.3, right=spec(G.OPEN_PALM, (0.6, 0.5), (0.7, 0.5)))
    assert all(c.arm.ee_position == ee for _, c in run(policy, back))  # dt = 0: no motion

"""Engagement that cannot surprise (issue 14), through the whole daemon from raw traces:
a hand that enters already showing the gesture, or comes back after a loss, engages only
once it rests, and its origin H0 is where it rests."""

from __future__ import annotations

import pytest
from gesture_teleop.daemon.perception.types import Gesture as G
from gesture_teleop.daemon.policy import load_profile_config
from gesture_teleop.protocol.messages import Subsystem, TeleopMode
from gesture_teleop.tools.tracegen import HandSpec, Trace

from tests.integration.operator.conftest import FACINGS, at

FIST = G.CLOSED_FIST


def engaged(frame) -> bool:
    return bool(frame.mode.subsystems & Subsystem.BASE)


@pytest.mark.parametrize("facing", FACINGS)
def test_a_fist_entering_from_the_edge_gives_zero_until_it_moves(drive, facing):
    """The issue's case: a fist sweeps in from the image edge and rests in the centre. It
    was ACTIVE on its second frame with H0 at the edge, so bringing it to the centre drove
    the robot. Now |v| = |omega| = 0 until the hand moves from where it rests."""
    edge, centre = at(0.97, 0.55, facing), at(0.55, 0.55, facing)
    trace = Trace(fps=30)
    trace.nothing(0.2)
    trace.move(0.6, left=HandSpec(FIST, edge, to=centre))  # 18 frames, 0.7 image widths
    trace.hold(1.0, left=HandSpec(FIST, centre))
    rest = 6 + 18  # the first frame at rest
    trace.move(0.5, left=HandSpec(FIST, centre, to=(centre[0], 0.45)))
    moves = rest + 30
    trace.hold(0.4, left=HandSpec(FIST, (centre[0], 0.45)))
    out = drive(trace, "husky_vx300", facing=facing)
    assert all(f.base.v == 0.0 and f.base.omega == 0.0 for f in out[:moves])
    assert not any(engaged(f) for f in out[:rest])  # never while it was moving in
    first = next(i for i, f in enumerate(out) if engaged(f))
    settle = load_profile_config("husky_vx300").safety.engage.settle_frames
    assert rest + settle - 1 <= first < rest + 15  # once it rested, not much later
    base = load_profile_config("husky_vx300").base
    # H0 is the rest point: moving up 0.10 from it drives at gain_v * (0.10 - deadzone)
    assert out[-1].base.v == pytest.approx(base.gain_v * (0.10 - base.deadzone), rel=0.02)
    assert out[-1].base.omega == 0.0


def test_loss_and_return_never_engages_while_the_hand_moves_in(drive):
    facing = "operator"
    trace = Trace(fps=30)
    trace.hold(0.5, left=HandSpec(FIST, at(0.40, 0.60, facing)))
    trace.move(0.5, left=HandSpec(FIST, at(0.40, 0.60, facing), to=at(0.40, 0.50, facing)))
    driving = 30  # drives forward by the end of the move
    trace.nothing(0.3)  # lost mid-drive
    back = driving + 9
    trace.move(0.7, left=HandSpec(FIST, at(0.10, 0.30, facing), to=at(0.45, 0.50, facing)))
    rest = back + 21
    trace.hold(0.8, left=HandSpec(FIST, at(0.45, 0.50, facing)))
    trace.move(0.4, left=HandSpec(FIST, at(0.45, 0.50, facing), to=at(0.45, 0.40, facing)))
    trace.hold(0.3, left=HandSpec(FIST, at(0.45, 0.40, facing)))
    out = drive(trace, "husky_vx300", facing=facing)
    assert out[driving - 1].base.v > 0.2
    assert out[driving].base.v == 0.0 and out[driving].base.valid  # zero on the loss frame
    assert not any(engaged(f) for f in out[driving:rest])  # not while it came back in
    assert all(f.base.v == 0.0 and f.base.omega == 0.0 for f in out[driving : rest + 24])
    assert any(engaged(f) for f in out[rest : rest + 15])  # engaged once at rest
    assert out[-1].base.v > 0.2  # and drives again from there


def test_a_kinova_palm_moving_in_does_not_take_the_arm(drive):
    facing = "operator"
    trace = Trace(fps=30)
    trace.move(0.8, right=HandSpec(G.OPEN_PALM, at(0.95, 0.30, facing), to=at(0.60, 0.55, facing)))
    rest = 24
    trace.hold(0.6, right=HandSpec(G.OPEN_PALM, at(0.60, 0.55, facing)))
    out = drive(trace, "kinova_softhand", facing=facing)
    home = load_profile_config("kinova_softhand").arm.ee_home
    assert not any(f.arm.valid or f.mode.mode == TeleopMode.ACTIVE for f in out[:rest])
    assert out[-1].mode.mode == TeleopMode.ACTIVE  # it engaged where it rests ...
    assert out[-1].arm.ee_position == pytest.approx(home, abs=2e-3)  # ... and nothing moved

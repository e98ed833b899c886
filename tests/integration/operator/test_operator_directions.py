"""Moving your hand to your own right: what each profile's robot does, through the whole
daemon (classifier, filter, debounce, operator frame, policy, codec), with the camera in
front of the operator (``camera.facing = operator``, the default) and behind them
(``scene``). The traces are raw camera coordinates, as ``record`` writes them; the
expected directions are docs/POLICIES.md's per-profile tables (issue 14)."""

from __future__ import annotations

import pytest
from gesture_teleop.daemon.perception.types import Gesture as G
from gesture_teleop.daemon.policy import load_profile_config
from gesture_teleop.daemon.policy.profiles.husky_vx300 import fk_wrist
from gesture_teleop.tools.tracegen import HandSpec, Trace

from tests.integration.operator.conftest import FACINGS, at, mirror_trace

ASPECT = 640 / 480
Y = 0.55


def drive_right(facing: str, gesture=G.CLOSED_FIST, side="left", x0=0.40, x1=0.55) -> Trace:
    """A hand rests (it settles, the mode engages), then moves to the operator's right."""
    trace = Trace(fps=30)
    trace.nothing(0.2)
    trace.hold(0.5, **{side: HandSpec(gesture, at(x0, Y, facing))})
    trace.move(0.6, **{side: HandSpec(gesture, at(x0, Y, facing), to=at(x1, Y, facing))})
    trace.hold(0.4, **{side: HandSpec(gesture, at(x1, Y, facing))})
    return trace


@pytest.mark.parametrize("facing", FACINGS)
def test_husky_turns_right_when_the_left_fist_moves_to_your_right(drive, facing):
    out = drive(drive_right(facing), "husky_vx300", facing=facing)
    base = load_profile_config("husky_vx300").base
    expected = -base.gain_omega * (0.15 * ASPECT - base.deadzone)
    assert out[-1].base.omega == pytest.approx(expected, rel=0.01)  # clockwise, omega < 0
    assert out[-1].base.v == 0.0
    assert all(f.base.omega == 0.0 for f in out[:20])  # nothing before the move


def test_one_trace_means_the_same_motion_of_the_camera_image_under_either_facing(drive):
    """A raw trace is what the camera saw: image-right is the operator's left with a camera
    in front of them, their right with one behind them. The same file, both settings."""
    trace = drive_right("scene")  # the fist moves image-right
    front = drive(trace, "husky_vx300", facing="operator")
    behind = drive(trace, "husky_vx300", facing="scene")
    assert front[-1].base.omega > 0.5 and behind[-1].base.omega < -0.5
    assert front[-1].base.omega == pytest.approx(-behind[-1].base.omega)


def test_a_mirroring_camera_driver_gives_the_same_commands(drive, tmp_path):
    """``perception.mirror`` (the driver mirrors the image, the tracker swaps the labels) and a
    plain camera in front of the operator are the same operator motion: same commands."""
    trace = drive_right("operator").write_jsonl(tmp_path / "plain.jsonl")
    mirrored = mirror_trace(trace, tmp_path / "mirrored.jsonl")
    plain = drive(trace, "husky_vx300", facing="operator")
    selfie = drive(mirrored, "husky_vx300", facing="operator", mirror=True)
    assert [f.mode.mode for f in plain] == [f.mode.mode for f in selfie]
    for a, b in zip(plain, selfie, strict=True):
        assert (a.base.v, a.base.omega) == pytest.approx((b.base.v, b.base.omega), abs=1e-5)
    assert plain[-1].base.omega < -0.5


@pytest.mark.parametrize("facing", FACINGS)
def test_vx300_waist_turns_right_when_pointing_up_moves_to_your_right(drive, facing):
    trace = drive_right(facing, G.POINTING_UP, "right", 0.50, 0.60)
    out = drive(trace, "husky_vx300", facing=facing)
    arm = load_profile_config("husky_vx300").arm
    waist = out[-1].arm.joint_positions[0]
    assert waist == pytest.approx(arm.waist_gain * 0.10 * ASPECT, rel=0.01)
    assert waist < -0.3  # clockwise from above: the arm turns to its right


@pytest.mark.parametrize("facing", FACINGS)
def test_vx300_reaches_out_when_the_finger_gun_moves_to_your_right(drive, facing):
    trace = drive_right(facing, G.FINGER_GUN, "right", 0.50, 0.58)
    out = drive(trace, "husky_vx300", facing=facing)
    config = load_profile_config("husky_vx300")
    q = out[-1].arm.joint_positions
    reach, height = fk_wrist(config, q[1], q[2])
    home, home_z = fk_wrist(config, 0.0, 0.0)
    assert reach == pytest.approx(home + config.arm.reach_gain * 0.08 * ASPECT, abs=2e-3)
    assert height == pytest.approx(home_z, abs=2e-3)


@pytest.mark.parametrize("facing", FACINGS)
def test_vx300_wrist_rolls_right_when_the_thumb_up_moves_to_your_right(drive, facing):
    trace = drive_right(facing, G.THUMB_UP, "right", 0.50, 0.56)
    q = drive(trace, "husky_vx300", facing=facing)[-1].arm.joint_positions
    arm = load_profile_config("husky_vx300").arm
    assert q[4] == pytest.approx(arm.wrist_roll_gain * 0.06 * ASPECT, rel=0.01) and q[4] > 0
    assert q[0] == 0.0 and q[3] == pytest.approx(0.0, abs=1e-3)


def stretch_drive_right(facing: str) -> Trace:
    """Hover 'base', then 'continue', rest the fingertip at the centre (the base picks up),
    then move it to the operator's right of the centre."""
    trace = Trace(fps=30)

    def tip(x, y, to=None):
        return HandSpec(G.POINTING_UP, at(x, y, facing), None if to is None else at(*to, facing),
                        anchor=8)  # fmt: skip

    for button in ((0.12, 0.095), (0.86, 0.90)):  # base, continue (as the operator sees them)
        trace.hold(0.2, right=tip(0.5, 0.5))
        trace.hold(2.1, right=tip(*button))
    trace.move(0.5, right=tip(0.86, 0.90, (0.5, 0.5)))
    trace.hold(0.3, right=tip(0.5, 0.5))
    trace.move(0.6, right=tip(0.5, 0.5, (0.7, 0.5)))
    trace.hold(0.8, right=tip(0.7, 0.5))
    return trace


@pytest.mark.parametrize("facing", FACINGS)
def test_stretch_menu_is_where_you_see_it_and_turns_right_for_your_right(drive, facing):
    out = drive(stretch_drive_right(facing), "stretch", facing=facing)
    hovered = [f.mode.hover_button for f in out]
    assert 0 in hovered and 4 in hovered  # 'base' and 'continue', where the operator sees them
    base = load_profile_config("stretch").base
    assert out[-1].mode.mode.name == "ACTIVE"
    assert out[-1].base.omega == pytest.approx(-base.gain_omega * (0.2 - base.deadzone), rel=0.01)
    assert out[-1].base.v == 0.0


@pytest.mark.parametrize("profile", ["kinova_rh8d", "kinova_softhand"])
@pytest.mark.parametrize("facing", FACINGS)
def test_kinova_ee_goes_right_and_up_with_your_hand(drive, profile, facing):
    arm = load_profile_config(profile).arm
    trace = drive_right(facing, G.OPEN_PALM, "right", 0.55, 0.65)
    trace.move(0.5, right=HandSpec(G.OPEN_PALM, at(0.65, Y, facing), to=at(0.65, Y - 0.1, facing)))
    trace.hold(0.5, right=HandSpec(G.OPEN_PALM, at(0.65, Y - 0.1, facing)))
    out = drive(trace, profile, facing=facing)
    x, y, z = out[-1].arm.ee_position
    assert y == pytest.approx(arm.ee_home[1] - arm.gain[1] * 0.10 * ASPECT, abs=2e-3)  # its right
    assert z == pytest.approx(arm.ee_home[2] + arm.gain[2] * 0.10, abs=2e-3)  # up
    assert x == pytest.approx(arm.ee_home[0], abs=1e-9)
    assert out[-1].mode.mode.name == "ACTIVE"


@pytest.mark.parametrize("facing", FACINGS)
def test_kinova_second_hand_up_reaches_forward(drive, facing):
    arm = load_profile_config("kinova_softhand").arm
    trace = Trace(fps=30)
    trace.nothing(0.2)
    trace.hold(0.5, left=HandSpec(G.OPEN_PALM, at(0.30, Y, facing)))
    trace.move(0.5, left=HandSpec(G.OPEN_PALM, at(0.30, Y, facing), to=at(0.30, Y - 0.1, facing)))
    trace.hold(0.5, left=HandSpec(G.OPEN_PALM, at(0.30, Y - 0.1, facing)))
    x, y, z = drive(trace, "kinova_softhand", facing=facing)[-1].arm.ee_position
    assert x == pytest.approx(arm.ee_home[0] + arm.gain[0] * 0.10, abs=2e-3)
    assert (y, z) == pytest.approx((arm.ee_home[1], arm.ee_home[2]))


def test_the_paper_preset_keeps_the_seeds_image_axes(drive):
    """``--preset paper``: the equations on image x of an unmirrored camera facing the
    operator, as before issue 14. Image-right (the operator's left): the Husky turns right
    (omega < 0), the waist turns right, the Kinova EE goes up (+z)."""
    image_right = drive_right("scene")  # raw image-right motion; the camera faces the operator
    husky = drive(image_right, "husky_vx300", facing="operator", preset="paper")
    assert husky[-1].base.omega < -0.5
    pointing = drive_right("scene", G.POINTING_UP, "right", 0.50, 0.60)
    waist = drive(pointing, "husky_vx300", facing="operator", preset="paper")
    assert waist[-1].arm.joint_positions[0] < -0.3
    palm = drive_right("scene", G.OPEN_PALM, "right", 0.55, 0.65)
    x, y, z = drive(palm, "kinova_rh8d", facing="operator", preset="paper")[-1].arm.ee_position
    arm = load_profile_config("kinova_rh8d").arm
    assert z == pytest.approx(arm.ee_home[2] + arm.gain[2] * 0.10 * ASPECT, abs=2e-3)
    assert y == pytest.approx(arm.ee_home[1]) and x == pytest.approx(arm.ee_home[0])

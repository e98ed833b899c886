"""Direct gesture switches, counted in frames through the whole daemon (issue 14).

Each trace changes a tracked, resting hand's shape between two frames (``k`` is the first
frame of the new shape). With the default debounce (enter 2, exit 3) and 30 fps:

* onset of a tracked hand -> first command: frame k + 1 (33 ms);
* palm -> fist -> gripper CLOSE: frame k + 1 (was k + 3 through None, plus a frame lost
  to the One Euro filter blending the two shapes);
* the old mode stops following the hand on frame k itself;
* two open palms -> back at the menu: k + hold_s * fps = k + 6 (0.2 s) for two hands that
  come up open; k + 7 when the pointing hand opens (the One Euro filter's first frame of a
  shape change is a blend, which the spread check rightly refuses); was k + 16 (0.53 s).
Wall-clock times with real MediaPipe on real images: bench/e2e.py (switch_and_quit_times).
"""

from __future__ import annotations

import pytest
from gesture_teleop.daemon.perception.types import Gesture as G
from gesture_teleop.daemon.policy import load_profile_config
from gesture_teleop.protocol.messages import GripperAction, Subsystem, TeleopMode
from gesture_teleop.tools.tracegen import HandSpec, Trace

from tests.integration.operator.conftest import at

FACING = "operator"
RIGHT = at(0.62, 0.60, FACING)


def first(out, predicate, after: int = 0) -> int:
    return next(i for i in range(after, len(out)) if predicate(out[i]))


def test_palm_to_fist_closes_the_gripper_on_the_next_frame(drive):
    trace = Trace(fps=30)
    trace.hold(0.6, right=HandSpec(G.OPEN_PALM, RIGHT))
    k = 18
    trace.hold(0.6, right=HandSpec(G.CLOSED_FIST, RIGHT))
    out = drive(trace, "husky_vx300", facing=FACING)
    opened = first(out, lambda f: f.gripper.valid and f.gripper.action == GripperAction.OPEN)
    assert opened <= 5  # the palm, once settled
    closed = first(out, lambda f: f.gripper.action == GripperAction.CLOSE)
    assert closed == k + 1  # one debounce frame: 33 ms at 30 fps


def test_a_resting_hand_engages_one_frame_after_its_gesture_onset(drive):
    left = at(0.40, 0.55, FACING)
    trace = Trace(fps=30)
    trace.hold(0.6, left=HandSpec(G.NONE, left))  # tracked, relaxed, still
    k = 18
    trace.hold(0.3, left=HandSpec(G.CLOSED_FIST, left))
    trace.move(0.4, left=HandSpec(G.CLOSED_FIST, left, to=(left[0], 0.45)))
    out = drive(trace, "husky_vx300", facing=FACING)
    assert not any(f.mode.subsystems for f in out[:k])
    assert first(out, lambda f: f.mode.subsystems & Subsystem.BASE) == k + 1
    assert out[-1].base.v > 0.2


def test_the_old_mode_stops_following_on_the_first_frame_of_a_switch(drive):
    """PointingUp (waist) -> ThumbUp (wrist) while the hand keeps moving right: the waist
    stops on the frame the shape changes (it followed for up to 2 more frames, 0.057 rad in
    the issue); the wrist mode takes over on the next frame but follows only from where the
    hand comes to rest, so the rest of the move moves nothing."""
    a, m, b = at(0.50, 0.55, FACING), at(0.60, 0.55, FACING), at(0.70, 0.55, FACING)
    trace = Trace(fps=30)
    trace.hold(0.4, right=HandSpec(G.POINTING_UP, a, anchor=0))
    trace.move(0.5, right=HandSpec(G.POINTING_UP, a, to=m, anchor=0))  # moving right ...
    k = 12 + 15  # ... the shape changes, and the hand keeps moving at the same speed
    trace.move(0.5, right=HandSpec(G.THUMB_UP, m, to=b, anchor=0))
    trace.hold(0.5, right=HandSpec(G.THUMB_UP, b, anchor=0))
    out = drive(trace, "husky_vx300", facing=FACING)
    waist = [f.arm.joint_positions[0] for f in out]
    assert waist[k - 1] < waist[k - 2] < 0  # following the move right up to the change
    assert all(w == waist[k - 1] for w in waist[k:])  # not one frame more
    assert out[k].mode.subsystems & Subsystem.LIFT  # still the old mode (held), not following
    assert first(out, lambda f: f.mode.subsystems & Subsystem.WRIST, k) == k + 1
    assert all(f.mode.subsystems & Subsystem.WRIST for f in out[k + 1 :])
    # engaged at rest: the wrist moves by no more than the filter's last creep (3 rad per
    # height unit x ~0.003), never by the 0.09 height units the hand travelled before
    assert all(f.arm.joint_positions[3:5] == pytest.approx((0.0, 0.0), abs=0.02) for f in out)


def test_a_switch_at_rest_engages_the_new_mode_on_the_next_frame(drive):
    right = at(0.55, 0.55, FACING)
    trace = Trace(fps=30)
    trace.hold(0.6, right=HandSpec(G.POINTING_UP, right, anchor=0))
    k = 18
    trace.hold(0.4, right=HandSpec(G.FINGER_GUN, right, anchor=0))
    out = drive(trace, "husky_vx300", facing=FACING)
    assert out[k - 1].mode.subsystems & Subsystem.LIFT
    assert first(out, lambda f: f.mode.subsystems & Subsystem.ARM, k) == k + 1


def test_opening_the_driving_fist_stops_the_base_next_frame_and_never_follows(drive):
    left = at(0.40, 0.60, FACING)
    trace = Trace(fps=30)
    trace.hold(0.4, left=HandSpec(G.CLOSED_FIST, left))
    trace.move(0.5, left=HandSpec(G.CLOSED_FIST, left, to=(left[0], 0.50)))
    k = 12 + 15
    trace.move(0.3, left=HandSpec(G.OPEN_PALM, (left[0], 0.50), to=(left[0], 0.40)))
    out = drive(trace, "husky_vx300", facing=FACING)
    assert out[k - 1].base.v > 0.2
    assert out[k].base.v == out[k - 1].base.v  # the change: held, not following the hand up
    assert all(f.base.v == 0.0 and f.base.omega == 0.0 for f in out[k + 1 :])


@pytest.mark.parametrize("pointer_opens", [False, True])
def test_two_palms_quit_in_six_or_seven_frames(drive, pointer_opens):
    """Stretch, base active and driving; two open palms come up (after 0.3 s without hands,
    or the pointing hand opens and the other hand comes up open beside it): MENU after
    quit.hold_s from the first frame of both palms."""
    trace = Trace(fps=30)

    def tip(x, y, to=None):
        return HandSpec(G.POINTING_UP, at(x, y, FACING), None if to is None else at(*to, FACING),
                        anchor=8)  # fmt: skip

    for button in ((0.12, 0.095), (0.86, 0.90)):
        trace.hold(0.2, right=tip(0.5, 0.5))
        trace.hold(2.1, right=tip(*button))
    trace.move(0.5, right=tip(0.86, 0.90, (0.5, 0.5)))
    trace.hold(0.3, right=tip(0.5, 0.5))
    trace.move(0.5, right=tip(0.5, 0.5, (0.5, 0.3)))
    if not pointer_opens:
        trace.nothing(0.3)
    k = len(trace.observations())
    trace.hold(1.0, right=HandSpec(G.OPEN_PALM, at(0.62, 0.45, FACING)),
               left=HandSpec(G.OPEN_PALM, at(0.30, 0.45, FACING)))  # fmt: skip
    out = drive(trace, "stretch", facing=FACING)
    assert out[k - 1].mode.mode == TeleopMode.ACTIVE
    hold = load_profile_config("stretch").quit.hold_s
    menu = first(out, lambda f: f.mode.mode == TeleopMode.MENU, k)
    assert menu == k + round(hold * 30) + int(pointer_opens)  # 0.2 s (0.23 s) at 30 fps
    assert all(f.base.v == 0.0 and f.base.omega == 0.0 for f in out[menu:])

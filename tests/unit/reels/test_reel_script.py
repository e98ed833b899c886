"""Reel scripts: the committed ones parse, bad ones fail with a clear message, and keyframes
interpolate as documented."""

from __future__ import annotations

import copy

import pytest
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.tools.reels.script import (
    ReelScriptError,
    load_script,
    parse_script,
    script_names,
)

MINIMAL = {
    "name": "tiny",
    "duration": 2.0,
    "tracks": [
        {
            "name": "fist",
            "source": "images/x.jpg",
            "source_hand": "Left",
            "gesture": "ClosedFist",
            "keys": [
                {"t": 0.5, "x": 0.4, "y": 0.7},
                {"t": 1.0},
                {"t": 1.5, "y": 0.5, "ease": "linear"},
            ],
        }
    ],
}


def _with(**changes) -> dict:
    data = copy.deepcopy(MINIMAL)
    track = data["tracks"][0]
    for key, value in changes.items():
        if key.startswith("track_"):
            track[key.removeprefix("track_")] = value
        else:
            data[key] = value
    return data


def test_committed_scripts_parse_with_the_lead_timings():
    assert {"husky_drive", "stretch_menu"} <= set(script_names())
    husky = load_script("husky_drive")
    assert husky.size == (640, 480) and husky.fps == 30 and husky.camera_mirrored is False
    fist = next(t for t in husky.tracks if t.name == "left_fist")
    assert fist.operator_hand == "Left" and fist.gesture is Gesture.CLOSED_FIST
    still, moved = fist.pose_at(fist.keys[1].t - 0.01), fist.pose_at(fist.keys[2].t)
    assert fist.keys[1].t - fist.keys[0].t == pytest.approx(0.6)  # it rests: engages, H0
    assert still.y - moved.y == pytest.approx(0.15)  # moves up by 0.15 of the height
    stretch = load_script("stretch_menu")
    point = next(t for t in stretch.tracks if t.gesture is Gesture.POINTING_UP)
    assert point.anchor == 8 and point.operator_hand == "Right"
    base, cont = point.pose_at(1.0), point.pose_at(5.0)
    # camera coordinates; the menu is laid out in the daemon's mirror view (x -> 1 - x)
    assert 0.02 < 1 - base.x < 0.22 and 0.02 < base.y < 0.17
    assert 0.74 < 1 - cont.x < 0.98 and 0.82 < cont.y < 0.98
    palms = [t for t in stretch.tracks if t.gesture is Gesture.OPEN_PALM]
    assert sorted(t.operator_hand for t in palms) == ["Left", "Right"]


def test_keys_inherit_and_interpolate():
    script = parse_script(MINIMAL)
    track = script.tracks[0]
    assert script.n_frames == 60
    assert [k.x for k in track.keys] == [0.4, 0.4, 0.4]  # x inherited from the first key
    assert not track.visible(0.49) and track.visible(0.5) and not track.visible(1.5)
    assert track.pose_at(0.75).y == 0.7 and not track.moving(0.75)  # hold
    assert track.moving(1.2)
    assert track.pose_at(1.25).y == pytest.approx(0.6)  # linear midpoint
    assert track.operator_hand == "Left"


def test_smoothstep_is_default_ease():
    data = _with(track_keys=[{"t": 0.0, "x": 0.0, "y": 0.0}, {"t": 1.0, "x": 1.0}])
    track = parse_script(data).tracks[0]
    assert track.pose_at(0.25).x == pytest.approx(0.25 * 0.25 * (3 - 0.5))
    assert track.pose_at(0.5).x == pytest.approx(0.5)


def test_flip_swaps_the_operator_hand():
    track = parse_script(_with(track_flip=True)).tracks[0]
    assert track.operator_hand == "Right"


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (_with(colour=[1, 2, 3]), "unknown field"),
        (_with(track_gesture="Wave"), "gesture must be one of"),
        (_with(track_source_hand="left"), "source_hand must be one of"),
        (_with(track_anchor="nose"), "anchor must be a landmark name"),
        (_with(track_keys=[{"t": 0.0, "x": 0.1, "y": 0.1}]), "at least two keys"),
        (_with(track_keys=[{"t": 0.0, "y": 0.1}, {"t": 1.0}]), "missing 'x'"),
        (_with(track_keys=[{"t": 1.0, "x": 0, "y": 0}, {"t": 0.5}]), "key times must increase"),
        (_with(duration=1.0), "after the reel's duration"),
        (_with(size=[640]), "size must be"),
        (_with(track_keys=[{"t": 0, "x": 0, "y": 0, "height": 0}, {"t": 1}]), "height"),
        (_with(camera_mirrored="no"), "wrong type"),
    ],
)
def test_bad_scripts_are_rejected_with_the_reason(data, message):
    with pytest.raises(ReelScriptError, match=message):
        parse_script(data)


def test_unknown_reel_name_lists_the_known_ones():
    with pytest.raises(ReelScriptError, match="husky_drive"):
        load_script("no_such_reel")

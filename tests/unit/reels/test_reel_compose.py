"""The paste transform: the ground truth lands exactly where the pasted pixels land, under
scaling, rotation, flipping and a mirrored camera. Synthetic cut-outs, no real data."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from gesture_teleop.tools.reels.builder import _segments, render_frame
from gesture_teleop.tools.reels.cutout import CutoutStyle, cut_out_hand
from gesture_teleop.tools.reels.script import parse_script
from gesture_teleop.tools.reels.sources import ReelDataError, SourceHand, load_source_image
from gesture_teleop.tools.reels.truth import read_truth, write_truth

PHOTO_SIZE = (240, 240)
# A rough upright right hand in a 240x240 "photo" (pixels): wrist, thumb, four fingers.
HAND_PX = np.array(
    [
        [120, 200],
        [100, 185], [88, 165], [80, 148], [72, 132],
        [105, 140], [102, 110], [100, 92], [98, 76],
        [120, 138], [120, 105], [120, 86], [120, 70],
        [134, 140], [136, 110], [137, 94], [138, 80],
        [146, 146], [150, 124], [152, 110], [154, 98],
    ],
    dtype=np.float64,
)  # fmt: skip
MARKERS = {0: (255, 0, 0), 8: (0, 0, 255), 20: (0, 255, 0)}  # BGR: wrist blue, tip red...


def _photo_and_landmarks():
    photo = np.full((PHOTO_SIZE[1], PHOTO_SIZE[0], 3), 128, np.uint8)
    for index, colour in MARKERS.items():
        cv2.circle(photo, tuple(int(v) for v in HAND_PX[index]), 4, colour, -1)
    landmarks = np.column_stack([HAND_PX / PHOTO_SIZE, np.linspace(0, -0.05, 21)])
    return photo, landmarks


def _script(camera_mirrored: bool, rotate: float, flip: bool, height: float):
    return parse_script(
        {
            "name": "synthetic",
            "duration": 1.0,
            "camera_mirrored": camera_mirrored,
            "background": {"kind": "color", "color": [0, 0, 0]},
            "tracks": [
                {
                    "name": "hand",
                    "source": "synthetic.png",
                    "source_hand": "Right",
                    "gesture": "OpenPalm",
                    "anchor": "index_tip",
                    "flip": flip,
                    "keys": [
                        {"t": 0.0, "x": 0.45, "y": 0.3, "height": height, "rotate": rotate},
                        {"t": 0.5},
                        {"t": 1.0, "x": 0.6, "y": 0.4},
                    ],
                }
            ],
        }
    )


def _centroid(frame: np.ndarray, colour) -> np.ndarray:
    distance = np.abs(frame.astype(int) - np.array(colour)).sum(axis=2)
    ys, xs = np.nonzero(distance < 120)
    assert len(xs) > 5, f"marker {colour} not found"
    return np.array([xs.mean() + 0.5, ys.mean() + 0.5])  # pixel centres


@pytest.mark.parametrize(
    ("camera_mirrored", "rotate", "flip", "height"),
    [(False, 0.0, False, 0.4), (False, 35.0, False, 0.3), (True, -50.0, True, 0.5)],
)
def test_truth_follows_the_pasted_pixels(camera_mirrored, rotate, flip, height):
    photo, landmarks = _photo_and_landmarks()
    cutout = cut_out_hand(photo, landmarks, CutoutStyle(segment=False))
    script = _script(camera_mirrored, rotate, flip, height)
    background = np.zeros((480, 640, 3), np.uint8)
    for index in (0, 20):
        frame, hands = render_frame(script, index, background, {"hand": cutout})
        (hand,) = hands
        for marker, colour in MARKERS.items():
            found = _centroid(frame, colour) / (640, 480)
            assert np.hypot(*(found - hand.landmarks[marker, :2])) < 1.5 / 480
        box_height = np.ptp(hand.landmarks[:, 1]) if rotate == 0 else None
        if box_height is not None:
            assert box_height == pytest.approx(height, rel=1e-6)
    first_frame_tip = render_frame(script, 0, background, {"hand": cutout})[1][0].index_tip
    expected_x = 1.0 - 0.45 - 1 / 640 if camera_mirrored else 0.45
    assert first_frame_tip == pytest.approx([expected_x, 0.3], abs=1e-9)


def test_operator_hand_and_mediapipe_label_under_flip_and_mirror():
    photo, landmarks = _photo_and_landmarks()
    cutout = cut_out_hand(photo, landmarks, CutoutStyle(segment=False))
    background = np.zeros((480, 640, 3), np.uint8)
    cases = {(False, False): ("Right", "Right"), (False, True): ("Left", "Left"),
             (True, False): ("Right", "Left"), (True, True): ("Left", "Right")}  # fmt: skip
    for (mirrored, flip), (operator, label) in cases.items():
        script = _script(mirrored, 0.0, flip, 0.4)
        (hand,) = render_frame(script, 3, background, {"hand": cutout})[1]
        assert (hand.operator_hand, hand.mediapipe_label) == (operator, label)


def test_z_scales_with_the_paste_scale():
    photo, landmarks = _photo_and_landmarks()
    cutout = cut_out_hand(photo, landmarks, CutoutStyle(segment=False))
    background = np.zeros((480, 640, 3), np.uint8)
    small = render_frame(_script(False, 0, False, 0.2), 0, background, {"hand": cutout})[1][0]
    large = render_frame(_script(False, 0, False, 0.4), 0, background, {"hand": cutout})[1][0]
    assert large.landmarks[:, 2] == pytest.approx(2 * small.landmarks[:, 2])


def test_grabcut_mask_keeps_the_hand_and_drops_the_wall():
    # A skin-coloured hand blob on a blue wall: the segmented mask covers the blob only.
    photo, landmarks = _photo_and_landmarks()
    photo[:] = (200, 90, 40)
    hull = cv2.convexHull(HAND_PX.astype(np.int32))
    cv2.fillConvexPoly(photo, hull, (120, 150, 210))
    cv2.line(photo, (120, 200), (120, 239), (120, 150, 210), 30)  # forearm
    cutout = cut_out_hand(photo, landmarks)
    skin = np.abs(cutout.premultiplied / np.maximum(cutout.alpha[:, :, None], 1e-3)
                  - (120, 150, 210)).sum(axis=2) < 60  # fmt: skip
    solid = cutout.alpha > 0.9  # (the feathered rim is a few pixels of each)
    assert (solid & ~skin).sum() < 0.03 * solid.sum()  # hardly any wall inside the mask
    assert (solid & skin).sum() > 0.95 * cv2.contourArea(hull)  # the whole hand is kept
    plain = cut_out_hand(photo, landmarks, CutoutStyle(segment=False))
    assert ((plain.alpha > 0.9) & ~skin).sum() > 20 * (solid & ~skin).sum()


def test_segments_and_truth_round_trip(tmp_path):
    from gesture_teleop.tools.reels.truth import FrameTruth, ReelTruth

    photo, landmarks = _photo_and_landmarks()
    cutout = cut_out_hand(photo, landmarks, CutoutStyle(segment=False))
    script = _script(False, 0.0, False, 0.4)
    background = np.zeros((480, 640, 3), np.uint8)
    frames = tuple(
        FrameTruth(i, i / 30, render_frame(script, i, background, {"hand": cutout})[1])
        for i in range(script.n_frames)
    )
    segments = tuple(_segments(script))
    assert [(s.kind, s.first_frame, s.last_frame) for s in segments] == [
        ("hold", 0, 14),
        ("move", 15, 29),
    ]
    truth = ReelTruth("synthetic", 30, (640, 480), False, False, ({"name": "hand"},),
                      segments, frames, {"note": "x"})  # fmt: skip
    path = tmp_path / "t.truth.json"
    write_truth(truth, path)
    back = read_truth(path)
    assert back.n_frames == 30 and back.hold_frames() == list(range(15))
    assert back.header == {"note": "x"}
    assert np.abs(back.frames[7].hands[0].landmarks - frames[7].hands[0].landmarks).max() < 1e-5
    assert back.frames[7].hand("Right").gesture == "OpenPalm"


def test_changed_source_photo_is_refused(tmp_path):
    (tmp_path / "photo.jpg").write_bytes(b"not the annotated photo")
    hand = SourceHand("photo.jpg", "0" * 64, (800, 600), "Left", 0.9, np.zeros((21, 3)))
    with pytest.raises(ReelDataError, match="changed since it was annotated"):
        load_source_image(tmp_path, hand)
    with pytest.raises(ReelDataError, match="source photo missing"):
        load_source_image(tmp_path / "nowhere", hand)

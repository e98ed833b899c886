"""ParallelHandTracker against MediaPipe's own two-hand landmarker, on real video."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from gesture_teleop.daemon.perception.hands import HandTracker
from gesture_teleop.daemon.perception.parallel_hands import (
    Box,
    ParallelHandTracker,
    ParallelTrackingConfig,
    SerialHandTracker,
    square_around,
)
from gesture_teleop.daemon.perception.types import HandTracker as TrackerProtocol

FINGER_VIDEO = "videos/dex_retargeting/human_hand_video.mp4"
ANDROID_VIDEO = "videos/mediapipe_samples/hand_landmarker_android_test_video.mp4"


def _frames(path: Path, n: int) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(path))
    frames = []
    while len(frames) < n:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(image)
    capture.release()
    assert len(frames) == n, f"{path}: only {len(frames)} frames"
    return frames


def _two_hand(frame: np.ndarray) -> np.ndarray:
    """640x480: the centre half of a finger-video frame beside its mirror (bench/e2e.py)."""
    image = cv2.resize(frame, (640, 480), interpolation=cv2.INTER_AREA)
    crop = image[:, 160:480]
    return np.ascontiguousarray(np.hstack([crop, cv2.flip(crop, 1)]))


def _run(tracker, frames: list[np.ndarray], fps: float = 30.0) -> list[list]:
    return [tracker.detect(image, int(i * 1000 / fps)) for i, image in enumerate(frames)]


def _compare(single: list[list], parallel: list[list], width: int, height: int):
    """(frames whose hand count or labels differ, per-hand median landmark offsets px)."""
    differ, offsets = 0, []
    for a, b in zip(single, parallel, strict=True):
        if [h.handedness for h in a] != [h.handedness for h in b]:
            differ += 1
            continue
        for x, y in zip(a, b, strict=True):
            d = (x.landmarks[:, :2] - y.landmarks[:, :2]) * (width, height)
            offsets.append(float(np.median(np.linalg.norm(d, axis=1))))
    return differ, np.array(offsets)


def test_two_hands_match_mediapipes_own_tracker(model_paths, shared_data: Path) -> None:
    frames = [_two_hand(f) for f in _frames(shared_data / FINGER_VIDEO, 60)]
    with HandTracker(model_paths.hand) as tracker:
        assert isinstance(tracker, TrackerProtocol)  # drop-in: one Protocol for both
        single = _run(tracker, frames)
    with ParallelHandTracker(model_paths.hand) as tracker:
        assert isinstance(tracker, TrackerProtocol)
        parallel = _run(tracker, frames)
        search_runs = tracker.search_runs
    assert all(len(hands) == 2 for hands in single)
    # hands that appear together are acquired one per frame: one on frame 0, both on 1
    assert len(parallel[0]) == 1 and all(len(hands) == 2 for hands in parallel[1:])
    differ, offsets = _compare(single[1:], parallel[1:], 640, 480)
    assert differ == 0
    assert np.median(offsets) < 1.0 and np.percentile(offsets, 95) < 3.0, offsets
    # then only the two tracking slots run: no more palm detection
    assert search_runs == 2
    assert {h.handedness for h in parallel[-1]} == {"Left", "Right"}
    # whole-frame coordinates: the left image half holds one hand, the right half the other
    xs = sorted(float(h.landmarks[:, 0].mean()) for h in parallel[-1])
    assert xs[0] < 0.5 < xs[1]


def test_a_small_moving_hand_is_kept_on_every_frame(model_paths, shared_data: Path) -> None:
    """The Android sample starts with a 51x76 px hand that then reaches for the camera."""
    frames = _frames(shared_data / ANDROID_VIDEO, 40)
    height, width = frames[0].shape[:2]
    with HandTracker(model_paths.hand) as tracker:
        single = _run(tracker, frames, fps=25.0)
    with ParallelHandTracker(model_paths.hand) as tracker:
        parallel = _run(tracker, frames, fps=25.0)
    assert sum(len(h) == 1 for h in single) == len(frames)
    differ, offsets = _compare(single, parallel, width, height)
    assert differ == 0
    assert np.median(offsets) < 1.0


@pytest.mark.parametrize("tracker_class", [ParallelHandTracker, SerialHandTracker])
def test_a_hand_that_leaves_is_dropped_and_found_again(
    model_paths, shared_data: Path, tracker_class
) -> None:
    frames = [_two_hand(f) for f in _frames(shared_data / FINGER_VIDEO, 30)]
    blank = np.zeros_like(frames[0])
    sequence = frames[:10] + [blank] * 5 + frames[10:]
    with tracker_class(model_paths.hand) as tracker:
        result = _run(tracker, sequence)
        slots_in_use = sum(slot.tracking for slot in tracker._slots)
        if tracker_class is SerialHandTracker:
            # both hands found (frames 0, 1), the pair probed (2) and alone from frame 3
            # until both left; again from the frame after both were found again
            assert tracker.handovers == 1 and tracker._pair_on
            assert tracker.pair_frames == (10 - 3 + 1) + (len(sequence) - 18)
            slots_in_use = 2
    assert len(result[0]) == 1 and all(len(h) == 2 for h in result[1:10])
    assert all(len(h) == 0 for h in result[10:15])
    # found again one hand per frame: one on the first frame back, both from the second
    assert len(result[15]) == 1 and all(len(h) == 2 for h in result[16:])
    assert slots_in_use == 2


def test_hands_read_from_the_c_result_are_mediapipes_own(model_paths, shared_data) -> None:
    """The trackers' array read of MediaPipe's C result (hands._ArrayCall) gives exactly
    what its public detect_for_video gives: every landmark, label and score; and their
    images (hands.mp_image) are the public constructor's."""
    import mediapipe as mp
    from gesture_teleop.daemon.perception import hands as hands_module
    from gesture_teleop.daemon.perception.hands import LandmarkerHands, LandmarkerSettings
    from gesture_teleop.daemon.perception.parallel_hands import mp_image, to_rgb

    frames = [_two_hand(f) for f in _frames(shared_data / FINGER_VIDEO, 8)]
    settings = LandmarkerSettings(model_paths.hand)
    public, arrays = settings.create("video", 2), settings.create("video", 2)
    try:
        assert arrays._arrays is not None  # this mediapipe has what the array read needs
        hands = 0
        for i, frame in enumerate(frames):
            rgb = to_rgb(frame)
            image, reference = mp_image(rgb), mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb)
            assert hands_module._image_maker is not None  # (the fast constructor)
            assert (image.width, image.height, image.channels) == (640, 480, 3)
            np.testing.assert_array_equal(image.numpy_view(), reference.numpy_view())
            a = LandmarkerHands.of(public.detect_for_video(reference, i * 33))
            b = arrays.hands_for_video(image, i * 33)
            assert (a.labels, a.scores) == (b.labels, b.scores)
            for x, y in zip(a.landmarks + a.world, b.landmarks + b.world, strict=True):
                assert y.dtype == np.float32 and y.shape == (21, 3)
                np.testing.assert_array_equal(x, y)
            hands += len(b.landmarks)
        assert hands >= 2 * len(frames) - 2  # (past the first, noisy frames: the array read)
    finally:
        public.close()
        arrays.close()


def test_mirror_swaps_the_labels(model_paths, shared_data: Path) -> None:
    frames = _frames(shared_data / FINGER_VIDEO, 10)
    labels = {}
    for mirror in (False, True):
        with ParallelHandTracker(model_paths.hand, mirror=mirror) as tracker:
            labels[mirror] = [h.handedness for hands in _run(tracker, frames) for h in hands]
    swap = {"Left": "Right", "Right": "Left"}
    assert len(labels[False]) == 10
    assert labels[True] == [swap[x] for x in labels[False]]


def test_closed_tracker_refuses_frames(model_paths) -> None:
    tracker = ParallelHandTracker(model_paths.hand)
    tracker.close()
    tracker.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        tracker.detect(np.zeros((480, 640, 3), np.uint8))


def test_bad_arguments_are_refused(model_paths, tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        ParallelHandTracker(tmp_path / "missing.task")
    with pytest.raises(ValueError, match="min_tracking_confidence"):
        ParallelHandTracker(model_paths.hand, min_tracking_confidence=1.5)
    with ParallelHandTracker(model_paths.hand) as tracker, pytest.raises(ValueError, match="HxWx3"):
        tracker.detect(np.zeros((480, 640), np.uint8))


# -- geometry and config (no MediaPipe) -------------------------------------------------


def test_square_around_stays_inside_the_image() -> None:
    box = square_around(np.array([10.0, 470.0]), 200, 640, 480)
    assert (box.x0, box.y0, box.x1, box.y1) == (0, 280, 200, 480)
    whole = square_around(np.array([320.0, 240.0]), 900, 640, 480)
    assert whole.side == 480 and whole.y0 == 0 and whole.y1 == 480


def test_box_overlap() -> None:
    a = Box(0, 0, 100, 100)
    assert a.iou(a) == 1.0
    assert a.iou(Box(200, 200, 300, 300)) == 0.0
    assert a.iou(Box(50, 0, 150, 100)) == pytest.approx(1 / 3, abs=0.01)


@pytest.mark.parametrize(
    "bad",
    [{"duplicate_iou": 1.0}, {"duplicate_iou": 0.0}, {"mask_scale": 0.5}],
)
def test_config_is_validated(bad: dict) -> None:
    with pytest.raises(ValueError):
        ParallelTrackingConfig(**bad)


@pytest.mark.parametrize(
    ("setting", "expected"), [("parallel", ParallelHandTracker), ("single", SerialHandTracker)]
)
def test_the_daemon_builds_the_configured_tracker(model_paths, setting: str, expected) -> None:
    from gesture_teleop.daemon.config import DaemonConfig, PerceptionConfig
    from gesture_teleop.daemon.pipeline import build_perception

    models_dir = str(model_paths.hand.parent)
    config = DaemonConfig(
        perception=PerceptionConfig(hand_tracker=setting, models_dir=models_dir, fetch_models=False)
    )
    perception = build_perception(config, needs_pose=False, needs_trackers=True)
    try:
        assert type(perception.hands) is expected
        # the perception stage takes any of them through one Protocol
        assert isinstance(perception.hands, TrackerProtocol)
        assert perception.model_variant == "full"
    finally:
        perception.close()

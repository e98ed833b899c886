"""The palm search cadence: with one hand tracked, the missing one is looked for on every
k-th frame only, and a hand that appears is still found within the frame budget.

Real MediaPipe on the ``second_hand`` reel (docs/REELS.md): a left fist holds for the
whole reel, a right open palm appears beside it four times, at four phases of a 2- or
3-frame cadence. MediaPipe's own landmarker (which runs palm detection on every frame
while it has fewer hands than wanted) is the reference for when a hand can be found.
"""

from __future__ import annotations

import numpy as np
import pytest
from gesture_teleop.daemon.perception.hands import HandTracker
from gesture_teleop.daemon.perception.parallel_hands import (
    ParallelHandTracker,
    ParallelTrackingConfig,
    SerialHandTracker,
)

FPS = 30.0
BUDGET_MS = 100.0  # a new hand must be found within this (issue 17)


@pytest.fixture(scope="module")
def reel(shared_data):
    from gesture_teleop.tools.reels import ensure_reel, read_frames, read_truth

    built = ensure_reel("second_hand", data_dir=shared_data)
    truth = read_truth(built.truth)
    frames = read_frames(built.video)
    appear = sorted(s.first_frame for s in truth.segments if s.track.startswith("right_palm"))
    assert len(frames) == truth.n_frames and len(appear) == 4
    return frames, appear


def _run(tracker, frames) -> list[list]:
    return [tracker.detect(image, int(i * 1000 / FPS)) for i, image in enumerate(frames)]


def _found(results: list[list], appeared: int) -> int:
    """The first frame from ``appeared`` on with both hands."""
    return next(i for i in range(appeared, len(results)) if len(results[i]) == 2)


@pytest.fixture(scope="module")
def reference(reel, model_paths) -> list[list]:
    frames, _ = reel
    with HandTracker(model_paths.hand) as tracker:
        return _run(tracker, frames)


@pytest.mark.parametrize(("tracker_class", "every"), [(SerialHandTracker, 2),
                                                      (ParallelHandTracker, 3)])  # fmt: skip
def test_a_second_hand_is_found_within_the_frame_budget(
    reel, reference, model_paths, tracker_class, every: int
) -> None:
    frames, appear = reel
    config = ParallelTrackingConfig(search_every=every)
    with tracker_class(model_paths.hand, config=config) as tracker:
        results = _run(tracker, frames)
        if tracker_class is SerialHandTracker:
            # with both hands tracked the pair tracks them in one call, and each time the
            # palm leaves the slots take the fist over: it is never lost...
            assert tracker.handovers == len(appear) and tracker.pair_frames >= 60
            seen = [bool(hands) for hands in results]
            assert seen == [bool(hands) for hands in reference]
            # ...and the pair's hands are MediaPipe's own
            both = [(a, b) for a, b in zip(reference, results, strict=True)
                    if len(a) == len(b) == 2]  # fmt: skip
            offsets = [np.abs(x.landmarks[:, :2] - y.landmarks[:, :2]).max() * 640
                       for a, b in both for x, y in zip(a, b, strict=True)]  # fmt: skip
            assert len(both) >= 60 and np.median(offsets) < 1.0, offsets
    for appeared in appear:
        earliest = _found(reference, appeared)
        assert earliest - appeared <= 1  # MediaPipe sees it on the frame it appears
        found = _found(results, appeared)
        # never more than the cadence later than a search on every frame...
        assert earliest <= found <= earliest + every - 1
        # ...so within 100 ms of frames at 30 fps (plus that frame's own processing)
        assert (found - appeared) * 1000 / FPS < BUDGET_MS
        assert {h.handedness for h in results[found]} == {"Left", "Right"}


def test_fewer_searches_and_the_same_tracked_hand(reel, model_paths) -> None:
    """k = 3 runs a third of the searches of k = 1 and tracks the fist identically."""
    frames, _ = reel
    runs, searches = {}, {}
    for every in (1, 3):
        config = ParallelTrackingConfig(search_every=every)
        with ParallelHandTracker(model_paths.hand, config=config) as tracker:
            runs[every] = _run(tracker, frames)
            searches[every] = tracker.search_runs
    one_hand = sum(len(hands) < 2 for hands in runs[1])
    assert searches[1] == one_hand  # k = 1: a search on every frame short of a hand
    # k = 3: every third frame, plus the frame after each search that found a hand
    assert searches[3] <= one_hand / 3 + 2 * 5, searches
    fists = 0
    for a, b in zip(runs[1], runs[3], strict=True):
        left_a = [h for h in a if h.handedness == "Left"]
        left_b = [h for h in b if h.handedness == "Left"]
        assert len(left_a) == len(left_b)
        for x, y in zip(left_a, left_b, strict=True):
            np.testing.assert_allclose(x.landmarks, y.landmarks, atol=1e-6)
            fists += 1
    assert fists >= len(frames) - 10


def test_the_cadence_is_configured_and_validated(model_paths) -> None:
    from gesture_teleop.daemon.config import ConfigError, DaemonConfig, PerceptionConfig
    from gesture_teleop.daemon.pipeline import build_perception

    with pytest.raises(ValueError, match="search_every"):
        ParallelTrackingConfig(search_every=0)
    with pytest.raises(ConfigError, match="palm_search_every"):
        PerceptionConfig(palm_search_every=0)
    perception = PerceptionConfig(
        palm_search_every=4, models_dir=str(model_paths.hand.parent), fetch_models=False
    )
    built = build_perception(DaemonConfig(perception=perception), needs_pose=False,
                             needs_trackers=True)  # fmt: skip
    try:
        assert built.hands.config.search_every == 4
    finally:
        built.close()

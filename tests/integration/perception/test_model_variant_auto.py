"""--model-variant auto: both hand models timed on the first real frames, one kept.

The choice itself depends on the machine; these tests make it certain by the frame budget
(a budget nothing misses, or one nothing fits), never by a timing margin."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from gesture_teleop.daemon.perception.auto_variant import AutoVariantHands, choose_variant
from gesture_teleop.daemon.perception.models import ensure_models
from gesture_teleop.daemon.perception.parallel_hands import ParallelHandTracker

FINGER_VIDEO = "videos/dex_retargeting/human_hand_video.mp4"


@pytest.fixture(scope="module")
def frames(shared_data: Path) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(shared_data / FINGER_VIDEO))
    out = []
    while len(out) < 16:
        ok, image = capture.read()
        assert ok
        image = cv2.resize(image, (640, 480), interpolation=cv2.INTER_AREA)
        crop = image[:, 160:480]
        out.append(np.ascontiguousarray(np.hstack([crop, cv2.flip(crop, 1)])))
    capture.release()
    return out


@pytest.fixture(scope="module")
def models() -> dict[str, Path]:
    return {v: ensure_models(variant=v, allow_fetch=False).hand for v in ("full", "lite")}


def _run(hands, frames) -> list[list]:
    return [hands.detect(image, int(i * 1000 / 30)) for i, image in enumerate(frames)]


@pytest.mark.parametrize(("budget_s", "expected"), [(10.0, "full"), (1e-4, "lite")])
def test_probes_both_then_keeps_the_one_that_fits(frames, models, budget_s, expected) -> None:
    auto = AutoVariantHands(lambda v: ParallelHandTracker(models[v]), frame_budget_s=budget_s,
                            probe_frames=6)  # fmt: skip
    with auto, ParallelHandTracker(models["full"]) as reference:
        assert auto.model_variant == "auto"
        results = _run(auto, frames)
        expected_full = _run(reference, frames[:6])
        assert auto.model_variant == expected and auto.chosen == expected
        assert set(auto._trackers) == {expected}  # the other one is closed
    # while probing the loop got the full model's hands, frame for frame
    for got, want in zip(results[:6], expected_full, strict=True):
        assert [h.handedness for h in got] == [h.handedness for h in want]
        for a, b in zip(got, want, strict=True):
            np.testing.assert_allclose(a.landmarks, b.landmarks, atol=1e-6)
    # and the chosen tracker kept tracking both hands through the switch
    assert all(len(hands) == 2 for hands in results[2:])
    choice = auto.choice
    assert choice["variant"] == expected and choice["frames"] == 6 and choice["hands"] == 2
    assert choice["full_ms"] > 0 and choice["lite_ms"] > 0


def test_the_rule() -> None:
    assert choose_variant(20.0, 10.0, 33.3, 0.2) == "full"  # 20 <= 26.6
    assert choose_variant(30.0, 10.0, 33.3, 0.2) == "lite"  # 30 > 26.6
    assert choose_variant(30.0, 31.0, 33.3, 0.2) == "full"  # lite is no faster
    with pytest.raises(ValueError, match="frame_budget_s"):
        AutoVariantHands(lambda v: None, frame_budget_s=0.0)

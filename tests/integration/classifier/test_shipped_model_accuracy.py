"""The shipped gesture model on every labelled real photo of ../shared/data through the
real MediaPipe tracker (IMAGE mode) with both hand models: an in-distribution check of
the whole chain (these photos' landmarks are in the training data since issue 13; the
numbers for people never seen are bench/accuracy.py's leave-one-person-out). The floors
are issue 3's, except lite PointingUp (docs/GESTURES.md: five of its 109 hands have
broken lite landmarks)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import cv2
import pytest
from gesture_teleop.daemon.perception.classifier import GestureClassifier
from gesture_teleop.daemon.perception.hands import HandTracker
from gesture_teleop.daemon.perception.models import ensure_models
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.training import datasets

G = Gesture
FLOORS = {
    "full": {G.OPEN_PALM: 0.97, G.CLOSED_FIST: 0.97, G.POINTING_UP: 0.97, G.NONE: 0.90},
    "lite": {G.OPEN_PALM: 0.97, G.CLOSED_FIST: 0.97, G.POINTING_UP: 0.93, G.NONE: 0.90},
}


def _per_class(shared_data: Path, variant: str) -> dict[Gesture, tuple[int, int]]:
    """(correct, hands) per expected class over the labelled images."""
    classifier = GestureClassifier.load()
    hits: Counter = Counter()
    totals: Counter = Counter()
    model = ensure_models(variant=variant).hand
    with HandTracker(model, running_mode="image", num_hands=2) as tracker:
        for item in datasets.load_manifest(shared_data):
            if item.gesture is None and not item.boxes:
                continue
            image = cv2.imread(str(item.path))
            assert image is not None, item.path
            size = (image.shape[1], image.shape[0])
            hands = tracker.detect(image)
            for hand, (got, _) in zip(hands, classifier.classify_batch(hands, size), strict=True):
                expected = item.hand_label(hand.landmarks, *size)
                if expected is None:
                    continue  # a detected hand outside every labelled box
                totals[expected] += 1
                hits[expected] += got is expected
    return {g: (hits[g], totals[g]) for g in totals}


@pytest.mark.parametrize("variant", ["full", "lite"])
def test_held_out_accuracy(shared_data: Path, variant: str) -> None:
    result = _per_class(shared_data, variant)
    for gesture, floor in FLOORS[variant].items():
        correct, total = result[gesture]
        assert total >= 50, f"{variant}: MediaPipe found only {total} {gesture} hands"
        assert correct / total >= floor, f"{variant} {gesture}: {correct}/{total} < {floor}"

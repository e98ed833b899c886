"""The two-palms check on real photos through real MediaPipe and the shipped classifier.

Issue 14 shortened the hold (0.5 -> 0.2 s) and lets this frame's label start it; the
per-frame pair check below is what decides false positives, and it is unchanged: all 15
two-palm photos pass, none of the 20 two-fist / fist+palm photos."""

from __future__ import annotations

import csv
from dataclasses import replace

import cv2
import pytest
from gesture_teleop.daemon.policy.twopalms import TwoPalmsConfig, TwoPalmsDetector


@pytest.fixture(scope="module")
def tracked(shared_data):
    from gesture_teleop.daemon.perception.classifier import GestureClassifier
    from gesture_teleop.daemon.perception.hands import HandTracker
    from gesture_teleop.daemon.perception.models import ensure_models

    with (shared_data / "MANIFEST.tsv").open() as handle:
        labels = {r["local_path"]: r["my_label"] for r in csv.DictReader(handle, delimiter="\t")}
    wanted = ("TwoOpenPalms", "ClosedFist_TwoHands", "Mixed_TwoHands")
    chosen = {p: lab for p, lab in labels.items() if "subhih" in p and lab.startswith(wanted)}
    tracker = HandTracker(ensure_models(None, allow_fetch=False).hand, running_mode="image")
    classifier = GestureClassifier.load()
    result = []
    try:
        for path, label in sorted(chosen.items()):
            image = cv2.imread(str(shared_data / path))
            hands = tracker.detect(image)
            for hand in hands:  # a photo: this frame's label is the debounced one too
                hand.gesture = hand.raw_gesture = classifier.classify(hand)[0]
            result.append((label, hands, (image.shape[1], image.shape[0])))
    finally:
        tracker.close()
    return result


def pair(detector, hands, size) -> bool:
    by_side = {h.handedness: h for h in hands}
    if set(by_side) != {"Left", "Right"}:
        return False
    return detector.pair_ok(by_side["Left"], by_side["Right"], size)


def test_real_two_open_palms_pass_and_fists_do_not(tracked):
    detector = TwoPalmsDetector(TwoPalmsConfig())
    positives = [pair(detector, h, s) for label, h, s in tracked if label == "TwoOpenPalms"]
    negatives = [pair(detector, h, s) for label, h, s in tracked if label != "TwoOpenPalms"]
    assert len(positives) == 15 and len(negatives) == 20
    assert all(positives), positives
    assert not any(negatives), negatives


def test_one_real_open_palm_alone_never_pairs(tracked):
    """A single spread hand, even reported twice under both labels (a tracker glitch)."""
    detector = TwoPalmsDetector(TwoPalmsConfig())
    checked = 0
    for label, hands, size in tracked:
        if label != "TwoOpenPalms":
            continue
        for hand in hands:
            other = "Left" if hand.handedness == "Right" else "Right"
            assert not pair(detector, [hand], size)
            assert not pair(detector, [hand, replace(hand, handedness=other)], size)
            checked += 1
    assert checked == 30

"""GestureClassifier: the shipped weights on MediaPipe's own landmarks, thresholds,
never forcing unknown poses, weights-file errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gesture_teleop.daemon.perception.classifier import (
    DEFAULT_WEIGHTS,
    GestureClassifier,
    GestureModelError,
)
from gesture_teleop.daemon.perception.types import Gesture, HandObservation
from gesture_teleop.training import synth

MP_CSV = "landmarks/mediapipe_tasks_testdata_gesture_landmarks.csv"


def _mediapipe_hands(shared_data: Path) -> dict[str, HandObservation]:
    """MediaPipe's expected outputs for its gesture test images (real hands, incl. the
    only real ThumbUp hands we have), as the tracker would deliver them."""
    import csv

    with open(shared_data / MP_CSV) as f:
        rows = list(csv.DictReader(f))
    hands: dict[str, dict] = {}
    for row in rows:
        coords = np.array([[float(row[f"{a}{i}"]) for a in "xyz"] for i in range(21)])
        entry = hands.setdefault(row["source_file"], {"handedness": row["handedness"]})
        entry[row["coord_space"]] = coords
    return {
        name: HandObservation(h["handedness"], h["normalized_image"], h.get("world_m"))
        for name, h in hands.items()
    }


@pytest.fixture(scope="module")
def classifier() -> GestureClassifier:
    return GestureClassifier.load()


def test_shipped_weights_exist_and_are_small() -> None:
    assert DEFAULT_WEIGHTS.is_file()
    assert DEFAULT_WEIGHTS.stat().st_size < 200_000


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("fist_landmarks.pbtxt", Gesture.CLOSED_FIST),
        ("pointing_up_landmarks.pbtxt", Gesture.POINTING_UP),
        ("thumb_up_landmarks.pbtxt", Gesture.THUMB_UP),
        ("victory_landmarks.pbtxt", Gesture.NONE),
    ],
)
def test_mediapipe_reference_hands(classifier, shared_data: Path, name, expected) -> None:
    hand = _mediapipe_hands(shared_data)[name]
    gesture, score = classifier.classify(hand)  # aspect estimated from world landmarks
    assert gesture is expected, (gesture, score)
    assert 0.0 <= score <= 1.0


def test_unknown_shapes_are_not_forced(classifier) -> None:
    """Synthetic None shapes (victory, rock, call, O...) mostly come out as NONE."""
    rng = np.random.default_rng(123)
    names = ["victory", "rock", "call", "o_shape", "three", "ok"]
    got = []
    for i in range(60):
        points, _ = synth.synthesize_one(rng, names[i % len(names)])
        hand = HandObservation("Right", points / np.array([640.0, 480.0, 640.0]))
        got.append(classifier.classify(hand, (640, 480))[0])
    assert sum(g is Gesture.NONE for g in got) >= 48, got


def test_threshold_one_gives_none(shared_data: Path) -> None:
    strict = GestureClassifier.load(threshold=1.0)
    for hand in _mediapipe_hands(shared_data).values():
        assert strict.classify(hand)[0] is Gesture.NONE


def test_mirrored_image_swaps_the_chirality(classifier, shared_data: Path) -> None:
    hand = _mediapipe_hands(shared_data)["thumb_up_landmarks.pbtxt"]
    other = HandObservation("Left" if hand.handedness == "Right" else "Right",
                            hand.landmarks, hand.world_landmarks)  # fmt: skip
    mirrored = GestureClassifier.load(mirrored_image=True)
    np.testing.assert_allclose(classifier.probabilities([hand]), mirrored.probabilities([other]))


def test_batch_matches_single(classifier, shared_data: Path) -> None:
    hands = list(_mediapipe_hands(shared_data).values())
    batch = classifier.classify_batch(hands)
    single = [classifier.classify(h) for h in hands]
    assert [g for g, _ in batch] == [g for g, _ in single]
    np.testing.assert_allclose([s for _, s in batch], [s for _, s in single], atol=1e-12)
    assert classifier.classify_batch([]) == []


def test_save_load_round_trip(classifier, tmp_path: Path) -> None:
    path = tmp_path / "w.npz"
    classifier.save(path)
    again = GestureClassifier.load(path)
    x = np.random.default_rng(0).normal(size=(3, classifier.model.n_in))
    np.testing.assert_array_equal(classifier.model.predict_proba(x), again.model.predict_proba(x))
    assert again.threshold == classifier.threshold


def test_bad_weight_files(tmp_path: Path) -> None:
    with pytest.raises(GestureModelError, match="not found"):
        GestureClassifier.load(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(GestureModelError):
        GestureClassifier.load(junk)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    with pytest.raises(GestureModelError, match="not a gesture-teleop"):
        GestureClassifier.load(other)
    with np.load(DEFAULT_WEIGHTS) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["feature_version"] = np.array(999)
    old = tmp_path / "old.npz"
    np.savez(old, **arrays)
    with pytest.raises(GestureModelError, match="feature version"):
        GestureClassifier.load(old)


def test_broken_landmarks_are_none_not_a_crash(classifier, shared_data: Path) -> None:
    good = _mediapipe_hands(shared_data)["thumb_up_landmarks.pbtxt"]
    bad = HandObservation("Right", np.full((21, 3), np.nan))
    got = classifier.classify_batch([bad, good, bad])
    assert got[0] == got[2] == (Gesture.NONE, 0.0)
    assert got[1][0] is Gesture.THUMB_UP

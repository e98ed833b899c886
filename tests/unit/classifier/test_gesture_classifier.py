"""GestureClassifier: the shipped weights on MediaPipe's own landmarks (these few hands
are in the training data now, so this is a sanity check; the held-out numbers are
bench/accuracy.py's leave-one-person-out), thresholds, never forcing unknown poses,
the 2D mode, operator weights, weights-file errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gesture_teleop.daemon.perception.classifier import (
    DEFAULT_WEIGHTS,
    SEED000_WEIGHTS,
    GestureClassifier,
    GestureModelError,
    operator_weights,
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
    assert DEFAULT_WEIGHTS.stat().st_size < 400_000  # three 128/64/32 MLPs (float32)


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


def test_a_frames_hands_are_classified_exactly_as_one_by_one(classifier, shared_data) -> None:
    """classify_batch's stacked path for an image of known size (every live frame) gives
    the per-hand path's gestures and scores exactly, float32 landmarks as the trackers
    give them or float64; a broken hand among them takes the per-hand path."""
    hands = list(_mediapipe_hands(shared_data).values())
    rng = np.random.default_rng(3)
    hands += [HandObservation(h.handedness, (h.landmarks + rng.normal(0, 0.02, (21, 3)))
                              .astype(np.float32), h.world_landmarks)
              for h in hands for _ in range(5)]  # fmt: skip
    for size in ((640, 480), (1280, 720), (480, 640)):
        for i in range(0, len(hands) - 1, 2):
            pair = hands[i : i + 2]
            expected = classifier.decide(classifier.probabilities(pair, size))
            assert classifier.classify_batch(pair, size) == expected
            assert all(type(score) is float for _, score in expected)
    bad = HandObservation("Right", np.full((21, 3), np.nan, np.float32))
    got = classifier.classify_batch([hands[0], bad], (640, 480))
    assert got == [classifier.classify(hands[0], (640, 480)), (Gesture.NONE, 0.0)]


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


def test_the_two_shipped_models() -> None:
    """The default is the ensemble (3 MLPs 128/64/32, feature version 3); the seed-000
    64/16/16 MLP on feature version 1 ships beside it."""
    ensemble, seed000 = GestureClassifier.load(), GestureClassifier.load(SEED000_WEIGHTS)
    assert ensemble.feature_version == 3 and len(ensemble.model.members) == 3
    assert [w.shape[1] for w in ensemble.model.members[0].weights] == [128, 64, 32, 6]
    assert seed000.feature_version == 1 and len(seed000.model.members) == 1
    assert [w.shape[1] for w in seed000.model.members[0].weights] == [64, 16, 16, 6]
    assert SEED000_WEIGHTS.stat().st_size < 200_000


def test_2d_mode_reads_both_chiralities(classifier, shared_data: Path) -> None:
    """Rows without z or handedness: a row and its mirror image get the same answer, and
    the answer is the mean of reading the row as a right and as a left hand."""
    hands = list(_mediapipe_hands(shared_data).values())
    xy = np.array([h.landmarks[:, :2] for h in hands])
    p = classifier.probabilities_2d(xy)
    np.testing.assert_array_equal(p, classifier.probabilities_2d(xy * [-1.0, 1.0]))
    points = np.concatenate([xy, np.zeros((len(xy), 21, 1))], axis=2)
    flat = np.zeros(len(xy), bool)
    halves = [classifier.probabilities_points(points, right, flat) for right in (~flat, flat)]
    np.testing.assert_allclose(p, (halves[0] + halves[1]) / 2, atol=1e-15)
    assert classifier.classify_rows(xy[:0]) == []


def test_enrolled_operator_weights(classifier, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    path = operator_weights("alice")
    assert path == tmp_path / "gesture-teleop" / "operators" / "alice.npz"
    with pytest.raises(GestureModelError, match="not enrolled"):
        GestureClassifier.load(operator="alice")
    classifier.save(path)
    again = GestureClassifier.load(operator="alice", threshold=0.9)
    assert again.threshold == 0.9 and len(again.model.members) == len(classifier.model.members)
    for bad in ("", "../x", "a/b", "x" * 65, ".hidden"):
        with pytest.raises(GestureModelError, match="bad operator name"):
            operator_weights(bad)

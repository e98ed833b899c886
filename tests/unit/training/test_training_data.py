"""The training corpus: people, labels by the orientation rules, honest re-posing, and the
leave-one-person-out split (a person's derived rows leave with them)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.training import lopo, sources
from gesture_teleop.training.datasets import CLASS_INDEX, LandmarkSet
from gesture_teleop.training.repose import random_rolls, turn_points, turned
from gesture_teleop.training.rules import (
    DROP,
    directions,
    finger_reach,
    label_by_rules,
    not_a_middle_finger,
)

G = Gesture
IDX = CLASS_INDEX


@pytest.fixture(scope="module")
def corpus(shared_data: Path) -> LandmarkSet:
    return sources.corpus(shared_data)


def test_every_person_of_every_source(corpus: LandmarkSet) -> None:
    persons = set(lopo.test_persons(corpus))
    community = {
        "0Aditya-Singhal0/mediapipe-hand-gesture-recognition",
        "0xSamantha/hand-gesture-recognition", "AdiosSora/FOCUS",
        "Dikshant-Thakur/hand_gesture", "Dwight-Schrutee/Hand-gesture-recognition",
        "SHN2004/hand-gesture-recognition-mediapipe",
        "abhiramvad/hand-gesture-recognition-mediapipe",
        "kinivi/hand-gesture-recognition-mediapipe",
        "ocar1053/hand-gesture-recognition-mediapipe",
    }  # fmt: skip
    assert community | {"Kazuhito00", "subhih", "mediapipe-gestures"} <= persons
    digits = {p for p in persons if p.startswith("sign-digits:")}
    assert len(digits) >= 4
    # a photo's hands belong to exactly one person; full and lite landmarks of each photo
    photos = corpus.take(np.isin(corpus.variant, ("full", "lite")))
    assert set(photos.variant) == {"full", "lite"}
    assert all(p for p in photos.person)


def test_labels_follow_the_orientation_rules(corpus: LandmarkSet) -> None:
    derived = corpus.take(np.isin(corpus.origin, ("real", "turned")))
    np.testing.assert_array_equal(derived.labels, label_by_rules(derived.points, derived.shapes))
    assert not np.any(derived.labels == DROP)
    # Kazuhito00's "Pointer" hands pointing sideways or down are None, tagged as such
    kaz = corpus.take((corpus.person == "Kazuhito00") & (corpus.shapes == IDX[G.POINTING_UP]))
    tags = Counter(kaz.tag[kaz.labels == IDX[G.NONE]])
    assert tags["pointing sideways"] > 100 and tags["pointing down"] > 100


def test_middle_finger_rows_are_shaped_as_one(corpus: LandmarkSet, shared_data: Path) -> None:
    """SHN2004's "Fuck" rows include open hands and fists recorded around the sign: with
    ``check_middle_finger`` only the rows whose middle finger is out and whose other
    fingers are not all out are kept (as None, tag "middle finger"); without it (the
    shipped recipe) every row is."""
    checked = sources.community(shared_data, check_middle_finger=True)
    rows = checked.take(checked.tag == "middle finger")
    assert len(rows) > 400 and set(rows.labels) == {IDX[G.NONE]}
    assert not not_a_middle_finger(rows.points).any()
    assert np.all(finger_reach(rows.points, "middle") >= 1.2)
    shipped = corpus.take((corpus.tag == "middle finger") & (corpus.origin == "real"))
    dropped = not_a_middle_finger(shipped.points)
    assert 0 < dropped.sum() < len(shipped) / 2  # some dropped, most kept
    assert len(shipped) - dropped.sum() == len(rows)
    open_hand = np.zeros((1, 21, 2))
    for knuckle, tip in ((5, 8), (9, 12), (13, 16), (17, 20)):
        open_hand[0, knuckle], open_hand[0, tip] = [0, -50], [0, -100]
    middle = open_hand.copy()
    for tip in (8, 16, 20):
        middle[0, tip] = [0, -40]
    fist = middle.copy()
    fist[0, 12] = [0, -40]
    assert not_a_middle_finger(open_hand)[0] and not_a_middle_finger(fist)[0]
    assert not not_a_middle_finger(middle)[0]


def test_turned_thumbs_and_guns(corpus: LandmarkSet) -> None:
    down = corpus.take((corpus.tag == "thumbs-down") & (corpus.origin == "turned"))
    assert len(down) > 500 and set(down.labels) == {IDX[G.NONE]}
    assert np.all(directions(down.points)["thumb"] > 120)  # the thumb points down
    assert len(set(down.person)) >= 4  # every ThumbUp person's rows
    gun = corpus.take(corpus.tag == "FingerGun (turned L)")
    assert len(gun) > 20 and set(gun.labels) == {IDX[G.FINGER_GUN]}
    d = directions(gun.points)
    assert np.all(d["thumb"] <= 45) and np.all((d["index"] >= 50) & (d["index"] <= 130))
    as_recorded = corpus.take((corpus.tag == "L-shape") & (corpus.origin == "real"))
    assert set(as_recorded.labels) == {IDX[G.NONE]}  # index up, thumb out: not PointingUp


def test_registry_hands_are_two_more_people(corpus: LandmarkSet) -> None:
    """The registry packages' hands (training/registry.py, wave 5): gesture-hand-game's
    2D rows (index up -> PointingUp, down and sideways -> None, index sideways with the
    thumb up -> FingerGun, a second person's) and fingerpose's photos (a real fist), each
    person its own LOPO unit, opt-in: the shipped corpus has neither."""
    extra = sources.registry_hands()
    assert {"gesture-hand-game", "fingerpose"} == set(extra.person)
    assert not set(extra.person) & set(corpus.person)
    np.testing.assert_array_equal(extra.labels, label_by_rules(extra.points, extra.shapes))
    rows = extra.take(extra.person == "gesture-hand-game")
    counts = Counter(zip(rows.labels.tolist(), rows.tag.tolist(), strict=True))
    assert counts[(IDX[G.POINTING_UP], "PointingUp")] == 100  # 50 rows, recorded + mirrored
    assert counts[(IDX[G.NONE], "pointing down")] == 100
    assert counts[(IDX[G.NONE], "pointing sideways")] == 100
    assert 90 <= counts[(IDX[G.FINGER_GUN], "FingerGun")] <= 100  # a few ambiguous: dropped
    photos = extra.take(extra.person == "fingerpose")
    assert set(photos.variant) == {"full", "lite"}
    assert Counter(photos.labels.tolist())[IDX[G.CLOSED_FIST]] == 12  # 6 turns x 2 models


def test_registry_pickle_builds_data_only() -> None:
    import pickle

    from gesture_teleop.training import registry

    xy, labels = registry.read_rows(pickle.dumps({"data": [[0.0] * 42], "labels": ["0"]}))
    assert xy.shape == (1, 21, 2) and labels.tolist() == ["0"]
    with pytest.raises(pickle.UnpicklingError, match="refusing"):
        registry.read_rows(pickle.dumps({"data": Path("x"), "labels": []}))


def test_turning_is_a_camera_roll() -> None:
    rng = np.random.default_rng(0)
    p = rng.normal(size=(4, 21, 3))
    q = turn_points(p, 90.0)
    np.testing.assert_allclose(q[:, :, 2], p[:, :, 2])  # depth untouched
    np.testing.assert_allclose(q[:, 0], p[:, 0])  # about the wrist
    v, w = p[:, 8, :2] - p[:, 0, :2], q[:, 8, :2] - q[:, 0, :2]
    # counter-clockwise on screen (y down): image "right" turns into image "up"
    np.testing.assert_allclose(w, np.stack([v[:, 1], -v[:, 0]], axis=1), atol=1e-12)
    np.testing.assert_allclose(turn_points(q, -90.0), p, atol=1e-12)


def test_a_gesture_shape_turned_back_up_is_the_gesture_again(corpus: LandmarkSet) -> None:
    down = np.flatnonzero((corpus.tag == "thumbs-down") & (corpus.origin == "turned"))
    thumbs = corpus.take(down[:50])
    back = turned(thumbs, 180.0)
    assert Counter(back.labels)[IDX[G.THUMB_UP]] == len(back) > 40


def test_rolls_relabel_from_the_shape(corpus: LandmarkSet) -> None:
    palms = corpus.take((corpus.labels == IDX[G.OPEN_PALM]) & (corpus.variant == "full"))
    rolled = random_rolls(palms, 2, seed=1)
    assert set(rolled.origin) == {"rolled"} and set(rolled.person) <= set(palms.person)
    angle = directions(rolled.points)["hand"]
    np.testing.assert_array_equal(rolled.labels == IDX[G.OPEN_PALM], angle <= 45)
    assert 0.2 < np.mean(rolled.labels == IDX[G.NONE]) < 0.8


def test_lopo_fold_leaves_out_every_row_of_the_person(corpus: LandmarkSet) -> None:
    from gesture_teleop.training.train import TrainingOptions

    small = corpus.take(np.isin(corpus.person, ["kinivi/hand-gesture-recognition-mediapipe",
                                                "subhih"]))  # fmt: skip
    pool = lopo.Pool.build(small, TrainingOptions(model="seed000", synthetic_per_class=10))
    data, x = pool.without(["subhih"])
    assert len(data) == len(x)
    assert "subhih" not in set(data.person)
    assert {"rolled", "augmented", "synthetic"} <= set(data.origin)  # the rest stays
    rows_2d, rows_3d = lopo.test_rows(small, "subhih", "lite")
    assert len(rows_2d) == 0 and set(rows_3d.variant) == {"lite"}
    assert set(rows_3d.person) == {"subhih"} and set(rows_3d.origin) <= {"real", "turned"}
    rows_2d, _ = lopo.test_rows(small, "kinivi/hand-gesture-recognition-mediapipe", "full")
    assert np.all(rows_2d.right)  # each recorded row once (the 2D mode reads both sides)
    # folds trained in forked workers (bench/accuracy.py lopo --jobs) give the same
    # predictions in the same order as one after the other
    quick = TrainingOptions(model="seed000", synthetic_per_class=10, epochs=1)
    one = lopo.run(small, quick, pool=pool, variants=("full",)).arrays()
    two = lopo.run(small, quick, pool=pool, variants=("full",), jobs=2).arrays()
    assert len(one["label"]) > 500 and set(one["person"]) == set(lopo.test_persons(small))
    for key, value in one.items():
        np.testing.assert_array_equal(value, two[key])

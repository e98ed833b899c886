"""Enrolment: the guided session on the frame clock, fine-tuning from given weights, and
the None check that refuses a model that got worse."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Gesture, HandObservation
from gesture_teleop.training import enrol, sources, synth
from gesture_teleop.training.datasets import CLASS_INDEX, LandmarkSet
from gesture_teleop.training.repose import turn_points
from gesture_teleop.training.train import TrainingOptions, expand, features, fit_classifier

G = Gesture


def _open_palm() -> np.ndarray:
    rng = np.random.default_rng(2)
    while True:
        px, label = synth.synthesize_one(rng, "open")
        if label is G.OPEN_PALM:
            return px / np.array([640.0, 480.0, 640.0])


def test_session_counts_down_then_records_each_step() -> None:
    steps = enrol.default_steps([G.OPEN_PALM, G.NONE], seconds=1.0)
    assert [s.gesture for s in steps] == [G.OPEN_PALM, G.NONE, G.NONE, G.NONE]
    assert sum(s.seconds for s in steps if s.gesture is G.NONE) == pytest.approx(1.5)
    session = enrol.Session(steps, countdown_s=2.0, settle_s=0.5)
    palm = _open_palm()
    upright = HandObservation("Right", palm)
    sideways = HandObservation("Right", turn_points(palm[None], 100.0)[0])
    phases = []
    for k in range(13 * 30):
        t = 10.0 + k / 30
        hand = upright if k % 2 else sideways
        progress = session.update(t, [hand], (640, 480))
        phases.append((progress.step, progress.phase))
        if progress.phase == "record":
            assert 0.0 <= progress.fraction <= 1.0 and progress.rows > 0
    assert phases[0] == (0, "countdown") and phases[-1] == (4, "done") and session.done
    # 2.5 s of countdown + settle per step, then its recording
    assert phases[int(2.4 * 30)] == (0, "countdown") and phases[int(2.6 * 30)] == (0, "record")
    rows = session.rows("operator:test")
    assert set(rows.person) == {"operator:test"} and np.all(rows.has_depth)
    palm_rows = rows.take(rows.shapes == CLASS_INDEX[G.OPEN_PALM])
    assert 25 <= len(palm_rows) <= 32  # about 1 s at 30 fps
    # the upright hands are OpenPalm; the same hand turned sideways is None by the rules
    assert set(palm_rows.labels) == {CLASS_INDEX[G.OPEN_PALM], CLASS_INDEX[G.NONE]}
    assert abs(np.mean(palm_rows.labels == CLASS_INDEX[G.NONE]) - 0.5) < 0.1
    assert set(rows.labels[rows.shapes == CLASS_INDEX[G.NONE]]) == {CLASS_INDEX[G.NONE]}


def test_accept_refuses_any_worse_none() -> None:
    base = enrol.NoneScore(1000, 0.95, 0.02, 0.01)
    assert enrol.accept(base, enrol.NoneScore(1000, 0.96, 0.01, 0.01))[0]
    assert enrol.accept(base, base)[0]
    for worse in (
        enrol.NoneScore(1000, 0.949, 0.02, 0.01),
        enrol.NoneScore(1000, 0.97, 0.021, 0.0),
        enrol.NoneScore(1000, 0.97, 0.0, 0.011),
    ):
        ok, reason = enrol.accept(base, worse)
        assert not ok and "None" in reason


def test_a_harmful_enrolment_is_caught_by_the_none_check(shared_data: Path) -> None:
    """Enrol "fists" that are really thumbs-down hands: fine-tuning learns them, and the
    check on the shared None sets sees it and refuses."""
    corpus = sources.corpus(shared_data)
    persons = ["0xSamantha/hand-gesture-recognition", "kinivi/hand-gesture-recognition-mediapipe"]
    small = corpus.take(np.isin(corpus.person, persons))
    options = TrainingOptions(model="seed000", synthetic_per_class=60, epochs=3)
    pool = expand(small, options)
    base = fit_classifier(pool, features(pool, options), options)
    down = np.flatnonzero((small.tag == "thumbs-down") & small.right)[:60]
    fake = small.take(down)
    fist = np.full(len(fake), CLASS_INDEX[G.CLOSED_FIST])
    fake = LandmarkSet(fake.points, fake.right, fake.has_depth, fist, shapes=fist,
                       person="operator:mallory", variant="2d")  # fmt: skip
    tuned = enrol.fine_tune(base, fake, pool, enrol.EnrolOptions(epochs=3, replay_rows=5000))
    assert tuned.feature_version == base.feature_version
    assert len(tuned.model.members) == len(base.model.members)
    nones = enrol.none_rows(small)
    before, after = enrol.none_check(base, nones), enrol.none_check(tuned, nones)
    assert after.fist > before.fist
    ok, reason = enrol.accept(before, after)
    assert not ok and "ClosedFist" in reason
    assert enrol.none_check(base, nones).rows == len(nones.take(
        (nones.variant != "2d") | nones.right))  # fmt: skip


def test_fine_tune_needs_rows() -> None:
    from gesture_teleop.daemon.perception.classifier import GestureClassifier
    from gesture_teleop.daemon.perception.mlp import MLP

    base = GestureClassifier(MLP.init(103, len(GESTURE_CLASSES)), feature_version=2)
    with pytest.raises(ValueError, match="no operator rows"):
        enrol.fine_tune(base, LandmarkSet.empty(), LandmarkSet.empty())

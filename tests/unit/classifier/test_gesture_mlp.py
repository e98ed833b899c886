"""The numpy MLP: forward pass against a plain reference, persistence, training."""

from __future__ import annotations

import numpy as np
import pytest
from gesture_teleop.daemon.perception.features import hand_features_batch
from gesture_teleop.daemon.perception.mlp import HIDDEN, MLP, Ensemble, softmax
from gesture_teleop.training import synth
from gesture_teleop.training.fit import TrainConfig, train


def _reference_forward(model: MLP, x: np.ndarray) -> np.ndarray:
    """Scalar loops, no matrix products: the textbook definition."""
    out = []
    for row in x:
        h = [(row[i] - model.mean[i]) / model.std[i] for i in range(len(row))]
        for layer, (w, b) in enumerate(zip(model.weights, model.biases, strict=True)):
            nxt = []
            for j in range(w.shape[1]):
                s = b[j] + sum(h[i] * w[i, j] for i in range(w.shape[0]))
                nxt.append(s if layer == len(model.weights) - 1 else max(s, 0.0))
            h = nxt
        e = np.exp(np.array(h) - max(h))
        out.append(e / e.sum())
    return np.array(out)


def test_architecture_is_64_16_16() -> None:
    model = MLP.init(10, 6, seed=0)
    assert HIDDEN == (64, 16, 16)
    assert [w.shape for w in model.weights] == [(10, 64), (64, 16), (16, 16), (16, 6)]


def test_forward_matches_reference() -> None:
    rng = np.random.default_rng(0)
    model = MLP.init(7, 4, seed=3)
    model.mean = rng.normal(size=7)
    model.std = rng.uniform(0.5, 2.0, 7)
    model.biases = [rng.normal(size=b.shape) for b in model.biases]
    x = rng.normal(size=(5, 7))
    np.testing.assert_allclose(model.predict_proba(x), _reference_forward(model, x), atol=1e-12)
    np.testing.assert_allclose(softmax(np.array([[1000.0, 1000.0]])), [[0.5, 0.5]])


def test_arrays_round_trip() -> None:
    model = MLP.init(5, 3, seed=1)
    again = MLP.from_arrays(model.to_arrays())
    x = np.random.default_rng(2).normal(size=(4, 5))
    np.testing.assert_array_equal(model.predict_proba(x), again.predict_proba(x))


def test_ensemble_averages_its_members_and_round_trips() -> None:
    members = [MLP.init(5, 3, seed=k) for k in range(3)]
    ensemble = Ensemble(members)
    x = np.random.default_rng(4).normal(size=(6, 5))
    mean = sum(m.predict_proba(x) for m in members) / 3
    np.testing.assert_allclose(ensemble.predict_proba(x), mean, atol=1e-15)
    again = Ensemble.from_arrays(ensemble.to_arrays())
    np.testing.assert_array_equal(again.predict_proba(x), ensemble.predict_proba(x))
    single = Ensemble.from_arrays(members[0].to_arrays())  # an old single-MLP file
    np.testing.assert_array_equal(single.predict_proba(x), members[0].predict_proba(x))
    with pytest.raises(ValueError):
        Ensemble([MLP.init(5, 3), MLP.init(4, 3)])


def test_stacked_ensemble_is_bit_for_bit_its_members_average() -> None:
    """The per-frame path runs the members as one stacked product; the probabilities (and
    so every decision and score on the wire) are exactly those of the members one by one,
    on the shipped weights and on members whose layers differ (the member-wise path)."""
    from gesture_teleop.daemon.perception.classifier import GestureClassifier

    shipped = GestureClassifier.load().model
    assert len(shipped.members) > 1 and shipped._stack is not None
    rng = np.random.default_rng(5)
    for x in (rng.normal(size=(n, shipped.n_in)) * s for n in (1, 2, 3) for s in (0.1, 1, 10)):
        average = sum(m.predict_proba(x) for m in shipped.members) / len(shipped.members)
        assert np.array_equal(shipped.predict_proba(x), average)
    mixed = Ensemble([MLP.init(5, 3, seed=0), MLP.init(5, 3, seed=1, hidden=(8,))])
    assert mixed._stack is None
    x = rng.normal(size=(2, 5))
    average = sum(m.predict_proba(x) for m in mixed.members) / 2
    assert np.array_equal(mixed.predict_proba(x), average)


def test_fine_tuning_starts_from_the_given_weights() -> None:
    x, y = _gestures_only(60, seed=13)
    base = train(x, y, 5, TrainConfig(epochs=5, seed=1))
    zero = train(x, y, 5, TrainConfig(epochs=1, seed=1, learning_rate=1e-9), init=base)
    for wa, wb in zip(base.weights, zero.weights, strict=True):
        np.testing.assert_allclose(wa, wb, atol=1e-5)  # a vanishing step keeps the weights
    np.testing.assert_array_equal(zero.mean, base.mean)  # and the input standardisation


def _gestures_only(n: int, seed: int):
    """Synthetic hands of the five gesture classes (the None class overlaps them by
    design, so it is left out of this separability check)."""
    data = synth.synthesize(n, seed=seed)
    keep = data.labels != 5
    x = hand_features_batch(data.points[keep], data.right[keep], data.has_depth[keep])
    return x, data.labels[keep]


def test_training_is_accurate_and_deterministic() -> None:
    x, y = _gestures_only(120, seed=11)
    xt, yt = _gestures_only(60, seed=12)
    a = train(x, y, 5, TrainConfig(epochs=30, seed=5))
    b = train(x, y, 5, TrainConfig(epochs=30, seed=5))
    for wa, wb in zip(a.weights, b.weights, strict=True):
        np.testing.assert_array_equal(wa, wb)
    accuracy = (a.predict_proba(xt).argmax(1) == yt).mean()
    assert accuracy > 0.95, accuracy
    c = train(x, y, 5, TrainConfig(epochs=30, seed=6))
    assert not np.array_equal(a.weights[0], c.weights[0])


def test_config_validation() -> None:
    with pytest.raises(ValueError):
        TrainConfig(epochs=0)
    with pytest.raises(ValueError):
        TrainConfig(learning_rate=2.0)

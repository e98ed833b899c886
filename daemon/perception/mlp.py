"""A small multilayer perceptron in pure numpy (inference and persistence only).

Architecture as in seed 000: hidden ReLU layers (64, 16, 16 by default), then a linear
layer and softmax over the classes. Inputs are standardised with the training set's
mean and standard deviation, which travel with the weights. :class:`Ensemble` averages
several of them. Training (Adam) lives in gesture_teleop.training.fit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np

HIDDEN = (64, 16, 16)


def _compact(a: np.ndarray) -> np.ndarray:
    small = np.asarray(a).astype(np.float32)
    return small if np.array_equal(small.astype(np.float64), a) else np.asarray(a)


def softmax(logits: np.ndarray) -> np.ndarray:
    z = logits - logits.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


@dataclass(slots=True)
class MLP:
    weights: list[np.ndarray]  # (in, out) per layer
    biases: list[np.ndarray]
    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def init(cls, n_in: int, n_out: int, seed: int = 0, hidden: tuple[int, ...] = HIDDEN) -> MLP:
        rng = np.random.default_rng(seed)
        sizes = (n_in, *hidden, n_out)
        weights = [rng.normal(0.0, np.sqrt(2.0 / a), (a, b)) for a, b in pairwise(sizes)]
        biases = [np.zeros(b) for b in sizes[1:]]
        return cls(weights, biases, np.zeros(n_in), np.ones(n_in))

    @property
    def n_in(self) -> int:
        return self.weights[0].shape[0]

    @property
    def n_out(self) -> int:
        return self.weights[-1].shape[1]

    def logits(self, x: np.ndarray) -> np.ndarray:
        h = (np.asarray(x, np.float64) - self.mean) / self.std
        for w, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            h = np.maximum(h @ w + b, 0.0)
        return h @ self.weights[-1] + self.biases[-1]

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        return softmax(self.logits(np.atleast_2d(x)))

    # ------------------------------------------------------------------ persistence
    def to_arrays(self) -> dict[str, np.ndarray]:
        """Weights and biases as float32 when that loses nothing (training runs in
        float32, so the shipped files are half the size), else as they are."""
        out = {"mean": self.mean, "std": self.std, "n_layers": np.array(len(self.weights))}
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            out[f"W{i}"], out[f"b{i}"] = _compact(w), _compact(b)
        return out

    @classmethod
    def from_arrays(cls, arrays) -> MLP:
        n = int(arrays["n_layers"])
        weights = [np.asarray(arrays[f"W{i}"], np.float64) for i in range(n)]
        biases = [np.asarray(arrays[f"b{i}"], np.float64) for i in range(n)]
        for a, b in pairwise(weights):
            if a.shape[1] != b.shape[0]:
                raise ValueError(f"inconsistent layer shapes {a.shape} -> {b.shape}")
        return cls(weights, biases, np.asarray(arrays["mean"]), np.asarray(arrays["std"]))


@dataclass(slots=True)
class Ensemble:
    """Several MLPs on the same features; the probabilities are averaged."""

    members: list[MLP]  # fixed once built (the stacked form below is made from them)
    # (means, stds, weights, biases) with a leading member axis; None: layers that differ
    _stack: tuple | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.members:
            raise ValueError("an ensemble needs at least one member")
        shapes = {(m.n_in, m.n_out) for m in self.members}
        if len(shapes) != 1:
            raise ValueError(f"ensemble members disagree on their shapes: {sorted(shapes)}")
        members = self.members
        if len(members) > 1 and len({tuple(w.shape for w in m.weights) for m in members}) == 1:
            layers = range(len(members[0].weights))
            self._stack = (
                np.stack([m.mean for m in members])[:, None],
                np.stack([m.std for m in members])[:, None],
                [np.stack([m.weights[i] for m in members]) for i in layers],
                [np.stack([m.biases[i] for m in members])[:, None] for i in layers],
            )

    @property
    def n_in(self) -> int:
        return self.members[0].n_in

    @property
    def n_out(self) -> int:
        return self.members[0].n_out

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(x)
        stacked = self._stack
        if stacked is None:
            return sum(m.predict_proba(x) for m in self.members) / len(self.members)
        # every member at once (it runs on every frame): a stacked matmul is one gemm per
        # member, the same arithmetic as the member's own predict_proba, in fewer calls
        means, stds, weights, biases = stacked
        h = (np.asarray(x, np.float64)[None] - means) / stds
        for w, b in zip(weights[:-1], biases[:-1], strict=True):
            h = np.maximum(h @ w + b, 0.0)
        probabilities = softmax(h @ weights[-1] + biases[-1])
        total = probabilities[0]  # sum()'s order: ((p0 + p1) + p2) (0 + p0 is p0 exactly)
        for member in probabilities[1:]:
            total = total + member
        return total / len(self.members)

    def to_arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {"n_members": np.array(len(self.members))}
        for k, member in enumerate(self.members):
            out |= {f"m{k}_{name}": v for name, v in member.to_arrays().items()}
        return out

    @classmethod
    def from_arrays(cls, arrays) -> Ensemble:
        """An ensemble file (``n_members``, ``m<k>_*`` keys) or a single-MLP file."""
        if "n_members" not in arrays:
            return cls([MLP.from_arrays(arrays)])
        n = int(arrays["n_members"])
        members = []
        for k in range(n):
            prefix = f"m{k}_"
            own = {key[len(prefix) :]: arrays[key] for key in arrays if key.startswith(prefix)}
            members.append(MLP.from_arrays(own))
        return cls(members)

"""Minibatch Adam for the numpy MLP (training only; inference is daemon/perception/mlp.py)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from gesture_teleop.daemon.perception.mlp import HIDDEN, MLP, softmax
from threadpoolctl import threadpool_limits


@dataclass(slots=True)
class TrainConfig:
    epochs: int = 60
    batch_size: int = 256
    learning_rate: float = 2e-3
    weight_decay: float = 1e-4
    label_smoothing: float = 0.05
    seed: int = 0
    hidden: tuple[int, ...] = HIDDEN
    log: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1:
            raise ValueError("epochs and batch_size must be >= 1")
        if not 0 < self.learning_rate < 1:
            raise ValueError("learning_rate must be in (0, 1)")
        if not 0 <= self.label_smoothing < 1:
            raise ValueError("label_smoothing must be in [0, 1)")


def train(
    x: np.ndarray,
    y: np.ndarray,
    n_classes: int,
    config: TrainConfig | None = None,
    sample_weight: np.ndarray | None = None,
    init: MLP | None = None,
    progress=None,
) -> MLP:
    """Minibatch Adam on (optionally weighted) cross entropy. Deterministic for a seed.

    ``init``: start from these weights (and keep their input standardisation), e.g. to
    fine-tune the shipped model. ``progress(epoch)`` is called after every epoch.

    Runs in float32 with one BLAS thread: on these small matrices BLAS threads only fight
    each other (one epoch of 113k rows took 12 s with OpenBLAS's default threads, 2.2 s
    with one, and float32 halves that again on the shared 2-core VM)."""
    cfg = config or TrainConfig()
    x = np.asarray(x, np.float64)
    y = np.asarray(y, int)
    weight = np.ones(len(y)) if sample_weight is None else np.asarray(sample_weight, np.float64)
    if init is not None:
        start_model = init
        mean, std = init.mean.copy(), init.std.copy()
    else:
        start_model = MLP.init(x.shape[1], n_classes, cfg.seed, cfg.hidden)
        mean, std = x.mean(axis=0), np.maximum(x.std(axis=0), 1e-6)
    f32 = np.float32
    weights = [w.astype(f32) for w in start_model.weights]
    biases = [b.astype(f32) for b in start_model.biases]
    xs = ((x - mean) / std).astype(f32)
    target = np.full((len(y), n_classes), cfg.label_smoothing / n_classes, f32)
    target[np.arange(len(y)), y] += 1.0 - cfg.label_smoothing
    weight = weight.astype(f32)
    params = [*weights, *biases]
    m = [np.zeros_like(p) for p in params]
    v = [np.zeros_like(p) for p in params]
    rng = np.random.default_rng(cfg.seed + 1)
    b1, b2, eps, step = 0.9, 0.999, 1e-8, 0
    n_layers = len(weights)
    decay = f32(cfg.weight_decay)
    with threadpool_limits(limits=1, user_api="blas"):
        for epoch in range(cfg.epochs):
            order = rng.permutation(len(y))
            lr = cfg.learning_rate * 0.5 * (1 + np.cos(np.pi * epoch / cfg.epochs))  # cosine
            total = 0.0
            for start in range(0, len(y), cfg.batch_size):
                idx = order[start : start + cfg.batch_size]
                acts = [xs[idx]]
                for w, b in zip(weights[:-1], biases[:-1], strict=True):
                    acts.append(np.maximum(acts[-1] @ w + b, f32(0.0)))
                prob = softmax(acts[-1] @ weights[-1] + biases[-1])
                wb = weight[idx] / weight[idx].sum()
                t = target[idx]
                total += float(-(wb * np.log(prob[t > 0.5] + 1e-12)).sum())
                grad = (prob - t) * wb[:, None]
                grads = [None] * (2 * n_layers)
                for layer in range(n_layers - 1, -1, -1):
                    grads[layer] = acts[layer].T @ grad + decay * weights[layer]
                    grads[n_layers + layer] = grad.sum(axis=0)
                    if layer:
                        grad = (grad @ weights[layer].T) * (acts[layer] > 0)
                step += 1
                c1, c2 = lr / (1 - b1**step), 1 / (1 - b2**step)
                for i, g in enumerate(grads):
                    m[i] *= b1
                    m[i] += (1 - b1) * g
                    v[i] *= b2
                    v[i] += (1 - b2) * g * g
                    params[i] -= f32(c1) * m[i] / (np.sqrt(v[i] * f32(c2)) + f32(eps))
            if progress is not None:
                progress(epoch)
            if epoch % 10 == 0 or epoch == cfg.epochs - 1:
                mean_loss = total / max(1, -(-len(y) // cfg.batch_size))
                cfg.log.append(f"epoch {epoch + 1}/{cfg.epochs} loss {mean_loss:.4f} (true class)")
    return MLP(
        [w.astype(np.float64) for w in weights],
        [b.astype(np.float64) for b in biases],
        np.asarray(mean, np.float64),
        np.asarray(std, np.float64),
    )

"""Per-episode feature statistics in LeRobot's form (meta/stats.json, stats/... columns).

For every numeric feature: min, max, mean, std, count and the quantiles q01, q10, q50, q90,
q99 over the episode's frames (per vector element). For a camera: per-channel statistics
of pixel values scaled to [0, 1], shape (3, 1, 1), over a sample of the episode's frames
(as lerobot/datasets/compute_stats.py does). Episodes are combined with their counts as
weights; quantiles are averaged by weight, as LeRobot's aggregate_stats does.
"""

from __future__ import annotations

import numpy as np

QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
IMAGE_SAMPLE_EVERY = 10  # frames
IMAGE_SAMPLE_SIDE = 64  # px: sampled frames are subsampled to about this size


def feature_stats(values: np.ndarray) -> dict[str, np.ndarray]:
    """Statistics over axis 0 of an (N, ...) array."""
    values = np.asarray(values, dtype=np.float64)
    stats = {
        "min": values.min(axis=0),
        "max": values.max(axis=0),
        "mean": values.mean(axis=0),
        "std": values.std(axis=0),
        "count": np.array([len(values)]),
    }
    for name, q in QUANTILES.items():
        stats[name] = np.quantile(values, q, axis=0)
    return stats


def sample_image(rgb: np.ndarray) -> np.ndarray:
    """A small (3, h, w) float copy of a frame for the image statistics."""
    step = max(1, min(rgb.shape[0], rgb.shape[1]) // IMAGE_SAMPLE_SIDE)
    return np.transpose(rgb[::step, ::step], (2, 0, 1)).astype(np.float32) / 255.0


def image_stats(samples: list[np.ndarray]) -> dict[str, np.ndarray]:
    """Per-channel statistics over sampled (3, h, w) frames, each of shape (3, 1, 1)."""
    pixels = np.concatenate([s.reshape(3, -1) for s in samples], axis=1).T  # (P, 3)
    stats = feature_stats(pixels)
    count = stats.pop("count")
    out = {k: v.reshape(3, 1, 1) for k, v in stats.items()}
    out["count"] = np.array([len(samples)]) if len(samples) else count
    return out


def aggregate(per_episode: list[dict[str, dict[str, np.ndarray]]]) -> dict[str, dict]:
    """Dataset statistics from episode statistics (weighted by each episode's count)."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for key in per_episode[0]:
        parts = [ep[key] for ep in per_episode]
        counts = np.array([float(p["count"][0]) for p in parts])
        weights = counts / counts.sum()
        mean = sum(w * p["mean"] for w, p in zip(weights, parts, strict=True))
        second = sum(
            w * (p["std"] ** 2 + p["mean"] ** 2) for w, p in zip(weights, parts, strict=True)
        )
        merged = {
            "min": np.min([p["min"] for p in parts], axis=0),
            "max": np.max([p["max"] for p in parts], axis=0),
            "mean": mean,
            "std": np.sqrt(np.maximum(second - mean**2, 0.0)),
            "count": np.array([int(counts.sum())]),
        }
        for name in QUANTILES:
            merged[name] = sum(w * p[name] for w, p in zip(weights, parts, strict=True))
        out[key] = merged
    return out


def to_lists(stats: dict[str, dict[str, np.ndarray]]) -> dict[str, dict[str, list]]:
    return {k: {s: np.asarray(v).tolist() for s, v in d.items()} for k, d in stats.items()}

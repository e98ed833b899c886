"""Training-time augmentation that models the landmark detector's own errors.

The real rows (Kazuhito00 CSV, traces) come from one MediaPipe model and one person;
at run time the daemon may use the lite hand model, another camera and other hands.
Compared label-free on the shared videos (not the held-out images), the lite model's
landmarks differ from the full model's mostly by (1) the depth spread (lite/full median
1.14, p10-p90 0.66-1.74) and (2) fingers drawn a little shorter, longer or bent (MCP->tip
length ratio p10-p90 0.91-1.09; mean landmark disagreement 2 %, p90 5 % of the hand
size). :func:`augment` makes extra copies of a landmark set with those kinds of error,
all seeded (the defaults are the shipped recipe):

- per-landmark jitter in the image plane, scaled to the hand size;
- per-finger length change and extra bend at the middle joints (in the image plane);
- a small in-plane rotation and an x/y scale (aspect) change;
- a depth gain on samples that have z.

Labels that depend on orientation are re-derived from each real row's shape after the
rotation (rules.py, the same rules as the class definitions); synthetic hands keep the
label of their 3D pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gesture_teleop.training.datasets import LandmarkSet
from gesture_teleop.training.rules import label_by_rules

_FINGERS = np.array([[5, 6, 7, 8], [9, 10, 11, 12], [13, 14, 15, 16], [17, 18, 19, 20]])
_THUMB = np.array([1, 2, 3, 4])


@dataclass(frozen=True, slots=True)
class AugmentConfig:
    copies: int = 1  # augmented copies of every input sample
    jitter: tuple[float, float] = (0.0, 0.03)  # landmark noise sd, share of hand size
    finger_scale: tuple[float, float] = (0.85, 1.08)  # per finger, MCP to tip
    bend_sd_deg: float = 8.0  # extra flexion at PIP and DIP, per finger
    rotation_deg: float = 10.0  # in-plane rotation, uniform +-
    aspect: float = 0.08  # x scaled by 1 +- aspect relative to y
    depth_gain: tuple[float, float] = (0.7, 2.0)  # z factor for samples with depth

    def __post_init__(self) -> None:
        if self.copies < 0:
            raise ValueError("copies must be >= 0")
        if not 0 <= self.jitter[0] <= self.jitter[1]:
            raise ValueError("jitter must be 0 <= low <= high")
        if not 0 < self.finger_scale[0] <= self.finger_scale[1]:
            raise ValueError("finger_scale must be 0 < low <= high")
        if not 0 < self.depth_gain[0] <= self.depth_gain[1]:
            raise ValueError("depth_gain must be 0 < low <= high")
        if self.bend_sd_deg < 0 or self.rotation_deg < 0 or not 0 <= self.aspect < 1:
            raise ValueError("bend_sd_deg, rotation_deg >= 0 and 0 <= aspect < 1")


def _rotate_2d(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate (N, K, 2) vectors by per-sample angles (N,) in radians."""
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    x, y = v[..., 0], v[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def _perturb_fingers(p: np.ndarray, rng: np.random.Generator, cfg: AugmentConfig) -> None:
    """In place: per finger, scale the chain from its MCP and bend it at PIP and DIP."""
    n = len(p)
    for chain in [*_FINGERS, _THUMB]:
        scale = rng.uniform(*cfg.finger_scale, n)[:, None, None]
        base = p[:, chain[0], :2][:, None]
        p[:, chain[1:], :2] = base + (p[:, chain[1:], :2] - base) * scale
        if chain is _THUMB:
            continue
        # flexion direction in the image is unknown; same sign at both joints
        bend = np.radians(rng.normal(0.0, cfg.bend_sd_deg, n))
        for joint in (1, 2):  # PIP, then DIP: rotate everything distal to it
            pivot = p[:, chain[joint], :2][:, None]
            distal = chain[joint + 1 :]
            p[:, distal, :2] = pivot + _rotate_2d(p[:, distal, :2] - pivot, bend)


def augment(data: LandmarkSet, cfg: AugmentConfig, seed: int) -> LandmarkSet:
    """``cfg.copies`` perturbed copies of every sample (not including the originals)."""
    if cfg.copies == 0 or len(data) == 0:
        return LandmarkSet.empty()
    rng = np.random.default_rng(seed)
    copies = data.take(np.tile(np.arange(len(data)), cfg.copies))
    p = copies.points.copy()
    has_depth = copies.has_depth
    n = len(p)
    p -= p[:, :1]
    size = np.linalg.norm(p[:, :, :2], axis=-1).max(axis=1)
    _perturb_fingers(p, rng, cfg)
    angle = np.radians(rng.uniform(-cfg.rotation_deg, cfg.rotation_deg, n))
    p[:, :, :2] = _rotate_2d(p[:, :, :2], angle)
    p[:, :, 0] *= 1.0 + rng.uniform(-cfg.aspect, cfg.aspect, n)[:, None]
    sd = rng.uniform(*cfg.jitter, n) * size
    p[:, :, :2] += rng.normal(0.0, 1.0, (n, 21, 2)) * sd[:, None, None]
    p[:, :, 2] *= np.where(has_depth, rng.uniform(*cfg.depth_gain, n), 1.0)[:, None]
    # Synthetic hands keep their label (from the 3D pose, well inside the rules' margins
    # for a tilt of rotation_deg); real rows are relabelled by the image-plane rules.
    labels = np.where(copies.origin == "synthetic", copies.labels, label_by_rules(p, copies.shapes))
    copies.points = p
    copies.origin = np.full(n, "augmented", dtype=object)
    return copies.relabel(labels)

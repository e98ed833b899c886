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

Labels that depend on orientation are re-checked after the rotation with
:func:`orientation_label_2d` (the same rules as the class definitions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.training.datasets import CLASS_INDEX, LandmarkSet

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


def _angle_from_up(v: np.ndarray) -> np.ndarray:
    """Image-plane angle (degrees) of vectors (N, 2) from image-up (y points down)."""
    return np.degrees(np.arctan2(np.abs(v[:, 0]), -v[:, 1]))


def orientation_label_2d(points: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Labels re-checked against the orientation rules of the class definitions, in the
    image plane: OpenPalm needs wrist->middle tip within 45 deg of up (beyond 65: None),
    PointingUp the index within 40 deg of up (beyond 60: None); -1 = in the gap, drop."""
    out = np.asarray(labels, int).copy()
    for gesture, (a, b), keep, none in (
        (Gesture.OPEN_PALM, (0, 12), 45.0, 65.0),
        (Gesture.POINTING_UP, (5, 8), 40.0, 60.0),
    ):
        mask = out == CLASS_INDEX[gesture]
        angle = _angle_from_up(points[:, b, :2] - points[:, a, :2])
        out[mask & (angle > none)] = CLASS_INDEX[Gesture.NONE]
        out[mask & (angle > keep) & (angle <= none)] = -1
    return out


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
        return LandmarkSet(
            np.zeros((0, 21, 3)), np.zeros(0, bool), np.zeros(0, bool), np.zeros(0, int), ""
        )
    rng = np.random.default_rng(seed)
    p = np.tile(data.points, (cfg.copies, 1, 1)).astype(np.float64)
    right = np.tile(data.right, cfg.copies)
    has_depth = np.tile(data.has_depth, cfg.copies)
    labels = np.tile(data.labels, cfg.copies)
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
    labels = orientation_label_2d(p, labels)
    keep = labels >= 0
    return LandmarkSet(p[keep], right[keep], has_depth[keep], labels[keep], "augmented")

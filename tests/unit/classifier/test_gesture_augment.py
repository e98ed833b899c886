"""augment.py: the landmark-detector error model and the orientation relabelling."""

from __future__ import annotations

import numpy as np
import pytest
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.training import datasets, synth
from gesture_teleop.training.augment import AugmentConfig, augment
from gesture_teleop.training.rules import label_by_rules

IDX = datasets.CLASS_INDEX


def _hands(n: int = 120, seed: int = 4) -> datasets.LandmarkSet:
    return synth.synthesize(n // 6, seed=seed)


def _rotated(points: np.ndarray, degrees: float) -> np.ndarray:
    """Rotate about the wrist in the image plane (positive = clockwise on screen)."""
    a = np.radians(degrees)
    r = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    out = points.copy()
    out[:, :2] = (points[:, :2] - points[0, :2]) @ r.T + points[0, :2]
    return out


def _one(archetype: str, label: Gesture) -> np.ndarray:
    """An upright synthetic hand of ``archetype`` that the geometric rules call ``label``."""
    rng = np.random.default_rng(0)
    while True:
        points, got = synth.synthesize_one(rng, archetype)
        if got is label:
            return points


@pytest.mark.parametrize(
    ("archetype", "label", "degrees", "expected"),
    [
        ("point", Gesture.POINTING_UP, 0, Gesture.POINTING_UP),
        ("point", Gesture.POINTING_UP, 90, Gesture.NONE),  # pointing sideways
        ("point", Gesture.POINTING_UP, 180, Gesture.NONE),  # pointing down
        ("open", Gesture.OPEN_PALM, 100, Gesture.NONE),  # palm not upright
        ("fist", Gesture.CLOSED_FIST, 120, Gesture.CLOSED_FIST),  # any orientation
        ("thumb", Gesture.THUMB_UP, 0, Gesture.THUMB_UP),
        ("thumb", Gesture.THUMB_UP, 180, Gesture.NONE),  # thumbs-down
        ("thumb", Gesture.THUMB_UP, 90, Gesture.NONE),  # thumb sideways
    ],
)
def test_orientation_rules(archetype, label, degrees, expected) -> None:
    hand = _one(archetype, label)
    up = _rotated(hand, degrees)
    # the rule measures from image-up, so first undo the hand's own small tilt
    tip, base = {"point": (8, 5), "thumb": (4, 2)}.get(archetype, (12, 0))
    v = hand[tip, :2] - hand[base, :2]
    tilt = np.degrees(np.arctan2(v[0], -v[1]))
    points = _rotated(up, -tilt)[None]
    got = label_by_rules(points, np.array([IDX[label]]))
    assert got[0] == IDX[expected]


def test_orientation_gap_is_dropped() -> None:
    hand = _one("point", Gesture.POINTING_UP)
    v = hand[8, :2] - hand[5, :2]
    tilt = np.degrees(np.arctan2(v[0], -v[1]))
    got = label_by_rules(_rotated(hand, 50 - tilt)[None], np.array([IDX[Gesture.POINTING_UP]]))
    assert got[0] == -1  # between 40 and 60 degrees: neither PointingUp nor None


def test_augment_is_seeded_and_keeps_what_it_should() -> None:
    data = _hands()
    cfg = AugmentConfig(copies=2)
    a, b, c = augment(data, cfg, seed=1), augment(data, cfg, seed=1), augment(data, cfg, seed=2)
    np.testing.assert_array_equal(a.points, b.points)
    assert not np.allclose(a.points[:10], c.points[:10])
    assert 0.9 * 2 * len(data) <= len(a) <= 2 * len(data)  # only gap rotations are dropped
    assert np.all(np.isfinite(a.points))
    assert np.abs(a.points[:, 0, :2]).max() < 0.2 * np.abs(a.points[:, :, :2]).max()  # ~wrist 0
    # ClosedFist does not depend on orientation: every copy keeps its label
    fist = IDX[Gesture.CLOSED_FIST]
    assert (a.labels == fist).sum() == 2 * (data.labels == fist).sum()
    assert (a.labels == IDX[Gesture.NONE]).sum() >= 2 * (data.labels == IDX[Gesture.NONE]).sum()
    assert set(a.origin) == {"augmented"}
    real = datasets.LandmarkSet(data.points, data.right, data.has_depth, data.labels)
    turned = augment(real, cfg, seed=1)  # real rows: labels follow the image-plane rules
    np.testing.assert_array_equal(turned.labels, label_by_rules(turned.points, turned.shapes))


def test_depth_gain_only_touches_real_depth() -> None:
    data = _hands()
    flat = datasets.LandmarkSet(
        data.points * np.array([1.0, 1.0, 0.0]), data.right, np.zeros(len(data), bool),
        data.labels,
    )  # fmt: skip
    out = augment(flat, AugmentConfig(), seed=3)
    np.testing.assert_array_equal(out.points[:, :, 2], 0.0)
    assert not np.any(out.has_depth)
    only_depth = AugmentConfig(
        jitter=(0, 0), finger_scale=(1, 1), bend_sd_deg=0, rotation_deg=0, aspect=0,
        depth_gain=(1.5, 1.5),
    )  # fmt: skip
    out = augment(data, only_depth, seed=3)
    expected = data.points - data.points[:, :1]
    np.testing.assert_allclose(out.points[:, :, :2], expected[:, :, :2], atol=1e-9)
    np.testing.assert_allclose(out.points[:, :, 2], 1.5 * expected[:, :, 2], atol=1e-9)


def test_finger_perturbation_keeps_the_palm() -> None:
    data = _hands()
    # classes without an orientation rule, so no sample is relabelled or dropped
    keep = np.isin(data.labels, [IDX[Gesture.CLOSED_FIST], IDX[Gesture.THUMB_UP]])
    data = datasets.LandmarkSet(
        data.points[keep], data.right[keep], data.has_depth[keep], data.labels[keep]
    )
    fingers_only = AugmentConfig(jitter=(0, 0), rotation_deg=0, aspect=0, depth_gain=(1, 1))
    out = augment(data, fingers_only, seed=5)
    palm = [0, 1, 5, 9, 13, 17]  # wrist, thumb CMC and the four MCPs do not move
    kept = data.points[:, palm] - data.points[:, :1]
    np.testing.assert_allclose(out.points[:, palm], kept, atol=1e-9)
    tips = out.points[:, [8, 12, 16, 20], :2]
    assert not np.allclose(tips, (data.points - data.points[:, :1])[:, [8, 12, 16, 20], :2])


def test_zero_copies_and_validation() -> None:
    assert len(augment(_hands(), AugmentConfig(copies=0), seed=0)) == 0
    for bad in (
        {"copies": -1},
        {"jitter": (0.05, 0.01)},
        {"finger_scale": (0.0, 1.0)},
        {"depth_gain": (2.0, 1.0)},
        {"aspect": 1.5},
        {"bend_sd_deg": -1.0},
    ):
        with pytest.raises(ValueError):
            AugmentConfig(**bad)

"""Feature invariances (and the one non-invariance that keeps classes apart)."""

from __future__ import annotations

import numpy as np
import pytest
from gesture_teleop.daemon.perception import features as feats
from gesture_teleop.daemon.perception.features import (
    FEATURE_SIZE,
    FEATURE_SIZES,
    hand_features,
    hand_features_batch,
)
from gesture_teleop.training import handmodel as hm
from gesture_teleop.training import synth


def _hand(archetype: str, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    while True:
        points, label = synth.synthesize_one(rng, archetype)
        if label is not None:
            return points


def test_size_and_finite() -> None:
    f = hand_features(_hand("open", 0), right=True)
    assert f.shape == (FEATURE_SIZE,)
    assert np.all(np.isfinite(f))


def test_translation_and_scale_invariant() -> None:
    points = _hand("thumb", 1)
    moved = points * 2.7 + np.array([123.0, -45.0, 9.0])
    np.testing.assert_allclose(
        hand_features(points, right=True), hand_features(moved, right=True), atol=1e-9
    )


def test_left_hand_is_mirrored_to_right() -> None:
    right = _hand("gun", 2)
    left = right * np.array([-1.0, 1.0, 1.0]) + np.array([640.0, 0.0, 0.0])  # mirror image
    np.testing.assert_allclose(
        hand_features(right, right=True), hand_features(left, right=False), atol=1e-9
    )
    # ...and the chirality flag matters: the mirrored hand read as a right hand differs.
    assert np.abs(hand_features(left, right=True) - hand_features(right, right=True)).max() > 0.1


@pytest.mark.parametrize("version", [1, 2, 3])
def test_not_rotation_invariant_thumb_up_vs_down(version) -> None:
    """Thumbs-down is thumbs-up turned 180 deg in the image: the features must differ,
    or ThumbUp could not be told from a thumbs-down (None)."""
    up = _hand("thumb", 3)
    c = up[0]
    down = (up - c) * np.array([-1.0, -1.0, 1.0]) + c  # in-plane 180 deg rotation
    a, b = (hand_features(h, right=True, version=version) for h in (up, down))
    assert np.abs(a - b).max() > 0.5
    if version < 3:  # the coordinates themselves are in the image frame
        assert np.abs(a - b)[:40].max() > 0.5


def test_version_3_reads_the_shape_in_the_hand_frame() -> None:
    """Version 3: the coordinates (first 40 values) are in the hand's own frame, so a
    hand turned in the image keeps them; only the directions in the image change."""
    hand = _hand("fist", 4)
    c = hand[0]
    for deg in (30.0, 90.0, 180.0):
        r = np.radians(deg)
        rot = np.array([[np.cos(r), -np.sin(r), 0.0], [np.sin(r), np.cos(r), 0.0], [0, 0, 1]])
        turned = (hand - c) @ rot.T + c
        a = hand_features(hand, right=True, version=3)
        b = hand_features(turned, right=True, version=3)
        np.testing.assert_allclose(a[:40], b[:40], atol=1e-9)
        assert np.abs(a[60:62] - b[60:62]).max() > 0.3  # the hand axis in the image
    assert len(a) == FEATURE_SIZES[3]


def test_thumb_separates_thumb_up_from_fist() -> None:
    """The same fist with the thumb tucked or raised: the features differ, and mostly in
    the thumb's coordinates (the other fingers are identical)."""
    flexed = np.radians([[80.0, 100.0, 60.0]] * 4)
    fist = hm.HandPose(
        flexed,
        thumb_spread=np.radians(15),
        thumb_palmar=np.radians(50),
        thumb_flex=np.radians([45.0, 30.0]),
        thumb_bend_dir=np.radians(25),
    )
    thumb_up = hm.HandPose(
        flexed,
        thumb_spread=np.radians(70),
        thumb_palmar=np.radians(10),
        thumb_flex=np.radians([5.0, 5.0]),
    )
    view = hm.rotation(np.radians(-70), np.radians(60), 0.0)  # fingers sideways, thumb up
    camera = hm.Camera()

    def feats(pose: hm.HandPose) -> np.ndarray:
        cam = hm.forward_kinematics(pose) @ view.T + np.array([0.0, 0.0, 600.0])
        return hand_features(camera.project(cam), right=True)

    a, b = feats(fist), feats(thumb_up)
    thumb = np.abs(a - b)[2:8]  # landmarks 2..4 (x, y) in the 2D block (wrist dropped)
    others = np.abs(a - b)[8:40]
    assert thumb.max() > 0.4
    assert thumb.mean() > 3 * others.mean()


@pytest.mark.parametrize("version", [1, 2])
def test_depth_block_zeroed_without_depth(version) -> None:
    points = _hand("open", 5)
    with_z = hand_features(points, right=True, has_depth=True, version=version)
    without = hand_features(points, right=True, has_depth=False, version=version)
    assert len(with_z) == FEATURE_SIZES[version]
    assert without[72] == 0.0 and with_z[72] == 1.0  # the depth flag
    np.testing.assert_array_equal(without[40:60], 0.0)
    np.testing.assert_allclose(with_z[:40], without[:40])
    if version == 2:  # thumb-to-tips and tip reach in 3D are zeroed, the 2D ones are kept
        depth_only = np.r_[77:81, 88:93]
        np.testing.assert_array_equal(without[depth_only], 0.0)
        assert np.abs(with_z[depth_only]).min() > 0.0
        kept = np.setdiff1d(np.arange(73, 103), depth_only)
        np.testing.assert_allclose(with_z[kept], without[kept])


def test_version_2_names_the_class_geometry() -> None:
    """A ring of thumb and index (OK) has its thumb tip on the index tip; an open palm
    does not, and in the image its index points up."""
    ok, palm = _hand("ok", 7), _hand("open", 7)
    f_ok, f_palm = (hand_features(h, right=True, version=2) for h in (ok, palm))
    assert f_ok[73] < 0.5 * f_palm[73]  # thumb tip to index tip, 2D
    assert f_palm[100] < -0.7  # index direction, y component (image y points down)


def test_bad_input_is_rejected() -> None:
    with pytest.raises(ValueError, match="21, 3"):
        hand_features_batch(np.zeros((1, 20, 3)), [True], [True])
    bad = _hand("open", 6)
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        hand_features(bad, right=True)


def _v3_block_by_block(points: np.ndarray, right: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Version 3 one block at a time, as it was defined (and the shipped weights trained):
    the reference the per-frame form must equal bit for bit."""
    unit = feats._unit
    p = np.array(points, dtype=np.float64, copy=True)
    p[~right, :, 0] *= -1.0
    p -= p[:, :1]
    p /= np.maximum(np.linalg.norm(p[:, :, :2], axis=-1).max(axis=1), 1e-9)[:, None, None]
    p[~depth, :, 2] = 0.0
    p[:, :, 2] = p[:, :, 2].clip(-2.0, 2.0)
    flag = depth.astype(np.float64)[:, None]
    palm = p[:, [0, 5, 9, 13, 17]].mean(axis=1)
    p2, n = p[:, :, :2], len(p)
    axis = unit(p2[:, [5, 9, 13, 17]].mean(axis=1))
    ax, ay = axis[:, 0:1], axis[:, 1:2]
    q = np.stack([-ay * p2[..., 0] + ax * p2[..., 1], -ax * p2[..., 0] - ay * p2[..., 1]], -1)
    digits = feats._DIGITS

    def cosines(points):
        bones = unit(np.diff(points[:, digits], axis=2))
        return (bones[:, :, :-1] * bones[:, :, 1:]).sum(axis=-1).reshape(n, -1)

    width = np.maximum(np.linalg.norm(q[:, 5] - q[:, 17], axis=-1), 1e-3)[:, None]
    blocks = [
        q[:, 1:].reshape(n, -1),
        p[:, 1:, 2],
        axis,
        unit(p2[:, 12]),
        unit(p2[:, digits[:, 4]] - p2[:, digits[:, 2]]).reshape(n, -1),
        feats._straightness(p2),
        feats._straightness(p) * flag,
        np.linalg.norm(p2[:, 4] - palm[:, :2], axis=-1)[:, None],
        np.linalg.norm(p[:, 4] - palm, axis=-1)[:, None] * flag,
        *feats._extra_v2(p, flag, palm)[:6],
        cosines(p2),
        cosines(p) * flag,
        ((q[:, [4, 3]] - q[:, 5:6]) / width[:, :, None]).reshape(n, -1).clip(-4.0, 4.0),
        flag,
    ]
    return np.concatenate(blocks, axis=1)


def test_version_3_per_frame_form_is_bit_for_bit_the_definition() -> None:
    """The classifier's per-frame features (few numpy calls) equal the block-by-block
    definition exactly, so the shipped weights see the same inputs: synthesized hands
    of several archetypes, both chiralities, with and without depth, and degenerate ones."""
    rng = np.random.default_rng(11)
    hands = [_hand(a, k) for k, a in enumerate(list(synth.ARCHETYPES)[::4])]
    hands += [rng.normal(size=(21, 3)) * s for s in (1e-3, 0.1, 1.0, 100.0)]
    flat = rng.normal(size=(21, 3))
    flat[1:] = flat[0]  # every point on the wrist
    narrow = rng.normal(size=(21, 3))
    narrow[5] = narrow[17]  # no palm width
    hands += [flat, narrow]
    points = np.stack(hands)
    for right in (np.ones(len(points), bool), rng.random(len(points)) < 0.5):
        for depth in (np.ones(len(points), bool), rng.random(len(points)) < 0.5):
            expected = _v3_block_by_block(points, right, depth)
            got = hand_features_batch(points, right, depth, 3)
            assert got.shape == (len(points), FEATURE_SIZES[3])
            assert np.array_equal(got, expected)
            for k in range(len(points)):  # one hand at a time, as a one-hand frame
                one = hand_features_batch(points[k : k + 1], right[k : k + 1], depth[k : k + 1])
                assert np.array_equal(one[0], expected[k])

"""The kinematic hand used to synthesise ThumbUp, FingerGun and None samples."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.training import handmodel as hm
from gesture_teleop.training import synth

# Landmarks and pixels of 24 random poses on sampled skeletons (plus the default pose), as
# the model gave them before the synthesis and tracegen hand models were merged.
REFERENCE = Path(__file__).with_name("handmodel_reference.npz")


def test_bone_lengths_are_kept_whatever_the_angles() -> None:
    rng = np.random.default_rng(0)
    sk = hm.Skeleton.sample(rng)
    pose = hm.HandPose(rng.uniform(0, 1.5, (4, 3)), rng.uniform(-0.2, 0.2, 4), 0.7, 0.3,
                       rng.uniform(0, 1, 2), 0.5)  # fmt: skip
    p = hm.forward_kinematics(pose, sk)
    for f, chain in enumerate(hm.FINGERS):
        lengths = np.linalg.norm(np.diff(p[list(chain)], axis=0), axis=1)
        np.testing.assert_allclose(lengths, sk.phalanges[f])
    thumb = np.linalg.norm(np.diff(p[list(hm.THUMB)], axis=0), axis=1)
    np.testing.assert_allclose(thumb, sk.thumb_bones)


def test_the_synthesis_skeleton_matches_the_reference() -> None:
    ref = np.load(REFERENCE)
    for i in range(len(ref["points"])):
        spread, palmar, mcp, ip, bend_dir = ref["thumb"][i]
        pose = hm.HandPose(ref["finger_flex"][i], ref["finger_abduction"][i], spread, palmar,
                           np.array([mcp, ip]), bend_dir)  # fmt: skip
        sk = hm.Skeleton(ref["mcp_positions"][i], ref["phalanges"][i], ref["thumb_cmc"][i],
                         ref["thumb_bones"][i])  # fmt: skip
        points = hm.forward_kinematics(pose, sk)
        np.testing.assert_allclose(points, ref["points"][i], rtol=0, atol=1e-9)
        focal, depth = ref["focal_depth"][i]
        cam = (points - points[hm.WRIST]) @ hm.rotation(*ref["view"][i]).T + [0.0, 0.0, depth]
        pixels = hm.Camera(640, 480, float(focal)).project(cam, depth_gain=0.6)
        np.testing.assert_allclose(pixels, ref["pixels"][i], rtol=0, atol=1e-9)
    default = hm.forward_kinematics(hm.HandPose(np.zeros((4, 3))))
    np.testing.assert_allclose(default, ref["default_points"], rtol=0, atol=1e-9)


def test_planar_skeleton_keeps_its_bone_lengths_and_rays() -> None:
    rng = np.random.default_rng(1)
    lengths = rng.uniform(0.02, 0.05, (5, 4))
    angles = rng.uniform(0.0, 1.2, (5, 3))
    points = hm.forward_kinematics(hm.HandPose.planar(angles), hm.Skeleton.planar(lengths))
    np.testing.assert_allclose(hm.bone_lengths(points), lengths)
    rest = hm.forward_kinematics(hm.HandPose.planar(np.zeros((5, 3))), hm.Skeleton.planar(lengths))
    rays = np.degrees(np.arctan2(rest[[4, 8, 12, 16, 20], 0], rest[[4, 8, 12, 16, 20], 1]))
    np.testing.assert_allclose(rays, hm.PLANAR_RAYS_DEG)  # straight digits lie on their rays
    assert np.allclose(rest[:, 2], 0.0)


def test_flexion_curls_towards_the_palm() -> None:
    straight = hm.forward_kinematics(hm.HandPose(np.zeros((4, 3))))
    curled = hm.forward_kinematics(hm.HandPose(np.full((4, 3), 1.3)))
    assert np.all(straight[[8, 12, 16, 20], 2] == 0.0)
    assert np.all(curled[[8, 12, 16, 20], 2] > 20.0)  # palmar side, mm
    assert np.all(curled[[8, 12, 16, 20], 1] < straight[[8, 12, 16, 20], 1] - 40.0)


def test_rotation_is_proper_and_palm_faces_camera() -> None:
    r = hm.rotation(0.3, -0.5, 0.2)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(r), 1.0)
    r0 = hm.rotation(0.0, 0.0, 0.0)
    np.testing.assert_allclose(r0 @ [0, 0, 1.0], [0, 0, -1.0])  # palmar -> towards camera
    np.testing.assert_allclose(r0 @ [0, 1.0, 0], [0, -1.0, 0])  # fingers -> image up


def test_labels_follow_geometry() -> None:
    up = np.zeros((21, 3))
    up[5], up[8] = [0, 0, 0], [0, -80, 0]  # index pointing up
    up[2], up[4] = [0, 0, 0], [60, 0, 0]  # thumb sideways
    assert synth.label_pose("point", up) is Gesture.POINTING_UP
    assert synth.label_pose("thumb", up) is Gesture.NONE  # thumb not up
    gun = up.copy()
    gun[8], gun[4] = [-80, 0, 0], [0, -60, 0]  # index sideways, thumb up
    assert synth.label_pose("gun", gun) is Gesture.FINGER_GUN
    assert synth.label_pose("thumb", gun) is Gesture.THUMB_UP
    down = gun * np.array([1, -1, 1])
    assert synth.label_pose("thumb", down) is Gesture.NONE  # thumbs-down


def test_synthesize_is_balanced_and_seeded() -> None:
    a = synth.synthesize(30, seed=3)
    b = synth.synthesize(30, seed=3)
    assert np.bincount(a.labels).tolist() == [30] * 6
    np.testing.assert_array_equal(a.points, b.points)


def test_the_thumb_over_the_fingers_fist_rests_on_the_index_not_its_tip() -> None:
    """fist_over: the thumb's angles are solved until its tip rests on the index's
    middle phalanx (the fist with the thumb wrapped over the fingers), not on the index
    tip as in a pinch; the shape is a ClosedFist at any orientation, a pinch is None."""
    rng = np.random.default_rng(4)
    sk = hm.Skeleton.sample(rng)
    flexed = hm.HandPose(finger_flex=np.radians([[70.0, 90.0, 50.0]] * 4),
                         thumb_spread=np.radians(15), thumb_palmar=np.radians(45),
                         thumb_flex=np.radians([40.0, 25.0]))  # fmt: skip
    over = synth.touch_index(flexed, sk, target=synth.index_middle_phalanx)
    assert over is not None
    p = hm.forward_kinematics(over, sk)
    assert np.linalg.norm(p[4] - (p[6] + p[7]) / 2) < 6.0
    assert np.linalg.norm(p[4] - p[8]) > 10.0
    for name in ("fist_over", "fist_over_loose"):
        gaps = []
        for _ in range(8):
            px, label = synth.synthesize_one(rng, name)
            assert label is Gesture.CLOSED_FIST
            size = np.linalg.norm(px[:, :2] - px[0, :2], axis=1).max()
            gaps.append(np.linalg.norm(px[4, :2] - px[8, :2]) / size)
        assert 0.1 < np.median(gaps) < 0.35  # beside the index tip, not on it (a pinch)
    _, label = synth.synthesize_one(rng, "pinch")
    assert label is Gesture.NONE
    # only with thumb_over_fists (off in the shipped recipe)
    tags = set(synth.synthesize(8, seed=1, thumb_over_fists=True).tag)
    assert {"synthetic fist_over", "synthetic fist_upright"} <= tags

"""Real hands with depth tilted out of the image plane (repose.tilted): the depth gain
is recovered, the other side of a hand is its mirror image with the chirality flipped,
and the tilted copies keep their person and are labelled by the orientation rules."""

from __future__ import annotations

import numpy as np
import pytest
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.training import handmodel as hm
from gesture_teleop.training import synth
from gesture_teleop.training.datasets import CLASS_INDEX, LandmarkSet
from gesture_teleop.training.repose import TiltConfig, depth_gain, tilt_points, tilted
from gesture_teleop.training.rules import label_by_rules


def _hands(n: int, archetype: str = "fist", seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array([synth.synthesize_one(rng, archetype)[0] for _ in range(n)])


def test_depth_gain_recovers_a_compressed_depth() -> None:
    """A kinematic hand turned so that its bones reach into the camera, with z squeezed
    by 0.6 as MediaPipe's is: the fitted gain is about 0.6, and about 1 unsqueezed."""
    pose = hm.HandPose(finger_flex=np.radians([[40.0, 60.0, 30.0]] * 4))
    view = hm.rotation(np.radians(50), np.radians(30), 0.0)
    hand = hm.forward_kinematics(pose) @ view.T
    squeezed = hand * np.array([1.0, 1.0, 0.6])
    assert depth_gain(squeezed[None])[0] == pytest.approx(0.6, abs=0.1)
    assert depth_gain(hand[None])[0] == pytest.approx(1.0, abs=0.15)


def test_the_other_side_is_the_mirror_image() -> None:
    points = _hands(5)
    half_turn = tilt_points(points, 0.0, 180.0)
    wrist = points[:, :1]
    np.testing.assert_allclose(
        half_turn - wrist, (points - wrist) * np.array([-1.0, 1.0, -1.0]), atol=1e-9
    )
    assert np.allclose(tilt_points(points, 0.0, 0.0), points)


def test_tilted_copies_flip_chirality_keep_person_and_follow_the_rules() -> None:
    n = 40
    points = np.concatenate([_hands(n, "fist", 1), _hands(n, "thumb", 2)])
    shapes = np.repeat([CLASS_INDEX[Gesture.CLOSED_FIST], CLASS_INDEX[Gesture.THUMB_UP]], n)
    data = LandmarkSet(
        points, np.ones(2 * n, bool), np.r_[np.ones(2 * n - 4, bool), np.zeros(4, bool)],
        shapes, person="someone", variant="full", tag=np.where(shapes == 1, "fist", "thumb"),
    )  # fmt: skip
    mirrored = tilted(data, TiltConfig(copies=1, pitch_deg=0.0, yaw_deg=0.0, other_side=1.0), 0)
    assert len(mirrored) <= 2 * n - 4  # only hands with depth are tilted
    assert not mirrored.right.any() and set(mirrored.person) == {"someone"}
    assert set(mirrored.origin) == {"reposed"}
    out = tilted(data, TiltConfig(copies=3), seed=5)
    np.testing.assert_array_equal(out.labels, label_by_rules(out.points, out.shapes))
    fists = out.shapes == CLASS_INDEX[Gesture.CLOSED_FIST]
    assert (out.labels[fists] == CLASS_INDEX[Gesture.CLOSED_FIST]).all()
    assert 0 < out.right.sum() < len(out)  # seen from both sides
    with pytest.raises(ValueError, match="tilt"):
        TiltConfig(copies=-1)

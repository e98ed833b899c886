"""Gesture features from 21 hand landmarks.

Input points are pixel-proportional (x and z scaled by the image width, y by the
height; see :func:`to_pixel_units`), so the hand's shape is not squashed by the
image aspect ratio. The feature vector is:

- handedness-normalised: a left hand (as it appears in the image) is mirrored in x
  so every hand looks like a right one;
- wrist-relative and scale-normalised: divided by the largest wrist-to-landmark
  distance in the image plane, so distance to the camera and hand size drop out;
- rotation-*aware*, not invariant: the image "up" direction is kept, because ThumbUp
  vs ClosedFist (and thumbs-down) and FingerGun vs PointingUp differ by which way the
  thumb and index point. In-plane tilt robustness comes from training augmentation;
- version 1 (73 values, the seed-000 MLP): 2D coordinates (40) + depth (20) +
  per-finger straightness in 2D (5) and 3D (5) + thumb-tip-to-palm distance (2D, 3D) +
  a depth flag. The depth block is zeroed when z is unknown (Kazuhito00 CSV rows,
  2D-only traces) and the flag tells the MLP so;
- version 2 (103 values) adds what the class definitions are about, made explicit so
  that they carry over to hands of other people: thumb tip to each fingertip (2D, 3D)
  and to the index PIP and MCP (pinch, OK, O), how far each fingertip is from the wrist
  compared with its base joint (2D, 3D: extended or curled whichever way the finger
  points, also with the knuckles to the camera), each fingertip's distance to the palm
  centre, and the unit directions of thumb, index and hand in the image (which way
  they point decides ThumbUp against thumbs-down, FingerGun against PointingUp);
- version 3 (145 values) keeps the measures of version 2 but reads the shape in the
  **hand's own frame**: the 2D coordinates are turned so that the wrist -> knuckles axis
  points up, so a fist, a four or an OK looks the same at any camera roll and what one
  person shows upright carries over to another's tilted hand. Where the hand points is
  then given only by unit directions in the image (the hand axis, wrist -> middle tip,
  each digit's base -> tip), which is all the orientation rules look at. It adds the
  bend at every joint (cosines, 2D and 3D: curl measures that do not depend on which
  side of the hand faces the camera) and the thumb tip and IP joint in palm widths from
  the index knuckle (the thumb across the palm in a four, beside it in an open palm).
"""

from __future__ import annotations

import numpy as np
from gesture_teleop.daemon.perception.types import N_HAND_LANDMARKS

FEATURE_VERSION = 3  # the default for new models; every version below stays loadable
_CHAINS = np.array(
    [[1, 2, 3, 4], [5, 6, 7, 8], [9, 10, 11, 12], [13, 14, 15, 16], [17, 18, 19, 20]]
)
FEATURE_SIZES = {
    1: 20 * 2 + 20 + 5 + 5 + 2 + 1,
    2: 73 + 8 + 2 + 10 + 4 + 6,
    3: 40 + 20 + 14 + 10 + 2 + 8 + 2 + 10 + 4 + 30 + 4 + 1,
}
FEATURE_SIZE = FEATURE_SIZES[FEATURE_VERSION]
_DEPTH_CLIP = 2.0
_TIPS = np.array([8, 12, 16, 20])
_BASES = np.array([5, 9, 13, 17])
_DIGITS = np.array([[0, 1, 2, 3, 4], *[[0, b, b + 1, b + 2, b + 3] for b in _BASES]])
_THUMB_SPAN = 4.0  # clip for the thumb's position in palm widths


def aspect_from_world(landmarks: np.ndarray, world: np.ndarray) -> float:
    """Image width/height estimated from how normalised x, y scale against metric x, y."""
    x, y = landmarks[:, 0] - landmarks[:, 0].mean(), landmarks[:, 1] - landmarks[:, 1].mean()
    wx, wy = world[:, 0] - world[:, 0].mean(), world[:, 1] - world[:, 1].mean()
    sx, sy = (x @ wx) / max(wx @ wx, 1e-12), (y @ wy) / max(wy @ wy, 1e-12)
    if sx <= 1e-9 or sy <= 1e-9:
        return 1.0
    return float(np.clip(sy / sx, 0.25, 4.0))


def to_pixel_units(
    landmarks: np.ndarray,
    world: np.ndarray | None = None,
    image_size: tuple[int, int] | None = None,
) -> np.ndarray:
    """Normalised image landmarks -> pixel-proportional (x, z by width, y by height).

    Uses ``image_size`` if given, else the aspect estimated from world landmarks, else
    square pixels."""
    lm = np.asarray(landmarks, float)
    if image_size is not None:
        aspect = image_size[0] / image_size[1]
    elif world is not None:
        aspect = aspect_from_world(lm, np.asarray(world, float))
    else:
        aspect = 1.0
    return lm * np.array([aspect, 1.0, aspect])


def _straightness(points: np.ndarray) -> np.ndarray:
    """(N, 5): chord / path length of each finger from its base joint to the tip (1 = straight)."""
    chain = points[:, _CHAINS]  # (N, 5, 4, D)
    path = np.linalg.norm(np.diff(chain, axis=2), axis=-1).sum(axis=2)
    chord = np.linalg.norm(chain[:, :, 3] - chain[:, :, 0], axis=-1)
    return chord / np.maximum(path, 1e-9)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _extra_v2(p: np.ndarray, flag: np.ndarray, palm: np.ndarray) -> list[np.ndarray]:
    """The version-2 blocks (p: normalised, mirrored, wrist at the origin)."""
    p2 = p[:, :, :2]
    thumb_tips_2d = np.linalg.norm(p2[:, _TIPS] - p2[:, 4:5], axis=-1)
    thumb_tips_3d = np.linalg.norm(p[:, _TIPS] - p[:, 4:5], axis=-1) * flag
    thumb_index = np.linalg.norm(p2[:, [6, 5]] - p2[:, 4:5], axis=-1)
    reach = np.concatenate([_TIPS, [4]])
    base = np.concatenate([_BASES, [2]])
    ext_2d = np.linalg.norm(p2[:, reach], axis=-1) / np.maximum(
        np.linalg.norm(p2[:, base], axis=-1), 1e-6
    )
    ext_3d = np.linalg.norm(p[:, reach], axis=-1) / np.maximum(
        np.linalg.norm(p[:, base], axis=-1), 1e-6
    )
    tips_palm = np.linalg.norm(p2[:, _TIPS] - palm[:, None, :2], axis=-1)
    directions = np.concatenate(
        [_unit(p2[:, 4] - p2[:, 2]), _unit(p2[:, 8] - p2[:, 5]), _unit(p2[:, 9])], axis=1
    )
    return [
        thumb_tips_2d,
        thumb_tips_3d,
        thumb_index,
        ext_2d.clip(0.0, 3.0),
        ext_3d.clip(0.0, 3.0) * flag,
        tips_palm,
        directions,
    ]


# Version 3 in few numpy calls (it runs on every frame): every distance it uses is one row
# of two gathers, and every unit vector one row of another. Each value is computed with
# the same operations in the same order as the one-block-at-a-time form (the sum of
# squares over x, y, then + z; the means and the bone sums in the same order), so the
# features are bit for bit those of that form (kept as the reference in
# tests/unit/classifier/test_gesture_features.py) and the shipped weights read them alike.
_PALM = 21  # index of the palm centre appended to the 21 landmarks
_CHORDS = _CHAINS[:, [3, 0]]  # (5, 2): base joint -> tip of each finger
_STEPS = np.stack([_CHAINS[:, 1:], _CHAINS[:, :-1]], axis=-1).reshape(15, 2)  # along each
_REACH = np.concatenate([_TIPS, [4]])
_REACH_BASE = np.concatenate([_BASES, [2]])
# (end, start) pairs whose distance v3 reads in 2D and 3D
_PAIRS = np.concatenate(
    [
        _STEPS,  # 0:15 finger path segments
        _CHORDS,  # 15:20 finger chords
        [[4, _PALM]],  # 20 thumb tip to the palm centre
        np.stack([_TIPS, np.full(4, 4)], axis=-1),  # 21:25 thumb tip to the fingertips
        [[6, 4], [5, 4]],  # 25:27 thumb tip to index PIP, MCP (2D only)
        np.stack([_REACH, np.zeros(5, int)], axis=-1),  # 27:32 reach from the wrist
        np.stack([_REACH_BASE, np.zeros(5, int)], axis=-1),  # 32:37 base joints' reach
        np.stack([_TIPS, np.full(4, _PALM)], axis=-1),  # 37:41 fingertips to the palm
    ]
)
_PAIR_ENDS, _PAIR_STARTS = _PAIRS[:, 0].copy(), _PAIRS[:, 1].copy()
_BONES = _DIGITS[:, 1:].copy(), _DIGITS[:, :-1].copy()  # (5, 4) ends and starts of bones
_PALM_POINTS = np.array([0, 5, 9, 13, 17])
_DIGIT_TIPS, _DIGIT_MIDS = _DIGITS[:, 4].copy(), _DIGITS[:, 2].copy()
_add = np.add.reduce  # what .sum() and .mean() call, without their Python wrappers


def _clip(a: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return np.minimum(np.maximum(a, lo), hi)  # what .clip() computes, without its wrapper


def _lengths(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lengths of 3-vectors ``d`` (..., 3): in the image plane and in 3D."""
    sq = d * d
    s2 = sq[..., 0] + sq[..., 1]
    return np.sqrt(s2), np.sqrt(s2 + sq[..., 2])


def _features_v3(p: np.ndarray, flag: np.ndarray, palm: np.ndarray) -> list[np.ndarray]:
    """Version 3 (p: normalised, mirrored, wrist at the origin)."""
    n = len(p)
    pp = np.concatenate([p, palm[:, None]], axis=1)  # (N, 22, 3)
    n2, n3 = _lengths(pp[:, _PAIR_ENDS] - pp[:, _PAIR_STARTS])
    p2 = p[:, :, :2]
    # unit vectors in the image: the hand axis, wrist -> middle tip, each digit's direction
    axis_v = _add(p2[:, _BASES], axis=1) / len(_BASES)
    vecs = np.concatenate(
        [axis_v[:, None], p2[:, 12:13], p2[:, _DIGIT_TIPS] - p2[:, _DIGIT_MIDS]], axis=1
    )
    units = vecs / np.maximum(np.sqrt(_add(vecs * vecs, axis=-1)), 1e-9)[..., None]
    axis = units[:, 0]
    ax, ay = axis[:, 0:1], axis[:, 1:2]
    x, y = p2[..., 0], p2[..., 1]
    # turned so that the wrist -> knuckles axis points up (image y down): a rotation
    q = np.stack([-ay * x + ax * y, -ax * x - ay * y], axis=-1)
    dq = q[:, 5] - q[:, 17]
    width = np.maximum(np.sqrt(_add(dq * dq, axis=-1)), 1e-3)[:, None]
    thumb_in_palm = ((q[:, [4, 3]] - q[:, 5:6]) / width[:, :, None]).reshape(n, -1)
    # bends: both readings of every bone from one set of differences
    bones = pp[:, _BONES[0]] - pp[:, _BONES[1]]  # (N, 5, 4, 3)
    b2, b3 = _lengths(bones)
    u2 = bones[..., :2] / np.maximum(b2, 1e-9)[..., None]
    u3 = bones / np.maximum(b3, 1e-9)[..., None]
    cos2 = _add(u2[:, :, :-1] * u2[:, :, 1:], axis=-1).reshape(n, -1)
    cos3 = _add(u3[:, :, :-1] * u3[:, :, 1:], axis=-1).reshape(n, -1)
    path2, path3 = (
        _add(n2[:, :15].reshape(n, 5, 3), axis=2),
        _add(n3[:, :15].reshape(n, 5, 3), axis=2),
    )
    return [
        q[:, 1:].reshape(n, -1),
        p[:, 1:, 2],
        axis,
        units[:, 1],
        units[:, 2:].reshape(n, -1),
        n2[:, 15:20] / np.maximum(path2, 1e-9),
        n3[:, 15:20] / np.maximum(path3, 1e-9) * flag,
        n2[:, 20:21],
        n3[:, 20:21] * flag,
        n2[:, 21:25],
        n3[:, 21:25] * flag,
        n2[:, 25:27],
        _clip(n2[:, 27:32] / np.maximum(n2[:, 32:37], 1e-6), 0.0, 3.0),
        _clip(n3[:, 27:32] / np.maximum(n3[:, 32:37], 1e-6), 0.0, 3.0) * flag,
        n2[:, 37:41],
        cos2,
        cos3 * flag,
        _clip(thumb_in_palm, -_THUMB_SPAN, _THUMB_SPAN),
        flag,
    ]


def _normalised(
    p: np.ndarray, right: np.ndarray, depth: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """In place: mirrored to a right hand, wrist at the origin, scaled by the farthest
    landmark in the image, z zeroed without depth and clipped. Returns (p, flag, palm).
    Written in few numpy calls (every frame), bit for bit what the norm/mean/clip forms give."""
    p[:, :, 0] *= np.where(right, 1.0, -1.0)[:, None]
    p -= p[:, :1]
    sq = p[:, :, :2] * p[:, :, :2]
    scale = np.sqrt(sq[..., 0] + sq[..., 1]).max(axis=1)
    p /= np.maximum(scale, 1e-9)[:, None, None]
    z = np.where(depth[:, None], p[:, :, 2], 0.0)
    p[:, :, 2] = _clip(z, -_DEPTH_CLIP, _DEPTH_CLIP)
    flag = depth.astype(np.float64)[:, None]
    palm = _add(p[:, _PALM_POINTS], axis=1) / len(_PALM_POINTS)
    return p, flag, palm


def hand_features_batch(
    points: np.ndarray, right: np.ndarray, has_depth: np.ndarray, version: int = FEATURE_VERSION
) -> np.ndarray:
    """Features for N hands: points (N, 21, 3) pixel-proportional, right (N,) bool
    (chirality as seen in the image), has_depth (N,) bool. Returns
    (N, FEATURE_SIZES[version])."""
    if version not in FEATURE_SIZES:
        raise ValueError(f"unknown feature version {version}")
    p = np.array(points, dtype=np.float64, copy=True)
    if p.ndim != 3 or p.shape[1:] != (N_HAND_LANDMARKS, 3):
        raise ValueError(f"expected (N, 21, 3) landmarks, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("landmarks contain NaN or inf")
    right = np.asarray(right, bool).reshape(-1)
    depth = np.asarray(has_depth, bool).reshape(-1)
    p, flag, palm = _normalised(p, right, depth)
    if version >= 3:
        return np.concatenate(_features_v3(p, flag, palm), axis=1)
    thumb_palm_2d = np.linalg.norm(p[:, 4, :2] - palm[:, :2], axis=-1)[:, None]
    thumb_palm_3d = np.linalg.norm(p[:, 4] - palm, axis=-1)[:, None] * flag
    blocks = [
        p[:, 1:, :2].reshape(len(p), -1),
        p[:, 1:, 2],
        _straightness(p[:, :, :2]),
        _straightness(p) * flag,
        thumb_palm_2d,
        thumb_palm_3d,
        flag,
    ]
    if version >= 2:
        blocks += _extra_v2(p, flag, palm)
    return np.concatenate(blocks, axis=1)


def hand_features(
    points: np.ndarray, *, right: bool, has_depth: bool = True, version: int = FEATURE_VERSION
) -> np.ndarray:
    """Features of one hand (see :func:`hand_features_batch`)."""
    batch = hand_features_batch(
        np.asarray(points)[None], np.array([right]), np.array([has_depth]), version
    )
    return batch[0]

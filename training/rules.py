"""The orientation part of the class definitions (docs/GESTURES.md), in the image plane.

A real row is labelled with the hand *shape* its recorder meant (open hand, fist,
index up, thumb up, gun); whether that shape is the gesture depends on which way it
points, so every real, turned or augmented row is relabelled here:

| shape | key direction (from up) | the gesture if | None if |
|---|---|---|---|
| OpenPalm | wrist -> middle tip | within 45 deg | beyond 65 |
| PointingUp | index MCP -> tip | within 40 | beyond 60 |
| ThumbUp | thumb MCP -> tip | within 40 | beyond 60 |
| FingerGun | thumb and index MCP -> tip | thumb within 45, index 50-130 | thumb beyond 65, |
| | | | or index within 30 / beyond 150 |
| ClosedFist | - | any orientation | - |

Hands between the two bounds are ambiguous and dropped. A PointingUp-shaped hand whose
index tip does not reach beyond 1.2 times its knuckle's distance from the wrist (in the
image) does not show an extended index at all (curled, or pointing into the camera) and
is dropped too: it is neither PointingUp nor a pointing hand that is None.

Angles are measured in the image plane (y points down), as the 2D rows allow.
"""

from __future__ import annotations

import numpy as np
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Gesture
from numpy.typing import ArrayLike

_INDEX = {g: i for i, g in enumerate(GESTURE_CLASSES)}
NONE = _INDEX[Gesture.NONE]
DROP = -1


def angle_from_up(v: np.ndarray) -> np.ndarray:
    """Image-plane angle (degrees, 0..180) of vectors (..., >=2) from image-up."""
    v = np.asarray(v, float)
    return np.degrees(np.arctan2(np.abs(v[..., 0]), -v[..., 1]))


def directions(points: np.ndarray) -> dict[str, np.ndarray]:
    """The key angles from up of hands (N, 21, >=2)."""
    p = np.asarray(points, float)
    return {
        "hand": angle_from_up(p[:, 12, :2] - p[:, 0, :2]),
        "index": angle_from_up(p[:, 8, :2] - p[:, 5, :2]),
        "thumb": angle_from_up(p[:, 4, :2] - p[:, 2, :2]),
    }


INDEX_REACH = 1.2  # index tip / index knuckle distance from the wrist: extended above it


FINGER_TIPS = {"index": (5, 8), "middle": (9, 12), "ring": (13, 16), "little": (17, 20)}


def finger_reach(points: np.ndarray, finger: str) -> np.ndarray:
    """Fingertip / knuckle distance from the wrist in the image: above INDEX_REACH the
    finger is extended in the image, below it curled (or pointing into the camera)."""
    knuckle, tip = FINGER_TIPS[finger]
    p = np.asarray(points, float)[:, :, :2]
    far = np.linalg.norm(p[:, tip] - p[:, 0], axis=-1)
    return far / np.maximum(np.linalg.norm(p[:, knuckle] - p[:, 0], axis=-1), 1e-9)


def index_reach(points: np.ndarray) -> np.ndarray:
    return finger_reach(points, "index")


def not_a_middle_finger(points: np.ndarray) -> np.ndarray:
    """Rows recorded as the middle finger whose shape is not one (the class list's
    "middle finger": the middle extended, the others flexed): the middle finger curled
    in the image (a fist-like hand), or every other finger extended too (an open hand)."""
    curled = finger_reach(points, "middle") < INDEX_REACH
    others = np.stack([finger_reach(points, f) for f in ("index", "ring", "little")])
    return curled | (others >= INDEX_REACH).all(axis=0)


def _band(angle: np.ndarray, keep: float, none: float, label: int) -> np.ndarray:
    return np.where(angle <= keep, label, np.where(angle > none, NONE, DROP))


def label_by_rules(points: np.ndarray, shapes: ArrayLike | None) -> np.ndarray:
    """Labels of hands (N, 21, >=2) whose intended shape is ``shapes`` (class indices).
    Returns class indices, ``DROP`` (-1) for hands in a gap between two definitions."""
    if shapes is None:
        raise ValueError("the rules label rows by their intended shape: these rows have none")
    shapes = np.asarray(shapes, int)
    out = shapes.copy()
    if not len(out):
        return out
    d = directions(points)
    open_palm, point, thumb, gun = (
        _INDEX[g]
        for g in (Gesture.OPEN_PALM, Gesture.POINTING_UP, Gesture.THUMB_UP, Gesture.FINGER_GUN)
    )
    for label, key, keep, none in (
        (open_palm, "hand", 45.0, 65.0),
        (point, "index", 40.0, 60.0),
        (thumb, "thumb", 40.0, 60.0),
    ):
        mask = shapes == label
        out[mask] = _band(d[key], keep, none, label)[mask]
    curled = (shapes == point) & (index_reach(points) < INDEX_REACH)
    out[curled] = DROP
    mask = shapes == gun
    is_gun = (d["thumb"] <= 45.0) & (d["index"] >= 50.0) & (d["index"] <= 130.0)
    is_none = (d["thumb"] > 65.0) | (d["index"] < 30.0) | (d["index"] > 150.0)
    out[mask] = np.where(is_gun, gun, np.where(is_none, NONE, DROP))[mask]
    return out

"""Joint angles of each gesture for the kinematic hand, and the real MediaPipe shapes.

The hand is training/handmodel.py's planar skeleton sized by MediaPipe's own test hands
(real_shapes.json), so the flexions geometry.finger_flexions measures are the sums of the
joint angles given here.

The synthetic shapes are what the classes look like (seed 000, Table I): OpenPalm all
straight, ClosedFist all flexed, PointingUp index straight, FingerGun index and thumb
straight with the hand rolled sideways, ThumbUp thumb straight with the hand rolled so
the thumb points up.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.training import handmodel as hm

SHAPES_FILE = Path(__file__).resolve().parent / "real_shapes.json"

FingerAngles = tuple[float, float, float]
HandAngles = tuple[FingerAngles, FingerAngles, FingerAngles, FingerAngles, FingerAngles]


@cache
def real_shapes() -> dict:
    return json.loads(SHAPES_FILE.read_text())


@cache
def real_skeleton() -> hm.Skeleton:
    """The planar skeleton (m) with the median bone lengths of the real test hands."""
    hands = np.array([h["world_landmarks"] for h in real_shapes()["hands"].values()])
    return hm.Skeleton.planar(np.median(hm.bone_lengths(hands), axis=0))


@dataclass(frozen=True)
class HandShape:
    """Joint angles (rad) per finger, thumb first: (CMC|MCP, MCP|PIP, IP|DIP)."""

    angles: HandAngles

    @property
    def flexions(self) -> tuple[float, ...]:
        return tuple(sum(finger) for finger in self.angles)

    def world(self, handedness: str = "Right", roll: float = 0.0) -> np.ndarray:
        """(21, 3) metres, wrist at the origin, x right, y down, z away from the camera: palm
        to the camera, fingers up, turned by ``roll`` rad in the image plane (positive turns
        "up" toward image right; a left hand is the mirror image)."""
        hand = hm.forward_kinematics(hm.HandPose.planar(self.angles), real_skeleton())
        points = hand @ hm.rotation(roll, 0.0, 0.0).T
        if handedness == "Left":
            points[:, 0] *= -1.0
        return points


STRAIGHT = (0.10, 0.10, 0.05)
CURLED = (1.50, 1.70, 0.90)
THUMB_OPEN = (0.35, 0.15, 0.10)
THUMB_TUCKED = (0.90, 0.80, 0.70)
THUMB_STRAIGHT = (0.10, 0.0, 0.0)
# FingerGun's thumb is fully extended along its base direction (55 degrees off the
# fingers), so after the -90 degree roll it points within 45 degrees of up while the index
# is near horizontal (the class definition in docs/GESTURES.md).
THUMB_SPREAD = (0.05, 0.0, 0.0)

SHAPES: dict[Gesture, HandShape] = {
    Gesture.OPEN_PALM: HandShape((THUMB_OPEN, STRAIGHT, STRAIGHT, STRAIGHT, STRAIGHT)),
    Gesture.CLOSED_FIST: HandShape((THUMB_TUCKED, CURLED, CURLED, CURLED, CURLED)),
    Gesture.POINTING_UP: HandShape((THUMB_TUCKED, STRAIGHT, CURLED, CURLED, CURLED)),
    Gesture.FINGER_GUN: HandShape((THUMB_SPREAD, STRAIGHT, CURLED, CURLED, CURLED)),
    Gesture.THUMB_UP: HandShape((THUMB_STRAIGHT, CURLED, CURLED, CURLED, CURLED)),
    Gesture.NONE: HandShape(
        ((0.6, 0.4, 0.3), (0.6, 0.8, 0.4), (0.5, 0.7, 0.3), (0.6, 0.8, 0.4), (0.7, 0.9, 0.4))
    ),
}

# Roll in the image plane that makes the shape look like the class (rad, Right hand): the
# index points sideways for FingerGun; the thumb (based 55 degrees off "up") points up.
ROLLS: dict[Gesture, float] = {Gesture.FINGER_GUN: -math.pi / 2, Gesture.THUMB_UP: -0.96}


def blend(closure: float) -> HandShape:
    """A hand between OpenPalm (0) and ClosedFist (1), every joint interpolated."""
    a = np.array(SHAPES[Gesture.OPEN_PALM].angles)
    b = np.array(SHAPES[Gesture.CLOSED_FIST].angles)
    mix = a + (b - a) * float(closure)
    return HandShape(tuple(tuple(float(v) for v in finger) for finger in mix))  # type: ignore[arg-type]


REAL_HANDS: dict[str, Gesture] = {
    "fist": Gesture.CLOSED_FIST,
    "pointing_up": Gesture.POINTING_UP,
    "pointing_up_rotated": Gesture.POINTING_UP,
    "thumb_up": Gesture.THUMB_UP,
    "thumb_up_rotated": Gesture.THUMB_UP,
    "victory": Gesture.NONE,
}


def real_hand(name: str) -> tuple[np.ndarray, np.ndarray, Gesture]:
    """(image landmarks, world landmarks, gesture) of one of MediaPipe's real test hands."""
    entry = real_shapes()["hands"][name]
    return np.array(entry["landmarks"]), np.array(entry["world_landmarks"]), REAL_HANDS[name]


def real_pose() -> np.ndarray:
    """(33, 4) a real MediaPipe body pose (x, y, z, visibility), person facing the camera."""
    return np.array(real_shapes()["pose"])

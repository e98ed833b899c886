"""Finger retargeting by angle mapping (seed 001).

Each finger's flexion is the sum of its three joint angles (geometry.FINGER_JOINT_TRIPLES):

    thumb  : CMC (0-1-2), MCP (1-2-3), IP (2-3-4)          -> channel 0 "thumb"
    index  : MCP (0-5-6), PIP (5-6-7), DIP (6-7-8)         -> channel 1 "index"
    middle : MCP (0-9-10), PIP (9-10-11), DIP (10-11-12)   -> channel 2 "middle"
    ring   : MCP (0-13-14), PIP (13-14-15), DIP (14-15-16) -> channel 3 "ring"
    little : MCP (0-17-18), PIP (17-18-19), DIP (18-19-20) -> channel 4 "little"

closure_i = clip((flex_i - open_i) / (fist_i - open_i), 0, 1), with the operator's open-hand
and fist flexions from calibration. The SoftHand synergy is the same normalization applied to
the mean of all 15 joint angles. Angles come from world landmarks when present (metric, the
best 3D), else from image landmarks with x and z scaled to height units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gesture_teleop.common.config import check, check_range
from gesture_teleop.daemon.perception.types import HandObservation
from gesture_teleop.daemon.policy.geometry import (
    FINGER_JOINT_TRIPLES,
    N_FINGER_JOINTS,
    aspect_scaled,
    finger_flexions,
)

FINGER_NAMES = ("thumb", "index", "middle", "ring", "little")


@dataclass
class Calibration:
    """Per-finger total flexion (rad) with the hand fully open and in a fist.

    Defaults are MediaPipe world-landmark flexions: the fist from MediaPipe's own
    ClosedFist test hand (2.3, 3.8, 4.5, 4.2, 4.2 rad), rounded down a little; the open
    values from extended fingers of its PointingUp/Victory test hands (index 0.7-0.9 rad).
    `gesture-daemon calibrate` measures the operator's own.
    """

    open: tuple[float, float, float, float, float] = (1.0, 0.5, 0.5, 0.5, 0.5)
    fist: tuple[float, float, float, float, float] = (2.3, 3.7, 4.1, 3.9, 3.9)

    def __post_init__(self) -> None:
        for i, (lo, hi) in enumerate(zip(self.open, self.fist, strict=False)):
            check_range(lo, f"open[{i}]", 0.0, 3 * math.pi)
            check_range(hi, f"fist[{i}]", 0.0, 3 * math.pi)
            check(hi - lo >= 0.2, f"fist[{i}]", f"must exceed open[{i}] by >= 0.2 rad")

    @property
    def open_mean(self) -> float:
        return sum(self.open) / N_FINGER_JOINTS

    @property
    def fist_mean(self) -> float:
        return sum(self.fist) / N_FINGER_JOINTS


def hand_points(hand: HandObservation, image_size: tuple[int, int]) -> np.ndarray:
    """The 3D points the angles are measured on: world landmarks, else scaled image ones."""
    if hand.world_landmarks is not None:
        return np.asarray(hand.world_landmarks, dtype=float)
    return aspect_scaled(hand.landmarks, image_size)


def finger_closures(points: np.ndarray, calibration: Calibration) -> np.ndarray:
    flex = finger_flexions(points)
    lo = np.array(calibration.open)
    hi = np.array(calibration.fist)
    return np.clip((flex - lo) / (hi - lo), 0.0, 1.0)


def synergy_closure(points: np.ndarray, calibration: Calibration) -> float:
    mean = float(finger_flexions(points).sum()) / N_FINGER_JOINTS
    lo, hi = calibration.open_mean, calibration.fist_mean
    return float(np.clip((mean - lo) / (hi - lo), 0.0, 1.0))


def wrist_angles(points: np.ndarray) -> tuple[float, float]:
    """(pitch, yaw) of the wrist -> middle-MCP direction d (rad).

    yaw   = atan2(d_x, -d_y): 0 with the fingers up in the image, + when tilted to image right;
    pitch = atan2(-d_z, hypot(d_x, d_y)): + when the fingers point toward the camera.
    """
    d = points[9] - points[0]
    yaw = math.atan2(float(d[0]), float(-d[1]))
    pitch = math.atan2(float(-d[2]), math.hypot(float(d[0]), float(d[1])))
    return pitch, yaw


__all__ = [
    "FINGER_JOINT_TRIPLES",
    "FINGER_NAMES",
    "Calibration",
    "finger_closures",
    "hand_points",
    "synergy_closure",
    "wrist_angles",
]

"""Values that flow through the daemon: Source -> trackers -> classifier -> policy.

Coordinates follow MediaPipe: image landmarks are normalized (x right, y down, in
[0, 1] of the image width/height; z is relative depth with the wrist near 0, same
scale as x). World landmarks are metres in a hand-centred frame. The observation the
policy gets has gone through the operator frame (perception/operator_frame.py): there x
grows to the operator's own right.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Literal, Protocol, runtime_checkable

import numpy as np

Handedness = Literal["Left", "Right"]
HANDS: tuple[Handedness, Handedness] = ("Left", "Right")
N_HAND_LANDMARKS = 21
N_POSE_LANDMARKS = 33


class Gesture(StrEnum):
    OPEN_PALM = "OpenPalm"
    CLOSED_FIST = "ClosedFist"
    POINTING_UP = "PointingUp"
    FINGER_GUN = "FingerGun"
    THUMB_UP = "ThumbUp"
    NONE = "None"


GESTURE_CLASSES: tuple[Gesture, ...] = (
    Gesture.OPEN_PALM,
    Gesture.CLOSED_FIST,
    Gesture.POINTING_UP,
    Gesture.FINGER_GUN,
    Gesture.THUMB_UP,
    Gesture.NONE,
)


@dataclass(slots=True)
class Frame:
    """One image from a source. ``t`` is the capture time in seconds (source clock,
    monotonic within a run); ``stamp_us`` the capture wall time for message stamps."""

    image: np.ndarray  # HxWx3 uint8, BGR (OpenCV order)
    t: float
    stamp_us: int
    index: int


@dataclass(slots=True)
class HandObservation:
    """One tracked hand, labelled for the *operator* (after the mirror mapping)."""

    handedness: Handedness
    landmarks: np.ndarray  # (21, 3) float, normalized image coordinates
    world_landmarks: np.ndarray | None = None  # (21, 3) metres, or None (traces may omit)
    score: float = 1.0  # handedness confidence from the tracker
    gesture: Gesture = Gesture.NONE  # debounced gesture
    gesture_score: float = 0.0
    raw_gesture: Gesture = Gesture.NONE  # per-frame classifier output before debounce


@dataclass(slots=True)
class Observation:
    """Everything perception knows about one frame. The policy's only input."""

    t: float  # capture time, seconds
    stamp_us: int  # capture wall time, microseconds since the epoch
    index: int
    image_size: tuple[int, int]  # (width, height) in pixels
    hands: list[HandObservation] = field(default_factory=list)
    pose: np.ndarray | None = None  # (33, 4): x, y, z, visibility (normalized image coords)

    def hand(self, side: Handedness) -> HandObservation | None:
        for hand in self.hands:
            if hand.handedness == side:
                return hand
        return None


#: What a source yields per read: an image to track, or (a landmark trace) an Observation
#: that is tracked already. Both carry ``t``, ``stamp_us`` and ``index``.
SourceItem = Frame | Observation


@dataclass(slots=True)
class Perceived:
    """What the perception stage gives the loop for one frame: the Observation for the
    policy and how long tracking and classification took (ms)."""

    observation: Observation
    track_ms: float
    classify_ms: float


@runtime_checkable
class HandTracker(Protocol):
    """What the perception stage needs of a hand tracker. MediaPipe's own
    (perception/hands.py), the one-landmarker-per-hand ones (perception/parallel_hands.py)
    and ``--model-variant auto`` (perception/auto_variant.py) are all one."""

    @property
    def model_variant(self) -> str:
        """full | lite | custom (a --hand-model) | auto (still probing)."""
        ...

    def detect(self, image_bgr: np.ndarray, t_ms: int = 0) -> list[HandObservation]:
        """The operator's hands in one BGR image captured at ``t_ms``."""
        ...

    def reset(self) -> None:
        """Forget tracks and handedness continuity (e.g. after a source restart)."""
        ...

    def close(self) -> None: ...

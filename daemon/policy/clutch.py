"""Clutch helpers: when a hand may engage a mode, and tracked-hand jump rejection.

A mode that follows a hand captures the hand's origin H0, so where and when that happens
decides what the robot does next (issue 14, "engagement that cannot surprise").
:class:`HandTracks` keeps, per operator hand, its recent wrist positions:

* **settled**: tracked in each of the last ``settle_frames`` frames, the wrist within
  ``settle_radius`` (image-height units) of where it is now over them. The wrist, not the
  palm centre: closing the fingers moves the knuckles, not the wrist.
* **armed**: the hand has been settled at least once since it appeared. A hand that has
  just appeared, or come back after a loss, is not armed until it rests: it never engages
  anything while it is still moving in.
* **blocked**: after an e-stop reset, a hand must first show another gesture than the one
  it showed (or leave the picture).

A hand *may engage* when it is armed, not blocked and not changing gesture (the
debouncer's pending change, ``raw_gesture != gesture``). A mode that follows the hand then
captures H0 only once the hand is settled: until then it holds its output and keeps H0 at
the hand (:class:`Anchor`), so a switch made while the hand moves, or while the tracker's
landmarks are still moving to the new shape, moves nothing; motion is followed from where
the hand comes to rest. A discrete command (gripper open/close) acts as soon as the hand
may engage, one debounce frame after the gesture's onset.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from gesture_teleop.common.config import check
from gesture_teleop.daemon.perception.types import Handedness, HandObservation

SIDES: tuple[Handedness, Handedness] = ("Left", "Right")
_PENDING = "pending"  # blocked, the gesture to release not seen yet


@dataclass
class EngageConfig:
    """When a tracked hand counts as settled (``[safety.engage]`` in every profile)."""

    settle_frames: int = 4  # tracked in each of the last N frames (4 = 100 ms at 30 fps)
    settle_radius: float = 0.015  # image-height units the wrist may wander over them

    def __post_init__(self) -> None:
        check(1 <= self.settle_frames <= 60, "settle_frames", "must be in 1..60")
        check(0.0 < self.settle_radius <= 0.2, "settle_radius", "must be in (0, 0.2]")


def changing(hand: HandObservation) -> bool:
    """The hand is changing gesture: this frame's raw gesture is not the debounced one."""
    return hand.raw_gesture != hand.gesture


@dataclass
class HandTracks:
    """Per operator hand: its recent wrist positions and whether it is blocked."""

    config: EngageConfig = field(default_factory=EngageConfig)
    wrists: dict[str, deque] = field(default_factory=dict)
    armed: dict[str, bool] = field(default_factory=dict)
    blocked: dict[str, str | None] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.wrists = {side: deque(maxlen=self.config.settle_frames) for side in SIDES}
        self.armed = dict.fromkeys(SIDES, False)
        self.blocked = dict.fromkeys(SIDES)

    def update(self, hands: dict[Handedness, HandObservation | None], aspect: float) -> None:
        """Once per frame, with the usable hands and the image's width / height."""
        for side in SIDES:
            hand = hands.get(side)
            if hand is None:
                self.forget(side)
                self.blocked[side] = None  # leaving the picture releases a block
                continue
            wrist = np.array([hand.landmarks[0, 0] * aspect, hand.landmarks[0, 1]], dtype=float)
            self.wrists[side].append(wrist)
            self.armed[side] = self.armed[side] or self.settled(side)
            if self.blocked[side] == _PENDING:
                self.blocked[side] = str(hand.gesture)
            elif self.blocked[side] is not None and str(hand.gesture) != self.blocked[side]:
                self.blocked[side] = None

    def settled(self, side: Handedness) -> bool:
        wrists = self.wrists[side]
        if len(wrists) < self.config.settle_frames:
            return False
        now = wrists[-1]
        return all(float(np.linalg.norm(w - now)) <= self.config.settle_radius for w in wrists)

    def may_engage(self, side: Handedness, hand: HandObservation | None) -> bool:
        return (
            hand is not None
            and not changing(hand)
            and self.blocked[side] is None
            and self.armed[side]
        )

    def forget(self, side: Handedness) -> None:
        """The hand counts as new (lost, or a persistent jump): it has to settle again."""
        self.wrists[side].clear()
        self.armed[side] = False

    def reset(self) -> None:
        """After a stop: every hand has to settle again."""
        for side in SIDES:
            self.forget(side)

    def block(self) -> None:
        """After an e-stop reset: every hand has to settle and show another gesture first."""
        self.reset()
        self.blocked = dict.fromkeys(SIDES, _PENDING)


@dataclass(slots=True)
class Anchor:
    """A following mode's origin: H0 stays at the hand (and the output holds) until the hand
    is settled, then it is fixed and motion is followed from there."""

    following: bool = False

    def update(self, settled: bool) -> bool:
        """True when the mode follows the hand this frame; False: re-capture the origin."""
        if not self.following and settled:
            self.following = True
            return False  # the origin is taken on the frame the hand is found at rest
        return self.following

    def reset(self) -> None:
        self.following = False


@dataclass(slots=True)
class JumpGuard:
    """Rejects frames where a tracked point jumps further than ``threshold`` in one frame.

    ``check`` returns True when the point is accepted. A rejected point is not
    adopted as the reference; after ``max_rejections`` rejections in a row the
    guard gives up (``tripped``), adopts the new position and the caller
    disengages: a persistent jump is a new hand, not a motion to follow.
    """

    threshold: float
    max_rejections: int
    last: np.ndarray | None = None
    rejections: int = 0
    tripped: bool = False

    def check(self, point: np.ndarray) -> bool:
        self.tripped = False
        if self.last is None:
            self.last = np.array(point, dtype=float)
            return True
        if float(np.linalg.norm(point - self.last)) <= self.threshold:
            self.last = np.array(point, dtype=float)
            self.rejections = 0
            return True
        self.rejections += 1
        if self.rejections >= self.max_rejections:
            self.last = np.array(point, dtype=float)
            self.rejections = 0
            self.tripped = True
        return False

    def reset(self) -> None:
        self.last = None
        self.rejections = 0
        self.tripped = False


__all__ = ["Anchor", "EngageConfig", "HandTracks", "JumpGuard", "changing"]

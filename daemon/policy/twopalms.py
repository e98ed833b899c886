"""The "two open palms" quit gesture (seed 002), hardened against its 15% false positives.

It fires when, continuously for ``hold_s``:

* both a Left and a Right hand are tracked, each with score >= ``min_score``;
* both are classified OpenPalm on this frame or by the debounce (so the hold starts on the
  first palm frame, and a one-frame flicker does not restart it) *and* geometrically
  spread on this frame: every fingertip is at least ``spread_ratio`` hand sizes from the
  palm centre (seed: "all fingertips sufficiently far").
  On real MediaPipe output (../shared/data subhih images) open palms measure >= 0.57 and
  fists, pointing and 2-4 finger poses <= 0.43, hence 0.55;
* both are inside the image: no landmark further than ``-border_margin`` (3 %) past the
  border (MediaPipe extrapolates a clipped fingertip a little; a half-visible hand is far
  out, and does not count);
* they form a plausible pair: palm centres at least ``min_separation`` apart and hand sizes
  within a factor ``max_size_ratio`` of each other (one person, similar distance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gesture_teleop.common.config import check_positive, check_range
from gesture_teleop.daemon.perception.types import Gesture, Handedness, HandObservation
from gesture_teleop.daemon.policy.geometry import (
    FINGERTIPS,
    aspect_scaled,
    fully_visible,
    hand_size,
    palm_centre,
)


@dataclass
class TwoPalmsConfig:
    hold_s: float = 0.2  # from the first palm frame: 6 frames at 30 fps, + the pipeline
    min_score: float = 0.6
    spread_ratio: float = 0.55  # fingertip-to-palm-centre distance / hand size
    min_separation: float = 0.15  # image height units between the palm centres
    max_size_ratio: float = 1.8
    border_margin: float = -0.03  # landmarks may reach this far past the border (< 0)

    def __post_init__(self) -> None:
        check_range(self.hold_s, "hold_s", 0.0, 10.0)
        check_range(self.min_score, "min_score", 0.0, 1.0)
        check_positive(self.spread_ratio, "spread_ratio")
        check_range(self.min_separation, "min_separation", 0.0, 1.0)
        check_range(self.max_size_ratio, "max_size_ratio", 1.0, 10.0)
        check_range(self.border_margin, "border_margin", -0.1, 0.2)


class TwoPalmsDetector:
    def __init__(self, config: TwoPalmsConfig) -> None:
        self.config = config
        self.since: float | None = None

    def spread_palm(self, hand: HandObservation, image_size: tuple[int, int]) -> bool:
        cfg = self.config
        palm = Gesture.OPEN_PALM in (hand.gesture, hand.raw_gesture)
        if not palm or hand.score < cfg.min_score:
            return False
        if not fully_visible(hand.landmarks, cfg.border_margin):
            return False
        points = aspect_scaled(hand.landmarks, image_size)
        size = hand_size(points)
        if size <= 1e-6:
            return False
        centre = palm_centre(points)
        tips = np.linalg.norm(points[list(FINGERTIPS), :2] - centre, axis=1)
        return bool(np.all(tips >= cfg.spread_ratio * size))

    def pair_ok(
        self, left: HandObservation, right: HandObservation, image_size: tuple[int, int]
    ) -> bool:
        if not (self.spread_palm(left, image_size) and self.spread_palm(right, image_size)):
            return False
        a = aspect_scaled(left.landmarks, image_size)
        b = aspect_scaled(right.landmarks, image_size)
        separation = float(np.linalg.norm(palm_centre(a) - palm_centre(b)))
        sa, sb = hand_size(a), hand_size(b)
        ratio = max(sa, sb) / max(min(sa, sb), 1e-9)
        return separation >= self.config.min_separation and ratio <= self.config.max_size_ratio

    def update(
        self,
        t: float,
        hands: dict[Handedness, HandObservation | None],
        image_size: tuple[int, int],
    ) -> bool:
        left, right = hands.get("Left"), hands.get("Right")
        if left is None or right is None or not self.pair_ok(left, right, image_size):
            self.since = None
            return False
        if self.since is None:
            self.since = t
        return t - self.since >= self.config.hold_s - 1e-9

    def reset(self) -> None:
        self.since = None

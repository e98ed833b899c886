"""Two hands tracked in parallel: one MediaPipe landmarker per hand.

MediaPipe's HandLandmarker infers its hands one after the other on one core: with the
full model and two hands that is ~54 ms a frame on a 2-core board, so a 30 fps camera
cannot be kept up with, and every command is at least that old. MediaPipe releases the
GIL while it infers, so two landmarkers can run at once. ``ParallelHandTracker`` has one
*slot* per hand: a ``num_hands=1`` HandLandmarker in VIDEO mode. Slots run concurrently on
a thread pool, so a two-hand frame costs about one hand's time (bench/e2e.py).

Per frame:

1. every *tracking* slot gets the frame as it is. Its landmarker holds one hand, so it
   runs only the landmark model on its own tracking region (no palm detection);
2. while fewer than ``num_hands`` hands are tracked, one free slot *searches* at the same
   time: it gets the frame with the tracked hands blanked out, so MediaPipe's palm
   detection finds only a new hand. When it finds one it keeps tracking it from the next
   frame on (same image geometry, so MediaPipe's own tracking region stays valid);
3. two slots on one hand (hands crossing, a mask that lagged a fast hand) keep the more
   confident one; the other's landmarker is rebuilt before it searches again.

A slot whose landmarker returns no hand is free again (MediaPipe dropped its track, so
its state is clean). A hand appearing costs palm detection + landmarks once, the same as
MediaPipe's own tracker; after that each frame costs max(one hand, one search). Output is
the same as :class:`~.hands.HandTracker`'s: operator-labelled hands in normalized image
coordinates, Left first.
"""

from __future__ import annotations

import contextlib
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.handedness import HandednessConfig, HandednessTracker
from gesture_teleop.daemon.perception.hands import (
    LandmarkerSettings,
    MonotonicTimestamps,
    label_hands,
    landmark_array,
    to_rgb,
)
from gesture_teleop.daemon.perception.types import HandObservation


@dataclass(frozen=True, slots=True)
class ParallelTrackingConfig:
    mask_scale: float = 1.5  # blank this much around a tracked hand's box for a search
    duplicate_iou: float = 0.4  # two results overlapping this much are one hand

    def __post_init__(self) -> None:
        if not 0.0 < self.duplicate_iou < 1.0:
            raise ValueError("duplicate_iou must be in (0, 1)")
        if self.mask_scale < 1.0:
            raise ValueError("mask_scale must be >= 1")


@dataclass(frozen=True, slots=True)
class Box:
    """Axis-aligned box in pixels: x0, y0 inclusive, x1, y1 exclusive."""

    x0: int
    y0: int
    x1: int
    y1: int

    @property
    def side(self) -> int:
        return max(self.x1 - self.x0, self.y1 - self.y0)

    @property
    def centre(self) -> np.ndarray:
        return np.array([(self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2])

    def iou(self, other: Box) -> float:
        w = min(self.x1, other.x1) - max(self.x0, other.x0)
        h = min(self.y1, other.y1) - max(self.y0, other.y0)
        if w <= 0 or h <= 0:
            return 0.0
        inter = w * h
        area = (self.x1 - self.x0) * (self.y1 - self.y0) + (other.x1 - other.x0) * (
            other.y1 - other.y0
        )
        return inter / max(area - inter, 1)


def hand_box(landmarks: np.ndarray, width: int, height: int) -> Box:
    """The pixel box of a hand's landmarks (normalized image coordinates)."""
    x, y = landmarks[:, 0] * width, landmarks[:, 1] * height
    return Box(int(x.min()), int(y.min()), int(np.ceil(x.max())) + 1, int(np.ceil(y.max())) + 1)


def square_around(centre: np.ndarray, side: float, width: int, height: int) -> Box:
    """A square of ``side`` px centred on ``centre``, shifted (and if need be shrunk) to
    lie inside the image."""
    side = int(min(round(side), width, height))
    x0 = int(np.clip(round(centre[0] - side / 2), 0, width - side))
    y0 = int(np.clip(round(centre[1] - side / 2), 0, height - side))
    return Box(x0, y0, x0 + side, y0 + side)


@dataclass(slots=True)
class _Hand:
    """One hand found in this frame, in whole-frame coordinates."""

    landmarks: np.ndarray
    world: np.ndarray
    label: str
    score: float
    box: Box


def _hand_of(result, width: int, height: int) -> _Hand | None:
    """A num_hands=1 landmarker's result -> its hand, if any."""
    if not result.hand_landmarks:
        return None
    landmarks = landmark_array(result.hand_landmarks[0])
    category = result.handedness[0][0]
    return _Hand(
        landmarks,
        landmark_array(result.hand_world_landmarks[0]),
        category.category_name,
        float(category.score),
        hand_box(landmarks, width, height),
    )


class _Slot:
    """One hand: a num_hands=1 VIDEO landmarker, tracking or free."""

    def __init__(self, settings: LandmarkerSettings) -> None:
        self._settings = settings
        self.landmarker = settings.create("video", 1)
        self.timestamps = MonotonicTimestamps()
        self.box: Box | None = None  # the tracked hand's box in the last frame
        self.clean = True  # MediaPipe holds no track in this landmarker

    @property
    def tracking(self) -> bool:
        return self.box is not None

    def free(self, *, clean: bool) -> None:
        self.box = None
        self.clean = clean

    def ready_to_search(self) -> None:
        """A landmarker that still holds a track would not search: rebuild it."""
        if not self.clean:
            self.close()
            self.landmarker = self._settings.create("video", 1)
            self.timestamps = MonotonicTimestamps()
            self.clean = True

    def infer(self, rgb: np.ndarray, t_ms: int):
        import mediapipe as mp

        image = mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb)
        return self.landmarker.detect_for_video(image, self.timestamps(t_ms))

    def close(self) -> None:
        if self.landmarker is not None:
            self.landmarker.close()
            self.landmarker = None


class ParallelHandTracker:
    """Drop-in for :class:`~.hands.HandTracker` in VIDEO mode (see the module docstring)."""

    running_mode = "video"

    def __init__(
        self,
        model_path: str | Path,
        *,
        num_hands: int = 2,
        min_hand_detection_confidence: float = 0.5,
        min_hand_presence_confidence: float = 0.5,
        min_tracking_confidence: float = 0.5,
        mirror: bool = False,
        handedness: HandednessConfig | None = None,
        config: ParallelTrackingConfig | None = None,
    ) -> None:
        if num_hands < 1:
            raise ValueError(f"num_hands must be >= 1, got {num_hands}")
        settings = LandmarkerSettings(
            Path(model_path),
            min_hand_detection_confidence,
            min_hand_presence_confidence,
            min_tracking_confidence,
        )
        self.model_path = settings.model_path
        self.mirror = mirror
        self.num_hands = num_hands
        self.config = config or ParallelTrackingConfig()
        self._slots: list[_Slot] = []  # so that close() works if a landmarker fails to load
        self._pool: ThreadPoolExecutor | None = None
        self._slots = [_Slot(settings) for _ in range(num_hands)]
        self._pool = ThreadPoolExecutor(max_workers=num_hands, thread_name_prefix="hand-slot")
        self._continuity = HandednessTracker(handedness or HandednessConfig())
        self.search_runs = 0  # frames on which a slot searched (for benchmarks and tests)

    # -- per frame -------------------------------------------------------------------

    def detect(self, image_bgr: np.ndarray, t_ms: int = 0) -> list[HandObservation]:
        """Hands in one frame; ``t_ms`` is the capture time."""
        if self._pool is None:
            raise RuntimeError("ParallelHandTracker is closed")
        rgb = to_rgb(image_bgr)
        height, width = rgb.shape[:2]
        tracking = [slot for slot in self._slots if slot.tracking]
        jobs: list[tuple[_Slot, Future]] = [
            (slot, self._pool.submit(slot.infer, rgb, t_ms)) for slot in tracking
        ]
        searcher = next((slot for slot in self._slots if not slot.tracking), None)
        if searcher is not None:
            self.search_runs += 1
            searcher.ready_to_search()
            masked = self._masked(rgb, [slot.box for slot in tracking if slot.box])
            jobs.append((searcher, self._pool.submit(searcher.infer, masked, t_ms)))

        found: list[tuple[_Slot, _Hand]] = []
        for slot, job in jobs:
            hand = _hand_of(job.result(), width, height)
            if hand is None:
                slot.free(clean=True)  # MediaPipe found nothing / dropped its track
            else:
                found.append((slot, hand))
        kept = self._without_duplicates(found)
        for slot, hand in kept:
            slot.box = hand.box
        hands = [hand for _, hand in kept]
        return label_hands(
            [h.landmarks for h in hands],
            [h.world for h in hands],
            [h.label for h in hands],
            [h.score for h in hands],
            self.mirror,
            self._continuity,
            t_ms,
        )

    def _masked(self, rgb: np.ndarray, boxes: list[Box]) -> np.ndarray:
        """The frame with every tracked hand blanked (``mask_scale`` x its box)."""
        if not boxes:
            return rgb
        height, width = rgb.shape[:2]
        masked = rgb.copy()
        for box in boxes:
            blank = square_around(box.centre, box.side * self.config.mask_scale, width, height)
            masked[blank.y0 : blank.y1, blank.x0 : blank.x1] = 0
        return masked

    def _without_duplicates(self, found: list[tuple[_Slot, _Hand]]):
        """Two slots on one hand: keep the one that was tracking it, else the surer one."""
        kept: list[tuple[_Slot, _Hand]] = []
        order = sorted(found, key=lambda item: (not item[0].tracking, -item[1].score))
        for slot, hand in order:
            if any(hand.box.iou(other.box) >= self.config.duplicate_iou for _, other in kept):
                slot.free(clean=False)
            else:
                kept.append((slot, hand))
        return kept

    # -- lifecycle ---------------------------------------------------------------------

    def reset(self) -> None:
        """Forget every track and handedness continuity (e.g. after a source restart)."""
        for slot in self._slots:
            if slot.tracking:
                slot.free(clean=False)
        self._continuity.reset()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        for slot in self._slots:
            slot.close()

    def __enter__(self) -> ParallelHandTracker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()

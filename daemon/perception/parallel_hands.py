"""Two hands tracked in parallel: one MediaPipe landmarker per hand, on its own crop.

MediaPipe's HandLandmarker infers its hands one after the other on one core: with the
full model and two hands that is ~54 ms a frame on a 2-core board, so a 30 fps camera
cannot be kept up with, and every command is at least that old. MediaPipe releases the
GIL while it infers, so two landmarkers can run at once. ``ParallelHandTracker`` gives
each tracked hand a *slot*: a ``num_hands=1`` HandLandmarker in VIDEO mode that sees only
a square crop around its hand. The slots run concurrently, so a two-hand frame costs
about one hand's time (measured in bench/e2e.py and docs/BENCHMARKS.md).

Per frame:

1. every slot with a hand infers on its crop (VIDEO mode: landmarks only while tracked);
2. while fewer hands than ``num_hands`` are tracked, a *finder* (HandLandmarker, IMAGE
   mode) runs palm detection at the same time on the whole frame with the tracked hands
   blanked out, so it finds only new hands. A found hand is reported in this frame and
   handed to a free slot for the next one;
3. landmarks are mapped back to the whole frame; two results on the same hand keep the
   more confident one; each crop follows its hand with hysteresis (it moves only when
   the hand nears its edge or changes size), so the landmarker's own tracking region
   stays valid between frames.

A slot whose landmarker returns no hand is free again (MediaPipe dropped its track, so
its state is clean). A slot dropped for any other reason gets a new landmarker before it
is used again. Output is the same as :class:`~.hands.HandTracker`'s: operator-labelled
hands in whole-frame normalized coordinates, Left first.
"""

from __future__ import annotations

import contextlib
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from gesture_teleop.daemon.perception.handedness import HandednessConfig, HandednessTracker
from gesture_teleop.daemon.perception.hands import (
    LandmarkerSettings,
    MonotonicTimestamps,
    label_hands,
    landmark_array,
)
from gesture_teleop.daemon.perception.types import HandObservation


@dataclass(frozen=True, slots=True)
class ParallelTrackingConfig:
    # crop side / the hand's landmark box side. MediaPipe's palm detector needs context:
    # on the Android sample video it finds a 76 px hand in a 266 px crop, not in 198 px.
    crop_scale: float = 3.5
    min_crop_fraction: float = 0.5  # smallest crop, as a share of the image's short side
    recentre_fraction: float = 0.18  # move the crop when the hand is this far off centre
    resize_fraction: float = 0.3  # ...or its size changed by this much
    mask_scale: float = 1.6  # blank this much around a tracked hand for the finder
    duplicate_iou: float = 0.4  # two results overlapping this much are one hand

    def __post_init__(self) -> None:
        if self.crop_scale < 1.5:
            raise ValueError("crop_scale must be >= 1.5 (the crop must hold the hand)")
        for name in ("recentre_fraction", "resize_fraction", "duplicate_iou"):
            if not 0.0 < getattr(self, name) < 1.0:
                raise ValueError(f"{name} must be in (0, 1)")
        if not 0.0 < self.min_crop_fraction <= 1.0:
            raise ValueError("min_crop_fraction must be in (0, 1]")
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


def _hands_of(result, crop: Box | None, width: int, height: int) -> list[_Hand]:
    """A landmarker result on ``crop`` (None: the whole frame) -> whole-frame hands."""
    hands = []
    for points, world, handedness in zip(
        result.hand_landmarks, result.hand_world_landmarks, result.handedness, strict=True
    ):
        lm = landmark_array(points)
        if crop is not None:
            side_x, side_y = crop.x1 - crop.x0, crop.y1 - crop.y0
            lm[:, 0] = (crop.x0 + lm[:, 0] * side_x) / width
            lm[:, 1] = (crop.y0 + lm[:, 1] * side_y) / height
            lm[:, 2] *= side_x / width  # MediaPipe's z is scaled like x
        category = handedness[0]
        hands.append(
            _Hand(
                lm,
                landmark_array(world),
                category.category_name,
                float(category.score),
                hand_box(lm, width, height),
            )
        )
    return hands


class _Slot:
    """One tracked hand: a num_hands=1 VIDEO landmarker and the crop it sees."""

    def __init__(self, make_landmarker) -> None:
        self._make = make_landmarker
        self.landmarker = None
        self.crop: Box | None = None
        self.hand_side = 0.0  # the hand's size when the crop was placed
        self.last_box: Box | None = None  # the hand's box in the last frame
        self.clean = True  # MediaPipe holds no track for this landmarker
        self.fresh = False

    def start(self, crop: Box, hand: Box) -> None:
        if self.landmarker is None or not self.clean:
            self.close()
            self.landmarker = self._make()
            self.timestamps = MonotonicTimestamps()
        self.crop, self.hand_side, self.last_box, self.clean = crop, float(hand.side), hand, False
        self.fresh = True  # its first frame runs palm detection on the crop

    def stop(self, *, clean: bool) -> None:
        self.crop = None
        self.clean = clean

    def infer(self, rgb: np.ndarray, t_ms: int, others: list[Box]):
        """Landmarks on the crop. On a fresh slot's first frame (palm detection) the other
        hands are blanked, so it cannot pick up a neighbour."""
        import mediapipe as mp

        assert self.crop is not None and self.landmarker is not None
        c = self.crop
        crop = np.ascontiguousarray(rgb[c.y0 : c.y1, c.x0 : c.x1])
        if self.fresh:
            self.fresh = False
            for o in others:
                y0, y1 = max(o.y0 - c.y0, 0), max(o.y1 - c.y0, 0)
                x0, x1 = max(o.x0 - c.x0, 0), max(o.x1 - c.x0, 0)
                crop[y0:y1, x0:x1] = 0
        image = mp.Image(image_format=mp.ImageFormat.SRGB, data=crop)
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
        self._finder = settings.create("image", num_hands)

        def make_slot_landmarker():
            return settings.create("video", 1)

        self._slots = [_Slot(make_slot_landmarker) for _ in range(num_hands)]
        self._pool: ThreadPoolExecutor | None = ThreadPoolExecutor(
            max_workers=num_hands, thread_name_prefix="hand-slot"
        )
        self._continuity = HandednessTracker(handedness or HandednessConfig())
        self.finder_runs = 0  # frames on which the finder ran (for benchmarks and tests)

    # -- per frame -------------------------------------------------------------------

    def detect(self, image_bgr: np.ndarray, t_ms: int = 0) -> list[HandObservation]:
        """Hands in one frame; ``t_ms`` is the capture time."""
        if self._pool is None:
            raise RuntimeError("ParallelHandTracker is closed")
        if image_bgr.ndim != 3 or image_bgr.shape[2] != 3 or image_bgr.dtype != np.uint8:
            raise ValueError(
                f"expected an HxWx3 uint8 BGR image, got {image_bgr.shape} {image_bgr.dtype}"
            )
        height, width = image_bgr.shape[:2]
        rgb = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2RGB)
        active = [s for s in self._slots if s.crop is not None]
        masks = {id(slot): self._mask_of(slot, width, height) for slot in active}
        jobs: list[tuple[_Slot | None, Future]] = [
            (
                slot,
                self._pool.submit(
                    slot.infer, rgb, t_ms, [masks[id(o)] for o in active if o is not slot]
                ),
            )
            for slot in active
        ]
        if len(active) < self.num_hands:
            self.finder_runs += 1
            jobs.append((None, self._pool.submit(self._find, rgb, list(masks.values()))))

        tracked: list[tuple[_Slot, _Hand]] = []
        found: list[_Hand] = []
        for slot, job in jobs:
            result = job.result()
            if slot is None:
                found = _hands_of(result, None, width, height)
                continue
            hands = _hands_of(result, slot.crop, width, height)
            if hands:
                tracked.append((slot, hands[0]))
            else:
                slot.stop(clean=True)  # MediaPipe lost it and dropped its track

        tracked = self._without_duplicates(tracked)
        hands = [hand for _, hand in tracked]
        for hand in found:
            if len(hands) >= self.num_hands:
                break
            if any(hand.box.iou(other.box) >= self.config.duplicate_iou for other in hands):
                continue
            free = next(s for s in self._slots if s.crop is None)
            free.start(self._crop_for(hand.box, width, height), hand.box)
            hands.append(hand)
        for slot, hand in tracked:
            self._follow(slot, hand.box, width, height)
        return label_hands(
            [h.landmarks for h in hands],
            [h.world for h in hands],
            [h.label for h in hands],
            [h.score for h in hands],
            self.mirror,
            self._continuity,
            t_ms,
        )

    def _mask_of(self, slot: _Slot, width: int, height: int) -> Box:
        """The region to blank around a tracked hand for the finder and fresh slots."""
        assert slot.last_box is not None
        side = slot.last_box.side * self.config.mask_scale
        return square_around(slot.last_box.centre, side, width, height)

    def _find(self, rgb: np.ndarray, masks: list[Box]):
        """Palm detection on the whole frame with the tracked hands blanked."""
        import mediapipe as mp

        if masks:
            rgb = rgb.copy()
            for blank in masks:
                rgb[blank.y0 : blank.y1, blank.x0 : blank.x1] = 0
        return self._finder.detect(mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb))

    def _without_duplicates(self, tracked: list[tuple[_Slot, _Hand]]):
        """Two slots on one hand (hands crossed, or one slot jumped): keep the surer one."""
        kept: list[tuple[_Slot, _Hand]] = []
        for slot, hand in sorted(tracked, key=lambda item: -item[1].score):
            if any(hand.box.iou(other.box) >= self.config.duplicate_iou for _, other in kept):
                slot.stop(clean=False)
            else:
                kept.append((slot, hand))
        return kept

    def _crop_for(self, box: Box, width: int, height: int) -> Box:
        side = max(
            box.side * self.config.crop_scale, self.config.min_crop_fraction * min(width, height)
        )
        return square_around(box.centre, side, width, height)

    def _follow(self, slot: _Slot, box: Box, width: int, height: int) -> None:
        """Move the crop only when the hand nears its edge or changed size."""
        assert slot.crop is not None
        cfg = self.config
        slot.last_box = box
        off_centre = np.abs(box.centre - slot.crop.centre).max() / slot.crop.side
        resized = abs(box.side - slot.hand_side) / max(slot.hand_side, 1.0)
        if off_centre > cfg.recentre_fraction or resized > cfg.resize_fraction:
            slot.crop, slot.hand_side = self._crop_for(box, width, height), float(box.side)

    # -- lifecycle ---------------------------------------------------------------------

    def reset(self) -> None:
        """Forget every track and handedness continuity (e.g. after a source restart)."""
        for slot in self._slots:
            if slot.crop is not None:
                slot.stop(clean=False)
        self._continuity.reset()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        for slot in self._slots:
            slot.close()
        if self._finder is not None:
            self._finder.close()
            self._finder = None

    def __enter__(self) -> ParallelHandTracker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()

"""Hands tracked by one MediaPipe landmarker each, in parallel or one after the other.

MediaPipe's HandLandmarker infers its hands one after the other on one core: with the
full model and two hands that is ~54 ms a frame on a 2-core board, so a 30 fps camera
cannot be kept up with, and every command is at least that old. MediaPipe releases the
GIL while it infers, so two landmarkers can run at once. A *slot tracker* has one *slot*
per hand: a ``num_hands=1`` HandLandmarker in VIDEO mode. ``ParallelHandTracker`` runs
the slots concurrently (a two-hand frame costs about one hand's time, bench/e2e.py);
``SerialHandTracker`` runs them one after the other on the calling thread (single-core
boards: no thread hand-offs).

Per frame:

1. every *tracking* slot gets the frame as it is (one shared mp.Image). Its landmarker
   holds one hand, so it runs only the landmark model on its own tracking region (no
   palm detection);
2. while fewer than ``num_hands`` hands are tracked, one free slot *searches*: it gets
   the frame with the tracked hands blanked out, so MediaPipe's palm detection finds only
   a new hand. When it finds one it keeps tracking it from the next frame on (same image
   geometry, so MediaPipe's own tracking region stays valid);
3. two slots on one hand (hands crossing, a mask that lagged a fast hand) keep the more
   confident one; the other's landmarker is rebuilt before it searches again.

**Search cadence.** MediaPipe's own landmarker runs palm detection on every frame while
it has fewer hands than ``num_hands``: with one hand in view that doubles the cost of a
frame. Here, while at least one hand is tracked, a search that found nothing is repeated
only on every ``search_every``-th frame (a search that found a hand is repeated on the
next frame: hands often come together). A hand that appears is then found at most
``search_every - 1`` frames later than MediaPipe would find it; with no hand tracked a
search runs on every frame (it is the only work there is, and the first hand's onset
stays as short as it can be).

A slot whose landmarker returns no hand is free again (MediaPipe dropped its track, so
its state is clean). A hand appearing costs palm detection + landmarks once, the same as
MediaPipe's own tracker. Output is the same as :class:`~.hands.HandTracker`'s:
operator-labelled hands in normalized image coordinates, Left first.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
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
    # with a hand tracked, an empty search is repeated on every k-th frame (1: every frame)
    search_every: int = 2

    def __post_init__(self) -> None:
        if not 0.0 < self.duplicate_iou < 1.0:
            raise ValueError("duplicate_iou must be in (0, 1)")
        if self.mask_scale < 1.0:
            raise ValueError("mask_scale must be >= 1")
        if not 1 <= self.search_every <= 30:
            raise ValueError(f"search_every must be in 1..30, got {self.search_every}")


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

    def infer(self, image, t_ms: int):
        """``image``: a mediapipe.Image (shared by the tracking slots of one frame)."""
        return self.landmarker.detect_for_video(image, self.timestamps(t_ms))

    def search(self, rgb: np.ndarray, blanks: list[Box], t_ms: int):
        """Palm detection on the frame with ``blanks`` zeroed (a copy; on this slot's
        thread, so the caller does not wait for it)."""
        if blanks:
            rgb = rgb.copy()
            for box in blanks:
                rgb[box.y0 : box.y1, box.x0 : box.x1] = 0
        return self.infer(mp_image(rgb), t_ms)

    def close(self) -> None:
        if self.landmarker is not None:
            self.landmarker.close()
            self.landmarker = None


def mp_image(rgb: np.ndarray):
    import mediapipe as mp

    return mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb)


class SlotHandTracker:
    """One landmarker per hand (see the module docstring); subclasses decide whether the
    slots of a frame run at once (:class:`ParallelHandTracker`) or one after the other
    (:class:`SerialHandTracker`). Drop-in for :class:`~.hands.HandTracker` in VIDEO mode."""

    running_mode = "video"
    model_variant = "custom"  # which cached model (full | lite), set by whoever built it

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
        self._closed = False
        self._slots: list[_Slot] = []  # so that close() works if a landmarker fails to load
        self._slots = [_Slot(settings) for _ in range(num_hands)]
        self._continuity = HandednessTracker(handedness or HandednessConfig())
        self._search_wait = 0  # frames to skip before the next search (while tracking)
        self.search_runs = 0  # frames on which a slot searched (for benchmarks and tests)

    # -- per frame -------------------------------------------------------------------

    def _run(self, jobs: list[tuple[Callable, tuple]]) -> list:
        """Run ``fn(*args)`` for every job; results in order."""
        raise NotImplementedError

    def _searcher(self, tracking: list[_Slot]) -> _Slot | None:
        """The free slot that searches on this frame, if any (the search cadence)."""
        searcher = next((slot for slot in self._slots if not slot.tracking), None)
        if searcher is None:
            return None
        if tracking and self._search_wait > 0:
            self._search_wait -= 1
            return None
        return searcher

    def detect(self, image_bgr: np.ndarray, t_ms: int = 0) -> list[HandObservation]:
        """Hands in one frame; ``t_ms`` is the capture time."""
        if self._closed:
            raise RuntimeError(f"{type(self).__name__} is closed")
        rgb = to_rgb(image_bgr)
        height, width = rgb.shape[:2]
        tracking = [slot for slot in self._slots if slot.tracking]
        slots: list[_Slot] = []
        jobs: list[tuple[Callable, tuple]] = []
        if tracking:
            image = mp_image(rgb)
            slots += tracking
            jobs += [(slot.infer, (image, t_ms)) for slot in tracking]
        searcher = self._searcher(tracking)
        if searcher is not None:
            self.search_runs += 1
            searcher.ready_to_search()
            scale = self.config.mask_scale
            blanks = [
                square_around(slot.box.centre, slot.box.side * scale, width, height)
                for slot in tracking
                if slot.box is not None
            ]
            slots.append(searcher)
            jobs.append((searcher.search, (rgb, blanks, t_ms)))

        found: list[tuple[_Slot, _Hand]] = []
        for slot, result in zip(slots, self._run(jobs), strict=True):
            hand = _hand_of(result, width, height)
            if hand is None:
                slot.free(clean=True)  # MediaPipe found nothing / dropped its track
            else:
                found.append((slot, hand))
        kept = self._without_duplicates(found)
        if searcher is not None:
            new = any(slot is searcher for slot, _ in kept)
            self._search_wait = 0 if new else self.config.search_every - 1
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
        self._search_wait = 0
        self._continuity.reset()

    def close(self) -> None:
        self._closed = True
        for slot in self._slots:
            slot.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()


class SerialHandTracker(SlotHandTracker):
    """The slots one after the other on the calling thread (``hand_tracker = "single"``):
    for a single-core board, where threads could not overlap anything."""

    def _run(self, jobs: list[tuple[Callable, tuple]]) -> list:
        return [fn(*args) for fn, args in jobs]


class ParallelHandTracker(SlotHandTracker):
    """The slots of a frame at once: all but one on a thread pool, the last on the calling
    thread (one hand-off fewer). The daemon's default."""

    def __init__(self, model_path: str | Path, **options) -> None:
        self._pool: ThreadPoolExecutor | None = None
        super().__init__(model_path, **options)
        if self.num_hands > 1:
            self._pool = ThreadPoolExecutor(self.num_hands - 1, thread_name_prefix="hand-slot")

    def _run(self, jobs: list[tuple[Callable, tuple]]) -> list:
        if not jobs:
            return []
        assert self._pool is not None or len(jobs) == 1
        futures: list[Future] = [self._pool.submit(fn, *args) for fn, args in jobs[:-1]]
        fn, args = jobs[-1]
        last = fn(*args)
        return [future.result() for future in futures] + [last]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        super().close()

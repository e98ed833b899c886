"""Hands tracked by one MediaPipe landmarker each, in parallel or one after the other.

MediaPipe's HandLandmarker infers its hands one after the other on one core: with the
full model and two hands that is ~54 ms a frame on a 2-core board, so a 30 fps camera
cannot be kept up with, and every command is at least that old. MediaPipe releases the
GIL while it infers, so two landmarkers can run at once. A *slot tracker* has one *slot*
per hand: a ``num_hands=1`` HandLandmarker in VIDEO mode. ``ParallelHandTracker`` runs
the slots concurrently (a two-hand frame costs about one hand's time, bench/e2e.py);
``SerialHandTracker`` runs them one after the other on the calling thread (single-core
boards: no thread hand-offs), and while every wanted hand is tracked hands them all to one
``num_hands`` landmarker, one MediaPipe call a frame (*the pair*, see its docstring).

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
import math
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.handedness import HandednessConfig, HandednessTracker
from gesture_teleop.daemon.perception.hands import (
    LandmarkerHands,
    LandmarkerSettings,
    MonotonicTimestamps,
    label_hands,
    mp_image,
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
    """The pixel box of a hand's landmarks (normalized image coordinates, float32)."""
    xy = landmarks[:, :2]
    size = np.array((width, height), xy.dtype)
    # min/max of the scaled coordinates = the scaled min/max (rounding is monotonic): two
    # reductions instead of four, and the ceiling of an exact float
    (x0, y0), (x1, y1) = (
        (np.minimum.reduce(xy) * size).tolist(),
        (np.maximum.reduce(xy) * size).tolist(),
    )
    return Box(int(x0), int(y0), math.ceil(x1) + 1, math.ceil(y1) + 1)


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


def _hands_of(result: LandmarkerHands, width: int, height: int) -> list[_Hand]:
    """A landmarker's hands, in whole-frame coordinates."""
    return [
        _Hand(landmarks, world, label, score, hand_box(landmarks, width, height))
        for landmarks, world, label, score in zip(
            result.landmarks, result.world, result.labels, result.scores, strict=True
        )
    ]


def _hand_of(result, width: int, height: int) -> _Hand | None:
    """A num_hands=1 landmarker's result -> its hand, if any."""
    hands = _hands_of(result, width, height)
    return hands[0] if hands else None


def _distinct(hands: list[_Hand], iou: float) -> list[_Hand]:
    """``hands`` without the less sure of two that overlap by ``iou`` (one hand tracked
    twice), in their order when there are none."""
    kept: list[_Hand] = []
    for hand in sorted(hands, key=lambda h: -h.score):
        if all(hand.box.iou(other.box) < iou for other in kept):
            kept.append(hand)
    return hands if len(kept) == len(hands) else kept


class _Slot:
    """One hand: a num_hands=1 VIDEO landmarker, tracking or free. (The serial tracker's
    *pair* is a ``_Slot`` of ``hands`` = all the hands wanted.)"""

    def __init__(self, settings: LandmarkerSettings, hands: int = 1) -> None:
        self._settings = settings
        self._hands = hands
        self.landmarker = settings.create("video", hands)
        self.timestamps = MonotonicTimestamps()
        self.box: Box | None = None  # the tracked hand's box in the last frame
        self.clean = True  # MediaPipe holds no track in this landmarker
        # holds a track from before the pair took over (serial tracker): the next call
        # either keeps a hand there or drops it, so it needs no rebuild (see _hand_over)
        self.stale = False

    @property
    def tracking(self) -> bool:
        return self.box is not None

    def free(self, *, clean: bool) -> None:
        self.box = None
        self.clean = clean
        self.stale = False

    def set_aside(self) -> None:
        """The pair tracks every hand now: this slot's track goes stale."""
        self.box = None
        self.clean = False
        self.stale = True

    def ready_to_search(self) -> None:
        """A landmarker that still holds a track would not search: rebuild it."""
        if not self.clean:
            self.close()
            self.landmarker = self._settings.create("video", self._hands)
            self.timestamps = MonotonicTimestamps()
            self.clean = True

    def infer(self, image, t_ms: int) -> LandmarkerHands:
        """``image``: a mediapipe.Image (shared by the tracking slots of one frame)."""
        return self.landmarker.hands_for_video(image, self.timestamps(t_ms))

    def search(self, rgb: np.ndarray, blanks: list[Box], t_ms: int):
        """Palm detection on the frame with ``blanks`` zeroed (a copy; on this slot's
        thread, so the caller does not wait for it)."""
        if blanks:
            rgb = rgb.copy()
            for box in blanks:
                rgb[box.y0 : box.y1, box.x0 : box.x1] = 0
        return self.infer(mp_image(rgb), t_ms)

    def only(self, rgb: np.ndarray, keep: Box, t_ms: int):
        """The frame with everything outside ``keep`` zeroed (a copy)."""
        shown = np.zeros_like(rgb)
        shown[keep.y0 : keep.y1, keep.x0 : keep.x1] = rgb[keep.y0 : keep.y1, keep.x0 : keep.x1]
        return self.infer(mp_image(shown), t_ms)

    def close(self) -> None:
        if self.landmarker is not None:
            self.landmarker.close()
            self.landmarker = None


class _Frame:
    """One frame in RGB, and its mp.Image made once, when a tracking call needs it (the
    tracking slots and the pair share it)."""

    __slots__ = ("_image", "height", "rgb", "t_ms", "width")

    def __init__(self, rgb: np.ndarray, t_ms: int) -> None:
        self.rgb = rgb
        self.t_ms = t_ms
        self.height, self.width = rgb.shape[:2]
        self._image = None

    def image(self):
        if self._image is None:
            self._image = mp_image(self.rgb)
        return self._image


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
        self._settings = settings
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
        hands = self._hands(_Frame(to_rgb(image_bgr), t_ms))
        return label_hands(
            [h.landmarks for h in hands],
            [h.world for h in hands],
            [h.label for h in hands],
            [h.score for h in hands],
            self.mirror,
            self._continuity,
            t_ms,
        )

    def _hands(self, frame: _Frame) -> list[_Hand]:
        return self._slot_hands(frame)

    def _slot_hands(self, frame: _Frame) -> list[_Hand]:
        """The tracking slots on the frame, and a search if one is due."""
        rgb, t_ms, width, height = frame.rgb, frame.t_ms, frame.width, frame.height
        tracking = [slot for slot in self._slots if slot.tracking]
        slots: list[_Slot] = []
        jobs: list[tuple[Callable, tuple]] = []
        if tracking:
            image = frame.image()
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
        return [hand for _, hand in kept]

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
            if slot.tracking or slot.stale:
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
    for a single-core board, where threads could not overlap anything.

    **The pair.** While every wanted hand is tracked there is nothing to search for, and
    one ``num_hands``-hand landmarker (*the pair*) tracks them all in one MediaPipe call,
    as MediaPipe's own tracker does: one call and one hand-off a frame instead of one per
    hand (bench/stage_cpu.py: the calls' Python side, their dispatcher threads and the
    graph's per-call work). The slots still do everything else (a hand missing: the
    search cadence):

    * **slots -> pair.** On a frame after the one whose search found the last hand (all
      ``num_hands`` tracked by slots, no search), the pair runs too (*the probe*; it does
      its own palm detection: it tracks fewer hands than it wants). If it finds the same
      hands (each box overlapping a slot's by ``duplicate_iou``) it tracks alone from the
      next frame on; the slots' tracks go stale. Else it is tried again
      ``probe_every`` frames later.
    * **pair -> slots.** When the pair finds fewer hands, its hands are this frame's
      output, and in the same frame the slots take over: slot ``i`` gets the frame with
      everything but hand ``i``'s square blanked (it keeps the hand if its stale track
      still holds it, else it drops that track and finds the hand by palm detection on
      the next frame's search), the other slots search with every hand blanked (which
      clears their stale tracks). A hand not taken over is searched for on the next
      frame. The pair never runs while a hand is missing, so the cadence holds.
    """

    probe_every = 30  # frames between two probes that did not find the slots' hands

    def __init__(self, model_path: str | Path, **options) -> None:
        self._pair: _Slot | None = None
        super().__init__(model_path, **options)
        if self.num_hands > 1:
            self._pair = _Slot(self._settings, self.num_hands)
        self._pair_on = False
        self._probe_wait = 0
        self.pair_frames = 0  # frames tracked by the pair alone (for benchmarks and tests)
        self.handovers = 0  # pair -> slots

    def _run(self, jobs: list[tuple[Callable, tuple]]) -> list:
        return [fn(*args) for fn, args in jobs]

    def _hands(self, frame: _Frame) -> list[_Hand]:
        if self._pair_on:
            return self._pair_hands(frame)
        searches = self.search_runs
        hands = self._slot_hands(frame)
        if self._pair is not None and len(hands) == self.num_hands:
            if self.search_runs != searches:
                self._probe_wait = 0  # the last hand was just found: probe on the next frame
            elif self._probe_wait > 0:
                self._probe_wait -= 1
            else:
                self._probe(frame, hands)
        return hands

    def _probe(self, frame: _Frame, hands: list[_Hand]) -> None:
        assert self._pair is not None
        found = _hands_of(self._pair.infer(frame.image(), frame.t_ms), frame.width, frame.height)
        iou = self.config.duplicate_iou
        if len(found) == len(hands) and all(
            any(hand.box.iou(other.box) >= iou for other in found) for hand in hands
        ):
            self._pair_on = True
            for slot in self._slots:
                slot.set_aside()
        else:
            self._probe_wait = self.probe_every

    def _pair_hands(self, frame: _Frame) -> list[_Hand]:
        assert self._pair is not None
        self.pair_frames += 1
        found = _hands_of(self._pair.infer(frame.image(), frame.t_ms), frame.width, frame.height)
        found = _distinct(found, self.config.duplicate_iou)  # as the slots' duplicates
        if len(found) < self.num_hands:
            self._pair_on = False
            self._hand_over(frame, found)
        return found

    def _hand_over(self, frame: _Frame, hands: list[_Hand]) -> None:
        """The pair lost a hand: the slots take over the ``hands`` it still has."""
        self.handovers += 1
        rgb, t_ms, width, height = frame.rgb, frame.t_ms, frame.width, frame.height
        scale = self.config.mask_scale
        squares = [square_around(h.box.centre, h.box.side * scale, width, height) for h in hands]
        jobs: list[tuple[Callable, tuple]] = [
            (slot.only, (rgb, squares[i], t_ms)) if i < len(hands)
            else (slot.search, (rgb, squares, t_ms))
            for i, slot in enumerate(self._slots)
        ]  # fmt: skip
        iou = self.config.duplicate_iou
        missing = False
        for i, (slot, result) in enumerate(zip(self._slots, self._run(jobs), strict=True)):
            hand = _hand_of(result, width, height)
            if hand is None:
                slot.free(clean=True)  # its stale track dropped
                missing |= i < len(hands)
            elif i < len(hands) and hand.box.iou(hands[i].box) >= iou:
                slot.free(clean=False)
                slot.box = hand.box  # tracking hand i from here on
            else:  # not the hand it was shown (or a search hit the pair missed)
                slot.free(clean=False)  # rebuilt before it searches
                missing |= i < len(hands)
        self._search_wait = 0 if missing else self.config.search_every - 1

    def reset(self) -> None:
        self._pair_on = False
        self._probe_wait = 0
        super().reset()

    def close(self) -> None:
        super().close()
        if self._pair is not None:
            self._pair.close()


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

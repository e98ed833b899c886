"""The perception stage of the loop: frame -> hands (+ pose) -> MLP -> One Euro -> debounce
-> operator frame.

``Perception(frame)`` returns a :class:`~gesture_teleop.daemon.perception.types.Perceived` (the
Observation for the policy plus per-stage times). Image frames go through the MediaPipe
trackers; trace records (already tracked, raw camera coordinates) skip straight to the
classifier, so a replayed trace exercises the same classifier, filter, debounce and
operator frame as a live camera. The classifier sees the tracker's landmarks (the hand's
shape as tracked this frame); the One Euro filter smooths what the policy follows. The
pose tracker is built and run only when the profile needs it.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gesture_teleop.daemon.config import DaemonConfig
from gesture_teleop.daemon.perception.debounce import DebounceConfig, HandDebouncers
from gesture_teleop.daemon.perception.filters import HandFilterBank, OneEuroConfig
from gesture_teleop.daemon.perception.operator_frame import OperatorFrame
from gesture_teleop.daemon.perception.types import HandTracker, Observation, Perceived, SourceItem

if TYPE_CHECKING:
    from gesture_teleop.daemon.perception.models import ModelPaths, Variant


class Perception:
    def __init__(
        self,
        classifier: Any,
        debouncers: HandDebouncers,
        filters: HandFilterBank,
        hands: HandTracker | None = None,
        pose: Any | None = None,
        frame: OperatorFrame | None = None,
    ) -> None:
        self.classifier = classifier
        self.debouncers = debouncers
        self.filters = filters
        self.hands = hands
        self.pose = pose
        self.frame = frame or OperatorFrame()

    @property
    def model_variant(self) -> str:
        """The hand model in use: full | lite | custom (--hand-model) | auto (still probing
        with --model-variant auto); empty without a hand tracker (a trace)."""
        return "" if self.hands is None else self.hands.model_variant

    def track(self, item: SourceItem) -> Observation:
        if isinstance(item, Observation):  # a trace record: hands already tracked
            return item
        if self.hands is None:
            raise RuntimeError("an image frame arrived but no hand tracker was built")
        t_ms = int(item.t * 1000)
        height, width = item.image.shape[:2]
        return Observation(
            t=item.t,
            stamp_us=item.stamp_us,
            index=item.index,
            image_size=(width, height),
            hands=self.hands.detect(item.image, t_ms),
            pose=self.pose.detect(item.image, t_ms) if self.pose is not None else None,
        )

    def __call__(self, item: SourceItem) -> Perceived:
        begin = time.perf_counter()
        seen = self.track(item)
        tracked = time.perf_counter()
        raw = self.classifier.classify_batch(seen.hands, seen.image_size)
        obs = self.filters.apply(seen)  # one filtered copy per hand, in the same order
        self.debouncers.apply(obs.hands, raw)  # a lost hand re-enters through the debounce
        obs = self.frame.apply(obs)  # +x = the operator's right, for the policy and preview
        done = time.perf_counter()
        return Perceived(obs, (tracked - begin) * 1e3, (done - tracked) * 1e3)

    def close(self) -> None:
        for tracker in (self.hands, self.pose):
            if tracker is not None:
                tracker.close()


def model_paths(config: DaemonConfig, variant: Variant, *, need_pose: bool) -> ModelPaths:
    """The model files ``config.perception`` names (``variant`` of the cached hand model)."""
    from gesture_teleop.daemon.perception.models import resolve_models

    p = config.perception
    return resolve_models(
        models_dir=p.models_dir or None,
        variant=variant,
        hand_model=p.hand_model or None,
        pose_model=p.pose_model or None,
        allow_fetch=p.fetch_models,
        need_pose=need_pose,
    )


def load_gestures(config: DaemonConfig):
    """The gesture classifier: the enrolled operator's weights (``perception.operator``)
    or the shipped ones. A missing or broken operator file is a ConfigError (exit 2,
    before anything is sent)."""
    from gesture_teleop.daemon.config import ConfigError
    from gesture_teleop.daemon.perception.classifier import GestureClassifier, GestureModelError

    p = config.perception
    try:
        return GestureClassifier.load(mirrored_image=p.mirror, operator=p.operator or None)
    except GestureModelError as exc:
        raise ConfigError("perception.operator", str(exc)) from None


def build_perception(
    config: DaemonConfig,
    *,
    needs_pose: bool,
    needs_trackers: bool,
    frame_budget_s: float = 1 / 30,
) -> Perception:
    """Load the classifier and, for image sources, the MediaPipe models (fetched if missing).
    ``frame_budget_s`` (1 / the camera's fps) is what --model-variant auto fits a model to."""
    p = config.perception
    hands: HandTracker | None = None
    pose = None
    if needs_trackers:
        from gesture_teleop.daemon.perception import hands as mediapipe_hands
        from gesture_teleop.daemon.perception.auto_variant import AutoVariantHands
        from gesture_teleop.daemon.perception.parallel_hands import (
            ParallelHandTracker,
            ParallelTrackingConfig,
            SerialHandTracker,
            SlotHandTracker,
        )
        from gesture_teleop.daemon.perception.pose import PoseTracker

        auto = p.model_variant == "auto"
        variant: Variant = "lite" if p.model_variant == "lite" else "full"  # auto starts full
        paths = model_paths(config, variant, need_pose=needs_pose)
        options: dict[str, Any] = {
            "num_hands": p.num_hands,
            "min_hand_detection_confidence": p.min_detection_confidence,
            "min_hand_presence_confidence": p.min_presence_confidence,
            "min_tracking_confidence": p.min_tracking_confidence,
            "mirror": p.mirror,
        }

        def hand_tracker(model: Path) -> mediapipe_hands.HandTracker | SlotHandTracker:
            if p.num_hands == 1:  # MediaPipe's own: it searches only while it tracks nothing
                return mediapipe_hands.HandTracker(model, **options)
            tracker = ParallelHandTracker if p.hand_tracker == "parallel" else SerialHandTracker
            search = ParallelTrackingConfig(search_every=p.palm_search_every)
            return tracker(model, config=search, **options)

        if auto:
            lite = model_paths(config, "lite", need_pose=False).hand
            model = {"full": paths.hand, "lite": lite}
            hands = AutoVariantHands(
                lambda v: hand_tracker(model[v]), frame_budget_s=frame_budget_s
            )
        else:
            tracker = hand_tracker(paths.hand)
            tracker.model_variant = "custom" if p.hand_model else p.model_variant
            hands = tracker
        if needs_pose:
            pose = PoseTracker(paths.pose)
    filters = HandFilterBank(OneEuroConfig(p.filter_min_cutoff, p.filter_beta, p.filter_d_cutoff))
    return Perception(
        load_gestures(config),
        HandDebouncers(DebounceConfig(p.debounce_enter_frames, p.debounce_exit_frames)),
        filters,
        hands=hands,
        pose=pose,
        frame=operator_frame(config),
    )


def operator_frame(config: DaemonConfig) -> OperatorFrame:
    """``camera.facing`` and ``perception.mirror`` as the operator's frame."""
    return OperatorFrame(facing=config.camera.facing, mirrored=config.perception.mirror)

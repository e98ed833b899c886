"""The perception stage of the loop: frame -> hands (+ pose) -> One Euro -> MLP -> debounce.

``Perception(frame)`` returns a :class:`~gesture_teleop.daemon.loop.Perceived` (the
Observation for the policy plus per-stage times). Image frames go through the MediaPipe
trackers; trace records (already tracked) skip straight to filtering, so a replayed
trace exercises the same filter, classifier and debounce as a live camera. The pose
tracker is built and run only when the profile needs it.
"""

from __future__ import annotations

import time
from argparse import Namespace
from typing import Any

from gesture_teleop.daemon.config import DaemonConfig
from gesture_teleop.daemon.loop import Perceived
from gesture_teleop.daemon.perception.debounce import DebounceConfig, HandDebouncers
from gesture_teleop.daemon.perception.filters import HandFilterBank, OneEuroConfig
from gesture_teleop.daemon.perception.types import Frame, Observation


class Perception:
    def __init__(
        self,
        classifier: Any,
        debouncers: HandDebouncers,
        filters: HandFilterBank,
        hands: Any | None = None,
        pose: Any | None = None,
    ) -> None:
        self.classifier = classifier
        self.debouncers = debouncers
        self.filters = filters
        self.hands = hands
        self.pose = pose

    def track(self, item: Frame | Observation) -> Observation:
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

    def __call__(self, item: Frame | Observation) -> Perceived:
        begin = time.perf_counter()
        obs = self.filters.apply(self.track(item))
        tracked = time.perf_counter()
        raw = self.classifier.classify_batch(obs.hands, obs.image_size)
        self.debouncers.apply(obs.hands, raw)  # a lost hand re-enters through the debounce
        done = time.perf_counter()
        return Perceived(obs, (tracked - begin) * 1e3, (done - tracked) * 1e3)

    def close(self) -> None:
        for tracker in (self.hands, self.pose):
            if tracker is not None:
                tracker.close()


def model_namespace(config: DaemonConfig) -> Namespace:
    p = config.perception
    return Namespace(
        models_dir=p.models_dir or None,
        model_variant=p.model_variant,
        hand_model=p.hand_model or None,
        pose_model=p.pose_model or None,
        no_fetch=not p.fetch_models,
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


def build_perception(config: DaemonConfig, *, needs_pose: bool, needs_trackers: bool) -> Perception:
    """Load the classifier and, for image sources, the MediaPipe models (fetched if missing)."""
    p = config.perception
    hands = pose = None
    if needs_trackers:
        from gesture_teleop.daemon.perception.hands import HandTracker
        from gesture_teleop.daemon.perception.models import models_from_args
        from gesture_teleop.daemon.perception.parallel_hands import ParallelHandTracker
        from gesture_teleop.daemon.perception.pose import PoseTracker

        paths = models_from_args(model_namespace(config), need_pose=needs_pose)
        parallel = p.hand_tracker == "parallel" and p.num_hands > 1
        hands = (ParallelHandTracker if parallel else HandTracker)(
            paths.hand,
            num_hands=p.num_hands,
            min_hand_detection_confidence=p.min_detection_confidence,
            min_hand_presence_confidence=p.min_presence_confidence,
            min_tracking_confidence=p.min_tracking_confidence,
            mirror=p.mirror,
        )
        if needs_pose:
            pose = PoseTracker(paths.pose)
    filters = HandFilterBank(OneEuroConfig(p.filter_min_cutoff, p.filter_beta, p.filter_d_cutoff))
    return Perception(
        load_gestures(config),
        HandDebouncers(DebounceConfig(p.debounce_enter_frames, p.debounce_exit_frames)),
        filters,
        hands=hands,
        pose=pose,
    )

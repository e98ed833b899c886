"""Check a built reel against its ground truth with the daemon's real hand tracker.

Every (sampled) frame goes through :class:`HandTracker` (MediaPipe VIDEO mode, the mirror
setting the sidecar states). Each ground-truth hand is matched to the nearest detection;
the check records whether it was found, with the right operator handedness, how far the
wrist and the 21 landmarks are from the truth (as a fraction of the image size:
sqrt(dx^2 + dy^2) with dx in widths and dy in heights), and optionally the gesture a
classifier gives it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from gesture_teleop.daemon.perception.types import Gesture, HandObservation
from gesture_teleop.tools.reels.truth import ReelTruth, read_truth, truth_path_for

INDEX_TIP = 8
MATCH_RADIUS = 0.12  # a detection whose wrist is farther from the truth is another hand
# (hand, (width, height)) -> (gesture, score), e.g. GestureClassifier(...).classify
Classify = Callable[[HandObservation, tuple[int, int]], tuple[Gesture, float]]


@dataclass(slots=True)
class TrackCheck:
    track: str
    operator_hand: str
    gesture: str
    expected: int = 0  # sampled frames showing this hand
    found: int = 0  # ... with a detection matched to it
    right_hand: int = 0  # ... whose operator handedness is right
    hold_frames: int = 0  # sampled frames in a hold segment, found
    hold_gesture_ok: int = 0  # ... classified as the intended gesture
    frames: list[int] = field(default_factory=list)  # found frames, parallel to the errors
    wrist_errors: list[float] = field(default_factory=list)
    landmark_errors: list[float] = field(default_factory=list)  # mean over 21, per frame
    tip_errors: list[float] = field(default_factory=list)  # index fingertip (landmark 8)

    @property
    def detection_rate(self) -> float:
        return self.found / self.expected if self.expected else 0.0

    @property
    def handedness_rate(self) -> float:
        return self.right_hand / self.found if self.found else 0.0

    @property
    def gesture_rate(self) -> float | None:
        return self.hold_gesture_ok / self.hold_frames if self.hold_frames else None


@dataclass(slots=True)
class ReelCheck:
    reel: str
    frames_checked: int
    tracks: dict[str, TrackCheck]
    empty_frames: int = 0  # sampled frames with no hand in the truth
    false_hands: int = 0  # detections on them, or unmatched extra detections
    classified: bool = False
    image_size: tuple[int, int] = (640, 480)

    def errors(self, kind: str, frames: set[int] | None = None) -> np.ndarray:
        """All tracks' ``kind`` errors ("wrist", "landmark" or "tip"), optionally only on
        the given frame indices."""
        values = []
        for track in self.tracks.values():
            for index, error in zip(track.frames, getattr(track, f"{kind}_errors"), strict=True):
                if frames is None or index in frames:
                    values.append(error)
        return np.array(values)

    def summary(self) -> str:
        lines = [f"reel {self.reel}: {self.frames_checked} frames checked"]
        for t in self.tracks.values():
            wrist = np.array(t.wrist_errors) if t.wrist_errors else np.array([np.nan])
            marks = np.array(t.landmark_errors) if t.landmark_errors else np.array([np.nan])
            tips = np.array(t.tip_errors) if t.tip_errors else np.array([np.nan])
            gesture = (
                f", gesture on holds {t.hold_gesture_ok}/{t.hold_frames}" if self.classified else ""
            )
            lines.append(
                f"  {t.track:12s} {t.operator_hand:5s} {t.gesture:10s} found {t.found}/"
                f"{t.expected}, handedness {t.right_hand}/{t.found}, wrist err median "
                f"{np.median(wrist):.4f} max {np.max(wrist):.4f}, landmark err median "
                f"{np.median(marks):.4f} p95 {np.percentile(marks, 95):.4f}, index tip err "
                f"median {np.median(tips):.4f} max {np.max(tips):.4f}{gesture}"
            )
        lines.append(f"  empty frames {self.empty_frames}, false hands {self.false_hands}")
        return "\n".join(lines)


def check_reel(
    video: Path,
    truth: ReelTruth | Path | None = None,
    *,
    hand_model: Path,
    stride: int = 1,
    classify: Classify | None = None,
) -> ReelCheck:
    """Run the tracker on every ``stride``-th frame of ``video`` and compare with the truth."""
    from gesture_teleop.daemon.perception.hands import HandTracker

    video = Path(video)
    if truth is None:
        truth = truth_path_for(video)
    if not isinstance(truth, ReelTruth):
        truth = read_truth(Path(truth))
    tracks = {
        info["name"]: TrackCheck(info["name"], info["operator_hand"], info["gesture"])
        for info in truth.tracks
    }
    holds = set(truth.hold_frames())
    result = ReelCheck(
        truth.reel, 0, tracks, classified=classify is not None, image_size=truth.size
    )
    capture = cv2.VideoCapture(str(video))
    if not capture.isOpened():
        raise RuntimeError(f"cannot open reel video {video}")
    try:
        with HandTracker(hand_model, running_mode="video", mirror=truth.daemon_mirror) as tracker:
            for frame_truth in truth.frames:
                ok, image = capture.read()
                if not ok:
                    raise RuntimeError(f"{video}: ended at frame {frame_truth.index}")
                if frame_truth.index % stride:
                    continue
                detections = tracker.detect(image, round(frame_truth.t * 1000))
                result.frames_checked += 1
                _score_frame(result, frame_truth, detections, holds, classify)
    finally:
        capture.release()
    return result


def _score_frame(result, frame_truth, detections, holds, classify) -> None:
    if not frame_truth.hands:
        result.empty_frames += 1
        result.false_hands += len(detections)
        return
    unmatched = list(detections)
    for hand in frame_truth.hands:
        stats = result.tracks[hand.track]
        stats.expected += 1
        best, best_error = None, MATCH_RADIUS
        for detection in unmatched:
            error = _distance(detection.landmarks[0, :2], hand.wrist)
            if error < best_error:
                best, best_error = detection, error
        if best is None:
            continue
        unmatched.remove(best)
        stats.found += 1
        stats.right_hand += best.handedness == hand.operator_hand
        stats.frames.append(frame_truth.index)
        stats.wrist_errors.append(best_error)
        per_landmark = np.hypot(*(best.landmarks[:, :2] - hand.landmarks[:, :2]).T)
        stats.landmark_errors.append(float(per_landmark.mean()))
        stats.tip_errors.append(float(per_landmark[INDEX_TIP]))
        if classify is not None and frame_truth.index in holds:
            stats.hold_frames += 1
            gesture, _score = classify(best, result.image_size)
            stats.hold_gesture_ok += gesture == hand.gesture
    result.false_hands += len(unmatched)


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.hypot(*(np.asarray(a, np.float64) - b)))

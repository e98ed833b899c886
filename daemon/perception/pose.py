"""Body pose: MediaPipe Tasks PoseLandmarker -> (33, 4) array x, y, z, visibility.

Run it only when the active profile needs the arm (shoulder 11/12, elbow 13/14, wrist
15/16). x and y are normalized image coordinates, z relative depth (hip-centred, same
scale as x), visibility in [0, 1]. Left/right indices are the person's anatomical sides.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.hands import (
    LandmarkerOwner,
    MonotonicTimestamps,
    QuietLandmarker,
    RunningMode,
    mp_running_mode,
    to_mp_image,
)

LEFT_SHOULDER, RIGHT_SHOULDER = 11, 12
LEFT_ELBOW, RIGHT_ELBOW = 13, 14
LEFT_WRIST, RIGHT_WRIST = 15, 16


class PoseTracker(LandmarkerOwner):
    def __init__(
        self,
        model_path: str | Path,
        *,
        running_mode: RunningMode = "video",
        min_pose_detection_confidence: float = 0.5,
        min_pose_presence_confidence: float = 0.5,
        min_tracking_confidence: float = 0.5,
    ) -> None:
        from mediapipe.tasks.python import BaseOptions, vision

        model_path = Path(model_path)
        if not model_path.is_file():
            raise FileNotFoundError(f"pose model not found: {model_path}")
        self.model_path = model_path
        self.running_mode = running_mode
        options = vision.PoseLandmarkerOptions(
            base_options=BaseOptions(model_asset_path=str(model_path)),
            running_mode=mp_running_mode(running_mode),
            num_poses=1,
            min_pose_detection_confidence=min_pose_detection_confidence,
            min_pose_presence_confidence=min_pose_presence_confidence,
            min_tracking_confidence=min_tracking_confidence,
        )
        self._landmarker = QuietLandmarker(
            lambda: vision.PoseLandmarker.create_from_options(options)
        )
        self._timestamps = MonotonicTimestamps()

    def detect(self, image_bgr: np.ndarray, t_ms: int = 0) -> np.ndarray | None:
        """(33, 4) float32 x, y, z, visibility of the most prominent person, or None."""
        if self._landmarker is None:
            raise RuntimeError("PoseTracker is closed")
        image = to_mp_image(image_bgr)
        if self.running_mode == "video":
            result = self._landmarker.detect_for_video(image, self._timestamps(t_ms))
        else:
            result = self._landmarker.detect(image)
        if not result.pose_landmarks:
            return None
        return np.array(
            [(p.x, p.y, p.z, p.visibility or 0.0) for p in result.pose_landmarks[0]],
            dtype=np.float32,
        )

"""Inputs of the HIL scenarios: reels built once per session, landmark traces derived from a
reel's ground truth (for the fault tests, which exercise the wire and the endpoint, not the
tracker), and the operator's finger flexion measured independently of the daemon."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
FINGER_VIDEO = "videos/dex_retargeting/human_hand_video.mp4"
FINGERS = ("thumb", "index", "middle", "ring", "little")
# Landmark chains per finger: the flexion is the sum of the angles between consecutive bones.
FINGER_CHAINS = (
    (0, 1, 2, 3, 4),
    (0, 5, 6, 7, 8),
    (0, 9, 10, 11, 12),
    (0, 13, 14, 15, 16),
    (0, 17, 18, 19, 20),
)


def build_reel(name: str, out_dir: Path, data: Path) -> tuple[Path, Path]:
    """Build a committed reel script with the project's builder from the photos in ``data``
    (the shared data folder); (video, truth sidecar)."""
    video = out_dir / f"{name}.avi"
    cmd = [sys.executable, "-m", "gesture_teleop.tools.reels", "build", name, "--out", str(video),
           "--data", str(data)]  # fmt: skip
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, f"reel build {name} failed: {proc.stdout}{proc.stderr}"
    truth = video.with_suffix(".truth.json")
    assert video.is_file() and truth.is_file(), proc.stdout
    return video, truth


def write_trace(truth_path: Path, frame_indices: Iterable[int], out: Path) -> Path:
    """A landmark trace (daemon ``--source X.jsonl``) of the given ground-truth frames of a
    reel, re-timed at the reel's fps: every hand with the operator's handedness and the 21
    image landmarks MediaPipe found on the source photo, moved as the reel moved it."""
    from gesture_teleop.tools.reels import read_truth

    truth = read_truth(truth_path)
    fps = float(truth.fps)
    with out.open("w") as f:
        for n, index in enumerate(frame_indices):
            frame = truth.frames[index]
            hands = [
                {
                    "handedness": hand.operator_hand,
                    "landmarks": np.asarray(hand.landmarks, dtype=float).tolist(),
                    "score": 0.98,
                }
                for hand in frame.hands
            ]
            line = {"t_ms": n * 1000.0 / fps, "frame": n, "image_size": list(truth.size)}
            f.write(json.dumps({**line, "hands": hands}) + "\n")
    return out


def hold_frame(truth_path: Path, track: str, at_s: float) -> int:
    """Index of the truth frame at ``at_s`` seconds, checked to show ``track`` holding still."""
    from gesture_teleop.tools.reels import read_truth

    truth = read_truth(truth_path)
    index = round(at_s * truth.fps)
    hands = [h for h in truth.frames[index].hands if h.track == track]
    assert hands and not hands[0].moving, f"{track} is not holding still at {at_s} s"
    return index


def finger_flexion(landmarks: np.ndarray) -> np.ndarray:
    """Per finger, the sum of the angles (rad) between consecutive bones; 0 = straight."""
    pts = np.asarray(landmarks, dtype=float)
    out = []
    for chain in FINGER_CHAINS:
        bones = np.diff(pts[list(chain)], axis=0)
        bones /= np.linalg.norm(bones, axis=1, keepdims=True) + 1e-12
        cosines = np.clip(np.sum(bones[:-1] * bones[1:], axis=1), -1.0, 1.0)
        out.append(float(np.sum(np.arccos(cosines))))
    return np.array(out)


def operator_finger_angles(
    video: Path, model: Path, stride: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """Finger flexions of the operator's hand in a video, straight from MediaPipe Tasks
    (IMAGE mode, world landmarks), without any daemon code: (video times s, (N, 5) rad).
    Frames without a hand are left out."""
    import cv2
    import mediapipe as mp
    from mediapipe.tasks.python import BaseOptions, vision

    options = vision.HandLandmarkerOptions(
        base_options=BaseOptions(model_asset_path=str(model)),
        running_mode=vision.RunningMode.IMAGE,
        num_hands=1,
    )
    cap = cv2.VideoCapture(str(video))
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    times, angles = [], []
    with vision.HandLandmarker.create_from_options(options) as landmarker:
        index = 0
        while True:
            ok, image = cap.read()
            if not ok:
                break
            if index % stride == 0:
                rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
                result = landmarker.detect(mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb))
                if result.hand_world_landmarks:
                    world = [(p.x, p.y, p.z) for p in result.hand_world_landmarks[0]]
                    times.append(index / fps)
                    angles.append(finger_flexion(np.array(world)))
            index += 1
    cap.release()
    return np.array(times), np.array(angles)


def best_lag_correlation(
    t_ref: np.ndarray,
    ref: np.ndarray,
    t_sig: np.ndarray,
    sig: np.ndarray,
    lags: Sequence[float],
) -> tuple[float, float]:
    """Max over ``lags`` of Pearson r between ref(t) and sig(t + lag) (sig interpolated at
    the reference times that fall inside its span); (r, lag)."""
    best = (-2.0, 0.0)
    for lag in lags:
        t = t_ref + lag
        inside = (t >= t_sig[0]) & (t <= t_sig[-1])
        if inside.sum() < 20:
            continue
        a, b = ref[inside], np.interp(t[inside], t_sig, sig)
        if np.std(a) < 1e-9 or np.std(b) < 1e-9:
            continue
        r = float(np.corrcoef(a, b)[0, 1])
        if r > best[0]:
            best = (r, lag)
    return best


def probe_perception_ms(video: Path, hand_model: Path, pose_model: Path, frames: int = 8) -> float:
    """Median wall ms per frame of hand + pose tracking on this machine right now."""
    import cv2
    from gesture_teleop.daemon.perception.hands import HandTracker
    from gesture_teleop.daemon.perception.pose import PoseTracker

    cap = cv2.VideoCapture(str(video))
    images = [cap.read()[1] for _ in range(frames + 2)]
    cap.release()
    durations = []
    with HandTracker(hand_model) as hands, PoseTracker(pose_model) as pose:
        for i, image in enumerate(images):
            start = time.perf_counter()
            hands.detect(image, i * 33)
            pose.detect(image, i * 33)
            if i >= 2:  # the first frames initialise the graphs
                durations.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(durations))

"""Steadiness on video: a gesture held for 5 s keeps its class after the daemon's debounce.

Runs the daemon's own chain per frame (MediaPipe hand landmarker in VIDEO mode, the
gesture classifier, the per-hand debouncer with its default settings) on

- the ``steady_hold`` reel (daemon/reels/scripts/steady_hold.toml: OpenPalm, ClosedFist,
  PointingUp and three real ThumbUp hands with the curled fingers (knuckles) to the
  camera, 5 s each with drift and tilt): per track, the share of its frames (after the
  first 0.3 s) whose debounced gesture is the track's, target >= 95 %;
- the real videos of ../shared/data/videos (no per-frame truth): the share of frames
  whose debounced class is the one the hand holds over the surrounding 5 s (the
  window's most common class), and what those classes are.

    nice -n 10 .venv/bin/python bench/steadiness.py [--weights W.npz] [--variants full,lite]
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.classifier import GestureClassifier
from gesture_teleop.daemon.perception.debounce import DebounceConfig, HandDebouncers
from gesture_teleop.daemon.perception.hands import HandTracker
from gesture_teleop.daemon.perception.models import ensure_models
from gesture_teleop.daemon.sources import VideoFileSource

ROOT = Path(__file__).resolve().parents[1]
REAL_VIDEOS = ("videos/dex_retargeting/human_hand_video.mp4",
               "videos/mediapipe_samples/hand_landmarker_android_test_video.mp4")  # fmt: skip
TARGET = 0.95
SETTLE_S = 0.3


def run_video(path: Path, classifier: GestureClassifier, hand_model: Path) -> list[list[dict]]:
    """Per frame: every hand's handedness, wrist, raw and debounced gesture."""
    frames = []
    debouncers = HandDebouncers(DebounceConfig())
    with VideoFileSource(path) as source, HandTracker(hand_model) as tracker:
        while (frame := source.read()) is not None:
            hands = tracker.detect(frame.image, round(frame.t * 1000))
            size = (frame.image.shape[1], frame.image.shape[0])
            debouncers.apply(hands, classifier.classify_batch(hands, size))
            frames.append([
                {"handedness": h.handedness, "wrist": h.landmarks[0, :2].copy(),
                 "raw": str(h.raw_gesture), "gesture": str(h.gesture)}
                for h in hands
            ])  # fmt: skip
    return frames


def reel_tracks(frames: list[list[dict]], truth) -> dict[str, dict]:
    """Per track: frames on screen after the settle time, and how many kept the class."""
    out: dict[str, dict] = {}
    first: dict[str, int] = {}
    settle = round(SETTLE_S * truth.fps)
    for ft in truth.frames:
        for hand in ft.hands:
            first.setdefault(hand.track, ft.index)
            if ft.index - first[hand.track] < settle:
                continue
            row = out.setdefault(hand.track, {"gesture": str(hand.gesture), "frames": 0,
                                              "kept": 0, "raw": 0, "got": Counter()})  # fmt: skip
            row["frames"] += 1
            detected = frames[ft.index] if ft.index < len(frames) else []
            near = [d for d in detected if np.linalg.norm(d["wrist"] - hand.wrist) < 0.1]
            got = near[0] if near else None
            row["got"][got["gesture"] if got else "(no hand)"] += 1
            row["kept"] += bool(got and got["gesture"] == row["gesture"])
            row["raw"] += bool(got and got["raw"] == row["gesture"])
    return out


def windowed(frames: list[list[dict]], fps: float, window_s: float = 5.0) -> dict:
    """Frames (one hand: the first) whose debounced class is the 5 s window's majority."""
    labels = [f[0]["gesture"] if f else "(no hand)" for f in frames]
    half = round(window_s * fps / 2)
    kept = 0
    for i, label in enumerate(labels):
        window = Counter(labels[max(0, i - half) : i + half + 1])
        kept += label == window.most_common(1)[0][0]
    return {"frames": len(labels), "kept": kept, "classes": Counter(labels)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--weights", type=Path, default=None)
    parser.add_argument("--variants", default="full,lite")
    parser.add_argument("--data", type=Path, default=None)
    args = parser.parse_args(argv)
    from gesture_teleop.daemon.reels import ensure_reel, read_truth
    from gesture_teleop.training.sources import data_dir

    data = args.data or data_dir()
    classifier = GestureClassifier.load(args.weights)
    reel = ensure_reel("steady_hold")
    truth = read_truth(reel.truth)
    passed = True
    print(f"weights: {args.weights or 'shipped default'}; debounce {DebounceConfig()}")
    for variant in args.variants.split(","):
        model = ensure_models(variant=variant).hand
        print(f"\n== {variant} hand model ==")
        frames = run_video(reel.video, classifier, model)
        print(f"reel steady_hold ({len(frames)} frames): share of each 5 s hold that keeps "
              f"its class after debounce (raw in brackets), target >= {TARGET:.0%}")  # fmt: skip
        for name, row in reel_tracks(frames, truth).items():
            share = row["kept"] / row["frames"]
            ok = share >= TARGET
            passed &= ok
            others = {k: v for k, v in row["got"].items() if k != row["gesture"]}
            print(f"  {name:8} {row['gesture']:11} {row['kept']:4d}/{row['frames']:<4d} "
                  f"{share:6.1%} (raw {row['raw'] / row['frames']:6.1%})  "
                  f"{'ok' if ok else 'MISSED'}  {dict(others) or ''}")  # fmt: skip
        for rel in REAL_VIDEOS:
            path = data / rel
            with VideoFileSource(path) as source:
                source_fps = source.fps
            frames = run_video(path, classifier, model)
            w = windowed(frames, source_fps)
            print(f"  {Path(rel).name}: {w['kept']}/{w['frames']} frames "
                  f"({w['kept'] / w['frames']:.1%}) hold their 5 s window's class; "
                  f"classes {dict(w['classes'].most_common())}")  # fmt: skip
    print("\nall held gestures steady" if passed else "\nSTEADINESS MISSED")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())

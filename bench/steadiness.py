"""Steadiness on video: a gesture held for 5 s keeps its class after the daemon's debounce.

Runs the daemon's own chain per frame (MediaPipe hand landmarker in VIDEO mode, the
gesture classifier, the per-hand debouncer with its default settings) on

- the ``steady_hold`` reel (tools/reels/scripts/steady_hold.toml: OpenPalm, ClosedFist,
  PointingUp and three real ThumbUp hands with the curled fingers (knuckles) to the
  camera, 5 s each with drift and tilt): per track, the share of its frames (after the
  first 0.3 s) whose debounced gesture is the track's, target >= 95 %;
- the real videos of ../shared/data/videos (no per-frame truth; neither is in the
  training data): the share of frames whose debounced class is the one the hand holds
  over the surrounding 5 s (the window's most common class), and what those classes are.

The reel's photos are in the shipped model's training data (as turned photos), so by
default (``--lopo``) each track is classified by a model trained with the shipped recipe
*without the person of its photo* (subhih, MediaPipe's gesture photos), as for a new
operator; ``--no-lopo`` uses the shipped weights (in-distribution).

    nice -n 10 .venv/bin/python bench/steadiness.py [--no-lopo] [--model ensemble]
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


def run_video(path: Path, classifiers: dict, hand_model: Path) -> dict[str, list[list[dict]]]:
    """Per classifier, per frame: every hand's handedness, wrist, raw and debounced
    gesture (one MediaPipe pass, each classifier with its own debouncers)."""
    frames: dict[str, list[list[dict]]] = {name: [] for name in classifiers}
    debouncers = {name: HandDebouncers(DebounceConfig()) for name in classifiers}
    with VideoFileSource(path) as source, HandTracker(hand_model) as tracker:
        while (frame := source.read()) is not None:
            hands = tracker.detect(frame.image, round(frame.t * 1000))
            size = (frame.image.shape[1], frame.image.shape[0])
            for name, classifier in classifiers.items():
                debouncers[name].apply(hands, classifier.classify_batch(hands, size))
                frames[name].append([
                    {"handedness": h.handedness, "wrist": h.landmarks[0, :2].copy(),
                     "raw": str(h.raw_gesture), "gesture": str(h.gesture)}
                    for h in hands
                ])  # fmt: skip
    return frames


def reel_tracks(frames: dict[str, list[list[dict]]], truth, model_of: dict) -> dict[str, dict]:
    """Per track: frames on screen after the settle time, and how many kept the class
    (each track read by its own classifier, ``model_of[track]``)."""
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
            mine = frames[model_of[hand.track]]
            detected = mine[ft.index] if ft.index < len(mine) else []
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
    parser.add_argument("--weights", type=Path, default=None, help="with --no-lopo")
    parser.add_argument("--model", choices=("ensemble", "seed000"), default="ensemble")
    parser.add_argument("--lopo", action=argparse.BooleanOptionalAction, default=True)
    parser.add_argument("--variants", default="full,lite")
    parser.add_argument("--data", type=Path, default=None)
    args = parser.parse_args(argv)
    from gesture_teleop.tools.reels import ensure_reel, read_truth
    from gesture_teleop.training.sources import data_dir, photo_person

    data = args.data or data_dir()
    reel = ensure_reel("steady_hold", data_dir=data)
    truth = read_truth(reel.truth)
    shipped = GestureClassifier.load(args.weights)
    classifiers = {"shipped": shipped}
    model_of = {t["name"]: "shipped" for t in truth.tracks}
    if args.lopo:
        from gesture_teleop.training import lopo, sources
        from gesture_teleop.training.train import TrainingOptions, fit_classifier

        options = TrainingOptions(model=args.model)
        corpus = sources.corpus(data)
        pool = lopo.Pool.build(corpus, options)
        for track in truth.tracks:
            person = photo_person(track["source"])
            model_of[track["name"]] = person
            if person not in classifiers:
                classifiers[person] = fit_classifier(*pool.without([person]), options)
                print(f"trained without {person}", flush=True)
    passed = True
    print(f"{'LOPO: each track by a model trained without its person' if args.lopo else ''}"
          f" weights: {args.weights or args.model}; debounce {DebounceConfig()}")  # fmt: skip
    for variant in args.variants.split(","):
        model = ensure_models(variant=variant).hand
        print(f"\n== {variant} hand model ==")
        frames = run_video(reel.video, classifiers, model)
        print(f"reel steady_hold ({len(frames['shipped'])} frames): share of each 5 s hold "
              f"that keeps its class after debounce (raw: brackets), >= {TARGET:.0%}")  # fmt: skip
        for name, row in reel_tracks(frames, truth, model_of).items():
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
            frames = run_video(path, {"shipped": shipped}, model)["shipped"]
            w = windowed(frames, source_fps)
            print(f"  {Path(rel).name}: {w['kept']}/{w['frames']} frames "
                  f"({w['kept'] / w['frames']:.1%}) hold their 5 s window's class; "
                  f"classes {dict(w['classes'].most_common())}")  # fmt: skip
    print("\nall held gestures steady" if passed else "\nSTEADINESS MISSED")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())

"""Gesture accuracy on the labelled real images of ../shared/data (none used in training).

Runs the real MediaPipe hand landmarker (IMAGE mode, 2 hands) and the gesture classifier
on every image in MANIFEST.tsv, then prints per-class accuracy on detected hands, the
confusion matrix, where MediaPipe found no hand (reported apart from misclassification),
and MediaPipe's own expected landmarks for its gesture test hands (incl. two real
ThumbUp hands). Writes the confusion matrix as a PNG.

    .venv/bin/python bench/accuracy.py [--model-variant full|lite] [--weights W.npz] [--errors]

The plot goes to docs/img/gesture_confusion.png (full hand model) or
docs/img/gesture_confusion_lite.png (lite) unless ``--png`` says otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter, defaultdict
from pathlib import Path

import cv2
import numpy as np
from gesture_teleop.daemon.perception.classifier import GestureClassifier
from gesture_teleop.daemon.perception.hands import HandTracker
from gesture_teleop.daemon.perception.models import ensure_models
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Gesture, HandObservation
from gesture_teleop.training import datasets

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SYNTH_SEED = 1000  # the shipped model is trained with seed 0
TARGETS = {Gesture.OPEN_PALM: 0.97, Gesture.CLOSED_FIST: 0.97, Gesture.POINTING_UP: 0.97,
           Gesture.NONE: 0.90}  # fmt: skip


def evaluate(data_dir: Path, classifier: GestureClassifier, hand_model: Path) -> dict:
    images = datasets.load_manifest(data_dir)
    confusion: dict[Gesture, Counter] = defaultdict(Counter)
    no_hand: Counter = Counter()
    images_per_class: Counter = Counter()
    errors = []
    records: list[tuple[Gesture, np.ndarray]] = []
    unlabelled = 0
    with HandTracker(hand_model, running_mode="image", num_hands=2) as tracker:
        for item in images:
            if item.gesture is None and not item.boxes:
                continue
            image = cv2.imread(str(item.path))
            if image is None:
                raise SystemExit(f"cannot read {item.path}")
            h, w = image.shape[:2]
            hands = tracker.detect(image)
            expected_any = item.gesture or item.boxes[0][0]
            images_per_class[expected_any] += 1
            if not hands:
                no_hand[(expected_any, item.label.startswith("NoHand"))] += 1
                continue
            probabilities = classifier.probabilities(hands, (w, h))
            decisions = classifier.decide(probabilities)
            for hand, row, (gesture, score) in zip(hands, probabilities, decisions, strict=True):
                expected = item.hand_label(hand.landmarks, w, h)
                if expected is None:
                    unlabelled += 1
                    continue
                confusion[expected][gesture] += 1
                records.append((expected, row))
                if gesture is not expected:
                    errors.append((str(item.path.relative_to(data_dir)), expected, gesture, score))
    return {
        "confusion": confusion,
        "no_hand": no_hand,
        "images": images_per_class,
        "errors": errors,
        "unlabelled": unlabelled,
        "records": records,
    }


def threshold_sweep(classifier: GestureClassifier, records, thresholds) -> list[tuple]:
    """Per-class accuracy if the score threshold were different (same probabilities)."""
    rows = []
    saved = classifier.threshold
    try:
        for t in thresholds:
            classifier.threshold = t
            hits: Counter = Counter()
            totals: Counter = Counter()
            for expected, row in records:
                totals[expected] += 1
                hits[expected] += classifier.decide(row)[0][0] is expected
            rows.append((t, {g: hits[g] / totals[g] for g in totals}))
    finally:
        classifier.threshold = saved
    return rows


def mediapipe_expected(data_dir: Path, classifier: GestureClassifier) -> list[tuple]:
    """Classify MediaPipe's expected landmarks for its gesture test images."""
    path = data_dir / "landmarks" / "mediapipe_tasks_testdata_gesture_landmarks.csv"
    data, names = datasets.load_mediapipe_landmark_csv(path)
    rows = []
    for name, points, right, label in zip(names, data.points, data.right, data.labels, strict=True):
        # points are pixel-proportional already: a 1x1 "image" keeps them as they are
        hand = HandObservation("Right" if right else "Left", points)
        gesture, score = classifier.classify(hand, (1, 1))
        rows.append((name, GESTURE_CLASSES[label], gesture, score))
    return rows


def synthetic_held_out(classifier: GestureClassifier, n_per_class: int, seed: int) -> dict:
    """Per-class accuracy on fresh synthetic hands (a seed the shipped model never saw):
    the only numbers there are for FingerGun."""
    data = datasets.synthesize(n_per_class, seed=seed)
    hands = [
        HandObservation("Right" if r else "Left", p / np.array([640.0, 480.0, 640.0]))
        for p, r in zip(data.points, data.right, strict=True)
    ]
    got = classifier.classify_batch(hands, (640, 480))
    out = {}
    for k, g in enumerate(GESTURE_CLASSES):
        idx = np.flatnonzero(data.labels == k)
        out[g] = float(np.mean([got[i][0] is g for i in idx]))
    return out


def plot(confusion: dict[Gesture, Counter], path: Path, variant: str = "full") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [g for g in GESTURE_CLASSES if g in confusion]
    matrix = np.array([[confusion[r][c] for c in GESTURE_CLASSES] for r in rows], float)
    share = matrix / np.maximum(matrix.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
    for i in range(len(rows)):
        for j in range(len(GESTURE_CLASSES)):
            if matrix[i, j]:
                color = "white" if share[i, j] > 0.5 else "black"
                ax.text(j, i, f"{int(matrix[i, j])}", ha="center", va="center", color=color)
    ax.set_xticks(
        range(len(GESTURE_CLASSES)), [str(g) for g in GESTURE_CLASSES], rotation=25, ha="right"
    )
    ax.set_yticks(range(len(rows)), [str(r) for r in rows])
    ax.set_xlabel("predicted")
    ax.set_ylabel("true (MANIFEST my_label)")
    ax.set_title(f"Gesture classifier on real images (detected hands, {variant} hand model)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=DATA)
    parser.add_argument("--weights", type=Path, default=None)
    parser.add_argument("--threshold", type=float, default=None)
    parser.add_argument("--png", type=Path, default=None, help="confusion plot (see above)")
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    parser.add_argument("--synthetic", type=int, default=300, help="synthetic hands per class")
    parser.add_argument("--errors", action="store_true", help="list every misclassified hand")
    parser.add_argument("--model-variant", choices=("full", "lite"), default="full")
    args = parser.parse_args(argv)

    classifier = GestureClassifier.load(args.weights, threshold=args.threshold)
    result = evaluate(args.data, classifier, ensure_models(variant=args.model_variant).hand)
    confusion = result["confusion"]
    print(
        f"weights: {args.weights or 'shipped default'}  threshold: {classifier.threshold}"
        f"  hand model: {args.model_variant}"
    )
    print("\nper-class accuracy on detected hands (target):")
    passed = True
    summary = {}
    for g in [g for g in GESTURE_CLASSES if g in confusion]:
        total = sum(confusion[g].values())
        acc = confusion[g][g] / total
        target = TARGETS.get(g)
        ok = target is None or acc >= target
        passed &= ok
        summary[str(g)] = {"hands": total, "accuracy": acc}
        print(f"  {g!s:11} {confusion[g][g]:4d}/{total:<4d} {acc:7.1%}"
              f"  (>= {target:.0%}) {'ok' if ok else 'MISSED'}")  # fmt: skip
    print("\nconfusion matrix (rows true, columns predicted):")
    print("  " + " " * 11 + "".join(f"{c!s:>11}" for c in GESTURE_CLASSES))
    for g in [g for g in GESTURE_CLASSES if g in confusion]:
        print("  " + f"{g!s:11}" + "".join(f"{confusion[g][c]:11d}" for c in GESTURE_CLASSES))
    print("\nimages where MediaPipe found no hand (not counted above):")
    for g in [g for g in GESTURE_CLASSES if g in result["images"]]:
        missed = result["no_hand"][(g, False)]
        print(f"  {g!s:11} {missed:3d} of {result['images'][g]} images")
    print(f"  (NoHand photos correctly empty: {result['no_hand'][(Gesture.NONE, True)]};"
          f" detected hands outside every labelled box: {result['unlabelled']})")  # fmt: skip
    print("\nMediaPipe's expected landmarks for its gesture test hands (validation only):")
    for name, label, gesture, score in mediapipe_expected(args.data, classifier):
        print(f"  {name:36} {label!s:11} -> {gesture!s:11} {score:.2f}")
    print(f"\nsynthetic held-out hands ({args.synthetic}/class, seed {SYNTH_SEED}):")
    for g, acc in synthetic_held_out(classifier, args.synthetic, SYNTH_SEED).items():
        print(f"  {g!s:11} {acc:7.1%}")
    print("\nthreshold sweep (accuracy on detected hands; shipped threshold marked *):")
    sweep = threshold_sweep(classifier, result["records"], (0.4, 0.5, 0.6, 0.7, 0.8, 0.9))
    shown = [g for g in GESTURE_CLASSES if g in confusion]
    print("  threshold " + "".join(f"{g!s:>11}" for g in shown))
    for t, acc in sweep:
        mark = "*" if abs(t - classifier.threshold) < 1e-9 else " "
        print(f"  {t:8.2f}{mark} " + "".join(f"{acc[g]:11.1%}" for g in shown))
    if args.errors:
        print("\nmisclassified hands:")
        for path, expected, got, score in result["errors"]:
            print(f"  {path}: {expected} -> {got} ({score:.2f})")
    if args.png is None:
        suffix = "" if args.model_variant == "full" else f"_{args.model_variant}"
        args.png = Path(f"docs/img/gesture_confusion{suffix}.png")
    plot(confusion, args.png, args.model_variant)
    print(f"\nconfusion matrix plot: {args.png}")
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    print("all targets met" if passed else "TARGETS MISSED")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())

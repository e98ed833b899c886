"""`gesture-daemon train`: landmark CSVs / traces + synthetic hands -> gesture weights.

The shipped model (daemon/perception/gesture_mlp.npz) is made by (all defaults are the
shipped recipe, see docs/GESTURES.md):

    gesture-daemon train --out daemon/perception/gesture_mlp.npz \\
        ../shared/data/csv/kazuhito00/keypoint.csv
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gesture_teleop.daemon.perception.classifier import DEFAULT_THRESHOLD
from gesture_teleop.daemon.perception.mlp import TrainConfig
from gesture_teleop.training.augment import AugmentConfig
from gesture_teleop.training.train import TrainingOptions, train_classifier

HELP = "train the gesture MLP from landmark CSVs, traces and synthetic hands"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "inputs",
        nargs="*",
        metavar="INPUT",
        help="Kazuhito00-format keypoint.csv (labels 0 Open, 1 Close, 2 Pointer), "
        "GESTURE=trace.jsonl (every hand labelled GESTURE, e.g. ThumbUp=thumbs.jsonl), "
        "or trace.jsonl whose hands carry a 'gesture' field",
    )
    parser.add_argument("--out", required=True, type=Path, help="weights file to write (.npz)")
    parser.add_argument(
        "--synthetic-per-class",
        type=int,
        default=2000,
        help="kinematic-hand samples per class (0 = none; default 2000)",
    )
    parser.add_argument(
        "--augment-copies",
        type=int,
        default=AugmentConfig().copies,
        help="perturbed copies of every training hand that model landmark-detector error "
        f"(see augment.py; 0 = none; default {AugmentConfig().copies})",
    )
    parser.add_argument(
        "--no-orientation-rules",
        dest="orientation_rules",
        action="store_false",
        help="keep the input labels as given instead of relabelling hands that break the "
        "classes' orientation rules (e.g. a pointing index far from up is None)",
    )
    parser.add_argument("--epochs", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--threshold",
        type=float,
        default=DEFAULT_THRESHOLD,
        help="minimum softmax score to report a gesture (else None); stored with the weights",
    )
    parser.add_argument(
        "--mirrored-traces",
        action="store_true",
        help="the traces were recorded from a mirrored (selfie) camera",
    )


def run(args: argparse.Namespace) -> int:
    try:
        options = TrainingOptions(
            synthetic_per_class=args.synthetic_per_class,
            threshold=args.threshold,
            seed=args.seed,
            mirrored_traces=args.mirrored_traces,
            orientation_rules=args.orientation_rules,
            augmentation=AugmentConfig(copies=args.augment_copies),
            mlp=TrainConfig(epochs=args.epochs),
        )
        classifier, summary = train_classifier(list(args.inputs), options)
    except (OSError, ValueError) as e:
        print(f"gesture-daemon train: {e}", file=sys.stderr)
        return 2
    classifier.save(args.out)
    summary.pop("log", None)
    print(json.dumps({"out": str(args.out), **summary}, indent=2))
    return 0

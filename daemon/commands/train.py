"""`gesture-daemon train`: the shared data, keypoint CSVs and traces -> gesture weights.

The shipped models are made by (from the repository root; all other options are the
shipped recipe, see docs/GESTURES.md):

    gesture-daemon train --shared-data ../shared/data --model ensemble \\
        --out daemon/perception/gesture_ensemble.npz
    gesture-daemon train --shared-data ../shared/data --model seed000 \\
        --out daemon/perception/gesture_mlp.npz
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HELP = "train the gesture classifier from the shared data, landmark CSVs, traces and synthesis"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "inputs",
        nargs="*",
        metavar="INPUT",
        help="keypoint CSV (Kazuhito00 form: labels 0 Open, 1 Close, 2 Pointer; or a header "
        "with x0..y20 and a 'label' column of class names), GESTURE=trace.jsonl (every hand "
        "labelled GESTURE, e.g. ThumbUp=thumbs.jsonl), or trace.jsonl whose hands carry a "
        "'gesture' field",
    )
    parser.add_argument("--out", required=True, type=Path, help="weights file to write (.npz)")
    parser.add_argument(
        "--shared-data",
        type=Path,
        default=None,
        metavar="DIR",
        help="train on every person of the shared data folder (../shared/data): its CSVs, "
        "the committed MediaPipe landmarks of its photos, and the rows turned from them",
    )
    parser.add_argument(
        "--model",
        choices=("ensemble", "seed000"),
        default="ensemble",
        help="ensemble: 3 MLPs 128/64/32 on feature version 3 (shipped default); seed000: "
        "the 64/16/16 MLP of seed 000 on feature version 1",
    )
    parser.add_argument(
        "--synthetic-per-class",
        type=int,
        default=2000,
        help="kinematic-hand samples per class (0 = none; default 2000)",
    )
    parser.add_argument(
        "--roll-copies",
        type=int,
        default=1,
        help="randomly turned copies of every real row, relabelled by the orientation rules "
        "(default 1)",
    )
    parser.add_argument(
        "--tilt-copies",
        type=int,
        default=2,
        help="copies of every real hand with depth tilted out of the image plane and seen "
        "from either side, relabelled by the orientation rules (0 = none; default 2)",
    )
    parser.add_argument(
        "--augment-copies",
        type=int,
        default=1,
        help="perturbed copies of every training hand that model landmark-detector error "
        "(see training/augment.py; 0 = none; default 1)",
    )
    parser.add_argument(
        "--no-orientation-rules",
        dest="orientation_rules",
        action="store_false",
        help="keep the input labels as given instead of relabelling hands that break the "
        "classes' orientation rules (e.g. a pointing index far from up is None)",
    )
    parser.add_argument(
        "--thumb-over-fists",
        action="store_true",
        help="also synthesise fists with the thumb wrapped over the fingers and fours with "
        "the thumb tucked (issue 13, wave 4; not in the shipped recipe)",
    )
    parser.add_argument(
        "--check-middle-finger",
        action="store_true",
        help="keep only the community middle-finger rows shaped as one (issue 13, wave 4; "
        "not in the shipped recipe)",
    )
    parser.add_argument(
        "--registry-data",
        action="store_true",
        help="also train on the real hands of two more people shipped in open-licence "
        "registry packages (training/registry.py; issue 13, wave 5; not in the shipped recipe)",
    )
    parser.add_argument(
        "--epochs", type=int, default=None, help="override the model's epochs (40 / 30)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--threshold",
        type=float,
        default=0.6,
        help="minimum softmax score to report a gesture (else None); stored with the weights",
    )
    parser.add_argument(
        "--mirrored-traces",
        action="store_true",
        help="the traces were recorded from a mirrored (selfie) camera",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    # training code is imported here only: the service never loads it
    from gesture_teleop.training.augment import AugmentConfig
    from gesture_teleop.training.repose import TiltConfig
    from gesture_teleop.training.train import TrainingOptions, train_classifier
    from tqdm import tqdm

    bar = None
    try:
        options = TrainingOptions(
            model=args.model,
            synthetic_per_class=args.synthetic_per_class,
            roll_copies=args.roll_copies,
            tilt=TiltConfig(copies=args.tilt_copies),
            threshold=args.threshold,
            seed=args.seed,
            mirrored_traces=args.mirrored_traces,
            orientation_rules=args.orientation_rules,
            augmentation=AugmentConfig(copies=args.augment_copies),
            epochs=args.epochs,
            thumb_over_fists=args.thumb_over_fists,
            check_middle_finger=args.check_middle_finger,
            registry_data=args.registry_data,
        )
        if args.shared_data is not None and not (args.shared_data / "MANIFEST.tsv").is_file():
            raise ValueError(f"--shared-data {args.shared_data}: no MANIFEST.tsv there")
        bar = tqdm(desc="training", unit="epoch", disable=args.no_progress, file=sys.stderr)

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        classifier, summary = train_classifier(
            list(args.inputs), options, args.shared_data, progress
        )
    except (OSError, ValueError) as e:
        if bar is not None:
            bar.close()
        print(f"gesture-daemon train: {e}", file=sys.stderr)
        return 2
    bar.close()
    classifier.save(args.out)
    print(json.dumps({"out": str(args.out), **summary}, indent=2))
    return 0

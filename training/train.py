"""Training pipeline: labelled landmark sets -> features -> MLP -> GestureClassifier.

Inputs are Kazuhito00-format keypoint CSVs (2D) and JSONL landmark traces (labelled as
``Gesture=path.jsonl``, or per hand by a ``"gesture"`` field in the trace), plus the
kinematic-hand synthetic set (see datasets.synthesize). Everything is seeded, so the
same inputs and options give the same weights.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.classifier import DEFAULT_THRESHOLD, GestureClassifier
from gesture_teleop.daemon.perception.features import hand_features_batch
from gesture_teleop.daemon.perception.mlp import TrainConfig, train
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Gesture
from gesture_teleop.training import datasets
from gesture_teleop.training.augment import (
    AugmentConfig,
    augment,
    orientation_label_2d,
)


@dataclass(slots=True)
class TrainingOptions:
    synthetic_per_class: int = 2000
    depth_dropout: float = 0.3  # share of 3D samples also shown without depth
    threshold: float = DEFAULT_THRESHOLD
    seed: int = 0
    mirrored_traces: bool = False
    orientation_rules: bool = True  # real rows relabelled by the classes' orientation rules
    augmentation: AugmentConfig = field(default_factory=AugmentConfig)  # see augment.py
    mlp: TrainConfig = field(default_factory=lambda: TrainConfig(epochs=40))

    def __post_init__(self) -> None:
        if self.synthetic_per_class < 0:
            raise ValueError("synthetic_per_class must be >= 0")
        if not 0.0 <= self.depth_dropout <= 1.0:
            raise ValueError("depth_dropout must be in [0, 1]")
        if not 0.0 <= self.threshold <= 1.0:
            raise ValueError("threshold must be in [0, 1]")


def _trace_label(hand: dict) -> Gesture | None:
    value = hand.get("gesture")
    return Gesture(value) if value is not None else None


def load_input(spec: str, *, mirrored_traces: bool = False) -> datasets.LandmarkSet:
    """``path.csv`` (Kazuhito00 format), ``Gesture=trace.jsonl`` or ``trace.jsonl`` whose
    hands carry a ``"gesture"`` field."""
    label: Gesture | None = None
    name, sep, rest = spec.partition("=")
    if sep and name in {g.value for g in GESTURE_CLASSES}:
        label, spec = Gesture(name), rest
    path = Path(spec)
    if not path.is_file():
        raise FileNotFoundError(f"training input not found: {path}")
    if path.suffix == ".csv":
        if label is not None:
            raise ValueError(f"{spec}: CSV rows carry their own labels; drop the '{label}=' prefix")
        return datasets.load_kazuhito_csv(path)
    if path.suffix == ".jsonl":
        return datasets.load_trace(path, label or _trace_label, mirrored_image=mirrored_traces)
    raise ValueError(f"{path}: expected a .csv (Kazuhito00 keypoints) or .jsonl trace")


def apply_orientation_rules(data: datasets.LandmarkSet) -> datasets.LandmarkSet:
    """Relabel real rows by the orientation part of the class definitions (e.g. the
    Kazuhito00 "Pointer" rows point in every direction; only those within 40 deg of up
    are PointingUp, those beyond 60 deg are None, the gap is dropped)."""
    labels = orientation_label_2d(data.points, data.labels)
    keep = labels >= 0
    return datasets.LandmarkSet(
        data.points[keep], data.right[keep], data.has_depth[keep], labels[keep], data.source
    )


def build_training_set(inputs: list[str], options: TrainingOptions) -> datasets.LandmarkSet:
    """Real inputs (relabelled by orientation) + synthetic hands, followed by
    ``augmentation.copies`` perturbed copies of all of them (see augment.py)."""
    sets = [load_input(s, mirrored_traces=options.mirrored_traces) for s in inputs]
    if options.orientation_rules:
        sets = [apply_orientation_rules(s) for s in sets]
    if options.synthetic_per_class:
        sets.append(datasets.synthesize(options.synthetic_per_class, seed=options.seed))
    sets = [s for s in sets if len(s)]
    if not sets:
        raise ValueError("no training data: give inputs or a synthetic count > 0")
    base = datasets.LandmarkSet.concat(sets)
    extra = augment(base, options.augmentation, seed=options.seed + 11)
    return datasets.LandmarkSet.concat([base, extra]) if len(extra) else base


def features_with_depth_dropout(data: datasets.LandmarkSet, options: TrainingOptions):
    """Features of every sample; a ``depth_dropout`` share of the 3D samples is shown
    without depth, so the model works with and without z."""
    rng = np.random.default_rng(options.seed + 7)
    drop = data.has_depth & (rng.random(len(data)) < options.depth_dropout)
    return hand_features_batch(data.points, data.right, data.has_depth & ~drop), data.labels


def train_classifier(
    inputs: list[str], options: TrainingOptions | None = None
) -> tuple[GestureClassifier, dict]:
    """Train on ``inputs`` (+ synthetic). Returns the classifier and a summary dict."""
    opts = options or TrainingOptions()
    data = build_training_set(inputs, opts)
    x, y = features_with_depth_dropout(data, opts)
    opts.mlp.seed = opts.seed
    model = train(x, y, len(GESTURE_CLASSES), opts.mlp)
    predicted = model.predict_proba(x).argmax(axis=1)
    summary = {
        "inputs": [str(s) for s in inputs],
        "sources": data.source,
        "synthetic_per_class": opts.synthetic_per_class,
        "seed": opts.seed,
        "epochs": opts.mlp.epochs,
        "depth_dropout": opts.depth_dropout,
        "orientation_rules": opts.orientation_rules,
        "augmentation": asdict(opts.augmentation),
        "samples_per_class": {
            str(GESTURE_CLASSES[k]): int(v) for k, v in sorted(Counter(y.tolist()).items())
        },
        "train_accuracy": float((predicted == y).mean()),
        "log": list(opts.mlp.log),
    }
    classifier = GestureClassifier(
        model, GESTURE_CLASSES, threshold=opts.threshold, metadata=summary
    )
    return classifier, summary

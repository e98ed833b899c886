"""Training pipeline: labelled hands -> training set -> features -> MLP(s) -> classifier.

The training set is built in three steps, all seeded (the same inputs and options give
bit-identical weights):

1. **real rows**: the shared corpus (sources.corpus: every person of ../shared/data,
   with the turned ThumbUp and Gun rows) and/or the given inputs (keypoint CSVs,
   labelled landmark traces), each labelled from its shape by the orientation rules;
2. **re-posed and synthetic rows**: ``roll_copies`` copies of every real row turned by
   a random angle (repose.random_rolls), ``tilt.copies`` copies of every real hand with
   depth tilted out of the image plane and seen from either side (repose.tilted) and
   ``synthetic_per_class`` kinematic hands per class (synth.synthesize);
3. **detector-error augmentation** of all of them (augment.py).

Rows are weighted so that every class weighs the same and, within a class, each kind of
hand of each person (their OK signs, their thumbs-down ...) with n rows weighs sqrt(n):
many rows of one person count, but do not drown the others, and no kind of None hand
drowns the rest; each synthetic archetype counts as a person.
Two models (``MODELS``): ``seed000``, the 64/16/16 MLP of seed 000 on feature version 1,
and ``ensemble``, three 128/64/32 MLPs (seeds differ) on feature version 3, averaged.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.classifier import DEFAULT_THRESHOLD, GestureClassifier
from gesture_teleop.daemon.perception.features import hand_features_batch
from gesture_teleop.daemon.perception.keypoint_rows import read_keypoint_rows
from gesture_teleop.daemon.perception.mlp import Ensemble
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Gesture
from gesture_teleop.training import datasets, sources, synth
from gesture_teleop.training.augment import AugmentConfig, augment
from gesture_teleop.training.fit import TrainConfig, train
from gesture_teleop.training.repose import TiltConfig, random_rolls, tilted
from gesture_teleop.training.rules import label_by_rules


@dataclass(frozen=True, slots=True)
class ModelSpec:
    feature_version: int
    hidden: tuple[int, ...]
    members: int
    epochs: int


MODELS = {
    "seed000": ModelSpec(feature_version=1, hidden=(64, 16, 16), members=1, epochs=40),
    "ensemble": ModelSpec(feature_version=3, hidden=(128, 64, 32), members=3, epochs=30),
}


@dataclass(slots=True)
class TrainingOptions:
    model: str = "ensemble"
    synthetic_per_class: int = 2000
    roll_copies: int = 1  # randomly turned copies of every real row
    tilt: TiltConfig = field(default_factory=TiltConfig)  # real hands with depth, tilted
    depth_dropout: float = 0.3  # share of 3D samples also shown without depth
    threshold: float = DEFAULT_THRESHOLD
    seed: int = 0
    mirrored_traces: bool = False
    orientation_rules: bool = True  # real rows relabelled by the classes' orientation rules
    balance: bool = True  # class-balanced, sqrt-per-person sample weights
    augmentation: AugmentConfig = field(default_factory=AugmentConfig)  # see augment.py
    epochs: int | None = None  # None: the model's own (MODELS)
    # issue 13, wave 4 (off in the shipped recipe: docs/GESTURES.md "Wave 4", full LOPO):
    thumb_over_fists: bool = False  # synthetic thumb-over fists, fours with the thumb tucked
    check_middle_finger: bool = False  # drop community "middle finger" rows not shaped so
    # issue 13, wave 5 (off in the shipped recipe: docs/GESTURES.md "Wave 5"):
    registry_data: bool = False  # the registry packages' hands of two more people
    mlp: TrainConfig = field(default_factory=TrainConfig)  # optimiser settings

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"unknown model {self.model!r} (known: {', '.join(MODELS)})")
        if self.synthetic_per_class < 0:
            raise ValueError("synthetic_per_class must be >= 0")
        if self.roll_copies < 0:
            raise ValueError("roll_copies must be >= 0")
        if not 0.0 <= self.depth_dropout <= 1.0:
            raise ValueError("depth_dropout must be in [0, 1]")
        if not 0.0 <= self.threshold <= 1.0:
            raise ValueError("threshold must be in [0, 1]")

    @property
    def spec(self) -> ModelSpec:
        return MODELS[self.model]

    @property
    def n_epochs(self) -> int:
        return self.epochs or self.spec.epochs


# --------------------------------------------------------------------------- inputs

KAZUHITO_SHAPES = {"0": Gesture.OPEN_PALM, "1": Gesture.CLOSED_FIST, "2": Gesture.POINTING_UP}


def load_keypoint_csv(path: Path) -> datasets.LandmarkSet:
    """Keypoint rows (2D) as training input: Kazuhito00's form (label 0 Open, 1 Close,
    2 Pointer, then 42 numbers) or a header with x0..y20 and a ``label`` column holding
    class names (a ``source_repo`` or ``person`` column names the person). Every row is
    used as recorded and mirrored (handedness unknown)."""
    xy, shapes, persons = [], [], []
    for row in read_keypoint_rows(path):
        if row.points is None:
            raise ValueError(f"{path}: row {row.row}: {row.error}")
        if row.fields:
            name = row.fields.get("label", "")
            try:
                shape = Gesture(name)
            except ValueError:
                continue  # "unclear" and other labels are not classes
            person = row.fields.get("person") or row.fields.get("source_repo") or ""
        else:
            if row.label not in KAZUHITO_SHAPES:
                continue
            shape, person = KAZUHITO_SHAPES[row.label], ""
        xy.append(row.points)
        shapes.append(datasets.CLASS_INDEX[shape])
        persons.append(person or f"input:{Path(path).name}")
    n = len(xy)
    if not n:
        return datasets.LandmarkSet.empty()
    points = np.concatenate([np.array(xy), np.zeros((n, 21, 1))], axis=2)
    both = np.concatenate
    return datasets.LandmarkSet(
        both([points, points]), both([np.ones(n, bool), np.zeros(n, bool)]),
        np.zeros(2 * n, bool), both([shapes, shapes]), f"csv:{Path(path).name}",
        np.array(persons * 2, object), "", "2d", "real",
    )  # fmt: skip


def _trace_label(hand: dict) -> Gesture | None:
    value = hand.get("gesture")
    return Gesture(value) if value is not None else None


def load_input(spec: str, *, mirrored_traces: bool = False) -> datasets.LandmarkSet:
    """``path.csv`` (keypoint rows), ``Gesture=trace.jsonl`` or ``trace.jsonl`` whose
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
        return load_keypoint_csv(path)
    if path.suffix == ".jsonl":
        data = datasets.load_trace(path, label or _trace_label, mirrored_image=mirrored_traces)
        data.person = np.full(len(data), f"input:{path.name}", dtype=object)
        data.variant = np.full(len(data), "trace", dtype=object)
        return data
    raise ValueError(f"{path}: expected a .csv (keypoint rows) or .jsonl trace")


def apply_orientation_rules(data: datasets.LandmarkSet) -> datasets.LandmarkSet:
    """Labels from the shapes by the orientation rules (rules.py); gap rows dropped."""
    return data.relabel(label_by_rules(data.points, data.shapes))


def real_rows(
    inputs: list[str], options: TrainingOptions, shared_data: Path | None = None
) -> datasets.LandmarkSet:
    """The shared corpus (if ``shared_data``) and the inputs, labelled by the rules."""
    sets = [load_input(s, mirrored_traces=options.mirrored_traces) for s in inputs]
    if options.orientation_rules:
        sets = [apply_orientation_rules(s) for s in sets]
    if shared_data is not None:
        sets.insert(
            0,
            sources.corpus(
                shared_data,
                check_middle_finger=options.check_middle_finger,
                registry_data=options.registry_data,
            ),
        )
    return datasets.LandmarkSet.concat(sets)


def expand(real: datasets.LandmarkSet, options: TrainingOptions) -> datasets.LandmarkSet:
    """Real rows + randomly turned and tilted copies + synthetic hands, then augmented
    copies of all of them. Every row keeps its person, so a person's derived rows leave
    with it."""
    sets = [real]
    if options.roll_copies and len(real):
        sets.append(random_rolls(real, options.roll_copies, seed=options.seed + 5))
    if options.tilt.copies and len(real):
        sets.append(tilted(real, options.tilt, seed=options.seed + 13))
    if options.synthetic_per_class:
        sets.append(
            synth.synthesize(
                options.synthetic_per_class, seed=options.seed,
                thumb_over_fists=options.thumb_over_fists,
            )
        )  # fmt: skip
    base = datasets.LandmarkSet.concat(sets)
    if not len(base):
        raise ValueError("no training data: give inputs, --shared-data or a synthetic count > 0")
    extra = augment(base, options.augmentation, seed=options.seed + 11)
    return datasets.LandmarkSet.concat([base, extra])


def features(data: datasets.LandmarkSet, options: TrainingOptions) -> np.ndarray:
    """Features of every sample; a ``depth_dropout`` share of the 3D samples is shown
    without depth, so the model works with and without z. Without depth the chirality
    says nothing about the class (in 2D a right palm is a left hand's back, and every
    class allows both), and 2D rows never know it: such samples get a random one, as
    the 2D rows are used both ways and the 2D mode reads both."""
    rng = np.random.default_rng(options.seed + 7)
    drop = data.has_depth & (rng.random(len(data)) < options.depth_dropout)
    flip = drop & (rng.random(len(data)) < 0.5)
    return hand_features_batch(
        data.points, data.right != flip, data.has_depth & ~drop, options.spec.feature_version
    )


def sample_weights(data: datasets.LandmarkSet) -> np.ndarray:
    """Every class weighs the same; within it, each kind of hand of each person (a
    person's OK signs, their thumbs-down, ...; for a gesture class its rows) with n rows
    weighs sqrt(n); each synthetic archetype counts as one person."""
    who = np.where(data.person == "", "synthetic", data.person)
    keys = [f"{p}\x00{t}\x00{c}" for p, t, c in zip(who, data.tag, data.labels, strict=True)]
    counts = Counter(keys)
    w = np.array([1.0 / np.sqrt(counts[k]) for k in keys])
    for c in np.unique(data.labels):
        mask = data.labels == c
        w[mask] /= w[mask].sum()
    return w * len(w) / w.sum()


def fit_classifier(
    data: datasets.LandmarkSet,
    x: np.ndarray,
    options: TrainingOptions,
    progress: Callable[[int], None] | None = None,
) -> GestureClassifier:
    """The model of ``options.model`` on samples ``x`` (features of ``data``)."""
    spec = options.spec
    weight = sample_weights(data) if options.balance else None
    members = []
    for k in range(spec.members):
        cfg = TrainConfig(
            epochs=options.n_epochs,
            batch_size=options.mlp.batch_size,
            learning_rate=options.mlp.learning_rate,
            weight_decay=options.mlp.weight_decay,
            label_smoothing=options.mlp.label_smoothing,
            seed=options.seed + 101 * k,
            hidden=spec.hidden,
        )
        members.append(train(x, data.labels, len(GESTURE_CLASSES), cfg, weight, progress=progress))
    return GestureClassifier(
        Ensemble(members),
        GESTURE_CLASSES,
        threshold=options.threshold,
        feature_version=spec.feature_version,
    )


def train_classifier(
    inputs: list[str],
    options: TrainingOptions | None = None,
    shared_data: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[GestureClassifier, dict]:
    """Train on the shared corpus and/or ``inputs`` (+ re-posed and synthetic rows).
    ``progress(done, total)`` counts epochs over all ensemble members."""
    opts = options or TrainingOptions()
    data = expand(real_rows(inputs, opts, shared_data), opts)
    x = features(data, opts)
    total = opts.n_epochs * opts.spec.members
    done = [0]

    def step(_epoch: int) -> None:
        done[0] += 1
        if progress is not None:
            progress(done[0], total)

    classifier = fit_classifier(data, x, opts, step)
    predicted = classifier.model.predict_proba(x).argmax(axis=1)
    summary = {
        "model": opts.model,
        "feature_version": opts.spec.feature_version,
        "hidden": list(opts.spec.hidden),
        "members": opts.spec.members,
        "inputs": [str(s) for s in inputs],
        "shared_data": shared_data is not None,
        "persons": sorted({str(p) for p in data.person if p}),
        "synthetic_per_class": opts.synthetic_per_class,
        "roll_copies": opts.roll_copies,
        "tilt": asdict(opts.tilt),
        "seed": opts.seed,
        "epochs": opts.n_epochs,
        "depth_dropout": opts.depth_dropout,
        "orientation_rules": opts.orientation_rules,
        "balance": opts.balance,
        "augmentation": asdict(opts.augmentation),
        "samples_per_class": {
            str(GESTURE_CLASSES[k]): int(v)
            for k, v in sorted(Counter(data.labels.tolist()).items())
        },
        "train_accuracy": float((predicted == data.labels).mean()),
    }
    for name in (
        "thumb_over_fists",
        "check_middle_finger",
        "registry_data",
    ):  # recorded only when on: the
        if getattr(opts, name):  # shipped files' bytes (and their repro check) stay as they are
            summary[name] = True
    classifier.metadata = summary
    return classifier, summary

"""Gesture classifier: HandObservation -> (Gesture, score), pure numpy at run time.

``GestureClassifier.load()`` reads the shipped weights (``gesture_ensemble.npz`` next to
this module; ``gesture_mlp.npz`` is the seed-000 64/16/16 MLP on the same data; both
trained by ``gesture-daemon train``, see docs/GESTURES.md), an operator's enrolled
weights (``load(operator=NAME)``, ``$XDG_DATA_HOME/gesture-teleop/operators/NAME.npz``)
or any weights file. A hand is given a
gesture only if the MLP's top class is not ``None`` and its softmax probability is at
least ``threshold``; everything else is ``Gesture.NONE``. Unknown poses are never forced
into a class, and a broken landmark set (NaN, wrong shape) is ``NONE`` with score 0.

Handedness: ``HandObservation.handedness`` is the operator's hand. The features need
the chirality *as seen in the image*, which equals the operator's hand for a normal
camera view and is swapped for a mirrored (selfie) image; pass ``mirrored_image`` to
match the tracker's ``mirror`` setting.

2D mode (:meth:`GestureClassifier.classify_rows`): rows of 21 (x, y) without z and
without handedness (Kazuhito00's keypoint.csv format) are classified with the depth
block off, averaging the two chirality readings (every class is mirror-symmetric).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.features import (
    FEATURE_SIZES,
    hand_features_batch,
    to_pixel_units,
)
from gesture_teleop.daemon.perception.mlp import MLP, Ensemble
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Gesture, HandObservation

DEFAULT_WEIGHTS = Path(__file__).with_name("gesture_ensemble.npz")
SEED000_WEIGHTS = Path(__file__).with_name("gesture_mlp.npz")
DEFAULT_THRESHOLD = 0.6
OPERATOR_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")


class GestureModelError(ValueError):
    """The weights file is missing, malformed or for another feature version."""


def operators_dir(environ=None) -> Path:
    """``$XDG_DATA_HOME/gesture-teleop/operators`` (XDG default ``~/.local/share``)."""
    environ = os.environ if environ is None else environ
    base = environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "gesture-teleop" / "operators"


def operator_weights(name: str, environ=None) -> Path:
    """Where an enrolled operator's weights live; a bad name is a GestureModelError."""
    if not OPERATOR_NAME.match(name or ""):
        raise GestureModelError(
            f"bad operator name {name!r}: use letters, digits, '.', '_' or '-' (max 64)"
        )
    return operators_dir(environ) / f"{name}.npz"


class GestureClassifier:
    def __init__(
        self,
        model: MLP | Ensemble,
        classes: Sequence[Gesture] = GESTURE_CLASSES,
        *,
        threshold: float = DEFAULT_THRESHOLD,
        mirrored_image: bool = False,
        metadata: dict | None = None,
        feature_version: int = 1,
    ) -> None:
        if not 0.0 <= threshold <= 1.0:
            raise ValueError(f"threshold must be in [0, 1], got {threshold}")
        if feature_version not in FEATURE_SIZES:
            raise GestureModelError(
                f"feature version {feature_version} is not known to this build "
                f"(known: {sorted(FEATURE_SIZES)}); retrain with `gesture-daemon train`"
            )
        model = model if isinstance(model, Ensemble) else Ensemble([model])
        size = FEATURE_SIZES[feature_version]
        if model.n_in != size or model.n_out != len(classes):
            raise GestureModelError(
                f"model shape {model.n_in}->{model.n_out} does not match "
                f"{size} features (version {feature_version}) -> {len(classes)} classes"
            )
        self.model = model
        self.classes = tuple(Gesture(c) for c in classes)
        self.threshold = threshold
        self.mirrored_image = mirrored_image
        self.metadata = metadata or {}
        self.feature_version = feature_version

    # ------------------------------------------------------------------ persistence
    @classmethod
    def load(
        cls,
        path: Path | str | None = None,
        *,
        threshold: float | None = None,
        mirrored_image: bool = False,
        operator: str | None = None,
    ) -> GestureClassifier:
        """Weights from ``path``, else the enrolled ``operator``'s, else the shipped model.
        ``threshold`` overrides the one stored with the weights."""
        if path is None and operator:
            path = operator_weights(operator)
            if not path.is_file():
                raise GestureModelError(
                    f"operator {operator!r} is not enrolled: {path} not found "
                    f"(run `gesture-daemon enrol {operator}`)"
                )
        path = Path(path) if path is not None else DEFAULT_WEIGHTS
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except FileNotFoundError:
            raise GestureModelError(f"gesture weights not found: {path}") from None
        except (OSError, ValueError) as e:
            raise GestureModelError(f"cannot read gesture weights {path}: {e}") from e
        try:
            version = int(arrays["feature_version"])
            classes = [Gesture(str(c)) for c in arrays["classes"]]
            model = Ensemble.from_arrays(arrays)
            stored_threshold = float(arrays["threshold"])
            metadata = json.loads(str(arrays.get("metadata", "{}")))
        except (KeyError, ValueError) as e:
            raise GestureModelError(f"{path}: not a gesture-teleop weights file ({e})") from e
        if version not in FEATURE_SIZES:
            raise GestureModelError(
                f"{path}: trained for feature version {version}, this build knows "
                f"{sorted(FEATURE_SIZES)}; retrain with `gesture-daemon train`"
            )
        try:
            return cls(
                model,
                classes,
                threshold=stored_threshold if threshold is None else threshold,
                mirrored_image=mirrored_image,
                metadata=metadata,
                feature_version=version,
            )
        except GestureModelError as e:
            raise GestureModelError(f"{path}: {e}") from None

    def save(self, path: Path | str) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        model = self.model.members[0] if len(self.model.members) == 1 else self.model
        np.savez_compressed(
            tmp,
            **model.to_arrays(),
            classes=np.array([str(c) for c in self.classes]),
            feature_version=np.array(self.feature_version),
            threshold=np.array(self.threshold),
            metadata=np.array(json.dumps(self.metadata, sort_keys=True)),
        )
        tmp.replace(path)

    # ------------------------------------------------------------------ inference
    def _points(self, hand: HandObservation, image_size: tuple[int, int] | None) -> np.ndarray:
        if image_size is not None and (image_size[0] <= 0 or image_size[1] <= 0):
            image_size = None  # unknown size: estimate the aspect from world landmarks
        return to_pixel_units(hand.landmarks, hand.world_landmarks, image_size)

    def probabilities(
        self, hands: Sequence[HandObservation], image_size: tuple[int, int] | None = None
    ) -> np.ndarray:
        """(N, n_classes) softmax probabilities."""
        if not hands:
            return np.zeros((0, len(self.classes)))
        points = np.stack([self._points(h, image_size) for h in hands])
        right = np.array([(h.handedness == "Right") != self.mirrored_image for h in hands])
        return self.probabilities_points(points, right, np.ones(len(hands), bool))

    def probabilities_points(
        self, points: np.ndarray, right: np.ndarray, has_depth: np.ndarray
    ) -> np.ndarray:
        """(N, n_classes) for pixel-proportional landmarks (N, 21, 3) and their image
        chirality; ``has_depth`` False rows are read in 2D (z ignored)."""
        features = hand_features_batch(points, right, has_depth, self.feature_version)
        return self.model.predict_proba(features)

    def probabilities_2d(self, xy: np.ndarray) -> np.ndarray:
        """(N, n_classes) for rows of 21 (x, y) without z and without handedness: the
        mean of the two chirality readings (every class is mirror-symmetric)."""
        xy = np.asarray(xy, float).reshape(-1, 21, 2)
        points = np.concatenate([xy, np.zeros((len(xy), 21, 1))], axis=2)
        flat = np.zeros(len(xy), bool)
        as_given = self.probabilities_points(points, ~flat, flat)
        mirrored = self.probabilities_points(points, flat, flat)
        return (as_given + mirrored) / 2.0

    def classify_rows(self, xy: np.ndarray) -> list[tuple[Gesture, float]]:
        """2D mode: (gesture, score) per row of 21 (x, y) (see :meth:`probabilities_2d`)."""
        return self.decide(self.probabilities_2d(xy)) if len(xy) else []

    def decide(self, probabilities: np.ndarray) -> list[tuple[Gesture, float]]:
        """Top class per row, or NONE (with the None-class probability) below threshold."""
        out = []
        none_index = self.classes.index(Gesture.NONE) if Gesture.NONE in self.classes else None
        rows = np.atleast_2d(probabilities)
        # as Python floats in two calls (the same values; a frame has one row per hand)
        for row, k in zip(rows.tolist(), rows.argmax(axis=1).tolist(), strict=True):
            if self.classes[k] is Gesture.NONE or row[k] < self.threshold:
                score = row[none_index] if none_index is not None else 1.0 - row[k]
                out.append((Gesture.NONE, score))
            else:
                out.append((self.classes[k], row[k]))
        return out

    def classify_batch(
        self, hands: Sequence[HandObservation], image_size: tuple[int, int] | None = None
    ) -> list[tuple[Gesture, float]]:
        """(gesture, score) per hand. ``image_size`` (width, height) fixes the aspect
        ratio of normalised landmarks; without it, it is estimated from world landmarks."""
        if not hands:
            return []
        if image_size is not None and image_size[0] > 0 and image_size[1] > 0:
            fast = self._classify_sized(hands, image_size)
            if fast is not None:
                return fast
        valid = [
            np.shape(h.landmarks) == (21, 3) and bool(np.all(np.isfinite(h.landmarks)))
            for h in hands
        ]
        if all(valid):
            return self.decide(self.probabilities(hands, image_size))
        # A broken landmark set (NaN, wrong shape) is never a gesture.
        good = [h for h, ok in zip(hands, valid, strict=True) if ok]
        decided = iter(self.decide(self.probabilities(good, image_size)) if good else [])
        return [next(decided) if ok else (Gesture.NONE, 0.0) for ok in valid]

    def _classify_sized(
        self, hands: Sequence[HandObservation], image_size: tuple[int, int]
    ) -> list[tuple[Gesture, float]] | None:
        """:meth:`classify_batch` of well-formed hands in an image of known size (every
        live frame) with the hands stacked once: the same values as the per-hand path
        (``to_pixel_units`` is one elementwise product, here on the stack); None when a
        hand is not a finite (21, 3) set, for the per-hand path to sort out."""
        landmarks = [h.landmarks for h in hands]
        if any(np.shape(lm) != (21, 3) for lm in landmarks):
            return None
        stack = np.array(landmarks, dtype=float)
        if not np.isfinite(stack).all():
            return None
        aspect = image_size[0] / image_size[1]
        points = stack * np.array([aspect, 1.0, aspect])
        right = np.array([(h.handedness == "Right") != self.mirrored_image for h in hands])
        return self.decide(self.probabilities_points(points, right, np.ones(len(hands), bool)))

    def classify(
        self, hand: HandObservation, image_size: tuple[int, int] | None = None
    ) -> tuple[Gesture, float]:
        return self.classify_batch([hand], image_size)[0]

"""Gesture classifier: HandObservation -> (Gesture, score), pure numpy at run time.

``GestureClassifier.load()`` reads the shipped weights (gesture_mlp.npz next to this
module, trained by ``gesture-daemon train``, see docs/GESTURES.md). A hand is given a
gesture only if the MLP's top class is not ``None`` and its softmax probability is at
least ``threshold``; everything else is ``Gesture.NONE``. Unknown poses are never forced
into a class, and a broken landmark set (NaN, wrong shape) is ``NONE`` with score 0.

Handedness: ``HandObservation.handedness`` is the operator's hand. The features need
the chirality *as seen in the image*, which equals the operator's hand for a normal
camera view and is swapped for a mirrored (selfie) image; pass ``mirrored_image`` to
match the tracker's ``mirror`` setting.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.features import (
    FEATURE_SIZE,
    FEATURE_VERSION,
    hand_features_batch,
    to_pixel_units,
)
from gesture_teleop.daemon.perception.mlp import MLP
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Gesture, HandObservation

DEFAULT_WEIGHTS = Path(__file__).with_name("gesture_mlp.npz")
DEFAULT_THRESHOLD = 0.6


class GestureModelError(ValueError):
    """The weights file is missing, malformed or for another feature version."""


class GestureClassifier:
    def __init__(
        self,
        model: MLP,
        classes: Sequence[Gesture] = GESTURE_CLASSES,
        *,
        threshold: float = DEFAULT_THRESHOLD,
        mirrored_image: bool = False,
        metadata: dict | None = None,
    ) -> None:
        if not 0.0 <= threshold <= 1.0:
            raise ValueError(f"threshold must be in [0, 1], got {threshold}")
        if model.n_in != FEATURE_SIZE or model.n_out != len(classes):
            raise GestureModelError(
                f"model shape {model.n_in}->{model.n_out} does not match "
                f"{FEATURE_SIZE} features -> {len(classes)} classes"
            )
        self.model = model
        self.classes = tuple(Gesture(c) for c in classes)
        self.threshold = threshold
        self.mirrored_image = mirrored_image
        self.metadata = metadata or {}

    # ------------------------------------------------------------------ persistence
    @classmethod
    def load(
        cls,
        path: Path | str | None = None,
        *,
        threshold: float | None = None,
        mirrored_image: bool = False,
    ) -> GestureClassifier:
        """Weights from ``path`` (default: the shipped model). ``threshold`` overrides
        the one stored with the weights."""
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
            model = MLP.from_arrays(arrays)
            stored_threshold = float(arrays["threshold"])
            metadata = json.loads(str(arrays.get("metadata", "{}")))
        except (KeyError, ValueError) as e:
            raise GestureModelError(f"{path}: not a gesture-teleop weights file ({e})") from e
        if version != FEATURE_VERSION:
            raise GestureModelError(
                f"{path}: trained for feature version {version}, this build uses "
                f"{FEATURE_VERSION}; retrain with `gesture-daemon train`"
            )
        return cls(
            model,
            classes,
            threshold=stored_threshold if threshold is None else threshold,
            mirrored_image=mirrored_image,
            metadata=metadata,
        )

    def save(self, path: Path | str) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(
            tmp,
            **self.model.to_arrays(),
            classes=np.array([str(c) for c in self.classes]),
            feature_version=np.array(FEATURE_VERSION),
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
        features = hand_features_batch(points, right, np.ones(len(hands), bool))
        return self.model.predict_proba(features)

    def decide(self, probabilities: np.ndarray) -> list[tuple[Gesture, float]]:
        """Top class per row, or NONE (with the None-class probability) below threshold."""
        out = []
        none_index = self.classes.index(Gesture.NONE) if Gesture.NONE in self.classes else None
        for row in np.atleast_2d(probabilities):
            k = int(row.argmax())
            if self.classes[k] is Gesture.NONE or row[k] < self.threshold:
                score = float(row[none_index]) if none_index is not None else 1.0 - float(row[k])
                out.append((Gesture.NONE, score))
            else:
                out.append((self.classes[k], float(row[k])))
        return out

    def classify_batch(
        self, hands: Sequence[HandObservation], image_size: tuple[int, int] | None = None
    ) -> list[tuple[Gesture, float]]:
        """(gesture, score) per hand. ``image_size`` (width, height) fixes the aspect
        ratio of normalised landmarks; without it, it is estimated from world landmarks."""
        if not hands:
            return []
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

    def classify(
        self, hand: HandObservation, image_size: tuple[int, int] | None = None
    ) -> tuple[Gesture, float]:
        return self.classify_batch([hand], image_size)[0]

"""Leave-one-person-out: train without a person, test on that person, for every person.

The training pool (train.expand of the whole corpus: real, turned, rolled, synthetic and
augmented rows) is built once; each fold trains on the rows of everyone else (a
person's rolled and augmented copies leave with them; synthetic rows belong to nobody)
with the fixed recipe of ``TrainingOptions`` (no choice is made on the held-out person).

A fold is tested on the person's **real** rows and the ones **turned** from them
(thumbs-down from their ThumbUp, FingerGun from their L-shaped Gun rows), never on
rolled, augmented or synthetic ones:

- 2D rows (Kazuhito00, community) through the classifier's 2D mode, once per recorded
  row (the mean of both chirality readings, as ``gesture-daemon classify`` does);
- photo hands with the landmarks of the hand model under test (``full`` or ``lite``),
  in the 3D mode the daemon runs;
- MediaPipe's expected landmarks in both tables.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from gesture_teleop.daemon.perception.classifier import GestureClassifier
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Gesture
from gesture_teleop.training.datasets import CLASS_INDEX, LandmarkSet
from gesture_teleop.training.train import TrainingOptions, expand, features, fit_classifier

VARIANTS = ("full", "lite")
TEST_ORIGINS = ("real", "turned")
HARD_NEGATIVES = ("OK", "pinch", "thumbs-down", "four", "three", "peace", "horns", "call",
                  "pointing sideways", "middle finger")  # fmt: skip
NONE = CLASS_INDEX[Gesture.NONE]


@dataclass(slots=True)
class Predictions:
    """One line per tested row."""

    person: list[str] = field(default_factory=list)
    variant: list[str] = field(default_factory=list)  # the table: "full" | "lite"
    label: list[int] = field(default_factory=list)
    tag: list[str] = field(default_factory=list)
    origin: list[str] = field(default_factory=list)
    predicted: list[int] = field(default_factory=list)
    score: list[float] = field(default_factory=list)

    def add(self, person, variant, rows: LandmarkSet, decisions) -> None:
        for i, (gesture, score) in enumerate(decisions):
            self.person.append(person)
            self.variant.append(variant)
            self.label.append(int(rows.labels[i]))
            self.tag.append(str(rows.tag[i]))
            self.origin.append(str(rows.origin[i]))
            self.predicted.append(CLASS_INDEX[gesture])
            self.score.append(float(score))

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.array(getattr(self, k)) for k in self.__slots__}

    def extend(self, other: Predictions) -> None:
        for k in self.__slots__:
            getattr(self, k).extend(getattr(other, k))


def test_rows(corpus: LandmarkSet, person: str, variant: str) -> tuple[LandmarkSet, LandmarkSet]:
    """(2D rows, 3D rows) of ``person`` for the ``variant`` table."""
    mine = (corpus.person == person) & np.isin(corpus.origin, TEST_ORIGINS)
    rows_2d = corpus.take(mine & (corpus.variant == "2d") & corpus.right)
    rows_3d = corpus.take(mine & np.isin(corpus.variant, (variant, "expected")))
    return rows_2d, rows_3d


def predict(classifier: GestureClassifier, rows_2d: LandmarkSet, rows_3d: LandmarkSet):
    """Decisions for the 2D rows (2D mode) and the 3D rows (3D mode)."""
    out_2d = (
        classifier.decide(classifier.probabilities_2d(rows_2d.points[:, :, :2]))
        if len(rows_2d)
        else []
    )
    out_3d = (
        classifier.decide(
            classifier.probabilities_points(
                rows_3d.points, rows_3d.right, np.ones(len(rows_3d), bool)
            )
        )
        if len(rows_3d)
        else []
    )
    return out_2d, out_3d


def evaluate_person(
    classifier: GestureClassifier,
    corpus: LandmarkSet,
    person: str,
    variants: Sequence[str] = VARIANTS,
) -> Predictions:
    out = Predictions()
    for variant in variants:
        rows_2d, rows_3d = test_rows(corpus, person, variant)
        d2, d3 = predict(classifier, rows_2d, rows_3d)
        out.add(person, variant, rows_2d, d2)
        out.add(person, variant, rows_3d, d3)
    return out


def test_persons(corpus: LandmarkSet) -> list[str]:
    real = corpus.person[np.isin(corpus.origin, TEST_ORIGINS)]
    return sorted({str(p) for p in real if p})


@dataclass(slots=True)
class Pool:
    """The expanded training pool and its features, built once for every fold."""

    data: LandmarkSet
    x: np.ndarray

    @classmethod
    def build(cls, corpus: LandmarkSet, options: TrainingOptions) -> Pool:
        data = expand(corpus, options)
        return cls(data, features(data, options))

    def without(self, persons: Sequence[str]) -> tuple[LandmarkSet, np.ndarray]:
        keep = ~np.isin(self.data.person, list(persons))
        return self.data.take(keep), self.x[keep]


def run(
    corpus: LandmarkSet,
    options: TrainingOptions,
    persons: Sequence[str] | None = None,
    variants: Sequence[str] = VARIANTS,
    pool: Pool | None = None,
    on_fold: Callable[[str, Predictions], None] | None = None,
    jobs: int = 1,
) -> Predictions:
    """Every fold; ``on_fold(person, predictions)`` after each; ``jobs`` > 1 trains that
    many folds at once in forked processes (the same predictions, in the same order)."""
    pool = pool or Pool.build(corpus, options)
    persons = list(persons) if persons is not None else test_persons(corpus)
    out = Predictions()

    def fold(person: str) -> Predictions:
        data, x = pool.without([person])
        classifier = fit_classifier(data, x, options)
        return evaluate_person(classifier, corpus, person, variants)

    if jobs > 1:  # forked workers share the pool (built once); results in person order
        _FOLD[0] = fold
        with multiprocessing.get_context("fork").Pool(jobs) as workers:
            results = workers.imap(_run_fold, persons)
            for person, result in zip(persons, results, strict=True):
                out.extend(result)
                if on_fold is not None:
                    on_fold(person, result)
        return out
    for person in persons:
        result = fold(person)
        out.extend(result)
        if on_fold is not None:
            on_fold(person, result)
    return out


_FOLD: list[Callable[[str], Predictions]] = [lambda person: Predictions()]


def _run_fold(person: str) -> Predictions:
    return _FOLD[0](person)


# --------------------------------------------------------------------------- tables


def class_table(p: dict[str, np.ndarray], variant: str) -> dict[str, tuple[int, int]]:
    """(correct, rows) per true class for one table."""
    m = p["variant"] == variant
    out = {}
    for k, g in enumerate(GESTURE_CLASSES):
        rows = m & (p["label"] == k)
        out[str(g)] = (int((p["predicted"][rows] == k).sum()), int(rows.sum()))
    return out


def hard_negative_table(p: dict[str, np.ndarray], variant: str) -> dict[str, dict]:
    """Per hard negative (None rows by tag): rows, share taken for ClosedFist, for
    OpenPalm, and for any gesture."""
    m = (p["variant"] == variant) & (p["label"] == NONE)
    fist, palm = CLASS_INDEX[Gesture.CLOSED_FIST], CLASS_INDEX[Gesture.OPEN_PALM]
    out = {}
    for tag in sorted(set(p["tag"][m])):
        rows = m & (p["tag"] == tag)
        n = int(rows.sum())
        pred = p["predicted"][rows]
        out[str(tag)] = {
            "rows": n,
            "persons": sorted(set(p["person"][rows])),
            "ClosedFist": float((pred == fist).mean()),
            "OpenPalm": float((pred == palm).mean()),
            "any gesture": float((pred != NONE).mean()),
        }
    return out


def person_table(p: dict[str, np.ndarray], variant: str) -> dict[str, dict[str, tuple[int, int]]]:
    """person -> class -> (correct, rows)."""
    m = p["variant"] == variant
    out: dict[str, dict[str, tuple[int, int]]] = {}
    for person in sorted(set(p["person"][m])):
        rows = m & (p["person"] == person)
        cells = {}
        for k, g in enumerate(GESTURE_CLASSES):
            r = rows & (p["label"] == k)
            if r.any():
                cells[str(g)] = (int((p["predicted"][r] == k).sum()), int(r.sum()))
        out[str(person)] = cells
    return out

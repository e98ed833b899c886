"""Enrolment of a new operator: a few seconds of each gesture -> fine-tuned weights.

``Session`` walks the operator through the steps on the frame clock (a countdown, then
about 3 s of recording per class, a few None poses among them) and keeps every hand
seen while recording, labelled with the step's gesture and then by the orientation
rules (a PointingUp held far from upright is None, as the class definition says).

``fine_tune`` starts from the given weights (the shipped ones) and trains every member
a few epochs on the operator's rows (with detector-error augmentation) mixed with a
replay of the shared training pool, so nothing the shipped model knows is dropped.

``none_check`` scores a model on the shared None sets (every real None row of the
corpus: the hard negatives, turned thumbs, sideways pointing, ...): the enrolled model
is saved only if it is not worse than the one it started from (``accept``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from gesture_teleop.daemon.perception.classifier import GestureClassifier
from gesture_teleop.daemon.perception.features import hand_features_batch
from gesture_teleop.daemon.perception.mlp import Ensemble
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Gesture, HandObservation
from gesture_teleop.training.augment import AugmentConfig, augment
from gesture_teleop.training.datasets import CLASS_INDEX, LandmarkSet
from gesture_teleop.training.fit import TrainConfig, train
from gesture_teleop.training.lopo import TEST_ORIGINS, predict
from gesture_teleop.training.rules import label_by_rules
from gesture_teleop.training.train import sample_weights

G = Gesture
PROMPTS = {
    G.OPEN_PALM: "OpenPalm: open hand, fingers up and spread, palm to the camera",
    G.CLOSED_FIST: "ClosedFist: a fist, turn it a little (palm, side, knuckles to the camera)",
    G.POINTING_UP: "PointingUp: index finger straight up, the other fingers folded",
    G.FINGER_GUN: "FingerGun: thumb up, index pointing sideways, the others folded",
    G.THUMB_UP: "ThumbUp: a fist with the thumb straight up",
}
NONE_POSES = (
    "None: thumbs-down",
    "None: OK sign (thumb and index in a ring, the others up)",
    "None: a relaxed, half-open hand",
)


@dataclass(frozen=True, slots=True)
class Step:
    gesture: Gesture
    prompt: str
    seconds: float


def default_steps(classes: Sequence[Gesture] = GESTURE_CLASSES, seconds: float = 3.0) -> list[Step]:
    """One step of ``seconds`` per gesture, then the None poses (``seconds`` in all)."""
    steps = [Step(g, PROMPTS[g], seconds) for g in classes if g is not G.NONE]
    if G.NONE in classes:
        steps += [Step(G.NONE, p, seconds / len(NONE_POSES) * 1.5) for p in NONE_POSES]
    return steps


@dataclass(slots=True)
class Progress:
    """What the operator should see now."""

    step: int  # index into the steps (len(steps) when done)
    phase: str  # "countdown" | "record" | "done"
    prompt: str
    remaining_s: float  # of the countdown or of the recording
    fraction: float  # of this step's recording
    rows: int  # hands recorded in this step

    def as_dict(self, total_steps: int) -> dict:
        return {
            "step": self.step + 1,
            "steps": total_steps,
            "phase": self.phase,
            "prompt": self.prompt,
            "remaining_s": round(self.remaining_s, 1),
            "progress": round(self.fraction, 3),
            "rows": self.rows,
        }


@dataclass(slots=True)
class Session:
    """The enrolment script on the frame clock: each step a countdown, a short settle
    (the hand is still moving into the pose; not recorded), then the recording."""

    steps: list[Step]
    countdown_s: float = 3.0
    settle_s: float = 0.4
    start_t: float | None = None
    points: list[np.ndarray] = field(default_factory=list)
    right: list[bool] = field(default_factory=list)
    shapes: list[int] = field(default_factory=list)
    step_of_row: list[int] = field(default_factory=list)
    done: bool = False  # the last update was past the last step

    def _where(self, t: float) -> tuple[int, str, float, float]:
        if self.start_t is None:
            self.start_t = t
        elapsed = t - self.start_t
        for i, step in enumerate(self.steps):
            span = self.countdown_s + self.settle_s + step.seconds
            if elapsed < span:
                if elapsed < self.countdown_s + self.settle_s:
                    return i, "countdown", self.countdown_s + self.settle_s - elapsed, 0.0
                into = elapsed - self.countdown_s - self.settle_s
                return i, "record", step.seconds - into, into / step.seconds
            elapsed -= span
        return len(self.steps), "done", 0.0, 1.0

    def update(
        self, t: float, hands: Sequence[HandObservation], image_size: tuple[int, int]
    ) -> Progress:
        """Feed one frame (capture time ``t`` in s); returns what to show."""
        from gesture_teleop.daemon.perception.features import to_pixel_units

        i, phase, remaining, fraction = self._where(t)
        if phase == "record":
            for hand in hands:
                self.points.append(to_pixel_units(hand.landmarks, hand.world_landmarks, image_size))
                self.right.append(hand.handedness == "Right")
                self.shapes.append(CLASS_INDEX[self.steps[i].gesture])
                self.step_of_row.append(i)
        prompt = self.steps[i].prompt if i < len(self.steps) else "done"
        self.done = phase == "done"
        rows = sum(1 for s in self.step_of_row if s == i)
        return Progress(i, phase, prompt, max(0.0, remaining), min(1.0, fraction), rows)

    def rows(self, person: str, mirrored_image: bool = False) -> LandmarkSet:
        """The recorded hands, labelled by the orientation rules (image chirality from
        the operator's handedness and the camera's mirror)."""
        if not self.points:
            return LandmarkSet.empty()
        right = np.array(self.right) != mirrored_image
        data = LandmarkSet(
            np.array(self.points), right, np.ones(len(right), bool), self.shapes, "enrol",
            person, "", "enrol", "real", self.shapes,
        )  # fmt: skip
        return data.relabel(label_by_rules(data.points, data.shapes))


# --------------------------------------------------------------------------- fine-tuning


@dataclass(frozen=True, slots=True)
class EnrolOptions:
    operator_share: float = 0.3  # of the total sample weight on the operator's rows
    augment_copies: int = 8  # detector-error copies of every operator row
    replay_rows: int = 0  # rows drawn from the shared training pool (0 = all of it)
    epochs: int = 6
    learning_rate: float = 5e-4
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 < self.operator_share < 1.0:
            raise ValueError("operator_share must be in (0, 1)")
        if self.epochs < 1 or self.replay_rows < 0 or self.augment_copies < 0:
            raise ValueError("epochs >= 1, replay_rows >= 0, augment_copies >= 0")


# The operator's share of the weight, tried in this order: the first fine-tuned model
# that is not worse on the shared None sets is kept (a smaller share moves the shipped
# model less). If none passes, nothing is saved.
SHARES = (0.3, 0.15, 0.075)


def _features(data: LandmarkSet, version: int) -> np.ndarray:
    return hand_features_batch(data.points, data.right, data.has_depth, version)


def fine_tune(
    base: GestureClassifier,
    operator: LandmarkSet,
    replay: LandmarkSet,
    options: EnrolOptions | None = None,
    progress=None,
) -> GestureClassifier:
    """``base`` fine-tuned on the operator's rows plus a replay of ``replay`` (the
    expanded shared training pool). ``progress(epoch)`` after every member's epoch."""
    opts = options or EnrolOptions()
    if not len(operator):
        raise ValueError("no operator rows were recorded (no hand seen while recording)")
    rng = np.random.default_rng(opts.seed)
    if opts.replay_rows and len(replay) > opts.replay_rows:
        replay = replay.take(np.sort(rng.choice(len(replay), opts.replay_rows, replace=False)))
    own = LandmarkSet.concat(
        [operator, augment(operator, AugmentConfig(copies=opts.augment_copies), opts.seed + 3)]
    )
    version = base.feature_version
    x = np.concatenate([_features(replay, version), _features(own, version)])
    y = np.concatenate([replay.labels, own.labels])
    w_replay = sample_weights(replay) if len(replay) else np.zeros(0)
    w_replay *= (1.0 - opts.operator_share) / max(w_replay.sum(), 1e-12)
    w_own = np.full(len(own), opts.operator_share / len(own))
    weight = np.concatenate([w_replay, w_own]) * len(y)
    members = []
    for k, member in enumerate(base.model.members):
        cfg = TrainConfig(
            epochs=opts.epochs, learning_rate=opts.learning_rate, seed=opts.seed + 101 * k,
            hidden=tuple(w.shape[1] for w in member.weights[:-1]),
        )  # fmt: skip
        members.append(train(x, y, len(base.classes), cfg, weight, init=member, progress=progress))
    return GestureClassifier(
        Ensemble(members),
        base.classes,
        threshold=base.threshold,
        mirrored_image=base.mirrored_image,
        metadata=dict(base.metadata),
        feature_version=version,
    )


# --------------------------------------------------------------------------- the None check


@dataclass(frozen=True, slots=True)
class NoneScore:
    rows: int
    accuracy: float  # None rows called None
    fist: float  # None rows taken for ClosedFist
    palm: float  # ... for OpenPalm

    def as_dict(self) -> dict:
        return {"rows": self.rows, "accuracy": self.accuracy, "ClosedFist": self.fist,
                "OpenPalm": self.palm}  # fmt: skip


def none_rows(corpus: LandmarkSet, exclude: Sequence[str] = ()) -> LandmarkSet:
    """The shared None sets: every real (or turned) None row, minus ``exclude`` persons."""
    mask = (corpus.labels == CLASS_INDEX[G.NONE]) & np.isin(corpus.origin, TEST_ORIGINS)
    return corpus.take(mask & ~np.isin(corpus.person, list(exclude)))


def none_check(classifier: GestureClassifier, nones: LandmarkSet) -> NoneScore:
    """How ``classifier`` does on the None rows: 2D rows in the 2D mode, photo hands
    (full and lite landmarks) in the 3D mode."""
    rows_2d = nones.take((nones.variant == "2d") & nones.right)
    rows_3d = nones.take(nones.variant != "2d")
    d2, d3 = predict(classifier, rows_2d, rows_3d)
    got = np.array([CLASS_INDEX[g] for g, _ in [*d2, *d3]], int)
    if not len(got):
        return NoneScore(0, 1.0, 0.0, 0.0)
    return NoneScore(
        len(got),
        float((got == CLASS_INDEX[G.NONE]).mean()),
        float((got == CLASS_INDEX[G.CLOSED_FIST]).mean()),
        float((got == CLASS_INDEX[G.OPEN_PALM]).mean()),
    )


def accept(before: NoneScore, after: NoneScore) -> tuple[bool, str]:
    """The enrolled model may not be worse on None: not fewer None rows right, and not
    more of them taken for ClosedFist or for OpenPalm (the errors that move a robot)."""
    problems = []
    if after.accuracy < before.accuracy:
        problems.append(f"None accuracy {after.accuracy:.4f} < {before.accuracy:.4f}")
    if after.fist > before.fist:
        problems.append(f"None taken for ClosedFist {after.fist:.4f} > {before.fist:.4f}")
    if after.palm > before.palm:
        problems.append(f"None taken for OpenPalm {after.palm:.4f} > {before.palm:.4f}")
    return (not problems, "; ".join(problems) or "None is not worse")


@dataclass(slots=True)
class Attempt:
    share: float
    score: NoneScore
    accepted: bool
    reason: str
    model: GestureClassifier


def enrol_model(
    base: GestureClassifier,
    operator: LandmarkSet,
    replay: LandmarkSet,
    nones: LandmarkSet,
    options: EnrolOptions | None = None,
    shares: Sequence[float] = SHARES,
    progress=None,
) -> tuple[GestureClassifier | None, NoneScore, list[Attempt]]:
    """Fine-tune with each operator share in turn until a model passes the None check.
    Returns (the accepted model or None, the base model's None score, the attempts)."""
    import dataclasses

    opts = options or EnrolOptions()
    before = none_check(base, nones)
    attempts = []
    for share in shares:
        tuned = fine_tune(base, operator, replay, dataclasses.replace(opts, operator_share=share),
                          progress=progress)  # fmt: skip
        after = none_check(tuned, nones)
        ok, reason = accept(before, after)
        attempts.append(Attempt(share, after, ok, reason, tuned))
        if ok:
            return tuned, before, attempts
    return None, before, attempts

"""Scripted landmark traces: hands moving along known paths with known gestures.

    trace = Trace(fps=30)
    trace.hold(0.5, right=HandSpec(Gesture.OPEN_PALM, (0.6, 0.5)))
    trace.move(1.0, right=HandSpec(Gesture.POINTING_UP, (0.6, 0.5), to=(0.7, 0.5)))
    for obs in trace.observations(): ...
    trace.write_jsonl("trace.jsonl")        # the project's trace format (issue 3)

Each segment lasts ``duration`` seconds; a hand's palm centre moves linearly from ``at`` to
``to`` over it (``palm_centre(landmarks)`` equals the scripted point exactly; with
``anchor=8`` the index fingertip follows the path instead). Hands not
named in a segment are absent. Gestures are the scripted (debounced) labels; the JSONL
carries them as an extra per-hand ``"gesture"`` field next to the landmarks.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.types import Gesture, HandObservation, Observation
from gesture_teleop.daemon.policy.geometry import PALM
from gesture_teleop.tools.tracegen.gestures import ROLLS, SHAPES, HandShape, real_pose

Point = tuple[float, float]


@dataclass
class HandSpec:
    """One hand in a segment. ``shape`` overrides the gesture's default joint angles;
    ``landmarks``/``world`` give a fixed real shape instead (moved so its palm centre
    follows the path)."""

    gesture: Gesture
    at: Point
    to: Point | None = None
    shape: HandShape | None = None
    roll: float | None = None
    scale: float = 2.2
    score: float = 0.95
    landmarks: np.ndarray | None = None
    world: np.ndarray | None = None
    with_world: bool = True
    anchor: int | None = None  # follow the path with this landmark (e.g. 8, the index tip)

    def centre(self, u: float) -> Point:
        if self.to is None:
            return self.at
        return (
            self.at[0] + (self.to[0] - self.at[0]) * u,
            self.at[1] + (self.to[1] - self.at[1]) * u,
        )


@dataclass
class PoseSpec:
    """The operator's right arm in the image plane (person facing the camera, so their right
    arm is on the image left). ``raise_deg`` turns the upper arm from hanging down (0) outward
    and up (90 = horizontal, 180 = straight up); ``elbow_deg`` is the shoulder-elbow-wrist
    angle (180 = straight). Both move linearly to their ``*_to`` values."""

    raise_deg: float
    elbow_deg: float
    raise_to: float | None = None
    elbow_to: float | None = None
    visibility: float = 0.99

    def angles(self, u: float) -> tuple[float, float]:
        r = (
            self.raise_deg
            if self.raise_to is None
            else self.raise_deg + (self.raise_to - self.raise_deg) * u
        )
        e = (
            self.elbow_deg
            if self.elbow_to is None
            else self.elbow_deg + (self.elbow_to - self.elbow_deg) * u
        )
        return r, e


@dataclass
class Segment:
    duration: float
    left: HandSpec | None = None
    right: HandSpec | None = None
    pose: PoseSpec | None = None


@dataclass
class Trace:
    fps: float = 30.0
    image_size: tuple[int, int] = (640, 480)
    t0: float = 0.0
    segments: list[Segment] = field(default_factory=list)

    def hold(self, duration: float, left: HandSpec | None = None, right: HandSpec | None = None,
             pose: PoseSpec | None = None) -> Trace:  # fmt: skip
        self.segments.append(Segment(duration, left, right, pose))
        return self

    move = hold  # a segment whose HandSpecs have ``to`` set moves them

    def nothing(self, duration: float) -> Trace:
        return self.hold(duration)

    def frames(self) -> Iterator[tuple[float, Segment, float]]:
        """(t, segment, u in [0, 1)) for every frame."""
        period = 1.0 / self.fps
        index = 0
        start = 0.0
        for segment in self.segments:
            n = max(1, round(segment.duration * self.fps))
            for k in range(n):
                yield self.t0 + (index + k) * period, segment, k / n
            index += n
            start += segment.duration

    def observations(self) -> list[Observation]:
        result = []
        for index, (t, segment, u) in enumerate(self.frames()):
            hands = [
                make_hand(side, spec, u, self.image_size)
                for side, spec in (("Left", segment.left), ("Right", segment.right))
                if spec is not None
            ]
            pose = None if segment.pose is None else make_pose(segment.pose, u, self.image_size)
            result.append(
                Observation(
                    t=t,
                    stamp_us=int(t * 1e6),
                    index=index,
                    image_size=self.image_size,
                    hands=hands,
                    pose=pose,
                )
            )
        return result

    def write_jsonl(self, path: str | Path) -> Path:
        path = Path(path)
        with path.open("w") as handle:
            for obs in self.observations():
                handle.write(json.dumps(observation_to_json(obs)) + "\n")
        return path


@lru_cache(maxsize=256)
def _model(shape: HandShape, side: str, roll: float) -> np.ndarray:
    model = shape.world(side, roll)
    model.setflags(write=False)
    return model


def place(
    world: np.ndarray,
    centre: tuple[float, float],
    image_size: tuple[int, int],
    scale: float = 2.2,
) -> np.ndarray:
    """Image landmarks of a hand whose palm centre is at normalized ``centre``.

    ``scale`` is image heights per metre (2.2: a 9 cm palm spans ~0.2 of the height). Image
    x and z are normalized by the width, as MediaPipe's are.
    """
    width, height = image_size
    aspect = width / height
    rel = world - world[list(PALM)].mean(axis=0)
    image = np.empty_like(world)
    image[:, 0] = centre[0] + rel[:, 0] * scale / aspect
    image[:, 1] = centre[1] + rel[:, 1] * scale
    image[:, 2] = (world[:, 2] - world[0, 2]) * scale / aspect
    return image


def make_hand(side: str, spec: HandSpec, u: float, image_size: tuple[int, int]) -> HandObservation:
    centre = spec.centre(u)
    if spec.landmarks is not None:
        lm = np.array(spec.landmarks, dtype=float)
        palm = lm[list(PALM), :2].mean(axis=0)
        lm[:, 0] += centre[0] - palm[0]
        lm[:, 1] += centre[1] - palm[1]
        world = None if spec.world is None or not spec.with_world else np.array(spec.world)
    else:
        shape = spec.shape or SHAPES[spec.gesture]
        roll = ROLLS.get(spec.gesture, 0.0) if spec.roll is None else spec.roll
        model = _model(shape, side, roll)
        lm = place(model, centre, image_size, spec.scale)
        # world landmarks about the hand's centre, as MediaPipe reports them
        world = model - model.mean(axis=0) if spec.with_world else None
    if spec.anchor is not None:
        lm[:, 0] += centre[0] - lm[spec.anchor, 0]
        lm[:, 1] += centre[1] - lm[spec.anchor, 1]
    return HandObservation(
        handedness=side,  # type: ignore[arg-type]
        landmarks=lm,
        world_landmarks=world,
        score=spec.score,
        gesture=spec.gesture,
        gesture_score=1.0,
        raw_gesture=spec.gesture,
    )


def make_pose(spec: PoseSpec, u: float, image_size: tuple[int, int]) -> np.ndarray:
    """A real body pose with its right arm (12, 14, 16) set by the spec's angles."""
    pose = real_pose().copy()
    width, height = image_size
    aspect = width / height
    raise_deg, elbow_deg = spec.angles(u)
    shoulder = pose[12, :2] * (aspect, 1.0)
    upper = float(np.linalg.norm((pose[14, :2] - pose[12, :2]) * (aspect, 1.0)))
    fore = float(np.linalg.norm((pose[16, :2] - pose[14, :2]) * (aspect, 1.0)))
    a = np.radians(raise_deg)
    upper_dir = np.array([-np.sin(a), np.cos(a)])  # image left (outward) and down at 0
    bend = np.radians(180.0 - elbow_deg)  # the forearm turns further up/inward
    c, s = np.cos(bend), np.sin(bend)
    fore_dir = np.array([c * upper_dir[0] + s * upper_dir[1], -s * upper_dir[0] + c * upper_dir[1]])
    elbow = shoulder + upper * upper_dir
    wrist = elbow + fore * fore_dir
    pose[14, :2] = elbow / (aspect, 1.0)
    pose[16, :2] = wrist / (aspect, 1.0)
    pose[[11, 12, 14, 16], 3] = spec.visibility
    return pose


def observation_to_json(obs: Observation) -> dict:
    record: dict = {
        "t_ms": obs.t * 1000.0,
        "frame": obs.index,
        "image_size": list(obs.image_size),
        "hands": [
            {
                "handedness": hand.handedness,
                "landmarks": np.round(hand.landmarks, 6).tolist(),
                **(
                    {"world_landmarks": np.round(hand.world_landmarks, 6).tolist()}
                    if hand.world_landmarks is not None
                    else {}
                ),
                "gesture": str(hand.gesture),
                "score": hand.score,
            }
            for hand in obs.hands
        ],
    }
    if obs.pose is not None:
        record["pose"] = np.round(obs.pose, 6).tolist()
    return record


def read_jsonl(path: str | Path, image_size: tuple[int, int] = (640, 480)) -> list[Observation]:
    """Observations from a trace file (the scripted ``gesture`` field when present, else None)."""
    result = []
    with Path(path).open() as handle:
        for index, line in enumerate(handle):
            if not line.strip():
                continue
            record = json.loads(line)
            t = float(record["t_ms"]) / 1000.0
            size = tuple(record.get("image_size", image_size))
            hands = []
            for entry in record.get("hands", []):
                world = entry.get("world_landmarks")
                gesture = Gesture(entry.get("gesture", "None"))
                hands.append(
                    HandObservation(
                        handedness=entry["handedness"],
                        landmarks=np.array(entry["landmarks"], dtype=float),
                        world_landmarks=None if world is None else np.array(world, dtype=float),
                        score=float(entry.get("score", 1.0)),
                        gesture=gesture,
                        raw_gesture=gesture,
                    )
                )
            pose = record.get("pose")
            result.append(
                Observation(
                    t=t,
                    stamp_us=int(t * 1e6),
                    index=index,
                    image_size=(int(size[0]), int(size[1])),
                    hands=hands,
                    pose=None if pose is None else np.array(pose, dtype=float),
                )
            )
    return result

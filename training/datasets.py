"""Labelled landmark sets for training and evaluation.

Every set is a :class:`LandmarkSet`: landmarks in pixel-proportional units (x and z
scaled by the image width, y by the height; any common scale), the chirality of the
hand *as it appears in the image* (``right``), whether z is real, and a class index
into ``GESTURE_CLASSES``. Sources:

- :func:`synthesize`: the kinematic hand model (handmodel.py), labelled by geometric
  rules on the 3D pose (see docs/GESTURES.md);
- :func:`load_kazuhito_csv`: Kazuhito00 keypoint.csv rows (2D, handedness unknown, so
  every row is used twice, as recorded and mirrored);
- :func:`load_trace`: the project's JSONL landmark traces, labelled by the caller;
- :func:`load_mediapipe_landmark_csv`: MediaPipe's expected test outputs (validation).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.features import to_pixel_units
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Gesture
from gesture_teleop.training import handmodel as hm

CLASS_INDEX = {g: i for i, g in enumerate(GESTURE_CLASSES)}
KAZUHITO_LABELS = {0: Gesture.OPEN_PALM, 1: Gesture.CLOSED_FIST, 2: Gesture.POINTING_UP}
UP = np.array([0.0, -1.0, 0.0])  # camera frame: y points down


@dataclass(slots=True)
class LandmarkSet:
    points: np.ndarray  # (N, 21, 3)
    right: np.ndarray  # (N,) bool, image-space chirality
    has_depth: np.ndarray  # (N,) bool
    labels: np.ndarray  # (N,) int
    source: str = ""

    def __len__(self) -> int:
        return len(self.labels)

    @staticmethod
    def concat(sets: list[LandmarkSet]) -> LandmarkSet:
        return LandmarkSet(
            np.concatenate([s.points for s in sets]),
            np.concatenate([s.right for s in sets]),
            np.concatenate([s.has_depth for s in sets]),
            np.concatenate([s.labels for s in sets]),
            "+".join(s.source for s in sets),
        )


# --------------------------------------------------------------------------- synthesis

Rng = np.random.Generator


def _deg(rng: Rng, lo: float, hi: float, n: int | None = None) -> np.ndarray:
    return np.radians(rng.uniform(lo, hi, n))


def _finger(rng: Rng, state: str) -> np.ndarray:
    ranges = {
        "extended": ((-10, 12), (0, 15), (0, 12)),
        "flexed": ((55, 95), (75, 110), (35, 75)),
        "half": ((15, 50), (35, 80), (15, 50)),
        "hook": ((0, 25), (70, 105), (40, 75)),
        "curved": ((20, 45), (20, 50), (10, 35)),
    }[state]
    return np.array([_deg(rng, lo, hi) for lo, hi in ranges])


THUMB_STATES = {
    # spread, palmar, mcp flex, ip flex, bend direction (degrees)
    "out": ((35, 75), (5, 35), (0, 20), (0, 25), (30, 50)),
    "up": ((45, 85), (0, 30), (0, 20), (-10, 20), (30, 50)),
    "wrapped": ((5, 25), (35, 60), (30, 60), (10, 45), (10, 40)),
    "tucked": ((0, 25), (20, 55), (10, 55), (10, 45), (10, 45)),
    "across": ((0, 30), (30, 70), (40, 90), (20, 70), (0, 30)),
    "side": ((0, 30), (0, 25), (0, 30), (0, 30), (20, 50)),
    "fist_side": ((0, 20), (10, 40), (30, 60), (20, 50), (20, 50)),
    "touch": ((15, 35), (35, 60), (10, 35), (10, 35), (40, 70)),
}


def _pose(rng: Rng, fingers: tuple[str, str, str, str], thumb: str) -> hm.HandPose:
    thumb = str(rng.choice(thumb.split("|")))
    t = [_deg(rng, lo, hi) for lo, hi in THUMB_STATES[thumb]]
    spread = fingers == ("extended",) * 4
    abduction = _deg(rng, -3, 12 if spread else 4, 4) * np.array([1, 0.3, -1, -1.5])
    return hm.HandPose(
        finger_flex=np.stack([_finger(rng, s) for s in fingers]),
        finger_abduction=abduction,
        thumb_spread=float(t[0]),
        thumb_palmar=float(t[1]),
        thumb_flex=np.array([t[2], t[3]]),
        thumb_bend_dir=float(t[4]),
    )


E, F = "extended", "flexed"
# name -> (finger states, thumb state(s) "a|b", key landmark pair that should point up,
#          cone sd around up (deg), spin range about that axis (deg))
ARCHETYPES: dict[str, tuple[tuple[str, str, str, str], str, tuple[int, int], float, float]] = {
    "open": ((E, E, E, E), "out", (0, 12), 22, 70),
    "fist": ((F, F, F, F), "wrapped|wrapped|fist_side", (0, 9), 90, 150),
    "fist_upright": ((F, F, F, F), "tucked|fist_side", (0, 9), 35, 120),  # thumb alongside
    "point": ((E, F, F, F), "tucked|side", (5, 8), 20, 80),
    "thumb": ((F, F, F, F), "up", (2, 4), 20, 150),
    "gun": ((E, F, F, F), "up", (2, 4), 20, 150),
    # None-class shapes, mostly upright like the gestures they could be mistaken for
    "four": ((E, E, E, E), "across", (0, 12), 25, 70),
    "call": ((F, F, F, E), "up|out", (2, 4), 30, 150),
    "thumb_down": ((F, F, F, F), "up", (4, 2), 25, 150),  # key reversed: thumb points down
    "rock": ((E, F, F, E), "tucked", (0, 9), 30, 90),
    "victory": ((E, E, F, F), "tucked", (0, 9), 30, 90),
    "three": ((E, E, E, F), "tucked", (0, 9), 30, 90),
    "three_thumb": ((E, E, F, F), "out", (0, 9), 30, 90),
    "o_shape": (("curved",) * 4, "touch", (0, 9), 30, 90),
    "claw": (("half",) * 4, "out", (0, 9), 40, 120),
    "hook": (("hook",) * 4, "tucked", (0, 9), 40, 120),
    "pinch": (("curved", F, F, F), "touch", (0, 9), 40, 120),
    "ok": (("curved", E, E, E), "touch", (0, 9), 30, 90),
}
# How often each archetype is drawn when synthesising the None class.
NONE_MIX = {
    "four": 4, "call": 3, "thumb_down": 3, "rock": 2, "victory": 2, "three": 2, "three_thumb": 2,
    "o_shape": 3, "claw": 2, "hook": 1, "pinch": 1, "ok": 1,
}  # fmt: skip


def _angle(v: np.ndarray, w: np.ndarray) -> float:
    return float(
        np.degrees(np.arccos(np.clip(v @ w / np.linalg.norm(v) / np.linalg.norm(w), -1, 1)))
    )


def label_pose(archetype: str, cam: np.ndarray) -> Gesture | None:
    """Class of a posed hand (camera frame, mm) by geometric rules; None = ambiguous."""
    index_up = _angle(cam[8] - cam[5], UP)
    thumb_up = _angle(cam[4] - cam[2], UP)
    if archetype == "open":
        hand_up = _angle(cam[12] - cam[0], UP)
        return Gesture.OPEN_PALM if hand_up < 45 else Gesture.NONE if hand_up > 65 else None
    if archetype in ("fist", "fist_upright"):
        return Gesture.CLOSED_FIST
    if archetype == "point":
        return Gesture.POINTING_UP if index_up < 40 else Gesture.NONE if index_up > 60 else None
    if archetype == "thumb":
        return Gesture.THUMB_UP if thumb_up < 40 else Gesture.NONE if thumb_up > 60 else None
    if archetype == "gun":
        if thumb_up < 45 and 50 < index_up < 130:
            return Gesture.FINGER_GUN
        if thumb_up > 65 and index_up > 60:
            return Gesture.NONE
        return None
    return Gesture.NONE


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking direction a to direction b."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    if np.linalg.norm(axis) < 1e-9:
        return np.eye(3) if a @ b > 0 else _axis_rotation(np.array([1.0, 0, 0]), np.pi)
    return _axis_rotation(axis, float(np.arccos(np.clip(a @ b, -1, 1))))


def _orientation(
    rng: Rng, sk_points: np.ndarray, key: tuple[int, int], cone_sd: float, spin_range: float
) -> np.ndarray:
    """Camera-from-hand rotation: the key direction lands within a cone around image-up
    (``cone_sd`` degrees, any azimuth, so also towards or away from the camera), then the
    hand spins about it, ``spin_range`` degrees either side of "palm to the camera"
    (a quarter of the time the back of the hand faces the camera instead)."""
    d = sk_points[key[1]] - sk_points[key[0]]
    tilt = np.radians(abs(rng.normal(0.0, cone_sd)))
    azimuth = rng.uniform(0, 2 * np.pi)
    target = np.array(
        [np.sin(tilt) * np.cos(azimuth), -np.cos(tilt), np.sin(tilt) * np.sin(azimuth)]
    )
    r = _align(d, target)
    normal = r @ np.array([0.0, 0.0, 1.0])  # palmar direction after alignment
    t = target / np.linalg.norm(target)
    n_perp = normal - (normal @ t) * t
    want = np.array([0.0, 0.0, -1.0]) - t[2] * t  # towards the camera, in the spin plane
    if np.linalg.norm(n_perp) < 1e-6 or np.linalg.norm(want) < 1e-6:
        spin0 = 0.0
    else:
        spin0 = np.arctan2(np.cross(n_perp, want) @ t, n_perp @ want)
    spin = spin0 + np.radians(rng.uniform(-spin_range, spin_range))
    if rng.random() < 0.25:
        spin += np.pi
    return _axis_rotation(t, float(spin)) @ r


def synthesize_one(rng: Rng, archetype: str, broad: bool = False):
    """One posed, projected, noisy hand: (pixel landmarks (21, 3), label or None)."""
    fingers, thumb, key, cone_sd, spin = ARCHETYPES[archetype]
    pose = _pose(rng, fingers, thumb)
    points = hm.forward_kinematics(pose, hm.Skeleton.sample(rng))
    r = _orientation(rng, points, key, 120.0 if broad else cone_sd, 180.0 if broad else spin)
    cam = (points - points[hm.WRIST]) @ r.T
    label = label_pose(archetype, cam)
    camera = hm.Camera(640, 480, float(rng.uniform(450, 900)))
    depth = rng.uniform(300, 1000)
    offset = np.array([rng.uniform(-0.25, 0.25) * depth, rng.uniform(-0.2, 0.2) * depth, depth])
    px = camera.project(cam + offset, depth_gain=float(rng.uniform(0.4, 0.9)))
    size = np.linalg.norm(px[:, :2] - px[0, :2], axis=1).max()
    px[:, :2] += rng.normal(0.0, rng.uniform(0.005, 0.025) * size, (21, 2))
    px[:, 2] += rng.normal(0.0, 0.04 * size, 21)
    return px, label


def synthesize(n_per_class: int, seed: int = 0) -> LandmarkSet:
    """Balanced synthetic set: ``n_per_class`` hands for each of the six classes."""
    rng = np.random.default_rng(seed)
    want = {g: n_per_class for g in GESTURE_CLASSES}
    got: dict[Gesture, list[np.ndarray]] = {g: [] for g in GESTURE_CLASSES}
    positives = {"open": Gesture.OPEN_PALM, "fist": Gesture.CLOSED_FIST,
                 "fist_upright": Gesture.CLOSED_FIST,
                 "point": Gesture.POINTING_UP, "thumb": Gesture.THUMB_UP,
                 "gun": Gesture.FINGER_GUN}  # fmt: skip
    none_names = list(NONE_MIX)
    none_p = np.array(list(NONE_MIX.values()), float)
    none_p /= none_p.sum()
    for _ in range(n_per_class * 60):
        if all(len(got[g]) >= want[g] for g in got):
            break
        if rng.random() < 0.3:  # positive archetypes seen at odd angles -> mostly None
            name, broad = str(rng.choice(list(positives))), True
        elif len(got[Gesture.NONE]) < want[Gesture.NONE] and rng.random() < 0.3:
            name, broad = str(rng.choice(none_names, p=none_p)), False
        else:
            short = [a for a, g in positives.items() if len(got[g]) < want[g]]
            if not short:
                name, broad = str(rng.choice(none_names, p=none_p)), False
            else:
                name, broad = str(rng.choice(short)), False
        px, label = synthesize_one(rng, name, broad)
        if label is not None and len(got[label]) < want[label]:
            got[label].append(px)
    points, labels = [], []
    for g, items in got.items():
        points += items
        labels += [CLASS_INDEX[g]] * len(items)
    n = len(labels)
    return LandmarkSet(
        np.array(points), np.ones(n, bool), np.ones(n, bool), np.array(labels), "synthetic"
    )


# --------------------------------------------------------------------------- real data


def load_kazuhito_csv(path: Path, label_map: dict[int, Gesture] | None = None) -> LandmarkSet:
    """Kazuhito00 keypoint.csv: label, then 21 (x, y) wrist-relative and max-normalised.

    Handedness was not recorded, so each row is used as recorded and mirrored."""
    label_map = label_map or KAZUHITO_LABELS
    raw = np.loadtxt(path, delimiter=",", ndmin=2)
    if raw.shape[1] != 43:
        raise ValueError(f"{path}: expected 43 columns (label + 21 x,y), got {raw.shape[1]}")
    keep = np.isin(raw[:, 0].astype(int), list(label_map))
    raw = raw[keep]
    xy = raw[:, 1:].reshape(-1, 21, 2)
    points = np.concatenate([xy, np.zeros((len(xy), 21, 1))], axis=2)
    labels = np.array([CLASS_INDEX[label_map[int(v)]] for v in raw[:, 0]])
    n = len(labels)
    return LandmarkSet(
        np.concatenate([points, points]),
        np.concatenate([np.ones(n, bool), np.zeros(n, bool)]),
        np.zeros(2 * n, bool),
        np.concatenate([labels, labels]),
        f"kazuhito:{Path(path).name}",
    )


def load_trace(
    path: Path,
    label: Gesture | Callable[[dict], Gesture | None],
    *,
    mirrored_image: bool = False,
) -> LandmarkSet:
    """A JSONL landmark trace; every hand gets ``label`` (or ``label(hand_dict)``).

    Handedness in traces is the operator's; ``mirrored_image`` says whether the
    recording camera was mirrored, so the image chirality can be recovered."""
    points, right, labels = [], [], []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            if not line.strip():
                continue
            try:
                frame = json.loads(line)
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}:{n}: not JSON: {e}") from e
            size = frame.get("image_size")
            for hand in frame.get("hands", []):
                g = label(hand) if callable(label) else label
                if g is None:
                    continue
                lm = np.asarray(hand["landmarks"], float)
                if lm.shape != (21, 3):
                    raise ValueError(f"{path}:{n}: landmarks must be 21 x 3")
                world = hand.get("world_landmarks")
                points.append(to_pixel_units(lm, world, tuple(size) if size else None))
                right.append((hand["handedness"] == "Right") != mirrored_image)
                labels.append(CLASS_INDEX[Gesture(g)])
    n = len(labels)
    return LandmarkSet(
        np.array(points).reshape(n, 21, 3),
        np.array(right, bool),
        np.ones(n, bool),
        np.array(labels, int),
        f"trace:{Path(path).name}",
    )


def load_mediapipe_landmark_csv(path: Path) -> tuple[LandmarkSet, list[str]]:
    """MediaPipe's expected gesture test outputs (normalized_image + world_m rows).

    Returns only the classes we know (others -> None class) and the source names."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    by_file: dict[str, dict[str, dict]] = {}
    for row in rows:
        by_file.setdefault(row["source_file"], {})[row["coord_space"]] = row
    points, right, labels, names = [], [], [], []
    for name, spaces in by_file.items():
        img, world = spaces["normalized_image"], spaces.get("world_m")

        def coords(row: dict) -> np.ndarray:
            return np.array([[float(row[f"{a}{i}"]) for a in "xyz"] for i in range(21)])

        lm = coords(img)
        w = coords(world) if world else None
        points.append(to_pixel_units(lm, w))
        right.append(img["handedness"] == "Right")
        try:
            g = Gesture(img["gesture_label"])
        except ValueError:
            g = Gesture.NONE
        labels.append(CLASS_INDEX[g])
        names.append(name)
    n = len(labels)
    data = LandmarkSet(
        np.array(points), np.array(right), np.ones(n, bool), np.array(labels), "mediapipe"
    )
    return data, names


# --------------------------------------------------------------------------- evaluation

# MANIFEST.tsv my_label -> the class every hand in that image should get.
MANIFEST_CLASSES = {
    "OpenPalm": Gesture.OPEN_PALM,
    "TwoOpenPalms": Gesture.OPEN_PALM,
    "ClosedFist": Gesture.CLOSED_FIST,
    "ClosedFist_TwoHands": Gesture.CLOSED_FIST,
    "PointingUp": Gesture.POINTING_UP,
}
# Per-hand box classes in the subhih notes ("5-hand:x0,y0,x1,y1" at 800x600).
BOX_CLASSES = {
    "5-hand": Gesture.OPEN_PALM,
    "0-hand": Gesture.CLOSED_FIST,
    "1-hand": Gesture.POINTING_UP,
    "2-hand": Gesture.NONE,
    "3-hand": Gesture.NONE,
    "4-hand": Gesture.NONE,
}


@dataclass(frozen=True, slots=True)
class LabelledImage:
    path: Path
    label: str  # MANIFEST my_label
    gesture: Gesture | None  # class of every hand, or None if per-hand boxes decide
    boxes: tuple[tuple[Gesture, tuple[float, float, float, float]], ...] = ()

    def hand_label(self, landmarks: np.ndarray, width: int, height: int) -> Gesture | None:
        """Expected class of a detected hand (normalised landmarks); None = unlabelled."""
        if not self.boxes:
            return self.gesture
        cx, cy = landmarks[:, 0].mean() * width, landmarks[:, 1].mean() * height
        for gesture, (x0, y0, x1, y1) in self.boxes:
            sx, sy = width / 800.0, height / 600.0
            if x0 * sx <= cx <= x1 * sx and y0 * sy <= cy <= y1 * sy:
                return gesture
        return None


def _boxes(notes: str) -> tuple[tuple[Gesture, tuple[float, float, float, float]], ...]:
    out = []
    if "dataset boxes" not in notes:
        return ()
    boxes = notes.split("):", 1)[1].split(";")
    for part in boxes:
        part = part.strip().split(" ")[0]
        name, _, coords = part.strip().partition(":")
        if name in BOX_CLASSES and coords:
            values = tuple(float(v) for v in coords.split(","))
            if len(values) == 4:
                out.append((BOX_CLASSES[name], values))
    return tuple(out)


def load_manifest(data_dir: Path) -> list[LabelledImage]:
    """The labelled real images of ../shared/data (MANIFEST.tsv, images/ only).

    ``Other(...)`` images are the None class; ``NoHand`` images expect no hand (None);
    subhih images with per-hand boxes are labelled hand by hand."""
    out = []
    with open(Path(data_dir) / "MANIFEST.tsv") as f:
        for row in csv.DictReader(f, delimiter="\t"):
            path = row["local_path"]
            if not path.startswith("images/"):
                continue
            label = row["my_label"]
            if label in MANIFEST_CLASSES:
                gesture: Gesture | None = MANIFEST_CLASSES[label]
            elif label.startswith(("Other", "NoHand")):
                gesture = Gesture.NONE
            else:
                gesture = None
            boxes = _boxes(row["notes"]) if path.startswith("images/subhih") else ()
            out.append(LabelledImage(Path(data_dir) / path, label, gesture, boxes))
    return out

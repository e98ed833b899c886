"""Labelled landmark sets for training and evaluation.

Every set is a :class:`LandmarkSet`: landmarks in pixel-proportional units (x and z
scaled by the image width, y by the height; any common scale), the chirality of the
hand *as it appears in the image* (``right``), whether z is real, a class index into
``GESTURE_CLASSES`` and, per row, the **person** who made it (leave-one-person-out
splits by it), a **tag** (what the hand does, e.g. ``OK`` or ``thumbs-down`` for the
hard negatives of the None class), the **variant** of landmarks (``2d`` rows without z,
``full`` / ``lite`` MediaPipe hand model, ``synthetic``) and the **origin** (``real``,
``turned``/``reposed`` real rows, ``synthetic``, ``augmented``). Loaders:

- :func:`load_keypoint_csv`: Kazuhito00-format keypoint rows (2D, handedness unknown,
  so every row is used twice, as recorded and mirrored), with or without a header;
- :func:`load_trace`: the project's JSONL landmark traces, labelled by the caller;
- :func:`load_mediapipe_landmark_csv`: MediaPipe's expected test outputs.

sources.py puts the shared data together; synth.py makes the synthetic hands.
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

CLASS_INDEX = {g: i for i, g in enumerate(GESTURE_CLASSES)}
KAZUHITO_LABELS = {0: Gesture.OPEN_PALM, 1: Gesture.CLOSED_FIST, 2: Gesture.POINTING_UP}
ROW_FIELDS = ("person", "tag", "variant", "origin", "key")


def _strings(value, n: int, default: str) -> np.ndarray:
    if value is None:
        return np.full(n, default, dtype=object)
    if isinstance(value, str):
        return np.full(n, value, dtype=object)
    out = np.asarray(value, dtype=object)
    if out.shape != (n,):
        raise ValueError(f"expected {n} per-row values, got shape {out.shape}")
    return out


@dataclass(slots=True)
class LandmarkSet:
    points: np.ndarray  # (N, 21, 3)
    right: np.ndarray  # (N,) bool, image-space chirality
    has_depth: np.ndarray  # (N,) bool
    labels: np.ndarray  # (N,) int
    source: str = ""
    person: np.ndarray | str | None = None  # (N,) who made the row ("" = nobody: synthetic)
    tag: np.ndarray | str | None = None  # (N,) what the hand does (hard-negative name ...)
    variant: np.ndarray | str | None = None  # (N,) "2d" | "full" | "lite" | "synthetic"
    origin: np.ndarray | str | None = None  # (N,) "real" | "turned" | "rolled" | ...
    shapes: np.ndarray | None = None  # (N,) the intended shape (class index) before the
    # orientation rules: a thumb-up hand turned upside down is labelled None, shape ThumbUp
    key: np.ndarray | str | None = None  # (N,) the recorded item (a CSV row, a photo) the
    # row comes from: its mirrored, turned and augmented copies share it

    def __post_init__(self) -> None:
        n = len(self.labels)
        self.labels = np.asarray(self.labels, int)
        self.shapes = self.labels.copy() if self.shapes is None else np.asarray(self.shapes, int)
        if self.shapes.shape != (n,):
            raise ValueError(f"expected {n} shapes, got {self.shapes.shape}")
        self.right = np.asarray(self.right, bool)
        self.has_depth = np.asarray(self.has_depth, bool)
        self.points = np.asarray(self.points, np.float64).reshape(n, 21, 3)
        self.person = _strings(self.person, n, "")
        self.tag = _strings(self.tag, n, "")
        self.variant = _strings(self.variant, n, "")
        self.origin = _strings(self.origin, n, "real")
        self.key = _strings(self.key, n, "")

    def __len__(self) -> int:
        return len(self.labels)

    def take(self, index) -> LandmarkSet:
        """The rows at ``index`` (a boolean mask or integer indices)."""
        return LandmarkSet(
            self.points[index],
            self.right[index],
            self.has_depth[index],
            self.labels[index],
            self.source,
            self.person[index],
            self.tag[index],
            self.variant[index],
            self.origin[index],
            self.shapes[index],
            self.key[index],
        )

    def relabel(self, labels: np.ndarray) -> LandmarkSet:
        """Same rows with new labels (shapes kept); rows with label -1 are dropped."""
        labels = np.asarray(labels, int)
        out = LandmarkSet(
            self.points, self.right, self.has_depth, labels, self.source,
            self.person, self.tag, self.variant, self.origin, self.shapes, self.key,
        )  # fmt: skip
        return out.take(labels >= 0)

    @staticmethod
    def empty() -> LandmarkSet:
        return LandmarkSet(np.zeros((0, 21, 3)), np.zeros(0, bool), np.zeros(0, bool), [])

    @staticmethod
    def concat(sets: list[LandmarkSet]) -> LandmarkSet:
        sets = [s for s in sets if len(s)]
        if not sets:
            return LandmarkSet.empty()
        return LandmarkSet(
            np.concatenate([s.points for s in sets]),
            np.concatenate([s.right for s in sets]),
            np.concatenate([s.has_depth for s in sets]),
            np.concatenate([s.labels for s in sets]),
            "+".join(dict.fromkeys(s.source for s in sets)),
            *(np.concatenate([getattr(s, k) for s in sets]) for k in ROW_FIELDS[:4]),
            np.concatenate([s.shapes for s in sets]),
            np.concatenate([s.key for s in sets]),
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

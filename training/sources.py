"""Every labelled source of real hands in ../shared/data, each row tagged with its person.

People (leave-one-person-out splits by them, never by row):

| person | source | landmarks |
|---|---|---|
| ``Kazuhito00`` | csv/kazuhito00/keypoint.csv (Open, Close, Pointer) | 2D rows |
| each ``source_repo`` | csv/community/keypoints_apache2.csv | 2D rows |
| ``subhih`` | images/subhih_handsdataset (one person) | MediaPipe full + lite |
| ``sign-digits:A-B`` | images/sign_language_digits, photos IMG_A..IMG_B | MediaPipe full, lite |
| ``mediapipe-gestures`` | images/mediapipe_model_maker_gesture_testdata | MediaPipe full, lite |
| ``mediapipe-coco`` | images/mediapipe_coco_testdata | MediaPipe full, lite |
| ``mediapipe-expected`` | landmarks/mediapipe_tasks_testdata_gesture_landmarks.csv | MediaPipe's |
| ``gesture-hand-game`` | registry package (registry.py; opt-in, ``registry_hands``) | 2D rows |
| ``fingerpose`` | registry package (registry.py; opt-in, ``registry_hands``) | MediaPipe |

The sign-language digits were taken by 218 students, ten photos each (one per digit) with
consecutive camera numbers, so a block of 500 numbers holds about 50 whole students; a
student whose ten numbers straddle a block boundary is the only possible overlap.
The photos' landmarks come from the committed cache of real MediaPipe runs (photos.py).

Every row keeps its intended **shape** and gets its label from the orientation rules
(rules.py). Tags name what the hand does; the None rows' tags are the hard negatives
(``OK``, ``thumbs-down``, ``peace``, ...). Derived rows (``origin``):

- ``turned``: each real ThumbUp turned by 180 deg (``thumbs-down``) and by +-90 deg
  (``thumb sideways``); each real L-shaped "Gun" row turned 90 deg the way that brings
  the thumb up (``FingerGun``, from the Gun rows);
- the photos are also run through MediaPipe turned by 90, 180, 270 and +-20 deg
  (origin ``real``: the detector's own landmarks of a turned photo).
"""

from __future__ import annotations

import csv
import os
import re
from functools import cache
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.features import to_pixel_units
from gesture_teleop.daemon.perception.keypoint_rows import read_keypoint_rows
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.training import photos, registry
from gesture_teleop.training.datasets import CLASS_INDEX, LandmarkSet
from gesture_teleop.training.repose import thumb_up_angle, turned
from gesture_teleop.training.rules import directions, label_by_rules, not_a_middle_finger

DATA_DIR_ENV = "GESTURE_TELEOP_DATA"
ROOT = Path(__file__).resolve().parents[1]
KAZUHITO_CSV = "csv/kazuhito00/keypoint.csv"
COMMUNITY_CSV = "csv/community/keypoints_apache2.csv"
MEDIAPIPE_CSV = "landmarks/mediapipe_tasks_testdata_gesture_landmarks.csv"
G = Gesture
SIGN_DIGIT_BLOCK = 500

# Hard-negative names (tags of None rows) by the recorders' own labels.
TAGS = {
    "OK": "OK", "Peace Sign": "peace", "Peace": "peace", "Scissor": "peace",
    "Three": "three", "Four": "four", "Rock": "horns", "Dang": "horns",
    "Fuck": "middle finger", "Left": "pointing sideways", "Right": "pointing sideways",
    "Piu Piu": "two-finger gun", "Gun": "L-shape", "One": "PointingUp", "Palm": "OpenPalm",
    "Thumbs Up": "ThumbUp", "ThumbsUp": "ThumbUp", "Thumbs-Up": "ThumbUp",
}  # fmt: skip
# Community rows marked "unclear" in the shared data, decided by docs/GESTURES.md's rules:
# two-finger guns have the middle finger out (None); the L-shaped "Gun" is FingerGun's hand
# turned by 90 deg: as recorded it is None (index up, thumb out sideways), turned it is
# FingerGun (see repose.py). "Dang" (47 rows, called horns with the thumb out) is left
# out: drawn, many of its rows are curled, fist- or claw-like hands, so neither label is
# safe.
UNCLEAR_SHAPES = {"Piu Piu": G.NONE, "Gun": G.FINGER_GUN}
# MANIFEST my_label -> (shape, tag)
PHOTO_SHAPES = {
    "OpenPalm": (G.OPEN_PALM, "OpenPalm"),
    "TwoOpenPalms": (G.OPEN_PALM, "OpenPalm"),
    "ClosedFist": (G.CLOSED_FIST, "ClosedFist"),
    "ClosedFist_TwoHands": (G.CLOSED_FIST, "ClosedFist"),
    "PointingUp": (G.POINTING_UP, "PointingUp"),
    "Other(ThumbDown)": (G.THUMB_UP, "ThumbUp"),  # a thumb-up hand, shown upside down
    "Other(call)": (G.NONE, "call"),
    "Other(four; OpenPalm confounder)": (G.NONE, "four"),
    "Other(rock/horns)": (G.NONE, "horns"),
    "Other(ASL digit 0, O-shape)": (G.NONE, "O-shape"),
    "Other(4 fingers)": (G.NONE, "four"),
    "Other(3 fingers)": (G.NONE, "three"),
    "Other(2 fingers)": (G.NONE, "peace"),
}
BOX_SHAPES = {"5-hand": "OpenPalm", "0-hand": "ClosedFist", "1-hand": "PointingUp",
              "2-hand": "Other(2 fingers)", "3-hand": "Other(3 fingers)",
              "4-hand": "Other(4 fingers)"}  # fmt: skip
# Tags of rows whose shape is a gesture but whose label the rules made None:
# shape -> (key direction, tag up to 120 deg from up, tag beyond)
TURNED_TAGS = {
    G.OPEN_PALM: ("hand", "palm not upright", "palm not upright"),
    G.POINTING_UP: ("index", "pointing sideways", "pointing down"),
    G.THUMB_UP: ("thumb", "thumb sideways", "thumbs-down"),
    G.FINGER_GUN: ("index", "L-shape", "L-shape"),
}


def data_dir() -> Path:
    """``$GESTURE_TELEOP_DATA``, else ``../shared/data`` next to the repository."""
    return Path(os.environ.get(DATA_DIR_ENV) or ROOT.parent / "shared" / "data")


def _retag_turned(data: LandmarkSet) -> LandmarkSet:
    """A gesture shape the rules call None gets the tag of what it then is."""
    none = CLASS_INDEX[G.NONE]
    tag = data.tag.copy()
    angles = directions(data.points)
    for shape, (key, sideways, down) in TURNED_TAGS.items():
        mask = (data.labels == none) & (data.shapes == CLASS_INDEX[shape])
        tag[mask] = np.where(angles[key][mask] > 120.0, down, sideways)
    data.tag = tag
    return data


def _rows_2d(xy: np.ndarray, shapes, person, tag, source: str) -> LandmarkSet:
    """2D rows, each used as recorded and mirrored (handedness unknown; every class is
    mirror-symmetric), labelled by the rules."""
    n = len(xy)
    keys = np.array([f"{source}:{i}" for i in range(n)], dtype=object)
    points = np.concatenate([xy, np.zeros((n, 21, 1))], axis=2)
    shapes = np.asarray(shapes, int)
    data = LandmarkSet(
        np.concatenate([points, points]),
        np.concatenate([np.ones(n, bool), np.zeros(n, bool)]),
        np.zeros(2 * n, bool),
        np.concatenate([shapes, shapes]),
        source,
        np.concatenate([person, person]) if not isinstance(person, str) else person,
        np.concatenate([tag, tag]) if not isinstance(tag, str) else tag,
        "2d",
        "real",
        np.concatenate([shapes, shapes]),
        np.concatenate([keys, keys]),
    )
    return _retag_turned(data.relabel(label_by_rules(data.points, data.shapes)))


def kazuhito(root: Path) -> LandmarkSet:
    labels = {"0": G.OPEN_PALM, "1": G.CLOSED_FIST, "2": G.POINTING_UP}
    rows = [r for r in read_keypoint_rows(root / KAZUHITO_CSV) if r.points is not None]
    xy = np.array([r.points for r in rows])
    shapes = [CLASS_INDEX[labels[r.label]] for r in rows]
    tags = np.array([str(labels[r.label]) for r in rows], dtype=object)
    return _rows_2d(xy, shapes, "Kazuhito00", tags, "kazuhito00")


def community(root: Path, check_middle_finger: bool = False) -> LandmarkSet:
    """The community rows; ``label`` is the shared data's judgement by hand shape.
    ``check_middle_finger``: keep only the middle-finger rows shaped as one (below)."""
    points: list[np.ndarray] = []
    shapes: list[int] = []
    persons: list[str] = []
    labels: list[str] = []
    for r in read_keypoint_rows(root / COMMUNITY_CSV):
        theirs, ours = r.fields["source_label"], r.fields["label"]
        shape = UNCLEAR_SHAPES.get(theirs) if ours == "unclear" else Gesture(ours)
        if shape is None or r.points is None:
            continue
        points.append(r.points)
        shapes.append(CLASS_INDEX[shape])
        persons.append(r.fields["source_repo"])
        labels.append(TAGS.get(theirs, theirs))
    xy, tags = np.array(points), np.array(labels, object)
    # SHN2004's "Fuck" rows include open hands and fists (recorded around the sign; 103
    # of 326 drawn so): with the check only the rows shaped as a middle finger are kept.
    keep = np.ones(len(xy), bool)
    if check_middle_finger:
        keep = ~((tags == "middle finger") & not_a_middle_finger(xy))
    return _rows_2d(
        xy[keep], np.array(shapes)[keep], np.array(persons, object)[keep], tags[keep],
        "community",
    )  # fmt: skip


def derived_turns(real: LandmarkSet) -> LandmarkSet:
    """Thumbs-down and sideways thumbs from real ThumbUp rows, FingerGun from real Gun rows."""
    thumb = real.take((real.shapes == CLASS_INDEX[G.THUMB_UP]) & (real.origin == "real"))
    turns = [turned(thumb, degrees, tag="ThumbUp") for degrees in (180.0, 90.0, -90.0)]
    gun = real.take((real.tag == "L-shape") & (real.origin == "real"))
    turns.append(turned(gun, thumb_up_angle(gun.points), tag="FingerGun (turned L)"))
    return LandmarkSet.concat(turns)


def _sign_digit_person(path: str) -> str:
    number = int(re.search(r"IMG_(\d+)", path).group(1))
    start = number // SIGN_DIGIT_BLOCK * SIGN_DIGIT_BLOCK
    return f"sign-digits:{start}-{start + SIGN_DIGIT_BLOCK - 1}"


def photo_person(path: str) -> str:
    folder = path.split("/")[1]
    if folder == "sign_language_digits":
        return _sign_digit_person(path)
    return {
        "subhih_handsdataset": "subhih",
        "mediapipe_model_maker_gesture_testdata": "mediapipe-gestures",
        "mediapipe_coco_testdata": "mediapipe-coco",
    }[folder]


@cache
def _manifest(root: Path) -> dict[str, tuple[str, str]]:
    with open(root / "MANIFEST.tsv") as f:
        return {
            r["local_path"]: (r["my_label"], r["notes"]) for r in csv.DictReader(f, delimiter="\t")
        }


def _boxes(notes: str) -> list[tuple[str, tuple[float, ...]]]:
    if "dataset boxes" not in notes:
        return []
    out = []
    for part in notes.split("):", 1)[1].split(";"):
        name, _, coords = part.strip().split(" ")[0].partition(":")
        values = tuple(float(v) for v in coords.split(",")) if coords else ()
        if name in BOX_SHAPES and len(values) == 4:
            out.append((BOX_SHAPES[name], values))
    return out


def _photo_label(root: Path, path: str, centre: np.ndarray, size: tuple[int, int]):
    """(shape, tag) of a detected hand, or None if it is not labelled."""
    label, notes = _manifest(root)[path]
    boxes = _boxes(notes) if path.startswith("images/subhih") else []
    if boxes:
        for name, (x0, y0, x1, y1) in boxes:
            sx, sy = size[0] / 800.0, size[1] / 600.0
            if x0 * sx <= centre[0] <= x1 * sx and y0 * sy <= centre[1] <= y1 * sy:
                return PHOTO_SHAPES[name]
        return None
    if label in PHOTO_SHAPES:
        return PHOTO_SHAPES[label]
    if label.startswith(("Other", "NoHand")):
        return (G.NONE, "scene")
    return None


GESTURE_PHOTOS = "images/mediapipe_model_maker_gesture_testdata/"


def _incidental(hands: photos.PhotoHands) -> set[int]:
    """In MediaPipe's gesture photos (whole people, one gesture) the gesture is made by
    the raised hand: a second, lower hand in the same run is not labelled."""
    groups: dict[tuple, list[int]] = {}
    for i, path in enumerate(hands.path):
        if str(path).startswith(GESTURE_PHOTOS):
            key = (str(path), str(hands.variant[i]), int(hands.rotation[i]))
            groups.setdefault(key, []).append(i)
    out = set()
    for rows in groups.values():
        if len(rows) > 1:
            raised = min(rows, key=lambda i: hands.center[i][1])
            out |= set(rows) - {raised}
    return out


def photo_hands(root: Path, cache_path: Path = photos.DEFAULT_CACHE) -> LandmarkSet:
    """Every labelled hand MediaPipe found in the photos (full and lite, every turn)."""
    hands = photos.PhotoHands.load(cache_path)
    sizes: dict[str, tuple[int, int]] = {}
    keep, shapes, tags, persons, points = [], [], [], [], []
    skip = _incidental(hands)
    for i in range(len(hands)):
        if i in skip:
            continue
        path = str(hands.path[i])
        if path not in sizes:
            import cv2

            image = cv2.imread(str(root / path))
            sizes[path] = (image.shape[1], image.shape[0])
        found = _photo_label(root, path, hands.center[i], sizes[path])
        if found is None:
            continue
        keep.append(i)
        shapes.append(CLASS_INDEX[found[0]])
        tags.append(found[1])
        persons.append(photo_person(path))
        w, h = hands.image_size[i]
        points.append(to_pixel_units(hands.landmarks[i], image_size=(int(w), int(h))))
    keep = np.array(keep, int)
    data = LandmarkSet(
        np.array(points),
        hands.right[keep],
        np.ones(len(keep), bool),
        shapes,
        "photos",
        np.array(persons, object),
        np.array(tags, object),
        hands.variant[keep].astype(object),
        "real",
        shapes,
        hands.path[keep].astype(object),
    )
    return _retag_turned(data.relabel(label_by_rules(data.points, data.shapes)))


def mediapipe_expected(root: Path) -> LandmarkSet:
    """MediaPipe's expected landmarks for its gesture test hands (3D, image + world)."""
    with open(root / MEDIAPIPE_CSV) as f:
        rows = list(csv.DictReader(f))
    by_file: dict[str, dict[str, dict]] = {}
    for row in rows:
        by_file.setdefault(row["source_file"], {})[row["coord_space"]] = row
    names = {"fist": G.CLOSED_FIST, "pointing_up": G.POINTING_UP, "thumb_up": G.THUMB_UP,
             "victory": G.NONE}  # fmt: skip
    points, right, shapes, tags = [], [], [], []
    for name, spaces in sorted(by_file.items()):
        img, world = spaces["normalized_image"], spaces.get("world_m")

        def coords(row: dict) -> np.ndarray:
            return np.array([[float(row[f"{a}{i}"]) for a in "xyz"] for i in range(21)])

        key = name.replace("_landmarks.pbtxt", "").replace("_rotated", "")
        shape = names[key]
        points.append(to_pixel_units(coords(img), coords(world) if world else None))
        right.append(img["handedness"] == "Right")
        shapes.append(CLASS_INDEX[shape])
        tags.append("peace" if shape is G.NONE else str(shape))
    n = len(shapes)
    data = LandmarkSet(
        np.array(points), right, np.ones(n, bool), shapes, "mediapipe-expected",
        "mediapipe-expected", np.array(tags, object), "expected", "real", shapes,
        np.array(sorted(by_file), dtype=object),
    )  # fmt: skip
    return _retag_turned(data.relabel(label_by_rules(data.points, data.shapes)))


# registry.py's rows and photos, by shape (drawn; see registry.py)
REGISTRY_ROW_SHAPES = {"0": G.POINTING_UP, "1": G.POINTING_UP, "2": G.POINTING_UP,
                       "3": G.FINGER_GUN}  # fmt: skip
REGISTRY_PHOTO_SHAPES = {"fullcurl": (G.CLOSED_FIST, "ClosedFist"), "halfcurl": (G.NONE, "hook"),
                         "nocurl": (G.POINTING_UP, "PointingUp")}  # fmt: skip


def registry_hands(cache_path: Path = registry.DEFAULT_CACHE) -> LandmarkSet:
    """The real hands of two more people from open-licence registry packages (registry.py):
    gesture-hand-game's 2D rows and fingerpose's photos (full and lite, every turn)."""
    data = registry.load(cache_path)
    shapes = [CLASS_INDEX[REGISTRY_ROW_SHAPES[label]] for label in data["rows_label"]]
    tags = np.array([str(REGISTRY_ROW_SHAPES[label]) for label in data["rows_label"]], object)
    rows = _rows_2d(data["rows_xy"].astype(np.float64), shapes, "gesture-hand-game", tags,
                    "gesture-hand-game")  # fmt: skip
    found = [REGISTRY_PHOTO_SHAPES[str(name)] for name in data["photo_path"]]
    points = [to_pixel_units(lm.astype(np.float64), image_size=(int(w), int(h)))
              for lm, (w, h) in zip(data["photo_landmarks"], data["photo_image_size"],
                                    strict=True)]  # fmt: skip
    n = len(found)
    photo_shapes = np.array([CLASS_INDEX[shape] for shape, _ in found], int)
    hands = LandmarkSet(
        np.array(points).reshape(n, 21, 3), data["photo_right"], np.ones(n, bool), photo_shapes,
        "fingerpose", "fingerpose", np.array([tag for _, tag in found], object),
        data["photo_variant"].astype(object), "real", photo_shapes,
        np.array([f"fingerpose:{name}" for name in data["photo_path"]], object),
    )  # fmt: skip
    hands = _retag_turned(hands.relabel(label_by_rules(hands.points, hands.shapes)))
    return LandmarkSet.concat([rows, hands])


def corpus(
    root: Path | None = None,
    photo_cache: Path = photos.DEFAULT_CACHE,
    check_middle_finger: bool = False,
    registry_data: bool = False,
) -> LandmarkSet:
    """All real rows of every person, plus the turned ones derived from them
    (``check_middle_finger``: see ``community``; ``registry_data``: also the registry
    packages' hands, ``registry_hands``; both off in the shipped recipe)."""
    root = Path(root) if root is not None else data_dir()
    if not (root / "MANIFEST.tsv").is_file():
        raise FileNotFoundError(
            f"shared data not found at {root} (set ${DATA_DIR_ENV} or give --data)"
        )
    real = LandmarkSet.concat(
        [
            kazuhito(root),
            community(root, check_middle_finger),
            photo_hands(root, photo_cache),
            mediapipe_expected(root),
            *([registry_hands()] if registry_data else []),
        ]
    )
    return LandmarkSet.concat([real, _retag_turned(derived_turns(real))])

"""The real photos reels are made of, and MediaPipe's landmarks for the hands in them.

The photos stay in the shared data folder. ``sources.json`` next to this module records,
for each photo, its sha256 and the hands MediaPipe (IMAGE mode, full model, no mirroring)
found in it: the raw handedness label, its score and the 21 normalized landmarks. It is
derived by ``python -m gesture_teleop.tools.reels annotate`` and committed, so building a
reel needs no model and gives the same ground truth on every machine.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from gesture_teleop.daemon.perception.types import Handedness

SOURCES_FILE = Path(__file__).resolve().parent / "sources.json"
SOURCES_FORMAT = "gesture-teleop-reel-sources/1"
DATA_DIR_ENV = "GESTURE_TELEOP_DATA"
# MANIFEST labels of the photos `annotate` records by default (one gesture per hand).
DEFAULT_LABELS = (
    "OpenPalm",
    "ClosedFist",
    "PointingUp",
    "TwoOpenPalms",
    "ClosedFist_TwoHands",
    "Mixed_TwoHands(ClosedFist+OpenPalm)",
    "Other(2 fingers)",  # None poses (peace, three, four)
    "Other(3 fingers)",
    "Other(4 fingers)",
)
DEFAULT_FOLDER = "images/subhih_handsdataset/"
# Thumb-up hands shown upside down (MediaPipe's "none" test photos): a reel turns them by
# 180 degrees to show a real ThumbUp, some with the knuckles to the camera.
THUMB_DOWN = ("images/mediapipe_model_maker_gesture_testdata/none/", "Other(ThumbDown)")


class ReelDataError(RuntimeError):
    """A source photo is missing, changed, or has no annotated hand of the asked side."""


@dataclass(frozen=True, slots=True)
class SourceHand:
    path: str  # relative to the shared data folder
    sha256: str
    image_size: tuple[int, int]  # (width, height)
    label: Handedness  # raw MediaPipe handedness in the unmirrored photo
    score: float
    landmarks: np.ndarray  # (21, 3) normalized image coordinates of the photo


def default_data_dir() -> Path:
    """The shared data folder named by ``$GESTURE_TELEOP_DATA`` (the tests, demo/ and bench/
    set it, or pass ``data_dir``/``--data``). Never guessed from where this module is: an
    installed package has no ``../shared`` beside it."""
    named = os.environ.get(DATA_DIR_ENV)
    if not named:
        raise ReelDataError(
            f"no shared data folder: give --data DIR (data_dir=...) or set ${DATA_DIR_ENV}"
        )
    folder = Path(named).expanduser()
    if not folder.is_dir():
        raise ReelDataError(f"${DATA_DIR_ENV} is {named}, which is not a folder")
    return folder


@cache
def _index(sources_file: Path) -> dict[tuple[str, str], SourceHand]:
    try:
        data = json.loads(sources_file.read_text())
    except FileNotFoundError:
        raise ReelDataError(
            f"{sources_file} missing: run `python -m gesture_teleop.tools.reels annotate`"
        ) from None
    if data.get("format") != SOURCES_FORMAT:
        raise ReelDataError(f"{sources_file}: format is not {SOURCES_FORMAT}")
    index: dict[tuple[str, str], SourceHand] = {}
    for image in data["images"]:
        for hand in image["hands"]:
            index[(image["path"], hand["label"])] = SourceHand(
                path=image["path"],
                sha256=image["sha256"],
                image_size=(image["width"], image["height"]),
                label=hand["label"],
                score=hand["score"],
                landmarks=np.asarray(hand["landmarks"], dtype=np.float64),
            )
    return index


def source_hand(path: str, label: Handedness, *, sources_file: Path = SOURCES_FILE) -> SourceHand:
    """The annotated hand ``label`` of photo ``path``."""
    index = _index(sources_file)
    try:
        return index[(path, label)]
    except KeyError:
        found = sorted(lab for (p, lab) in index if p == path)
        detail = f"it has {found}" if found else "the photo is not annotated"
        raise ReelDataError(
            f"no {label} hand for {path} in {sources_file.name} ({detail}); run "
            "`python -m gesture_teleop.tools.reels annotate` after adding photos"
        ) from None


def load_source_image(data_dir: Path, hand: SourceHand) -> np.ndarray:
    """The photo as BGR, after checking it is the very file that was annotated."""
    file = data_dir / hand.path
    try:
        raw = file.read_bytes()
    except FileNotFoundError:
        raise ReelDataError(
            f"source photo missing: {file} (set ${DATA_DIR_ENV} or --data to the shared "
            "data folder)"
        ) from None
    digest = hashlib.sha256(raw).hexdigest()
    if digest != hand.sha256:
        raise ReelDataError(f"{file} changed since it was annotated (sha256 {digest})")
    image = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR)
    if image is None or (image.shape[1], image.shape[0]) != hand.image_size:
        raise ReelDataError(f"{file}: cannot decode, or size differs from the annotation")
    return image


def default_annotation_paths(data_dir: Path) -> list[str]:
    """Photos of the shared folder whose MANIFEST label is one of DEFAULT_LABELS."""
    with (data_dir / "MANIFEST.tsv").open(newline="") as handle:
        rows = csv.DictReader(handle, delimiter="\t")
        return sorted(
            row["local_path"]
            for row in rows
            if (row["local_path"].startswith(DEFAULT_FOLDER) and row["my_label"] in DEFAULT_LABELS)
            or (row["local_path"].startswith(THUMB_DOWN[0]) and row["my_label"] == THUMB_DOWN[1])
        )


def annotate(data_dir: Path, paths: list[str], model_path: Path) -> dict:
    """Run MediaPipe's HandLandmarker (IMAGE mode, two hands, unmirrored) on each photo."""
    import mediapipe as mp
    from mediapipe.tasks.python import BaseOptions, vision

    options = vision.HandLandmarkerOptions(
        base_options=BaseOptions(model_asset_path=str(model_path)),
        running_mode=vision.RunningMode.IMAGE,
        num_hands=2,
    )
    images = []
    with vision.HandLandmarker.create_from_options(options) as landmarker:
        for path in paths:
            raw = (data_dir / path).read_bytes()
            bgr = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR)
            if bgr is None:
                raise ValueError(f"{data_dir / path}: not an image OpenCV can decode")
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            result = landmarker.detect(mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb))
            hands: list[dict[str, Any]] = []
            detections = sorted(
                zip(result.hand_landmarks, result.handedness, strict=True),
                key=lambda item: -item[1][0].score,
            )
            for landmarks, handedness in detections:
                label = handedness[0].category_name
                if any(h["label"] == label for h in hands):
                    continue  # two hands with one label: keep the more confident one only
                hands.append(
                    {
                        "label": label,
                        "score": round(float(handedness[0].score), 4),
                        "landmarks": [
                            [round(p.x, 5), round(p.y, 5), round(p.z, 5)] for p in landmarks
                        ],
                    }
                )
            images.append(
                {
                    "path": path,
                    "sha256": hashlib.sha256(raw).hexdigest(),
                    "width": int(bgr.shape[1]),
                    "height": int(bgr.shape[0]),
                    "hands": hands,
                }
            )
    return {
        "format": SOURCES_FORMAT,
        "method": "MediaPipe Tasks HandLandmarker, IMAGE mode, num_hands=2, full model, "
        "photo as stored (not mirrored); label = raw MediaPipe handedness",
        "images": images,
    }

"""Hand landmarks of the labelled photos, from real MediaPipe runs, cached as a fixture.

``extract`` runs the MediaPipe Tasks HandLandmarker (IMAGE mode, two hands, the given
hand model: full and lite) on every photo of ``../shared/data/images`` listed in
MANIFEST.tsv, as stored and turned by 90, 180 and 270 degrees and tilted by +-20 degrees
(the photo is turned, then MediaPipe runs on it: the landmarks of a turned hand are the
detector's own, not rotated numbers). Per detected hand it keeps the raw handedness
label, the 21 normalised landmarks, the image size and where the hand's centre lies in
the *unturned* photo (to find its per-hand box in the subhih notes).

The result is committed as ``training/data/photo_landmarks.npz`` (derived from the
shared photos, which stay outside the repository) so training never needs MediaPipe and
gives the same weights on every machine. Remake it with

    python -m gesture_teleop.training.photos --out training/data/photo_landmarks.npz

Labels are not stored: :func:`gesture_teleop.training.sources.photo_hands` decides them
from MANIFEST.tsv, the boxes and the orientation rules each time.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

ROTATIONS = (0, -20, 20, 90, 180, 270)  # degrees counter-clockwise on screen
VARIANTS = ("full", "lite")
DEFAULT_CACHE = Path(__file__).resolve().parent / "data" / "photo_landmarks.npz"


@dataclass(frozen=True, slots=True)
class PhotoHands:
    """Every detected hand (one row each)."""

    path: np.ndarray  # (N,) str, MANIFEST local_path
    variant: np.ndarray  # (N,) str, "full" | "lite"
    rotation: np.ndarray  # (N,) int, degrees counter-clockwise
    right: np.ndarray  # (N,) bool, MediaPipe's raw label == "Right" (image chirality)
    landmarks: np.ndarray  # (N, 21, 3) normalised in the turned image
    image_size: np.ndarray  # (N, 2) width, height of the turned image
    center: np.ndarray  # (N, 2) hand centre in pixels of the unturned photo

    def __len__(self) -> int:
        return len(self.path)

    @classmethod
    def load(cls, path: Path = DEFAULT_CACHE) -> PhotoHands:
        with np.load(path, allow_pickle=False) as data:
            return cls(
                data["path"].astype(str),
                data["variant"].astype(str),
                data["rotation"].astype(int),
                data["right"].astype(bool),
                data["landmarks"].astype(np.float64),
                data["image_size"].astype(int),
                data["center"].astype(np.float64),
            )


def turn(image: np.ndarray, degrees: int) -> tuple[np.ndarray, np.ndarray]:
    """The photo turned counter-clockwise on screen, and the 2x3 matrix mapping original
    pixels to turned pixels. Quarter turns are exact; tilts keep the size and fill the
    corners with the border colour (no mirrored copies of the hand)."""
    h, w = image.shape[:2]
    if degrees % 90 == 0:
        k = (degrees // 90) % 4
        codes = {1: cv2.ROTATE_90_COUNTERCLOCKWISE, 2: cv2.ROTATE_180, 3: cv2.ROTATE_90_CLOCKWISE}
        out = image if k == 0 else cv2.rotate(image, codes[k])
        matrix = {
            0: [[1, 0, 0], [0, 1, 0]],
            1: [[0, 1, 0], [-1, 0, w - 1]],
            2: [[-1, 0, w - 1], [0, -1, h - 1]],
            3: [[0, -1, h - 1], [1, 0, 0]],
        }[k]
        return out, np.array(matrix, float)
    matrix = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), float(degrees), 1.0)
    out = cv2.warpAffine(image, matrix, (w, h), borderMode=cv2.BORDER_REPLICATE)
    return out, matrix


def _photos(data_dir: Path) -> list[tuple[str, str]]:
    with open(data_dir / "MANIFEST.tsv") as f:
        rows = list(csv.DictReader(f, delimiter="\t"))
    return [(r["local_path"], r["sha256"]) for r in rows if r["local_path"].startswith("images/")]


def extract(data_dir: Path, hand_models: dict[str, Path], progress: bool = True) -> dict:
    """Run MediaPipe on every photo, turned every way, with every hand model."""
    from gesture_teleop.daemon.perception.hands import HandTracker
    from tqdm import tqdm

    photos = _photos(data_dir)
    out: dict[str, list] = {k: [] for k in ("path", "variant", "rotation", "right")}
    out |= {"landmarks": [], "image_size": [], "center": []}
    for variant, model in hand_models.items():
        with HandTracker(model, running_mode="image", num_hands=2) as tracker:
            for rel, sha in tqdm(photos, desc=f"MediaPipe {variant}", disable=not progress):
                raw = (data_dir / rel).read_bytes()
                if hashlib.sha256(raw).hexdigest() != sha:
                    raise ValueError(f"{rel}: sha256 differs from MANIFEST.tsv")
                image = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_COLOR)
                for degrees in ROTATIONS:
                    turned, matrix = turn(image, degrees)
                    h, w = turned.shape[:2]
                    inverse = cv2.invertAffineTransform(matrix)
                    for hand in tracker.detect(turned):
                        lm = np.asarray(hand.landmarks, float)
                        centre = lm[:, :2].mean(axis=0) * [w, h]
                        out["path"].append(rel)
                        out["variant"].append(variant)
                        out["rotation"].append(degrees)
                        out["right"].append(hand.handedness == "Right")  # mirror=False: raw
                        out["landmarks"].append(lm.astype(np.float32))
                        out["image_size"].append((w, h))
                        out["center"].append(inverse @ [*centre, 1.0])
    return {
        "path": np.array(out["path"]),
        "variant": np.array(out["variant"]),
        "rotation": np.array(out["rotation"], np.int16),
        "right": np.array(out["right"], bool),
        "landmarks": np.array(out["landmarks"], np.float32).reshape(-1, 21, 3),
        "image_size": np.array(out["image_size"], np.int16).reshape(-1, 2),
        "center": np.array(out["center"], np.float32).reshape(-1, 2),
    }


def main(argv: list[str] | None = None) -> int:
    from gesture_teleop.daemon.perception.models import ensure_models

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=None, help="the shared data folder")
    parser.add_argument("--out", type=Path, default=DEFAULT_CACHE)
    args = parser.parse_args(argv)
    from gesture_teleop.training.sources import data_dir

    data = args.data or data_dir()
    models = {v: ensure_models(variant=v).hand for v in VARIANTS}
    arrays = extract(data, models)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **arrays)
    print(f"{len(arrays['path'])} hands -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

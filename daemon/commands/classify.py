"""`gesture-daemon classify`: run hand tracking + the gesture classifier on files.

Output contract (used by outside checks; keep it exactly), one JSON object per line:

    {"path": str, "frame": int?, "t_ms": float?,
     "hands": [{"handedness": "Left"|"Right", "gesture": <one of the six names>,
                "score": float, "landmarks": [[x, y, z] x 21]}]}

Images give one line each (IMAGE mode, no debounce). A video gives one line per frame
(``frame`` and ``t_ms`` present) with the daemon's debounce applied per hand; so does a
``.jsonl`` landmark trace (recorded hands, no MediaPipe). A file
that cannot be read gives ``{"path": ..., "error": ...}``; the others are still
processed and the exit status is 1 at the end.

A ``.csv`` of landmark rows (Kazuhito00's keypoint.csv form, or a header naming
x0,y0,...,x20,y20; see daemon/perception/keypoint_rows.py) gives one line per data row,
classified in the 2D mode without debounce:

    {"path": str, "row": int (0-based), "hands": [{"handedness", "gesture", "score"}]}

and a row that cannot be parsed ``{"path", "row", "error"}`` (the other rows are still
classified; exit status 1 at the end).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from pathlib import Path

from gesture_teleop.daemon.perception.classifier import GestureClassifier, GestureModelError
from gesture_teleop.daemon.perception.debounce import (
    DEFAULT_ENTER_FRAMES,
    DEFAULT_EXIT_FRAMES,
    DebounceConfig,
    HandDebouncers,
)
from gesture_teleop.daemon.perception.keypoint_rows import (
    KeypointFileError,
    read_keypoint_rows,
    row_handedness,
)
from gesture_teleop.daemon.perception.models import (
    ModelError,
    add_model_arguments,
    models_from_args,
)
from gesture_teleop.daemon.perception.types import HandObservation

HELP = "classify hand gestures in images or videos (one JSON line per image / frame)"
IMAGE_SUFFIXES = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".webp", ".tif", ".tiff"})


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "paths",
        nargs="+",
        metavar="PATH",
        help="image or video files, .jsonl landmark traces or .csv landmark rows "
        "(Kazuhito00 keypoint form or a x0,y0,...,x20,y20 header), the last two "
        "classified without MediaPipe",
    )
    parser.add_argument("--json", action="store_true", help="JSON lines (default: text)")
    parser.add_argument(
        "--mirror",
        action="store_true",
        help="the images are mirrored (selfie view); decides how MediaPipe's handedness "
        "maps to the operator's hand (default: not mirrored)",
    )
    parser.add_argument("--weights", type=Path, default=None, help="gesture weights (.npz)")
    parser.add_argument(
        "--operator", metavar="NAME", default=None, help="an enrolled operator's weights"
    )
    parser.add_argument(
        "--threshold", type=float, default=None, help="override the weights' score threshold"
    )
    parser.add_argument(
        "--enter-frames",
        type=int,
        default=DEFAULT_ENTER_FRAMES,
        help="video: frames a gesture must hold to be reported (default %(default)s)",
    )
    parser.add_argument(
        "--exit-frames",
        type=int,
        default=DEFAULT_EXIT_FRAMES,
        help="video: frames of something else before it is dropped (default %(default)s)",
    )
    add_model_arguments(parser)


def _hand_json(hand: HandObservation) -> dict:
    return {
        "handedness": hand.handedness,
        "gesture": str(hand.gesture),
        "score": round(float(hand.gesture_score), 4),
        "landmarks": [[round(float(v), 6) for v in point] for point in hand.landmarks],
    }


class Classifier:
    """Tracker + classifier + per-hand debounce, as the daemon runs them."""

    def __init__(self, args: argparse.Namespace) -> None:
        self._args = args
        self._hand_model: Path | None = None
        self.mirror = bool(args.mirror)
        self.gestures = GestureClassifier.load(
            args.weights,
            threshold=args.threshold,
            mirrored_image=self.mirror,
            operator=args.operator,
        )
        self.debounce = DebounceConfig(args.enter_frames, args.exit_frames)
        self._image_tracker = None

    def _tracker(self, **options):
        """A HandTracker; the models are resolved (fetched if missing) on first use, so
        classifying traces needs no MediaPipe model at all."""
        from gesture_teleop.daemon.perception.hands import HandTracker

        if self._hand_model is None:
            self._hand_model = models_from_args(self._args, need_pose=False).hand
        return HandTracker(self._hand_model, mirror=self.mirror, **options)

    def _classify(self, hands: list[HandObservation], size: tuple[int, int]) -> None:
        for hand, (gesture, score) in zip(
            hands, self.gestures.classify_batch(hands, size), strict=True
        ):
            hand.raw_gesture = hand.gesture = gesture
            hand.gesture_score = score

    def image(self, path: Path) -> dict:
        import cv2  # here: every `gesture-daemon` start builds this command's parser

        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise ValueError("not an image OpenCV can decode")
        if self._image_tracker is None:
            self._image_tracker = self._tracker(running_mode="image")
        hands = self._image_tracker.detect(image)
        self._classify(hands, (image.shape[1], image.shape[0]))
        return {"path": str(path), "hands": [_hand_json(h) for h in hands]}

    def video(self, path: Path) -> Iterator[dict]:
        from gesture_teleop.daemon.sources import SourceError, VideoFileSource

        try:
            source = VideoFileSource(path)
        except SourceError as e:
            raise ValueError(str(e)) from e
        debouncers = HandDebouncers(self.debounce)
        with source, self._tracker() as tracker:
            while (frame := source.read()) is not None:
                t_ms = frame.t * 1000.0
                hands = tracker.detect(frame.image, round(t_ms))
                size = (frame.image.shape[1], frame.image.shape[0])
                raw = self.gestures.classify_batch(hands, size)
                debouncers.apply(hands, raw)
                yield {
                    "path": str(path),
                    "frame": frame.index,
                    "t_ms": round(t_ms, 3),
                    "hands": [_hand_json(h) for h in hands],
                }

    def trace(self, path: Path) -> Iterator[dict]:
        """A landmark trace (JSONL): recorded hands, no MediaPipe; debounced like a video."""
        from gesture_teleop.daemon.sources import SourceError, TraceSource

        debouncers = HandDebouncers(self.debounce)
        try:
            with TraceSource(path) as source:
                while (record := source.read()) is not None:
                    hands = record.hands
                    debouncers.apply(hands, self.gestures.classify_batch(hands, record.image_size))
                    yield {
                        "path": str(path),
                        "frame": record.index,
                        "t_ms": round(record.t * 1000.0, 3),
                        "hands": [_hand_json(h) for h in hands],
                    }
        except SourceError as e:
            raise ValueError(str(e)) from e

    def rows(self, path: Path) -> Iterator[dict]:
        """Landmark rows (2D mode, no debounce): one line per data row."""
        try:
            for row in read_keypoint_rows(path):
                if row.points is None:
                    yield {"path": str(path), "row": row.row, "error": row.error}
                    continue
                gesture, score = self.gestures.classify_rows(row.points[None])[0]
                hand = {
                    "handedness": row_handedness(row.points),
                    "gesture": str(gesture),
                    "score": round(float(score), 4),
                }
                yield {"path": str(path), "row": row.row, "hands": [hand]}
        except KeypointFileError as e:
            raise ValueError(str(e)) from e

    def close(self) -> None:
        if self._image_tracker is not None:
            self._image_tracker.close()


def _text(line: dict) -> str:
    where = line["path"] + (f" [frame {line['frame']}]" if "frame" in line else "")
    where += f" [row {line['row']}]" if "row" in line else ""
    if "error" in line:
        return f"{where}: ERROR {line['error']}"
    hands = ", ".join(f"{h['handedness']} {h['gesture']} {h['score']:.2f}" for h in line["hands"])
    return f"{where}: {hands or 'no hands'}"


def run(args: argparse.Namespace) -> int:
    try:
        DebounceConfig(args.enter_frames, args.exit_frames)
        classifier = Classifier(args)
    except (GestureModelError, ValueError, OSError) as e:
        print(f"gesture-daemon classify: {e}", file=sys.stderr)
        return 2

    def emit(line: dict) -> None:
        print(json.dumps(line) if args.json else _text(line), flush=True)

    status = 0
    try:
        for name in args.paths:
            path = Path(name)
            try:
                if not path.is_file():
                    raise ValueError("no such file")
                if path.suffix.lower() in IMAGE_SUFFIXES:
                    emit(classifier.image(path))
                elif path.suffix.lower() == ".jsonl":
                    for line in classifier.trace(path):
                        emit(line)
                elif path.suffix.lower() == ".csv":
                    for line in classifier.rows(path):
                        emit(line)
                        status = 1 if "error" in line else status
                else:
                    for line in classifier.video(path):
                        emit(line)
            except (ValueError, OSError) as e:
                emit({"path": str(path), "error": str(e)})
                status = 1
    except ModelError as e:
        print(f"gesture-daemon classify: {e}", file=sys.stderr)
        return 2
    finally:
        classifier.close()
    return status

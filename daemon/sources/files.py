"""Finite image sources: a video file, and a folder or glob of images.

Capture time ``t`` is the frame's position in the file (video: its timestamp, falling
back to index / fps; images: index / fps), so replays are deterministic. ``stamp_us`` is the
wall time at which the frame was read. ``width`` and ``height`` (both or neither) resize
every frame, e.g. to feed a benchmark 640x480.
"""

from __future__ import annotations

import glob
import time
from pathlib import Path

import cv2
import numpy as np
from gesture_teleop.daemon.perception.types import Frame
from gesture_teleop.daemon.sources.base import CorruptFrame, FrameSource, SourceConfigError
from gesture_teleop.daemon.sources.specs import IMAGE_SUFFIXES


def _resize_to(width: int | None, height: int | None) -> tuple[int, int] | None:
    if (width is None) != (height is None):
        raise SourceConfigError("give both width and height, or neither")
    if width is None or height is None:
        return None
    if width <= 0 or height <= 0:
        raise SourceConfigError(f"width and height must be > 0, got {width}x{height}")
    return int(width), int(height)


def _resized(image: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
    if size is None or (image.shape[1], image.shape[0]) == size:
        return image
    return cv2.resize(image, size, interpolation=cv2.INTER_AREA)


class VideoFileSource(FrameSource):
    is_finite = True

    def __init__(
        self,
        path: str | Path,
        *,
        width: int | None = None,
        height: int | None = None,
        fps: float | None = None,
    ) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise SourceConfigError(f"video file not found: {self.path}")
        self._size = _resize_to(width, height)
        self._cap: cv2.VideoCapture | None = cv2.VideoCapture(str(self.path))
        if not self._cap.isOpened():
            self._cap.release()
            raise SourceConfigError(f"{self.path}: not a video OpenCV can decode")
        native_fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = float(fps or native_fps or 30.0)
        self.frame_count = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self._index = 0

    def read(self) -> Frame | None:
        if self._cap is None:
            return None
        ok, image = self._cap.read()
        if not ok or image is None:
            return None
        index = self._index
        self._index += 1
        t = index / self.fps
        return Frame(_resized(image, self._size), t, time.time_ns() // 1000, index)

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


def list_images(spec: str | Path) -> list[Path]:
    """A folder (its image files, sorted), a glob pattern, or one image file."""
    text = str(spec)
    if any(ch in text for ch in "*?["):
        paths = [Path(p) for p in sorted(glob.glob(text, recursive=True))]
    elif Path(text).is_dir():
        paths = sorted(p for p in Path(text).iterdir())
    elif Path(text).is_file():
        paths = [Path(text)]
    else:
        raise SourceConfigError(f"no such image folder, file or pattern: {text}")
    images = [p for p in paths if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES]
    if not images:
        raise SourceConfigError(f"no images ({', '.join(sorted(IMAGE_SUFFIXES))}) in {text}")
    return images


class ImageFilesSource(FrameSource):
    """Images one by one. An unreadable file raises :class:`CorruptFrame` naming it; the
    next ``read()`` continues with the next file. ``last_path`` is the file just read."""

    is_finite = True

    def __init__(
        self,
        spec: str | Path | list[Path],
        *,
        width: int | None = None,
        height: int | None = None,
        fps: float | None = None,
    ) -> None:
        self.paths = [Path(p) for p in spec] if isinstance(spec, list) else list_images(spec)
        self._size = _resize_to(width, height)
        self.fps = float(fps or 30.0)
        self._index = 0
        self.last_path: Path | None = None

    def read(self) -> Frame | None:
        if self._index >= len(self.paths):
            return None
        index = self._index
        self._index += 1
        path = self.last_path = self.paths[index]
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise CorruptFrame(f"{path}: cannot decode image")
        return Frame(_resized(image, self._size), index / self.fps, time.time_ns() // 1000, index)

    def close(self) -> None:
        self._index = len(self.paths)

"""Frame sources: one interface over cameras, video files, image folders and landmark traces.

``open_source(spec, **options)`` picks the source from ``spec``:

=========================================  ==========================================
spec                                       source
=========================================  ==========================================
``camera:N``, ``N``, ``/dev/videoN``       :class:`CameraSource` (width, height, fps,
                                           fourcc, timeout_s, open_timeout_s)
``http://``, ``https://``, ``rtsp://``     :class:`NetworkCameraSource` (FFMPEG; fps,
                                           timeout_s, open_timeout_s)
``*.jsonl``                                :class:`TraceSource` (realtime, restamp, fps)
a folder, a glob (``*?[``), an image file  :class:`ImageFilesSource` (width, height, fps)
any other file                             :class:`VideoFileSource` (width, height, fps)
=========================================  ==========================================

Cameras (devices and URLs) are live (``is_finite`` False, ``is_camera_spec`` True): the
daemon reads them through its reconnecting LiveFeed. Image sources yield :class:`Frame`; a
trace yields :class:`TraceRecord` (an Observation); see :mod:`.base` for the errors and how
the loop tells the two apart. :class:`LoopingSource` replays any finite one forever
(``--loop-source``).
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gesture_teleop.daemon.sources.base import (
    CameraUnavailable,
    CorruptFrame,
    FrameSource,
    SourceConfigError,
    SourceError,
)
from gesture_teleop.daemon.sources.looping import LoopingSource
from gesture_teleop.daemon.sources.specs import (
    IMAGE_SUFFIXES,
    is_network_camera_spec,
    parse_camera_spec,
)
from gesture_teleop.daemon.sources.trace import (
    TraceFormatError,
    TraceRecord,
    TraceSource,
    TraceWriteError,
    TraceWriter,
)

if TYPE_CHECKING:
    from gesture_teleop.daemon.sources.camera import CameraSource
    from gesture_teleop.daemon.sources.files import ImageFilesSource, VideoFileSource
    from gesture_teleop.daemon.sources.network import NetworkCameraSource

# The sources that read images load OpenCV (and its FFmpeg) on first use only, so a trace
# replay or a configuration error never pays for it (PEP 562).
_IMAGE_SOURCES = {
    "CameraSource": "camera",
    "ImageFilesSource": "files",
    "VideoFileSource": "files",
    "NetworkCameraSource": "network",
}


def __getattr__(name: str) -> Any:
    module = _IMAGE_SOURCES.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)


__all__ = [
    "CameraSource",
    "CameraUnavailable",
    "CorruptFrame",
    "FrameSource",
    "ImageFilesSource",
    "LoopingSource",
    "NetworkCameraSource",
    "SourceConfigError",
    "SourceError",
    "TraceFormatError",
    "TraceRecord",
    "TraceSource",
    "TraceWriteError",
    "TraceWriter",
    "VideoFileSource",
    "is_camera_spec",
    "is_network_camera_spec",
    "open_source",
]


def is_camera_spec(spec: str) -> bool:
    """A live camera: a V4L2 device or a network camera URL."""
    text = str(spec)
    return parse_camera_spec(text) is not None or is_network_camera_spec(text)


def _drop_none(options: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in options.items() if v is not None}


def open_source(spec: str | Path, **options: Any) -> FrameSource:
    """Open the source named by ``spec``. Options a source does not take are an error,
    except that None values are ignored (so callers can pass config fields through)."""
    text = str(spec)
    options = _drop_none(options)
    device = parse_camera_spec(text)
    try:
        if device is not None:
            from gesture_teleop.daemon.sources.camera import CameraSource

            return CameraSource(device, **options)
        if is_network_camera_spec(text):
            from gesture_teleop.daemon.sources.network import NetworkCameraSource

            return NetworkCameraSource(text, **options)
        if text.endswith(".jsonl"):
            return TraceSource(text, **options)
        from gesture_teleop.daemon.sources.files import ImageFilesSource, VideoFileSource

        is_pattern = any(ch in text for ch in "*?[")
        path = Path(text)
        if is_pattern or path.is_dir() or path.suffix.lower() in IMAGE_SUFFIXES:
            return ImageFilesSource(text, **options)
        return VideoFileSource(text, **options)
    except TypeError as exc:
        raise SourceConfigError(f"source {text!r}: {exc}") from exc

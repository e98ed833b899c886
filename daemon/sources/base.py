"""The FrameSource interface and its typed errors.

A source yields one item per ``read()``:

- image sources (camera, video file, image folder/glob) yield
  :class:`~gesture_teleop.daemon.perception.types.Frame` (BGR image + capture time);
- a landmark trace yields :class:`~gesture_teleop.daemon.sources.trace.TraceRecord`, an
  :class:`~gesture_teleop.daemon.perception.types.Observation` with recorded hands/pose and
  no image.

``read()`` returns None at the end of a finite source. The loop tells the two kinds apart
with ``isinstance(item, Frame)`` (run the trackers) versus ``isinstance(item, Observation)``
(already tracked: skip to filtering/classification); ``source.kind`` says the same up
front ("frames" or "observations"), and ``fps`` is the nominal rate.

:class:`FrameSource` is the one type of every source (cameras, videos, image folders,
traces, the :class:`~.looping.LoopingSource` that replays one forever); the feeds
(daemon/feeds.py) read it and the loop sees what it yields as ``SourceItem``.

Errors: every failure is a :class:`SourceError`. ``retryable`` says whether reading again
(or reopening the source) may succeed: :class:`CameraUnavailable` (no device, unplugged,
no frame within the timeout) and :class:`CorruptFrame` (one bad frame or file; the next
read continues) are retryable; :class:`SourceConfigError` (bad spec, missing file,
malformed trace line at open) is not.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from typing import ClassVar, Literal, Self

from gesture_teleop.daemon.perception.types import SourceItem

SourceKind = Literal["frames", "observations"]


class SourceError(RuntimeError):
    retryable: ClassVar[bool] = True


class CameraUnavailable(SourceError):
    """The camera cannot be opened, has disappeared or delivers no frame in time."""


class CorruptFrame(SourceError):
    """One frame or file could not be decoded; the source itself is still usable."""


class SourceConfigError(SourceError, ValueError):
    """The source spec or its options are wrong; retrying will not help."""

    retryable: ClassVar[bool] = False


class FrameSource(ABC):
    kind: SourceKind = "frames"  # "observations": a trace, nothing to track
    is_finite: bool = True
    fps: float = 30.0  # nominal rate: device rate for a camera, file rate for a video

    @abstractmethod
    def read(self) -> SourceItem | None:
        """The next item, or None at the end of a finite source. Raises SourceError."""

    @abstractmethod
    def close(self) -> None:
        """Release the device or file. Idempotent."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __iter__(self) -> Iterator[SourceItem]:
        while (item := self.read()) is not None:
            yield item

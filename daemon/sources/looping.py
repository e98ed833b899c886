"""``--loop-source``: a finite source replayed forever."""

from __future__ import annotations

from collections.abc import Callable

from gesture_teleop.daemon.perception.types import SourceItem
from gesture_teleop.daemon.sources.base import FrameSource, SourceKind


class LoopingSource(FrameSource):
    """Replays a finite source forever: reopens it at the end and keeps ``t`` increasing."""

    is_finite = True

    def __init__(self, open_source: Callable[[], FrameSource]) -> None:
        self._open = open_source
        self._source = open_source()
        self.fps: float = self._source.fps
        self.kind: SourceKind = self._source.kind
        self._offset = 0.0
        self._last_t = 0.0
        self._index = 0
        self.rounds = 1

    def read(self) -> SourceItem | None:
        frame = self._source.read()
        if frame is None:
            self._source.close()
            self._source = self._open()
            self.rounds += 1
            self._offset = self._last_t + 1.0 / (self.fps or 30.0)
            frame = self._source.read()
            if frame is None:
                return None
            self._offset -= frame.t
        frame.t += self._offset
        self._last_t = frame.t
        frame.index = self._index
        self._index += 1
        return frame

    def close(self) -> None:
        self._source.close()

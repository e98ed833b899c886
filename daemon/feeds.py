"""Frame feeds: how the main loop gets the *newest* frame from a source, never a queue.

* ``LiveFeed``: a camera. A grabber thread reads continuously and keeps only the newest
  frame (older ones are counted as dropped). Faults never escape: the feed closes the
  source, reports ``camera_ok=False`` and reopens it with exponential backoff capped at
  ``reconnect_max_s`` (2 s).
* ``PacedFeed``: a finite source (video, folder, trace) replayed at its own frame rate,
  in the main thread. Frames whose time has passed while the loop was busy are skipped
  (counted as dropped), exactly like a camera under overload.
* ``FastFeed``: a finite source, every frame, as fast as the loop runs.

Replayed frames are re-stamped with the wall time at which they are released, so
frame->wire latency means the same thing for files as for a camera.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

from gesture_teleop.daemon.perception.types import SourceItem

if TYPE_CHECKING:  # the sources package imports OpenCV, only the opener needs it
    from gesture_teleop.daemon.sources.base import FrameSource, SourceKind

log = logging.getLogger(__name__)


class Feed(Protocol):
    kind: SourceKind  # what the source yields: "frames" to track or "observations"
    fps: float  # the source's nominal rate (0.0: not known before the first frame)
    exhausted: bool  # a finite source has ended
    camera_ok: bool
    dropped: int
    errors: int
    last_error: str

    def wait(self, deadline: float) -> SourceItem | None:
        """The newest unseen frame, waiting until ``deadline`` (monotonic s) at most."""
        ...

    def close(self) -> None: ...


def wall_us() -> int:
    return time.time_ns() // 1000


class FastFeed:
    """Every frame of a finite source, no pacing."""

    def __init__(self, source: FrameSource, retryable: tuple[type[BaseException], ...]) -> None:
        self._source = source
        self._retryable = retryable
        self.kind: SourceKind = source.kind
        self.fps: float = source.fps
        self.exhausted = False
        self.camera_ok = True
        self.dropped = 0
        self.errors = 0
        self.last_error = ""

    def _read(self) -> SourceItem | None:
        while True:
            try:
                frame = self._source.read()
            except self._retryable as exc:  # a corrupt file in a folder: skip it
                self.errors += 1
                self.last_error = str(exc)
                log.warning("skipping a bad frame: %s", exc)
                continue
            if frame is None:
                self.exhausted = True
            return frame

    def wait(self, deadline: float) -> SourceItem | None:
        if self.exhausted:
            return None
        frame = self._read()
        if frame is not None:
            frame.stamp_us = wall_us()
        return frame

    def close(self) -> None:
        self._source.close()


class PacedFeed(FastFeed):
    """A finite source at its own frame rate (frame ``t`` differences), dropping late frames.

    A frame is handed over at its due time without decoding the one after it first (as a
    camera's grabber thread would): the next frame is read when the loop asks for it.
    Only when the frame in hand is probably stale (one frame interval past due: the loop
    was busy) is its successor read to check, and the older one dropped if the newer one
    is due too."""

    def __init__(
        self,
        source: FrameSource,
        retryable: tuple[type[BaseException], ...],
        clock: Callable[[], float] = time.monotonic,
        speed: float = 1.0,
    ) -> None:
        super().__init__(source, retryable)
        self._clock = clock
        self._speed = speed
        self._next: SourceItem | None = None
        self._ahead: SourceItem | None = None  # read while checking whether _next is stale
        self._origin: tuple[float, float] | None = None  # (wall, source t) of the first frame
        self._interval: float | None = None  # wall s between the last two frames read
        self._last_t: float | None = None

    def _due(self, frame: SourceItem) -> float:
        if self._origin is None:
            self._origin = (self._clock(), frame.t)
        wall0, t0 = self._origin
        return wall0 + (frame.t - t0) / self._speed

    def _take(self) -> SourceItem | None:
        frame = self._read()
        if frame is not None:
            if self._last_t is not None:
                self._interval = max(0.0, frame.t - self._last_t) / self._speed
            self._last_t = frame.t
        return frame

    def _probably_stale(self, frame: SourceItem) -> bool:
        return self._interval is not None and self._due(frame) + self._interval <= self._clock()

    def wait(self, deadline: float) -> SourceItem | None:
        if self._next is None:
            self._next, self._ahead = self._ahead, None
        if self._next is None and not self.exhausted:
            self._next = self._take()
        # Skip frames whose successor is due too: the loop was busy, they are stale.
        while self._next is not None and self._ahead is None and self._probably_stale(self._next):
            following = self._take()
            if following is None:
                break
            if self._due(following) <= self._clock():
                self.dropped += 1
                self._next = following
            else:
                self._ahead = following
        if self._next is None:
            return None
        due = self._due(self._next)
        now = self._clock()
        if due > deadline:
            if deadline > now:
                time.sleep(deadline - now)
            return None
        if due > now:
            time.sleep(due - now)
        frame, self._next = self._next, None
        frame.stamp_us = wall_us() - int(max(0.0, self._clock() - due) * 1e6)
        return frame


class GrabbedPacedFeed(PacedFeed):
    """A finite source at its own frame rate, decoded by a grabber thread as a camera's
    frames are: the frame after the one handed over is decoded at once, in parallel with
    the loop's tracking, and put out at its due time into a newest-only slot (a frame not
    taken before the next one is due is dropped). The daemon's paced file sources use it,
    so a 1280x720 H.264 decode (2-5 ms) is not added to every frame's time; `PacedFeed`
    (everything on the caller's thread) remains for tests with a fake clock."""

    def __init__(self, source: FrameSource, retryable, speed: float = 1.0) -> None:
        super().__init__(source, retryable, speed=speed)
        self._cond = threading.Condition()
        self._slot: SourceItem | None = None
        self._ended = False
        self._closing = threading.Event()
        # started by the first wait(): the source's clock starts when the loop does
        self._thread = threading.Thread(target=self._grab, name="paced-grabber", daemon=True)

    def _read(self) -> SourceItem | None:
        """As FastFeed's, but the end is reported by ``wait`` once the last frame is out."""
        while True:
            try:
                return self._source.read()
            except self._retryable as exc:  # a corrupt file in a folder: skip it
                self.errors += 1
                self.last_error = str(exc)
                log.warning("skipping a bad frame: %s", exc)

    def _grab(self) -> None:
        while not self._closing.is_set():
            frame = self._take()  # decode now, while the loop tracks the previous frame
            if frame is None:
                with self._cond:
                    self._ended = True
                    self._cond.notify_all()
                return
            due = self._due(frame)
            if self._closing.wait(max(0.0, due - self._clock())):
                return
            frame.stamp_us = wall_us() - int(max(0.0, self._clock() - due) * 1e6)
            with self._cond:
                if self._slot is not None:
                    self.dropped += 1  # the loop was busy: only the newest frame counts
                self._slot = frame
                self._cond.notify_all()

    def wait(self, deadline: float) -> SourceItem | None:
        if not self._thread.ident and not self._closing.is_set():
            # the first frame as PacedFeed gives it: read now, due now (the source's clock
            # starts here); the grabber takes over from the second
            first = self._take()
            self._thread.start()
            if first is None:
                return None
            self._due(first)
            first.stamp_us = wall_us()
            return first
        with self._cond:
            while self._slot is None:
                if self._ended:
                    self.exhausted = True
                    return None
                remaining = deadline - self._clock()
                if remaining <= 0:
                    return None
                self._cond.wait(remaining)
            frame, self._slot = self._slot, None
            return frame

    def close(self) -> None:
        self._closing.set()
        if self._thread.ident:
            self._thread.join(timeout=2.0)
        super().close()


class LiveFeed:
    """A camera read by a grabber thread that keeps only the newest frame."""

    def __init__(
        self,
        open_source: Callable[[], FrameSource],
        reconnect_max_s: float = 2.0,
    ) -> None:
        self._open = open_source
        self._reconnect_max_s = reconnect_max_s
        self._cond = threading.Condition()
        self._newest: SourceItem | None = None
        self._closing = threading.Event()
        self.kind: SourceKind = "frames"
        self.fps = 0.0
        self.exhausted = False
        self.camera_ok = False
        self.dropped = 0
        self.errors = 0
        self.reconnects = 0
        self.last_error = ""
        self.backoff_history: list[float] = []  # the waits between reconnect attempts (s)
        self._thread = threading.Thread(target=self._run, name="frame-grabber", daemon=True)

    def start(self) -> LiveFeed:
        self._thread.start()
        return self

    def wait(self, deadline: float) -> SourceItem | None:
        with self._cond:
            while self._newest is None:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self._cond.wait(remaining)
            frame, self._newest = self._newest, None
            return frame

    def close(self) -> None:
        self._closing.set()
        self._thread.join(timeout=0.3)  # a camera read may block ~1 s; the thread is a daemon

    def _fault(self, message: str) -> None:
        self.errors += 1
        if self.camera_ok or message != self.last_error:
            log.warning("camera fault: %s", message)
        self.camera_ok = False
        self.last_error = message

    def _run(self) -> None:
        from gesture_teleop.daemon.sources import CorruptFrame

        source: FrameSource | None = None
        backoff = 0.1
        while not self._closing.is_set():
            if source is None:
                try:
                    source = self._open()
                except Exception as exc:  # no device, busy, bad driver: keep running, retry
                    self._fault(f"cannot open camera: {exc}")
                    self.backoff_history.append(backoff)
                    self._closing.wait(backoff)
                    backoff = min(backoff * 2, self._reconnect_max_s)
                    continue
                self.reconnects += 1
            try:
                frame = source.read()
            except CorruptFrame as exc:  # one bad frame: the source escalates if it persists
                self.errors += 1
                self.last_error = str(exc)
                continue
            except Exception as exc:  # unplugged or frozen: close and reopen
                self._fault(f"{type(exc).__name__}: {exc}")
                self._close_source(source)
                source = None
                continue
            if frame is None:  # the device ended the stream: treat as unplugged
                self._fault("camera stream ended")
                self._close_source(source)
                source = None
                continue
            backoff = 0.1
            with self._cond:
                if self._newest is not None:
                    self.dropped += 1
                self._newest = frame
                if not self.camera_ok:
                    log.info("camera ok")
                self.camera_ok = True
                self._cond.notify()
        if source is not None:
            self._close_source(source)

    @staticmethod
    def _close_source(source: FrameSource) -> None:
        try:
            source.close()
        except Exception:
            log.debug("closing the camera failed", exc_info=True)

"""A V4L2 camera by index (``camera:0``, ``0``) or path (``/dev/video2``), and the
grabber-thread capture it shares with the network camera (:class:`GrabbedCapture`).

Width, height and fps are requested and read back (``actual_width``, ``actual_height``,
``fps`` hold what the device granted). A grabber thread reads continuously and keeps only
the newest frame, so ``read()`` returns the freshest image and never blocks longer than
``timeout_s``: no frame in time raises :class:`CameraUnavailable` (retryable: close and
reopen). Frames of the wrong shape or empty ones raise :class:`CorruptFrame`; more than
``max_bad_frames`` in a row become CameraUnavailable.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import cv2
import numpy as np
from gesture_teleop.daemon.perception.types import Frame
from gesture_teleop.daemon.sources.base import (
    CameraUnavailable,
    CorruptFrame,
    FrameSource,
    SourceConfigError,
)


class GrabbedCapture(FrameSource):
    """A live ``cv2.VideoCapture`` read by a grabber thread that keeps only the newest frame.

    Subclasses open the capture (``_open_capture`` bounds the open by a thread and a
    timeout) and call ``_start_grabbing``. ``name`` labels the errors. When
    ``grab_failure_is_loss`` is set, one failed grab ends the source (a network stream that
    ended or timed out never recovers in place): ``read()`` raises CameraUnavailable.
    """

    is_finite = False
    grab_failure_is_loss: bool = False
    name: str = "camera"
    timeout_s: float = 1.0
    max_bad_frames: int = 10

    @staticmethod
    def _open_capture(
        name: str, timeout_s: float, *args: object, hint: str = "could not be opened"
    ) -> cv2.VideoCapture:
        """``cv2.VideoCapture(*args)`` in a thread, given up on after ``timeout_s``."""
        result: list[cv2.VideoCapture] = []

        def open_it() -> None:
            result.append(cv2.VideoCapture(*args))

        opener = threading.Thread(target=open_it, name="camera-open", daemon=True)
        opener.start()
        opener.join(timeout_s)
        if not result:
            raise CameraUnavailable(f"camera {name}: open did not finish in {timeout_s} s")
        cap = result[0]
        if not cap.isOpened():
            cap.release()
            raise CameraUnavailable(f"camera {name} {hint}")
        return cap

    def _start_grabbing(self, cap: cv2.VideoCapture) -> None:
        self._cap = cap
        self._lock = threading.Condition()
        self._latest: tuple[np.ndarray | None, float, int] | None = None
        self._seq = 0
        self._taken = 0
        self._bad = 0
        self._index = 0
        self._lost = ""
        self._running = True
        self._thread = threading.Thread(target=self._grab_loop, name="camera-grab", daemon=True)
        self._thread.start()

    def _grab_loop(self) -> None:
        while self._running:
            ok, image = self._cap.read()
            t = time.monotonic()
            stamp_us = time.time_ns() // 1000
            with self._lock:
                if not ok and self.grab_failure_is_loss:
                    self._lost = "the stream ended or stalled"
                    self._running = False
                    self._lock.notify_all()
                    return
                self._latest = (image if ok else None, t, stamp_us)
                self._seq += 1
                self._lock.notify_all()
            if not ok:
                time.sleep(0.01)

    def read(self) -> Frame:
        deadline = time.monotonic() + self.timeout_s
        with self._lock:
            while self._seq == self._taken:
                remaining = deadline - time.monotonic()
                if self._lost:
                    raise CameraUnavailable(f"camera {self.name}: {self._lost}")
                if remaining <= 0 or not self._running:
                    raise CameraUnavailable(
                        f"camera {self.name}: no frame within {self.timeout_s} s"
                    )
                self._lock.wait(remaining)
            self._taken = self._seq
            image, t, stamp_us = self._latest  # type: ignore[misc]
        if image is None or image.ndim != 3 or image.shape[2] != 3 or image.size == 0:
            self._bad += 1
            if self._bad > self.max_bad_frames:
                raise CameraUnavailable(f"camera {self.name}: {self._bad} bad frames in a row")
            raise CorruptFrame(f"camera {self.name}: unreadable frame")
        self._bad = 0
        self._index += 1
        return Frame(image=image, t=t, stamp_us=stamp_us, index=self._index - 1)

    def close(self) -> None:
        self._running = False
        thread = getattr(self, "_thread", None)
        if thread is not None:
            thread.join(timeout=self.timeout_s + 0.5)
        cap = getattr(self, "_cap", None)
        if cap is not None and not (thread is not None and thread.is_alive()):
            cap.release()
            self._cap = None


class CameraSource(GrabbedCapture):
    """A V4L2 device by index or path (see the module docstring)."""

    def __init__(
        self,
        device: int | str,
        *,
        width: int | None = 640,
        height: int | None = 480,
        fps: float | None = 30.0,
        fourcc: str | None = None,
        open_timeout_s: float = 5.0,
        timeout_s: float = 1.0,
        max_bad_frames: int = 10,
    ) -> None:
        if fourcc is not None and len(fourcc) != 4:
            raise SourceConfigError(f"fourcc must have 4 characters, got {fourcc!r}")
        for name, value in (("width", width), ("height", height), ("fps", fps)):
            if value is not None and value <= 0:
                raise SourceConfigError(f"camera {name} must be > 0, got {value}")
        self.device = device
        self.name = str(device)
        self.timeout_s = timeout_s
        self.max_bad_frames = max_bad_frames
        if isinstance(device, str) and not Path(device).exists():
            raise CameraUnavailable(f"camera {device} does not exist")
        if isinstance(device, int) and not Path(f"/dev/video{device}").exists():
            raise CameraUnavailable(f"camera {device}: /dev/video{device} does not exist")
        cap = self._open(device, open_timeout_s)
        if fourcc:
            cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter.fourcc(*fourcc))
        if width:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        if height:
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        if fps:
            cap.set(cv2.CAP_PROP_FPS, fps)
        self.actual_width = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.actual_height = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        self.fps = float(cap.get(cv2.CAP_PROP_FPS) or fps or 30.0)
        self._start_grabbing(cap)

    @classmethod
    def _open(cls, device: int | str, timeout_s: float) -> cv2.VideoCapture:
        return cls._open_capture(str(device), timeout_s, device, cv2.CAP_V4L2)

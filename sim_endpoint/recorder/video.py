"""One camera's episode as an MP4, encoded by FFmpeg through PyAV (the `record` extra).

LeRobot's settings (lerobot/datasets/video_utils.py, its `h264` choice): yuv420p and a
keyframe every 2 frames, so a reader seeks to any frame cheaply; CRF 23 (x264's default)
rather than LeRobot's 30, which smears the small 160x120 pictures (mean error 7 levels).
AV1 (libsvtav1, LeRobot's default) is available too, but SVT-AV1 gives its threads
SCHED_FIFO priority 99 when it may (as root): an encoder that preempts the physics loop
and the daemon. Every writer therefore puts its process's threads back to normal
scheduling once its encoder has started them (`demote_realtime_threads`).
Frames carry their frame number as the presentation time (time base 1/fps), so a frame
the recorder had to drop leaves a gap in time instead of shifting every later frame.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

CODECS = ("h264", "libsvtav1", "hevc")
FEATURE_CODEC = {"h264": "h264", "libsvtav1": "av1", "hevc": "hevc"}  # meta/info.json names


def demote_realtime_threads() -> int:
    """Every thread of this process that an encoder raised to a real-time policy goes back
    to SCHED_OTHER; returns how many were changed."""
    changed = 0
    for task in Path("/proc/self/task").iterdir():
        tid = int(task.name)
        try:
            if os.sched_getscheduler(tid) in (os.SCHED_FIFO, os.SCHED_RR):
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
                changed += 1
        except OSError:  # the thread has ended, or we may not change it
            continue
    return changed


@dataclass(frozen=True, slots=True)
class VideoSettings:
    codec: str = "h264"
    crf: int = 23
    gop: int = 2
    pix_fmt: str = "yuv420p"
    threads: int = 1  # the encoder shares the machine with the physics loop

    def __post_init__(self) -> None:
        if self.codec not in CODECS:
            raise ValueError(f"video codec must be one of {CODECS}, got {self.codec!r}")
        if not 0 <= self.crf <= 63:
            raise ValueError(f"video crf must be in 0..63, got {self.crf}")
        if not 1 <= self.gop <= 300:
            raise ValueError(f"video gop must be in 1..300, got {self.gop}")

    def options(self) -> dict[str, str]:
        options = {"g": str(self.gop), "crf": str(self.crf)}
        if self.codec == "libsvtav1":
            options["preset"] = "12"
            options["svtav1-params"] = f"lp={self.threads}"
        return options


class VideoWriter:
    def __init__(self, path: Path, width: int, height: int, fps: int, settings: VideoSettings):
        import av  # the `record` extra

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.frames = 0
        self._container = av.open(str(self.path), "w")
        stream = self._container.add_stream(settings.codec, rate=fps, options=settings.options())
        if not isinstance(stream, av.VideoStream):
            raise ValueError(f"{settings.codec} is not a video codec")
        stream.width, stream.height, stream.pix_fmt = width, height, settings.pix_fmt
        stream.time_base = Fraction(1, fps)
        stream.codec_context.time_base = Fraction(1, fps)
        if settings.codec != "libsvtav1":
            stream.codec_context.thread_count = settings.threads
        self._stream = stream
        self._av = av
        self.demoted = 0

    def add(self, rgb: np.ndarray, pts: int) -> None:
        """One (H, W, 3) uint8 frame at presentation time pts / fps."""
        frame = self._av.VideoFrame.from_ndarray(rgb, format="rgb24")
        frame.pts = pts
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        if self.frames == 0:  # the encoder's threads exist now
            self.demoted = demote_realtime_threads()
        self.frames += 1

    def close(self) -> None:
        try:
            for packet in self._stream.encode():
                self._container.mux(packet)
        finally:
            self._container.close()

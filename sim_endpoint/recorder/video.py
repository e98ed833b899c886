"""One camera's episode as an MP4, encoded by FFmpeg through PyAV (the `record` extra).

LeRobot's own settings (lerobot/datasets/video_utils.py): AV1 (libsvtav1, preset 12),
yuv420p, CRF 30 and a keyframe every 2 frames, so a reader seeks to any frame cheaply.
Frames carry their frame number as the presentation time (time base 1/fps), so a frame
the recorder had to drop leaves a gap in time instead of shifting every later frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

CODECS = ("libsvtav1", "h264", "hevc")


@dataclass(frozen=True, slots=True)
class VideoSettings:
    codec: str = "libsvtav1"
    crf: int = 30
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
        stream.width, stream.height, stream.pix_fmt = width, height, settings.pix_fmt
        stream.time_base = Fraction(1, fps)
        stream.codec_context.time_base = Fraction(1, fps)
        if settings.codec != "libsvtav1":
            stream.codec_context.thread_count = settings.threads
        self._stream = stream
        self._av = av

    def add(self, rgb: np.ndarray, pts: int) -> None:
        """One (H, W, 3) uint8 frame at presentation time pts / fps."""
        frame = self._av.VideoFrame.from_ndarray(rgb, format="rgb24")
        frame.pts = pts
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        try:
            for packet in self._stream.encode():
                self._container.mux(packet)
        finally:
            self._container.close()

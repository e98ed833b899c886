"""The recorder's settings (validated; `gesture-sim` builds them from its flags)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from gesture_teleop.sim_endpoint.recorder.episodes import EpisodeRules
from gesture_teleop.sim_endpoint.recorder.video import VideoSettings

# TinyRenderer cost grows with the pixel count: 160x120 keeps two cameras at 30 Hz inside
# one core (docs/BENCHMARKS.md, "Recording").
DEFAULT_IMAGE_SIZE = (160, 120)


@dataclass(frozen=True)
class RecordConfig:
    dataset_dir: Path | None = None  # LeRobot v3 dataset (None: no dataset)
    task: str = ""
    mcap_path: Path | None = None  # MCAP session log (None: none)
    fps: int = 30
    image_size: tuple[int, int] = DEFAULT_IMAGE_SIZE
    keep_failed: bool = True
    episodes: EpisodeRules = field(default_factory=EpisodeRules)
    video: VideoSettings = field(default_factory=VideoSettings)
    jpeg_quality: int = 80  # MCAP camera frames
    # Frames in flight to the worker before drops. A frame is ~2 kB (poses, not pictures),
    # so 30 s of backlog costs little and lets a worker starved for a while catch up.
    queue_seconds: float = 30.0
    start_timeout_s: float = 60.0  # the worker's start-up (imports, its world, its files)

    def __post_init__(self) -> None:
        if self.dataset_dir is None and self.mcap_path is None:
            raise ValueError("nothing to record: give a dataset directory or an MCAP file")
        if self.dataset_dir is not None and not self.task.strip():
            raise ValueError('--record-dataset needs --task "what the operator does"')
        if not 1 <= self.fps <= 120:
            raise ValueError(f"record fps must be in 1..120, got {self.fps}")
        width, height = self.image_size
        if not (64 <= width <= 1280 and 64 <= height <= 960) or width % 2 or height % 2:
            raise ValueError(f"image size must be even, 64x64..1280x960, got {width}x{height}")
        if not 10 <= self.jpeg_quality <= 100:
            raise ValueError(f"jpeg quality must be in 10..100, got {self.jpeg_quality}")
        if not 0.1 <= self.queue_seconds <= 600:
            raise ValueError(f"queue_seconds must be in 0.1..600, got {self.queue_seconds}")

    @property
    def queue_frames(self) -> int:
        return max(1, round(self.queue_seconds * self.fps))

    def check_against(self, physics_hz: int) -> None:
        """Frames fall on physics ticks: fps must divide the physics rate."""
        if physics_hz % self.fps:
            raise ValueError(f"record fps {self.fps} must divide the physics rate {physics_hz} Hz")

    def check_paths(self) -> None:
        if self.dataset_dir is not None:
            path = Path(self.dataset_dir)
            if path.exists() and (not path.is_dir() or any(path.iterdir())):
                raise ValueError(f"dataset directory {path} exists and is not empty")
        if self.mcap_path is not None:
            path = Path(self.mcap_path)
            if path.is_dir():
                raise ValueError(f"MCAP path {path} is a directory")


def parse_size(text: str) -> tuple[int, int]:
    """``160x120`` -> (160, 120)."""
    width, sep, height = text.lower().partition("x")
    if not sep or not width.isdigit() or not height.isdigit():
        raise ValueError(f"expected WIDTHxHEIGHT, got {text!r}")
    return int(width), int(height)

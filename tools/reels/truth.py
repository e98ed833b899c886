"""The ground-truth sidecar of a reel: what every frame shows, in normalized coordinates.

JSON, written next to the video (``reel.avi`` -> ``reel.truth.json``)::

    {"format": "gesture-teleop-reel-truth/1", "reel": ..., "fps": 30, "size": [640, 480],
     "n_frames": N, "camera_mirrored": false, "daemon_mirror": false,
     "tracks": [{"name", "operator_hand", "mediapipe_label", "gesture", "source", ...}],
     "segments": [{"track", "kind": "hold"|"move", "start", "end", "first_frame",
                   "last_frame"}],
     "frames": [{"index", "t", "hands": [{"track", "operator_hand", "mediapipe_label",
                 "gesture", "moving", "wrist": [x, y], "index_tip": [x, y],
                 "landmarks": [[x, y, z] * 21]}]}]}
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.types import Gesture, Handedness

TRUTH_FORMAT = "gesture-teleop-reel-truth/1"
WRIST, INDEX_TIP = 0, 8


def truth_path_for(video: Path) -> Path:
    """Where the sidecar of ``video`` lives by default."""
    return video.with_name(video.stem + ".truth.json")


@dataclass(frozen=True, slots=True)
class HandTruth:
    track: str
    operator_hand: Handedness
    mediapipe_label: Handedness  # what raw MediaPipe should call it on this frame
    gesture: Gesture
    moving: bool
    landmarks: np.ndarray  # (21, 3) normalized frame coordinates

    @property
    def wrist(self) -> np.ndarray:
        return self.landmarks[WRIST, :2]

    @property
    def index_tip(self) -> np.ndarray:
        return self.landmarks[INDEX_TIP, :2]

    def to_json(self) -> dict:
        return {
            "track": self.track,
            "operator_hand": self.operator_hand,
            "mediapipe_label": self.mediapipe_label,
            "gesture": str(self.gesture),
            "moving": self.moving,
            "wrist": _round(self.wrist),
            "index_tip": _round(self.index_tip),
            "landmarks": [_round(point) for point in self.landmarks],
        }


@dataclass(frozen=True, slots=True)
class FrameTruth:
    index: int
    t: float
    hands: tuple[HandTruth, ...]

    def hand(self, operator_hand: Handedness) -> HandTruth | None:
        for hand in self.hands:
            if hand.operator_hand == operator_hand:
                return hand
        return None


@dataclass(frozen=True, slots=True)
class Segment:
    track: str
    kind: str  # "hold" or "move"
    start: float
    end: float
    first_frame: int
    last_frame: int


@dataclass(frozen=True, slots=True)
class ReelTruth:
    reel: str
    fps: int
    size: tuple[int, int]
    camera_mirrored: bool
    daemon_mirror: bool
    tracks: tuple[dict, ...]
    segments: tuple[Segment, ...]
    frames: tuple[FrameTruth, ...]
    header: dict

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    def hold_frames(self, track: str | None = None, *, settle: float = 0.0) -> list[int]:
        """Frame indices inside "hold" segments (of one track, or of any), leaving out the
        first ``settle`` seconds of each hold (the tracker catching up after a move)."""
        skip = round(settle * self.fps)
        return [
            index
            for segment in self.segments
            if segment.kind == "hold" and track in (None, segment.track)
            for index in range(segment.first_frame + skip, segment.last_frame + 1)
        ]

    def to_json(self) -> dict:
        return {
            **self.header,
            "format": TRUTH_FORMAT,
            "reel": self.reel,
            "fps": self.fps,
            "size": list(self.size),
            "n_frames": self.n_frames,
            "camera_mirrored": self.camera_mirrored,
            "daemon_mirror": self.daemon_mirror,
            "tracks": list(self.tracks),
            "segments": [
                {
                    "track": s.track,
                    "kind": s.kind,
                    "start": s.start,
                    "end": s.end,
                    "first_frame": s.first_frame,
                    "last_frame": s.last_frame,
                }
                for s in self.segments
            ],
            "frames": [
                {
                    "index": f.index,
                    "t": round(f.t, 6),
                    "hands": [h.to_json() for h in f.hands],
                }
                for f in self.frames
            ],
        }


def write_truth(truth: ReelTruth, path: Path) -> None:
    path.write_text(json.dumps(truth.to_json(), separators=(",", ":")) + "\n")


def read_truth(path: Path) -> ReelTruth:
    data = json.loads(Path(path).read_text())
    if data.get("format") != TRUTH_FORMAT:
        raise ValueError(f"{path}: not a reel truth file ({TRUTH_FORMAT})")
    known = {
        "format",
        "reel",
        "fps",
        "size",
        "n_frames",
        "camera_mirrored",
        "daemon_mirror",
        "tracks",
        "segments",
        "frames",
    }
    frames = tuple(
        FrameTruth(
            index=f["index"],
            t=f["t"],
            hands=tuple(
                HandTruth(
                    track=h["track"],
                    operator_hand=h["operator_hand"],
                    mediapipe_label=h["mediapipe_label"],
                    gesture=Gesture(h["gesture"]),
                    moving=h["moving"],
                    landmarks=np.asarray(h["landmarks"], dtype=np.float64),
                )
                for h in f["hands"]
            ),
        )
        for f in data["frames"]
    )
    return ReelTruth(
        reel=data["reel"],
        fps=data["fps"],
        size=tuple(data["size"]),
        camera_mirrored=data["camera_mirrored"],
        daemon_mirror=data["daemon_mirror"],
        tracks=tuple(data["tracks"]),
        segments=tuple(Segment(**s) for s in data["segments"]),
        frames=frames,
        header={k: v for k, v in data.items() if k not in known},
    )


def _round(values) -> list[float]:
    return [round(float(v), 5) for v in values]

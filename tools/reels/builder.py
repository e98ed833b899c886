"""Build a reel: render every frame of a script, write the video and its ground truth."""

from __future__ import annotations

import hashlib
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from gesture_teleop.daemon.perception.types import Handedness
from gesture_teleop.tools.reels.compose import (
    paste,
    placement,
    render_background,
    transform_landmarks,
)
from gesture_teleop.tools.reels.cutout import HandCutout, cut_out_hand
from gesture_teleop.tools.reels.script import ReelScript, Track, load_script
from gesture_teleop.tools.reels.sources import (
    SOURCES_FILE,
    default_data_dir,
    load_source_image,
    source_hand,
)
from gesture_teleop.tools.reels.truth import (
    FrameTruth,
    HandTruth,
    ReelTruth,
    Segment,
    truth_path_for,
    write_truth,
)

# Both through OpenCV's FFmpeg backend: byte-identical output for identical frames, and
# its MJPEG encoder takes half the CPU of OpenCV's built-in one.
CODECS = {".avi": "MJPG", ".mp4": "mp4v"}
CACHE_ENV = "GESTURE_TELEOP_REEL_CACHE"
_PACKAGE_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True, slots=True)
class BuildResult:
    video: Path
    truth: Path
    n_frames: int
    seconds: float  # wall time of the build


def build_reel(
    script: ReelScript,
    out: Path,
    *,
    truth_out: Path | None = None,
    data_dir: Path | None = None,
) -> BuildResult:
    """Render ``script`` into ``out`` (.avi = MJPG, .mp4 = mp4v) and its truth sidecar."""
    started = time.perf_counter()
    out = Path(out)
    if out.suffix not in CODECS:
        raise ValueError(f"output must end in one of {sorted(CODECS)}, not {out.name!r}")
    truth_out = Path(truth_out) if truth_out else truth_path_for(out)
    data_dir = Path(data_dir) if data_dir else default_data_dir()
    cutouts = _cut_outs(script, data_dir)
    background = render_background(script.background, script.size, data_dir)
    frames: list[FrameTruth] = []
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".reel-") as scratch:
        partial = Path(scratch) / out.name
        writer = cv2.VideoWriter(
            str(partial),
            cv2.CAP_FFMPEG,
            cv2.VideoWriter.fourcc(*CODECS[out.suffix]),
            float(script.fps),
            script.size,
        )
        if not writer.isOpened():
            raise RuntimeError(f"OpenCV cannot write {CODECS[out.suffix]} video to {partial}")
        try:
            for index in range(script.n_frames):
                image, hands = render_frame(script, index, background, cutouts)
                writer.write(image)
                frames.append(FrameTruth(index, script.frame_time(index), hands))
        finally:
            writer.release()
        truth = ReelTruth(
            reel=script.name,
            fps=script.fps,
            size=script.size,
            camera_mirrored=script.camera_mirrored,
            daemon_mirror=script.camera_mirrored,
            tracks=tuple(_track_info(script, track) for track in script.tracks),
            segments=tuple(_segments(script)),
            frames=tuple(frames),
            header={
                "description": script.description,
                "handedness_convention": (
                    "operator_hand is the operator's real hand. mediapipe_label is the raw "
                    "MediaPipe Tasks handedness expected on this frame: on unmirrored frames "
                    "MediaPipe names the operator's hand correctly (measured on the source "
                    "photos), on mirrored frames it names the other hand. Run the daemon with "
                    "--mirror set to daemon_mirror."
                ),
                "video": out.name,
                "codec": CODECS[out.suffix],
                "script_sha256": _sha256(script.path) if script.path else None,
            },
        )
        # Truth first, then the video, each renamed into place complete: a reader that sees
        # the video (ensure_reel checks for both) never sees a half-written sidecar.
        partial_truth = Path(scratch) / truth_out.name
        write_truth(truth, partial_truth)
        os.replace(partial_truth, truth_out)
        os.replace(partial, out)
    return BuildResult(out, truth_out, script.n_frames, time.perf_counter() - started)


def render_frame(
    script: ReelScript,
    index: int,
    background: np.ndarray,
    cutouts: dict[str, HandCutout],
) -> tuple[np.ndarray, tuple[HandTruth, ...]]:
    """One frame of the reel (BGR) and the ground truth of the hands on it."""
    t = script.frame_time(index)
    image = background.copy()
    width = script.size[0]
    hands: list[HandTruth] = []
    for track in script.tracks:
        if not track.visible(t):
            continue
        cutout = cutouts[track.name]
        matrix, scale = placement(cutout, track.anchor, track.pose_at(t), track.flip, script.size)
        paste(image, cutout, matrix)
        landmarks = transform_landmarks(cutout, matrix, scale, script.size)
        hands.append(
            HandTruth(
                track=track.name,
                operator_hand=track.operator_hand,
                mediapipe_label=_expected_label(track, script.camera_mirrored),
                gesture=track.gesture,
                moving=track.moving(t),
                landmarks=landmarks,
            )
        )
    if script.camera_mirrored:
        image = np.ascontiguousarray(image[:, ::-1])
        for hand in hands:
            # Pixel centre c maps to width - 1 - c; in normalized units x -> 1 - x - 1/width.
            hand.landmarks[:, 0] = 1.0 - hand.landmarks[:, 0] - 1.0 / width
    return image, tuple(hands)


def build_named(
    name_or_path: str | Path, out: Path, *, data_dir: Path | None = None
) -> BuildResult:
    return build_reel(load_script(name_or_path), out, data_dir=data_dir)


def default_cache_dir() -> Path:
    """``$GESTURE_TELEOP_REEL_CACHE``, else ``$XDG_CACHE_HOME/gesture-teleop/reels``."""
    override = os.environ.get(CACHE_ENV)
    if override:
        return Path(override).expanduser()
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache).expanduser() / "gesture-teleop" / "reels"


def ensure_reel(
    name_or_path: str | Path,
    *,
    cache_dir: Path | None = None,
    data_dir: Path | None = None,
    suffix: str = ".avi",
) -> BuildResult:
    """The cached build of a reel, building it first if the script, the source annotations
    or the builder code changed (the cache key hashes all three)."""
    script = load_script(name_or_path)
    cache_dir = Path(cache_dir) if cache_dir else default_cache_dir()
    key = _cache_key(script)
    video = cache_dir / f"{script.name}-{key}{suffix}"
    truth = truth_path_for(video)
    if video.is_file() and truth.is_file():
        return BuildResult(video, truth, script.n_frames, 0.0)
    return build_reel(script, video, data_dir=data_dir)


def _cut_outs(script: ReelScript, data_dir: Path) -> dict[str, HandCutout]:
    images: dict[str, np.ndarray] = {}
    by_source: dict[tuple[str, str], HandCutout] = {}
    cutouts: dict[str, HandCutout] = {}
    for track in script.tracks:
        key = (track.source, track.source_hand)
        if key not in by_source:
            hand = source_hand(track.source, track.source_hand)
            if track.source not in images:
                images[track.source] = load_source_image(data_dir, hand)
            by_source[key] = cut_out_hand(images[track.source], hand.landmarks)
        cutouts[track.name] = by_source[key]
    return cutouts


def _expected_label(track: Track, camera_mirrored: bool) -> Handedness:
    hand = track.operator_hand
    if not camera_mirrored:
        return hand
    return "Right" if hand == "Left" else "Left"


def _track_info(script: ReelScript, track: Track) -> dict:
    hand = source_hand(track.source, track.source_hand)
    return {
        "name": track.name,
        "operator_hand": track.operator_hand,
        "mediapipe_label": _expected_label(track, script.camera_mirrored),
        "gesture": str(track.gesture),
        "start": track.start,
        "end": track.end,
        "source": track.source,
        "source_sha256": hand.sha256,
        "source_hand": track.source_hand,
        "flip": track.flip,
    }


def _segments(script: ReelScript) -> list[Segment]:
    segments = []
    for track in script.tracks:
        for before, after in zip(track.keys, track.keys[1:], strict=False):
            first = _first_frame_at(before.t, script.fps)
            last = _first_frame_at(after.t, script.fps) - 1
            if last < first:
                continue
            kind = "move" if track.moving(before.t) else "hold"
            segments.append(Segment(track.name, kind, before.t, after.t, first, last))
    return segments


def _first_frame_at(t: float, fps: int) -> int:
    """The first frame index whose time index / fps is >= t."""
    index = int(np.ceil(t * fps - 1e-9))
    return max(index, 0)


def _cache_key(script: ReelScript) -> str:
    digest = hashlib.sha256()
    digest.update(script.path.read_bytes() if script.path else repr(script).encode())
    digest.update(SOURCES_FILE.read_bytes())
    for module in sorted(_PACKAGE_DIR.glob("*.py")):
        digest.update(module.read_bytes())
    return digest.hexdigest()[:12]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_frames(video: str | Path) -> list[np.ndarray]:
    """Every frame of a reel's video, decoded (BGR), in order."""
    capture = cv2.VideoCapture(str(video))
    frames: list[np.ndarray] = []
    try:
        while True:
            ok, image = capture.read()
            if not ok:
                return frames
            frames.append(image)
    finally:
        capture.release()

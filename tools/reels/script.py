"""Reel scripts: declarative TOML files that say which real hand goes where, and when.

A script has a frame size, a frame rate, a duration, a background and a list of tracks.
A track is one hand cut out of one real photo, with one intended gesture, moved through
keyframes. It is on screen from its first key to its last key; between keys position,
size and rotation ease smoothly (smoothstep) or linearly. See docs/REELS.md for the format.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from gesture_teleop.daemon.perception.types import HANDS, Gesture, Handedness

SCRIPTS_DIR = Path(__file__).resolve().parent / "scripts"

# MediaPipe hand landmark names (index = position in the 21-landmark array).
LANDMARK_NAMES: tuple[str, ...] = (
    "wrist",
    "thumb_cmc",
    "thumb_mcp",
    "thumb_ip",
    "thumb_tip",
    "index_mcp",
    "index_pip",
    "index_dip",
    "index_tip",
    "middle_mcp",
    "middle_pip",
    "middle_dip",
    "middle_tip",
    "ring_mcp",
    "ring_pip",
    "ring_dip",
    "ring_tip",
    "pinky_mcp",
    "pinky_pip",
    "pinky_dip",
    "pinky_tip",
)
Ease = Literal["smooth", "linear"]
BackgroundKind = Literal["noise", "color", "image"]


class ReelScriptError(ValueError):
    """A reel script is malformed; the message names the file and the field."""


@dataclass(frozen=True, slots=True)
class Key:
    """Where a track's anchor landmark is at time ``t`` (normalized frame coordinates, y down).
    ``height`` is the hand's landmark-box height as a fraction of the frame height and
    ``rotate`` a counter-clockwise rotation in degrees; ``ease`` shapes the way *into* it."""

    t: float
    x: float
    y: float
    height: float
    rotate: float = 0.0
    ease: Ease = "smooth"


@dataclass(frozen=True, slots=True)
class Pose:
    x: float
    y: float
    height: float
    rotate: float


@dataclass(frozen=True, slots=True)
class Track:
    name: str
    source: str  # image path relative to the shared data folder (a MANIFEST local_path)
    source_hand: Handedness  # MediaPipe's label for that hand in the (unmirrored) photo
    gesture: Gesture
    anchor: int  # landmark index placed at the key's (x, y)
    keys: tuple[Key, ...]
    flip: bool = False  # mirror the cut-out, which turns a right hand into a left hand

    @property
    def start(self) -> float:
        return self.keys[0].t

    @property
    def end(self) -> float:
        return self.keys[-1].t

    @property
    def operator_hand(self) -> Handedness:
        """The operator's hand this track shows (flipping a cut-out swaps the hand)."""
        return _other(self.source_hand) if self.flip else self.source_hand

    def visible(self, t: float) -> bool:
        return self.start <= t < self.end

    def pose_at(self, t: float) -> Pose:
        keys = self.keys
        if t <= keys[0].t:
            return _pose(keys[0])
        for before, after in itertools.pairwise(keys):
            if t < after.t:
                u = (t - before.t) / (after.t - before.t)
                if after.ease == "smooth":
                    u = u * u * (3.0 - 2.0 * u)
                return Pose(
                    x=_lerp(before.x, after.x, u),
                    y=_lerp(before.y, after.y, u),
                    height=_lerp(before.height, after.height, u),
                    rotate=_lerp(before.rotate, after.rotate, u),
                )
        return _pose(keys[-1])

    def moving(self, t: float) -> bool:
        """True between two keys whose poses differ (the hand is in transit)."""
        for before, after in zip(self.keys, self.keys[1:], strict=False):
            if before.t <= t < after.t:
                return _pose(before) != _pose(after)
        return False


@dataclass(frozen=True, slots=True)
class Background:
    kind: BackgroundKind = "noise"
    color: tuple[int, int, int] = (96, 112, 128)  # BGR
    image: str | None = None  # shared-data path, for kind = "image"
    blur: float = 0.0  # Gaussian sigma in pixels applied to an image background
    seed: int = 0


@dataclass(frozen=True, slots=True)
class ReelScript:
    name: str
    description: str
    duration: float
    fps: int
    size: tuple[int, int]  # (width, height)
    camera_mirrored: bool
    background: Background
    tracks: tuple[Track, ...]
    path: Path | None = field(default=None, compare=False)

    @property
    def n_frames(self) -> int:
        return round(self.duration * self.fps)

    def frame_time(self, index: int) -> float:
        return index / self.fps

    def sources(self) -> list[tuple[str, Handedness]]:
        seen: dict[tuple[str, Handedness], None] = {}
        for track in self.tracks:
            seen[(track.source, track.source_hand)] = None
        return list(seen)


def script_names() -> list[str]:
    """Names of the committed reel scripts."""
    return sorted(path.stem for path in SCRIPTS_DIR.glob("*.toml"))


def resolve_script(name_or_path: str | Path) -> Path:
    """A script file: a path to a .toml file, or the name of a committed script."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ReelScriptError(f"reel script not found: {path}")
        return path
    committed = SCRIPTS_DIR / f"{name_or_path}.toml"
    if committed.is_file():
        return committed
    raise ReelScriptError(
        f"unknown reel {name_or_path!r}: not a file and not one of {script_names()}"
    )


def load_script(name_or_path: str | Path) -> ReelScript:
    path = resolve_script(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ReelScriptError(f"{path}: invalid TOML: {exc}") from exc
    return parse_script(data, path=path)


def parse_script(data: dict, *, path: Path | None = None) -> ReelScript:
    where = str(path) if path else "<script>"
    _check_keys(
        data,
        {
            "name",
            "description",
            "duration",
            "fps",
            "size",
            "camera_mirrored",
            "background",
            "tracks",
        },
        where,
    )
    name = _get(data, "name", str, where)
    fps = _get(data, "fps", int, where, default=30)
    duration = float(_get(data, "duration", (int, float), where))
    size = tuple(_get(data, "size", list, where, default=[640, 480]))
    if fps <= 0 or not 0 < duration <= 600:
        raise ReelScriptError(f"{where}: need fps > 0 and 0 < duration <= 600 s")
    if len(size) != 2 or not all(isinstance(v, int) and 16 <= v <= 4096 for v in size):
        raise ReelScriptError(f"{where}: size must be [width, height] in pixels, got {size}")
    tracks_data = _get(data, "tracks", list, where)
    tracks = tuple(
        _parse_track(item, f"{where}: tracks[{i}]") for i, item in enumerate(tracks_data)
    )
    names = [track.name for track in tracks]
    if len(set(names)) != len(names):
        raise ReelScriptError(f"{where}: track names must be unique, got {names}")
    for track in tracks:
        if track.end > duration + 1e-9:
            raise ReelScriptError(
                f"{where}: track {track.name!r} ends at {track.end} s, after the reel's "
                f"duration {duration} s"
            )
    return ReelScript(
        name=name,
        description=_get(data, "description", str, where, default=""),
        duration=duration,
        fps=fps,
        size=(int(size[0]), int(size[1])),
        camera_mirrored=_get(data, "camera_mirrored", bool, where, default=False),
        background=_parse_background(data.get("background", {}), f"{where}: background"),
        tracks=tracks,
        path=path,
    )


def _parse_track(data: dict, where: str) -> Track:
    if not isinstance(data, dict):
        raise ReelScriptError(f"{where}: must be a table")
    _check_keys(
        data,
        {"name", "source", "source_hand", "gesture", "anchor", "height", "rotate", "flip", "keys"},
        where,
    )
    source_hand = _get(data, "source_hand", str, where)
    if source_hand not in HANDS:
        raise ReelScriptError(f"{where}: source_hand must be one of {HANDS}, not {source_hand!r}")
    gesture_name = _get(data, "gesture", str, where)
    try:
        gesture = Gesture(gesture_name)
    except ValueError:
        allowed = [g.value for g in Gesture]
        raise ReelScriptError(f"{where}: gesture must be one of {allowed}") from None
    anchor = _get(data, "anchor", (str, int), where, default="wrist")
    if isinstance(anchor, str):
        if anchor not in LANDMARK_NAMES:
            raise ReelScriptError(f"{where}: anchor must be a landmark name, not {anchor!r}")
        anchor = LANDMARK_NAMES.index(anchor)
    if not 0 <= anchor < len(LANDMARK_NAMES):
        raise ReelScriptError(f"{where}: anchor index must be in 0..20")
    height = float(_get(data, "height", (int, float), where, default=0.3))
    rotate = float(_get(data, "rotate", (int, float), where, default=0.0))
    keys_data = _get(data, "keys", list, where)
    if len(keys_data) < 2:
        raise ReelScriptError(f"{where}: needs at least two keys (appear, disappear)")
    keys: list[Key] = []
    for i, item in enumerate(keys_data):
        key_where = f"{where}.keys[{i}]"
        if not isinstance(item, dict):
            raise ReelScriptError(f"{key_where}: must be an inline table")
        _check_keys(item, {"t", "x", "y", "height", "rotate", "ease"}, key_where)
        previous = keys[-1] if keys else None
        key = Key(
            t=float(_get(item, "t", (int, float), key_where)),
            x=float(_get(item, "x", (int, float), key_where, default=_inherit(previous, "x"))),
            y=float(_get(item, "y", (int, float), key_where, default=_inherit(previous, "y"))),
            height=float(
                _get(
                    item,
                    "height",
                    (int, float),
                    key_where,
                    default=previous.height if previous else height,
                )
            ),
            rotate=float(
                _get(
                    item,
                    "rotate",
                    (int, float),
                    key_where,
                    default=previous.rotate if previous else rotate,
                )
            ),
            ease=_get(item, "ease", str, key_where, default="smooth"),
        )
        if key.ease not in ("smooth", "linear"):
            raise ReelScriptError(f"{key_where}: ease must be 'smooth' or 'linear'")
        if previous and key.t <= previous.t:
            raise ReelScriptError(f"{key_where}: key times must increase")
        if key.t < 0 or not (0.0 < key.height <= 2.0):
            raise ReelScriptError(f"{key_where}: need t >= 0 and 0 < height <= 2")
        if not all(math.isfinite(v) for v in (key.x, key.y, key.rotate)):
            raise ReelScriptError(f"{key_where}: x, y and rotate must be finite")
        keys.append(key)
    return Track(
        name=_get(data, "name", str, where),
        source=_get(data, "source", str, where),
        source_hand=source_hand,
        gesture=gesture,
        anchor=anchor,
        keys=tuple(keys),
        flip=_get(data, "flip", bool, where, default=False),
    )


def _parse_background(data: dict, where: str) -> Background:
    if not isinstance(data, dict):
        raise ReelScriptError(f"{where}: must be a table")
    _check_keys(data, {"kind", "color", "image", "blur", "seed"}, where)
    kind = _get(data, "kind", str, where, default="noise")
    if kind not in ("noise", "color", "image"):
        raise ReelScriptError(f"{where}: kind must be 'noise', 'color' or 'image'")
    color = tuple(_get(data, "color", list, where, default=[96, 112, 128]))
    if len(color) != 3 or not all(isinstance(c, int) and 0 <= c <= 255 for c in color):
        raise ReelScriptError(f"{where}: color must be [b, g, r] with 0..255 integers")
    image = _get(data, "image", str, where, default=None)
    if kind == "image" and not image:
        raise ReelScriptError(f"{where}: kind 'image' needs image = 'path/in/shared/data'")
    return Background(
        kind=kind,
        color=color,
        image=image,
        blur=float(_get(data, "blur", (int, float), where, default=0.0)),
        seed=_get(data, "seed", int, where, default=0),
    )


_REQUIRED = object()


def _get(data: dict, key: str, types, where: str, default=_REQUIRED):
    if key not in data:
        if default is _REQUIRED:
            raise ReelScriptError(f"{where}: missing {key!r}")
        return default
    value = data[key]
    if isinstance(value, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
        raise ReelScriptError(f"{where}: {key!r} has the wrong type (bool)")
    if not isinstance(value, types):
        raise ReelScriptError(f"{where}: {key!r} has the wrong type ({type(value).__name__})")
    return value


def _check_keys(data: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ReelScriptError(f"{where}: unknown field(s) {unknown}; allowed: {sorted(allowed)}")


def _inherit(previous: Key | None, name: str):
    return getattr(previous, name) if previous is not None else _REQUIRED


def _pose(key: Key) -> Pose:
    return Pose(x=key.x, y=key.y, height=key.height, rotate=key.rotate)


def _lerp(a: float, b: float, u: float) -> float:
    return a + (b - a) * u


def _other(hand: Handedness) -> Handedness:
    return "Right" if hand == "Left" else "Left"

"""Landmark traces: recorded hands (and pose) as JSON Lines, replayed without camera or model.

One JSON object per line, one line per frame::

    {"t_ms": 33.3,
     "hands": [{"handedness": "Left" | "Right",       # the operator's hand
                "landmarks": [[x, y, z] x 21],          # normalized image coordinates
                "world_landmarks": [[x, y, z] x 21],    # metres; optional
                "score": 0.98}],                        # optional
     "pose": [[x, y, z, visibility] x 33],              # optional
     "frame": 1, "stamp_us": 1765600000000000,          # optional
     "image_size": [640, 480]}                          # optional

Blank lines and lines starting with ``#`` are skipped; unknown keys are ignored. A line
that is not a valid record is skipped too, whatever is wrong with it (not UTF-8, not JSON,
nested too deep, longer than ``MAX_LINE_BYTES``, a wrong type, NaN, a number too large for
its field): :meth:`TraceSource.read` raises :class:`TraceFormatError` naming the file and
line, the feed counts it (heartbeat and STATUS ``errors``) and the next read goes on after
it. Floats are
written with Python's shortest round-trip repr, so record -> replay gives back the very same
float32 values. :class:`TraceSource` yields :class:`TraceRecord` (an Observation);
``restamp=True`` (default) stamps each record with the wall time at which it is read, as a
camera would, so downstream freshness checks treat a replay like live input.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from gesture_teleop.daemon.perception.types import (
    HANDS,
    N_HAND_LANDMARKS,
    N_POSE_LANDMARKS,
    HandObservation,
    Observation,
)
from gesture_teleop.daemon.sources.base import (
    CorruptFrame,
    FrameSource,
    SourceConfigError,
)

DEFAULT_IMAGE_SIZE = (640, 480)
MAX_LINE_BYTES = 1 << 20  # a frame with two hands and a pose is ~6 KB
MAX_T_MS = 1e12  # ~30 years of trace time
MAX_IMAGE_SIDE = 16384
MAX_INDEX = 2**63 - 1
# |coordinate| bound: normalized image coordinates are ~0..1 (a little outside near the
# border), world landmarks are metres. Larger values are garbage, and their squares
# would overflow float32 in the features.
MAX_COORDINATE = 100.0
NUMBER_TYPES = frozenset((int, float))


@dataclass(slots=True)
class TraceRecord(Observation):
    """One replayed frame: an Observation whose hands come from the trace, not a tracker."""


class TraceFormatError(CorruptFrame):
    """A trace line is not valid trace JSON (names the file and line)."""


def _array(value: Any, rows: int, cols: int, what: str) -> np.ndarray:
    shaped = type(value) is list and len(value) == rows
    if not shaped or any(type(row) is not list or len(row) != cols for row in value):
        raise ValueError(f"{what} must be {rows}x{cols} numbers")
    if not all(type(v) in NUMBER_TYPES for row in value for v in row):  # bool is not a number
        raise TypeError(f"{what} must hold numbers only")
    try:
        array = np.array(value, dtype=np.float64)
    except OverflowError:  # an int beyond float64
        raise ValueError(f"{what} has a number beyond float64") from None
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what} contains non-finite values")
    if np.any(np.abs(array) > MAX_COORDINATE):
        raise ValueError(f"{what} has values beyond +-{MAX_COORDINATE:g}")
    return array.astype(np.float32)


def _number(data: dict[str, Any], key: str, default: float, low: float, high: float) -> float:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"{key} must be a number, got {type(value).__name__}")
    value = float(value)  # an int beyond float64 raises OverflowError: a bad line as well
    if not low <= value <= high:  # NaN fails this too
        raise ValueError(f"{key} must be in [{low:g}, {high:g}], got {value!r}")
    return value


def _integer(data: dict[str, Any], key: str, default: int, low: int, high: int) -> int:
    value = data.get(key, default)
    if isinstance(value, float) and value.is_integer():
        value = int(value)  # 3.0 is 3 (JSON writers differ); inf and NaN are not integers
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{key} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{key} must be in [{low}, {high}], got {value}")
    return value


def parse_line(data: dict[str, Any], index: int) -> TraceRecord:
    """A decoded trace line -> TraceRecord. Raises ValueError/KeyError/TypeError (or
    OverflowError) if bad."""
    if not isinstance(data, dict):
        raise TypeError("a trace line must be a JSON object")
    if "t_ms" not in data:
        raise KeyError("t_ms")
    t_ms = _number(data, "t_ms", 0.0, -MAX_T_MS, MAX_T_MS)
    raw_hands = data.get("hands") or []
    if not isinstance(raw_hands, list) or len(raw_hands) > 2:
        raise TypeError("hands must be a list of at most 2 hands")
    hands = []
    for hand in raw_hands:
        if not isinstance(hand, dict):
            raise TypeError("a hand must be a JSON object")
        side = hand["handedness"]
        if not isinstance(side, str) or side not in HANDS:
            raise ValueError(f"handedness must be Left or Right, got {side!r}")
        world = hand.get("world_landmarks")
        hands.append(
            HandObservation(
                handedness=side,
                landmarks=_array(hand["landmarks"], N_HAND_LANDMARKS, 3, "landmarks"),
                world_landmarks=None
                if world is None
                else _array(world, N_HAND_LANDMARKS, 3, "world_landmarks"),
                score=_number(hand, "score", 1.0, 0.0, 1.0),
            )
        )
    pose = data.get("pose")
    size = data.get("image_size") or DEFAULT_IMAGE_SIZE
    if not isinstance(size, list | tuple) or len(size) != 2:
        raise TypeError("image_size must be [width, height]")
    sides = {"width": size[0], "height": size[1]}
    return TraceRecord(
        t=t_ms / 1000.0,
        stamp_us=_integer(data, "stamp_us", 0, 0, MAX_INDEX),
        index=_integer(data, "frame", index, 0, MAX_INDEX),
        image_size=(
            _integer(sides, "width", 0, 1, MAX_IMAGE_SIDE),
            _integer(sides, "height", 0, 1, MAX_IMAGE_SIDE),
        ),
        hands=hands,
        pose=None if pose is None else _array(pose, N_POSE_LANDMARKS, 4, "pose"),
    )


#: Everything a bad line can raise while it is decoded and parsed. RecursionError: json
#: recurses once per nesting level ("[" * 100000); OverflowError: 1e999 is inf in JSON and
#: int(inf) overflows; UnicodeDecodeError is a ValueError.
BAD_LINE_ERRORS = (ValueError, KeyError, TypeError, OverflowError, RecursionError, IndexError)


def decode_line(raw: bytes, index: int) -> TraceRecord | None:
    """One line of a trace file -> a record, None for a blank or comment line; raises one
    of BAD_LINE_ERRORS for a bad line."""
    text = raw.decode("utf-8").strip()
    if not text or text.startswith("#"):
        return None
    return parse_line(json.loads(text), index)


def _floats(array: np.ndarray) -> list[list[float]]:
    return [[float(v) for v in row] for row in np.asarray(array)]


def observation_to_line(observation: Observation) -> dict[str, Any]:
    line: dict[str, Any] = {
        "t_ms": observation.t * 1000.0,
        "frame": observation.index,
        "stamp_us": observation.stamp_us,
        "image_size": list(observation.image_size),
        "hands": [],
    }
    for hand in observation.hands:
        entry: dict[str, Any] = {
            "handedness": hand.handedness,
            "landmarks": _floats(hand.landmarks),
            "score": float(hand.score),
        }
        if hand.world_landmarks is not None:
            entry["world_landmarks"] = _floats(hand.world_landmarks)
        line["hands"].append(entry)
    if observation.pose is not None:
        line["pose"] = _floats(observation.pose)
    return line


class TraceWriteError(OSError):
    """A line could not be written (a full disk, a file size limit). The file was cut back
    to its last complete line, so every line in it still parses."""


class TraceWriter:
    """Appends observations to a JSONL trace, one line per frame, each written with one
    ``write`` to the file (no user-space buffer: a crash loses at most the line being
    written). A line that cannot be written whole is cut off again (``ftruncate`` to the
    end of the last complete line) and :class:`TraceWriteError` says why."""

    def __init__(self, path: str | Path | IO[str]) -> None:
        self._fd: int | None = None
        if isinstance(path, (str, Path)):
            self.path: Path | None = Path(path)
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            self._file: IO[str] | None = None
        else:
            self.path, self._file = None, path
        self.count = 0
        self._good = 0  # bytes of complete lines written

    def write(self, observation: Observation) -> None:
        line = json.dumps(observation_to_line(observation), allow_nan=False) + "\n"
        if self._fd is None:
            assert self._file is not None
            self._file.write(line)
            self._file.flush()
        else:
            self._write_whole(line.encode("utf-8"))
        self.count += 1

    def _write_whole(self, data: bytes) -> None:
        fd = self._fd
        assert fd is not None
        view = memoryview(data)
        try:
            while view:
                written = os.write(fd, view)
                view = view[written:]
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, self._good)
                os.lseek(fd, self._good, os.SEEK_SET)
            reason = exc.strerror or str(exc)
            error = TraceWriteError(f"{self.path}: {reason} after {self.count} frames")
            error.errno = exc.errno
            raise error from None
        self._good += len(data)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> TraceWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _read_line(file: IO[bytes]) -> tuple[bytes, bool]:
    """The next line, at most MAX_LINE_BYTES of it: (bytes, complete). A longer line is
    read to its end and dropped, so memory stays bounded and the next line is intact."""
    raw = file.readline(MAX_LINE_BYTES + 1)
    if len(raw) <= MAX_LINE_BYTES or raw.endswith(b"\n"):
        return raw, True
    while (rest := file.readline(MAX_LINE_BYTES)) and not rest.endswith(b"\n"):
        pass
    return raw[:80], False


class TraceSource(FrameSource):
    """Replays a trace. ``realtime=True`` sleeps so records come out at their recorded
    spacing; by default they come as fast as they are read. A bad line raises
    :class:`TraceFormatError` naming file and line; the next read continues after it."""

    kind = "observations"
    is_finite = True

    def __init__(
        self,
        path: str | Path,
        *,
        realtime: bool = False,
        restamp: bool = True,
        fps: float | None = None,
    ) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise SourceConfigError(f"trace file not found: {self.path}")
        self._file: IO[bytes] | None = open(self.path, "rb")  # noqa: SIM115
        self.realtime = realtime
        self.restamp = restamp
        self.fps = float(fps or self._estimate_fps() or 30.0)
        self._line_no = 0
        self._index = 0
        self._start: tuple[float, float] | None = None  # (wall monotonic, trace t) at start

    def _estimate_fps(self) -> float | None:
        """From the t_ms of the first 30 lines that have a usable one."""
        times: list[float] = []
        with open(self.path, "rb") as f:
            for _ in range(1000):
                if len(times) >= 30:
                    break
                raw, complete = _read_line(f)
                if not raw:
                    break
                try:
                    text = raw.decode("utf-8").strip() if complete else ""
                    if text and not text.startswith("#"):
                        data = json.loads(text)
                        if isinstance(data, dict):
                            times.append(_number(data, "t_ms", math.nan, -MAX_T_MS, MAX_T_MS))
                except BAD_LINE_ERRORS:
                    continue
        steps = np.diff(times)
        steps = steps[steps > 0]
        fps = float(1000.0 / np.median(steps)) if steps.size else None
        return fps if fps is not None and math.isfinite(fps) and 0.1 <= fps <= 1000 else None

    def read(self) -> TraceRecord | None:
        if self._file is None:
            return None
        while True:
            raw, complete = _read_line(self._file)
            if not raw:
                return None
            self._line_no += 1
            where = f"{self.path}:{self._line_no}"
            if not complete:
                raise TraceFormatError(f"{where}: bad trace line: longer than {MAX_LINE_BYTES} B")
            try:
                record = decode_line(raw, self._index)
            except BAD_LINE_ERRORS as exc:
                reason = f"{type(exc).__name__}: {exc}" if isinstance(exc, RecursionError) else exc
                reason = " ".join(str(reason).split())
                reason = reason if len(reason) <= 160 else reason[:157] + "..."
                raise TraceFormatError(f"{where}: bad trace line: {reason}") from None
            if record is not None:
                break
        self._index += 1
        if self.realtime:
            self._pace(record.t)
        if self.restamp or not record.stamp_us:
            record.stamp_us = time.time_ns() // 1000
        return record

    def _pace(self, t: float) -> None:
        now = time.monotonic()
        if self._start is None:
            self._start = (now, t)
            return
        delay = (self._start[0] + (t - self._start[1])) - now
        if delay > 0:
            time.sleep(delay)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

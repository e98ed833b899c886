"""The trace reader skips every bad line and counts it (issue 12 §5): the lines that crashed
the daemon (OverflowError, RecursionError), huge numbers, wrong types, NaN, bad bytes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from gesture_teleop.daemon.feeds import FastFeed
from gesture_teleop.daemon.sources import CorruptFrame, TraceFormatError, TraceSource
from gesture_teleop.daemon.sources.trace import MAX_LINE_BYTES

LANDMARKS = [[0.3 + 0.01 * i, 0.5 - 0.01 * i, -0.001 * i] for i in range(21)]


def good(t_ms: float) -> str:
    hand = {"handedness": "Left", "landmarks": LANDMARKS, "score": 0.9}
    return json.dumps({"t_ms": t_ms, "hands": [hand]})


def with_hand(**fields) -> str:
    hand = {"handedness": "Left", "landmarks": LANDMARKS, **fields}
    return json.dumps({"t_ms": 40, "hands": [hand]})


def landmark(value) -> str:
    rows = [list(row) for row in LANDMARKS]
    rows[5][1] = value
    return json.dumps({"t_ms": 40, "hands": [{"handedness": "Left", "landmarks": rows}]})


BAD_LINES = {
    # the three lines of the issue: OverflowError, OverflowError, RecursionError
    "frame 1e999": '{"t_ms":0,"frame":1e999,"hands":[]}',
    "stamp_us 1e999": '{"t_ms": 40, "hands": [], "stamp_us": 1e999}',
    "nested 100000": "[" * 100000,
    # NaN and infinities (Python's json reads them)
    "t_ms NaN": '{"t_ms": NaN, "hands": []}',
    "t_ms -Infinity": '{"t_ms": -Infinity, "hands": []}',
    "landmark NaN": landmark(float("nan")),
    "score NaN": with_hand(score=float("nan")),
    # huge numbers
    "t_ms 1e300": '{"t_ms": 1e300, "hands": []}',
    "t_ms 400 digits": '{"t_ms": 1' + "0" * 400 + ', "hands": []}',
    "frame 400 digits": '{"t_ms": 40, "frame": 1' + "0" * 400 + ', "hands": []}',
    "landmark 1e30": landmark(1e30),
    "image_size 1e999": '{"t_ms": 40, "hands": [], "image_size": [1e999, 480]}',
    "image_size huge": '{"t_ms": 40, "hands": [], "image_size": [100000000, 480]}',
    "score 7": with_hand(score=7),
    # wrong types
    "a list": "[1, 2, 3]",
    "a string": '"t_ms"',
    "hands a number": '{"t_ms": 40, "hands": 5}',
    "hands a string": '{"t_ms": 40, "hands": "LeftRight"}',
    "hands a table": '{"t_ms": 40, "hands": {"handedness": "Left"}}',
    "three hands": json.dumps({"t_ms": 40, "hands": [json.loads(good(0))["hands"][0]] * 3}),
    "hand a list": '{"t_ms": 40, "hands": [[1, 2]]}',
    "handedness a list": with_hand(handedness=["Left"]),
    "landmarks a string": with_hand(landmarks="21 points"),
    "landmarks ragged": with_hand(landmarks=[[0.1, 0.2]] * 21),
    "landmark a bool": landmark(True),
    "landmark a string": landmark("0.5"),
    "score a string": with_hand(score="high"),
    "t_ms a string": '{"t_ms": "0", "hands": []}',
    "t_ms a bool": '{"t_ms": true, "hands": []}',
    "t_ms missing": '{"hands": []}',
    "frame fractional": '{"t_ms": 40, "frame": 2.5, "hands": []}',
    "frame negative": '{"t_ms": 40, "frame": -1, "hands": []}',
    "stamp_us a string": '{"t_ms": 40, "stamp_us": "now", "hands": []}',
    "image_size one number": '{"t_ms": 40, "hands": [], "image_size": 640}',
    "image_size a string": '{"t_ms": 40, "hands": [], "image_size": "640x480"}',
    "pose wrong shape": '{"t_ms": 40, "hands": [], "pose": [[0.5, 0.5, 0.0]]}',
    "not json": "{not json",
    "truncated": good(40)[:-20],
}


def write(path: Path, lines: list[str | bytes]) -> Path:
    data = b"".join((line if isinstance(line, bytes) else line.encode()) + b"\n" for line in lines)
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("bad", list(BAD_LINES.values()), ids=list(BAD_LINES))
def test_a_bad_line_is_skipped_and_the_next_line_read(tmp_path: Path, bad: str) -> None:
    source = TraceSource(write(tmp_path / "t.jsonl", [good(0), bad, good(80)]))
    assert source.read().t == 0.0
    with pytest.raises(TraceFormatError, match=r"t\.jsonl:2: bad trace line") as caught:
        source.read()
    assert isinstance(caught.value, CorruptFrame)  # the feeds skip and count these
    assert "\n" not in str(caught.value) and len(str(caught.value)) < 400  # one short line
    assert source.read().t == pytest.approx(0.08)
    assert source.read() is None


@pytest.mark.parametrize(
    "raw",
    [b"\xff\xfe{}", b'{"t_ms": 40, "hands": [], "x": "\xc3\x28"}', b"\x00" * 50],
    ids=["utf16 bom", "bad utf-8 in a string", "nul bytes"],
)
def test_bytes_that_are_not_utf8_are_a_bad_line(tmp_path: Path, raw: bytes) -> None:
    source = TraceSource(write(tmp_path / "t.jsonl", [good(0), raw, good(80)]))
    assert source.read() is not None
    with pytest.raises(TraceFormatError, match=":2:"):
        source.read()
    assert source.read().t == pytest.approx(0.08)


def test_an_overlong_line_is_dropped_without_reading_it_whole(tmp_path: Path) -> None:
    huge = b'{"t_ms": 40, "hands": [], "pad": "' + b"x" * (3 * MAX_LINE_BYTES) + b'"}'
    source = TraceSource(write(tmp_path / "t.jsonl", [good(0), huge, good(80)]))
    source.read()
    with pytest.raises(TraceFormatError, match="longer than"):
        source.read()
    assert source.read().t == pytest.approx(0.08)  # the line after it is intact


def test_the_feed_counts_every_bad_line_and_passes_the_good_ones(tmp_path: Path) -> None:
    lines = [good(0)]
    for i, bad in enumerate(BAD_LINES.values()):
        lines += [bad, good(40 * (i + 1))]
    path = write(tmp_path / "mixed.jsonl", lines)
    feed = FastFeed(TraceSource(path), (CorruptFrame,))
    frames = []
    while (frame := feed.wait(0.0)) is not None:
        frames.append(frame)
    assert len(frames) == len(BAD_LINES) + 1
    assert feed.errors == len(BAD_LINES)  # what the heartbeat's and STATUS's errors include
    assert [f.index for f in frames] == list(range(len(frames)))


def test_bad_first_lines_do_not_break_opening_the_trace(tmp_path: Path) -> None:
    """The frame rate is estimated at open from the first lines; the crash lines there too."""
    lines = [BAD_LINES["nested 100000"], BAD_LINES["frame 1e999"], BAD_LINES["t_ms 1e300"]]
    lines += [good(33.3 * i) for i in range(10)]
    source = TraceSource(write(tmp_path / "t.jsonl", lines))
    assert source.fps == pytest.approx(30.0, rel=0.01)

"""Frame feeds against real sources: a camera that is not there, a replayed trace."""

from __future__ import annotations

import itertools
import time
from pathlib import Path

from gesture_teleop.daemon.feeds import FastFeed, LiveFeed, PacedFeed
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.daemon.sources import CorruptFrame, FrameSource, LoopingSource, open_source
from gesture_teleop.tools.tracegen import HandSpec, Trace


def test_missing_camera_retries_with_capped_backoff() -> None:
    feed = LiveFeed(lambda: open_source("/dev/video98"), reconnect_max_s=0.4).start()
    try:
        begin = time.monotonic()
        assert feed.wait(time.monotonic() + 1.6) is None  # waits, never raises
        assert 1.5 <= time.monotonic() - begin < 1.8
        assert not feed.camera_ok and feed.errors >= 4
        assert feed.backoff_history[:5] == [0.1, 0.2, 0.4, 0.4, 0.4][: len(feed.backoff_history)]
        assert "cannot open camera" in feed.last_error
    finally:
        feed.close()


def trace_file(tmp_path: Path, seconds: float) -> Path:
    trace = Trace(fps=30)
    trace.hold(seconds, right=HandSpec(Gesture.OPEN_PALM, (0.5, 0.5)))
    return trace.write_jsonl(tmp_path / "palm.jsonl")


def test_paced_feed_releases_frames_at_the_source_rate(tmp_path: Path) -> None:
    feed = PacedFeed(open_source(str(trace_file(tmp_path, 0.5))), (CorruptFrame,))
    got, begin = [], time.monotonic()
    while not feed.exhausted:
        frame = feed.wait(time.monotonic() + 0.1)
        if frame is not None:
            got.append((time.monotonic() - begin, frame))
    assert len(got) == 15 and feed.dropped == 0
    for wall, frame in got:  # released on time, stamped with the release time
        assert abs(wall - frame.t) < 0.03
    assert 0.45 <= got[-1][0] <= 0.55


class CountingSource(FrameSource):
    """A real trace source that counts its reads."""

    def __init__(self, path: Path) -> None:
        self.source = open_source(str(path))
        self.kind, self.fps = self.source.kind, self.source.fps
        self.reads = 0

    def read(self):
        self.reads += 1
        return self.source.read()

    def close(self) -> None:
        self.source.close()


def test_paced_feed_hands_a_frame_over_before_reading_the_next(tmp_path: Path) -> None:
    source = CountingSource(trace_file(tmp_path, 0.5))
    feed = PacedFeed(source, (CorruptFrame,))
    first = feed.wait(time.monotonic() + 0.1)
    assert first is not None and first.index == 0 and source.reads == 1
    second = feed.wait(time.monotonic() + 0.1)
    assert second is not None and second.index == 1 and source.reads == 2


def test_paced_feed_skips_frames_that_went_stale(tmp_path: Path) -> None:
    feed = PacedFeed(open_source(str(trace_file(tmp_path, 1.0))), (CorruptFrame,))
    assert feed.wait(time.monotonic() + 0.1).index == 0
    assert feed.wait(time.monotonic() + 0.1).index == 1
    time.sleep(0.2)  # the loop was busy for six frame periods
    late = feed.wait(time.monotonic() + 0.1)
    released_us = time.time() * 1e6
    assert late.index in (6, 7, 8) and feed.dropped == late.index - 2
    # stamped with its due time: at most one frame interval before its release
    assert 0 <= (released_us - late.stamp_us) / 1e3 < 40
    following = feed.wait(time.monotonic() + 0.1)
    assert following.index == late.index + 1


def test_looping_source_keeps_time_increasing(tmp_path: Path) -> None:
    path = trace_file(tmp_path, 0.2)
    looping = LoopingSource(lambda: open_source(str(path)))
    assert isinstance(looping, FrameSource)  # the one source type, a trace's kind and rate
    assert (looping.kind, looping.fps) == ("observations", open_source(str(path)).fps)
    feed = FastFeed(looping, (CorruptFrame,))
    assert (feed.kind, feed.fps) == (looping.kind, looping.fps)  # what the service asks
    times = [feed.wait(0.0).t for _ in range(20)]  # 6 frames per round
    assert all(b > a for a, b in itertools.pairwise(times))
    assert not feed.exhausted


def test_grabbed_paced_feed_decodes_on_its_own_thread_and_keeps_the_rate(tmp_path: Path):
    """The daemon's paced file feed: the first frame at once (as PacedFeed), then frames
    out at the source rate, decoded by a grabber thread (not the caller's); a busy loop
    gets the newest frame and the rest are counted."""
    import threading

    from gesture_teleop.daemon.feeds import GrabbedPacedFeed

    threads: list[str] = []

    class ThreadNoting(CountingSource):
        def read(self):
            threads.append(threading.current_thread().name)
            return super().read()

    source = ThreadNoting(trace_file(tmp_path, 1.0))
    feed = GrabbedPacedFeed(source, (CorruptFrame,))
    try:
        begin = time.monotonic()
        first = feed.wait(time.monotonic() + 0.5)
        assert first is not None and first.index == 0
        time.sleep(0.2)  # the loop is busy for six frame periods
        late = feed.wait(time.monotonic() + 0.1)
        assert late.index in (5, 6, 7, 8) and feed.dropped == late.index - 1
        got = [late]
        while not feed.exhausted:
            frame = feed.wait(time.monotonic() + 0.2)
            if frame is not None:
                got.append(frame)
        assert [f.index for f in got] == list(range(late.index, 30))
        assert 0.9 <= time.monotonic() - begin <= 1.6  # 30 frames at 30 fps, not faster
        assert threads[0] == threading.current_thread().name
        assert set(threads[1:]) == {"paced-grabber"}
    finally:
        feed.close()

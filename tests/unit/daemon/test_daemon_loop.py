"""The main loop on a landmark trace with the in-process transport: every real stage
(trace source, One Euro filters, gesture MLP, debounce, husky policy, LCM codec)."""

from __future__ import annotations

import time
import uuid
from collections import defaultdict
from pathlib import Path

import pytest
from gesture_teleop.daemon.config import DaemonConfig, LoopConfig, SourceConfig
from gesture_teleop.daemon.loop import TeleopLoop
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.daemon.pipeline import build_perception
from gesture_teleop.daemon.policy import build_policy
from gesture_teleop.daemon.publisher import Publisher
from gesture_teleop.daemon.service import build_feed
from gesture_teleop.protocol.messages import BaseVelocity, DaemonState, Heartbeat, ModeState
from gesture_teleop.protocol.transports import open_transport
from gesture_teleop.tools.tracegen import HandSpec, Trace


@pytest.fixture(scope="module")
def fist_trace(tmp_path_factory) -> Path:
    """No hand, then a left fist that rises (the husky base drives forward), then no hand."""
    trace = Trace(fps=30)
    trace.nothing(0.3)
    trace.hold(0.4, left=HandSpec(Gesture.CLOSED_FIST, (0.3, 0.6)))
    trace.move(0.8, left=HandSpec(Gesture.CLOSED_FIST, (0.3, 0.6), to=(0.3, 0.45)))
    trace.nothing(0.3)
    return trace.write_jsonl(tmp_path_factory.mktemp("trace") / "fist.jsonl")


def run_loop(
    trace: Path, *, slow_s: float = 0.0, threaded: bool = False, **loop_options
) -> tuple[TeleopLoop, dict[type, list], float]:
    config = DaemonConfig(source=SourceConfig(spec=str(trace)), loop=LoopConfig(**loop_options))
    policy = build_policy("husky_vx300")
    perceive = build_perception(config, needs_pose=False, needs_trackers=False)
    if slow_s:  # fault injection: a tracker slower than the command period
        real_perceive = perceive

        def perceive(frame):
            time.sleep(slow_s)
            return real_perceive(frame)

    bus = uuid.uuid4().hex
    sender = open_transport("inproc", bus=bus)
    receiver = open_transport("inproc", bus=bus)
    got: dict[type, list] = defaultdict(list)
    receiver.subscribe(lambda msg: got[type(msg)].append(msg))
    loop = TeleopLoop(
        build_feed(config),
        perceive,
        policy,
        Publisher(sender),
        config.loop,
        threaded_perception=threaded,
    )
    begin = time.monotonic()
    assert loop.run() == 0
    elapsed = time.monotonic() - begin
    while receiver.poll(0.0):
        pass
    sender.close()
    receiver.close()
    return loop, got, elapsed


def test_fast_trace_one_command_set_per_frame_then_stop(fist_trace: Path) -> None:
    loop, got, _ = run_loop(fist_trace, as_fast_as_possible=True, stop_repeats=3)
    frames = loop.stats.frames
    assert frames == 54  # 0.3 + 0.4 + 0.8 + 0.3 s at 30 fps
    base = got[BaseVelocity]
    assert len(base) == frames + 3
    assert all(b.valid for b in base)
    # Each frame's commands carry that frame's capture stamp; stamps only go forward.
    stamps = [b.stamp_us for b in base[:frames]]
    assert len(set(stamps)) == frames and stamps == sorted(stamps)
    assert [m.stamp_us for m in got[ModeState][:frames]] == stamps
    assert [b.seq for b in base] == list(range(len(base)))
    # No hand: zero and valid. A rising left fist: forward. The end: stop.
    assert all(b.v == 0.0 and b.omega == 0.0 for b in base[:9])
    assert max(b.v for b in base[21:45]) > 0.05
    assert all(b.v == 0.0 and b.omega == 0.0 for b in base[-3:])
    beats = got[Heartbeat]
    assert beats and beats[-1].state == DaemonState.STOPPING


def test_paced_trace_runs_at_the_command_rate(fist_trace: Path) -> None:
    loop, got, elapsed = run_loop(fist_trace, command_rate_hz=30.0, heartbeat_rate_hz=5.0)
    assert 1.7 <= elapsed <= 3.0  # 1.8 s of trace, replayed at its own rate (slack: busy CI)
    sets = len(got[BaseVelocity]) - loop.settings.stop_repeats
    assert 0.7 * 30 * elapsed <= sets <= 1.15 * 30 * elapsed
    beats = got[Heartbeat]
    assert 0.7 * 5 * elapsed <= len(beats) <= 1.3 * 5 * elapsed + 1
    assert loop.feed.dropped == 0
    running = [b for b in beats if b.state == DaemonState.RUNNING]
    assert running and all(b.camera_ok for b in running)
    assert max(b.fps for b in running) == pytest.approx(30.0, rel=0.2)


def test_overload_drops_stale_frames_instead_of_queueing(fist_trace: Path) -> None:
    # Replayed 200x faster (6000 frames/s) than the loop can process them.
    config_speed = 200.0
    config = DaemonConfig(source=SourceConfig(spec=str(fist_trace), replay_speed=config_speed))
    feed = build_feed(config)
    policy = build_policy("husky_vx300")
    perceive = build_perception(config, needs_pose=False, needs_trackers=False)
    sender = open_transport("inproc", bus=uuid.uuid4().hex)
    loop = TeleopLoop(feed, perceive, policy, Publisher(sender), LoopConfig(frame_timeout_s=1.0))
    begin = time.monotonic()
    assert loop.run() == 0
    elapsed = time.monotonic() - begin
    assert elapsed < 0.5  # no backlog: it ends with the source
    assert feed.dropped > 0
    assert loop.stats.frames + feed.dropped == 54
    assert loop.stats.latency_ms.median < 40.0


@pytest.mark.parametrize("threaded", [False, True])
def test_a_slow_tracker_keeps_the_command_rate_only_when_threaded(fist_trace, threaded):
    """100 ms per frame (a tracker at 10 fps): the synchronous loop can only publish at the
    frame rate; with perception on its worker thread the command rate stays at 30 Hz and
    the robot still drives forward on the rising fist."""
    loop, got, elapsed = run_loop(
        fist_trace, slow_s=0.1, threaded=threaded, command_rate_hz=30.0, heartbeat_rate_hz=5.0
    )
    sets = len(got[BaseVelocity]) - loop.settings.stop_repeats
    rate = sets / elapsed
    assert loop.stats.frames <= 12 * elapsed  # the tracker really was the bottleneck
    if threaded:
        assert rate >= 0.8 * 30, rate
        assert max(b.v for b in got[BaseVelocity]) > 0.05
        # repeats carry the stamp of the frame they came from; stamps never go backwards
        stamps = [b.stamp_us for b in got[BaseVelocity][: -loop.settings.stop_repeats]]
        assert stamps == sorted(stamps)
        # The reported capture -> wire latency is each frame's first send: ~100 ms of
        # tracking plus the frame's wait, not the age of the repeats (~150 ms median).
        assert 100.0 <= loop.stats.latency_ms.median < 140.0, loop.stats.latency_ms.median
    else:
        assert rate <= 15, rate


class _SendTimes(Publisher):
    """Records when each frame's first command set left (wall us, as the stamps are)."""

    def __init__(self, transport) -> None:
        super().__init__(transport)
        self.first_sent: dict[int, int] = {}

    def publish_commands(self, commands, stamp_us: int) -> None:
        super().publish_commands(commands, stamp_us)
        self.first_sent.setdefault(stamp_us, time.time_ns() // 1000)


def test_paced_frames_go_out_when_processed_not_on_a_drifting_command_clock(tmp_path) -> None:
    """A camera at the command rate (30 fps, 30 Hz), a 15 ms tracker and now and then a
    26 ms frame: each frame's commands leave when it is processed. After a slow frame
    they used to wait for the loop's own 30 Hz publish slot, which stays phase-locked
    late (and drifts), so latency ramped well past the tracker's time until the next slow
    frame (the sawtooth in bench/e2e.py's paced runs)."""
    trace = Trace(fps=30)
    trace.hold(4.0, left=HandSpec(Gesture.CLOSED_FIST, (0.3, 0.6)))
    path = trace.write_jsonl(tmp_path / "hold.jsonl")
    config = DaemonConfig(
        source=SourceConfig(spec=str(path)), loop=LoopConfig(command_rate_hz=30.0)
    )
    real_perceive = build_perception(config, needs_pose=False, needs_trackers=False)

    def perceive(frame):
        time.sleep(0.026 if frame.index % 15 == 0 else 0.015)  # now and then a slow frame
        return real_perceive(frame)

    publisher = _SendTimes(open_transport("inproc", bus=uuid.uuid4().hex))
    loop = TeleopLoop(
        build_feed(config),
        perceive,
        build_policy("husky_vx300"),
        publisher,
        config.loop,
        threaded_perception=True,
    )
    assert loop.run() == 0
    publisher.transport.close()
    stamps = sorted(publisher.first_sent)[5:-5]  # the frames, without start and stop
    latency_ms = sorted((publisher.first_sent[s] - s) / 1e3 for s in stamps)
    assert len(latency_ms) > 90
    median = latency_ms[len(latency_ms) // 2]
    p90 = latency_ms[int(0.9 * len(latency_ms))]
    assert 15.0 <= median < 22.0, latency_ms
    assert p90 < 28.0, latency_ms

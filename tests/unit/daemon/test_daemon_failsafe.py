"""The loop's top-level guard (issue 12 §5): whatever ends the main loop, a valid stop and a
STOPPING heartbeat go out first. Real trace feed, policy, codec and in-process transport;
the faults are injected where the issue found them (the feed, the policy, a fatal signal)."""

from __future__ import annotations

import logging
import os
import signal
import threading
import uuid
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

import pytest
from gesture_teleop.daemon.config import DaemonConfig, LoopConfig, SourceConfig
from gesture_teleop.daemon.loop import TeleopLoop
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.daemon.pipeline import build_perception
from gesture_teleop.daemon.policy import build_policy
from gesture_teleop.daemon.publisher import Publisher
from gesture_teleop.daemon.service import build_feed, effective_frame_timeout
from gesture_teleop.daemon.signals import FatalSignal, SignalFlags
from gesture_teleop.protocol.messages import (
    BaseVelocity,
    DaemonState,
    Heartbeat,
    ModeState,
    ProfileId,
)
from gesture_teleop.protocol.transports import open_transport
from gesture_teleop.tools.tracegen import HandSpec, Trace


@pytest.fixture(scope="module")
def drive_trace(tmp_path_factory) -> Path:
    """A left fist that rises and holds: the husky base drives forward for the whole trace."""
    trace = Trace(fps=30)
    trace.hold(0.3, left=HandSpec(Gesture.CLOSED_FIST, (0.3, 0.6)))
    trace.move(0.6, left=HandSpec(Gesture.CLOSED_FIST, (0.3, 0.6), to=(0.3, 0.45)))
    trace.hold(3.0, left=HandSpec(Gesture.CLOSED_FIST, (0.3, 0.45)))
    return trace.write_jsonl(tmp_path_factory.mktemp("trace") / "drive.jsonl")


class Notes:
    """A Notify that keeps what the loop said (the systemd side is tested elsewhere)."""

    ready = False

    def __init__(self) -> None:
        self.said: list[str] = []

    def notify_ready(self, status: str = "") -> None:
        self.ready = True

    def status(self, text: str) -> None:
        pass

    def stopping(self, status: str = "stopping") -> None:
        self.said.append(f"STOPPING=1 {status}")

    def tick(self, now: float | None = None) -> None:
        pass


class FeedThatFails:
    """The real feed, until its ``n``-th wait raises (a fault the loop does not expect)."""

    def __init__(self, feed, n: int, error: BaseException, also=None) -> None:
        self._feed, self._n, self._error, self._also = feed, n, error, also

    def wait(self, deadline: float):
        self._n -= 1
        if self._n <= 0:
            if self._also is not None:
                self._also()
            raise self._error
        return self._feed.wait(deadline)

    def __getattr__(self, name: str):
        return getattr(self._feed, name)


def make_loop(
    trace: Path, *, loop_source: bool = False, flags=None, fail_after=None, fast: bool = False
):
    """The loop on a real trace feed; ``received()`` maps each message type to what came in,
    and ``object`` to everything in the order it came."""
    config = DaemonConfig(
        source=SourceConfig(spec=str(trace), loop=loop_source),
        loop=LoopConfig(stop_repeats=3, as_fast_as_possible=fast),
    )
    feed = build_feed(config)
    if fail_after is not None:
        feed = FeedThatFails(feed, *fail_after)
    bus = uuid.uuid4().hex
    sender, receiver = open_transport("inproc", bus=bus), open_transport("inproc", bus=bus)
    got: dict[type, list] = defaultdict(list)
    receiver.subscribe(lambda msg: (got[type(msg)].append(msg), got[object].append(msg)))
    notes = Notes()
    loop = TeleopLoop(
        feed,
        build_perception(config, needs_pose=False, needs_trackers=False),
        build_policy("husky_vx300"),
        Publisher(sender),
        config.loop,
        notifier=notes,
        flags=flags,
        threaded_perception=True,
    )

    def received() -> dict[type, list]:
        while receiver.poll(0.0):
            pass
        return got

    return loop, received, notes


def assert_stopped_after_driving(got: dict[type, list], notes: Notes) -> None:
    base = got[BaseVelocity]
    assert max(b.v for b in base) > 0.3, "the fault must come while the base is driving"
    assert all(b.valid and b.v == 0.0 and b.omega == 0.0 for b in base[-3:]), base[-4:]
    assert got[Heartbeat][-1].state == DaemonState.STOPPING
    assert notes.said and notes.said[-1].startswith("STOPPING=1")


@pytest.mark.parametrize(
    "error",
    [OverflowError("cannot convert float infinity to integer"), RecursionError("x"), KeyError(7)],
    ids=["overflow", "recursion", "keyerror"],
)
def test_an_exception_in_the_main_loop_sends_the_stop_then_exits_1(
    drive_trace, error, caplog
) -> None:
    loop, received, notes = make_loop(drive_trace, fail_after=(60, error))
    with caplog.at_level(logging.INFO):
        assert loop.run() == 1
    assert_stopped_after_driving(received(), notes)
    assert type(error).__name__ in notes.said[-1]
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and "stopped the robot" in errors[0].getMessage()
    assert errors[0].exc_info is None  # the traceback only at debug level


def test_a_policy_without_a_stop_still_gets_zero_velocity_out(drive_trace) -> None:
    def break_the_policy() -> None:
        def broken_stop(t: float):
            raise ValueError("the policy is what broke")

        loop.policy.stop = broken_stop

    loop, received, notes = make_loop(
        drive_trace, fail_after=(60, RuntimeError("feed"), break_the_policy)
    )
    assert loop.run() == 1
    assert_stopped_after_driving(received(), notes)


def test_a_fatal_signal_in_the_loop_sends_the_stop_then_raises(drive_trace) -> None:
    flags = SignalFlags().install()
    try:
        loop, received, notes = make_loop(drive_trace, loop_source=True, flags=flags)
        timer = threading.Timer(1.2, os.kill, (os.getpid(), signal.SIGQUIT))
        timer.start()
        with pytest.raises(FatalSignal) as caught:
            loop.run()
        timer.join()
    finally:
        flags.restore()
    assert caught.value.signum == signal.SIGQUIT
    assert_stopped_after_driving(received(), notes)
    assert "SIGQUIT" in notes.said[-1]


def test_the_frame_timeout_is_at_most_1s_whatever_the_source() -> None:
    assert effective_frame_timeout(0.25, 30.0) == 0.25
    assert effective_frame_timeout(0.25, 5.0) == 0.5  # 2.5 frame intervals
    assert effective_frame_timeout(0.25, 0.5) == 1.0  # a 0.5 fps source: capped
    assert effective_frame_timeout(1.0, 1e-3) == 1.0


class ReloadAfter:
    """Signal flags that ask for one reload once the loop has decided ``frames`` frames."""

    stop_requested = False

    def __init__(self, frames: int) -> None:
        self.frames = frames
        self.loop: TeleopLoop | None = None

    def take_reload(self) -> bool:
        if self.loop is None or self.loop.stats.frames < self.frames:
            return False
        self.loop = None
        return True

    def take_estop(self) -> tuple[bool, bool]:
        return False, False


def test_a_reload_swaps_the_policy_after_the_old_ones_stop_and_applies_settings(
    drive_trace,
) -> None:
    """What SIGHUP's Reloader does, through the loop's own seams: the driving Husky policy
    stops on the wire before the Stretch one takes over, and the new settings (five stop
    repeats) are what the end of the run uses."""
    flags = ReloadAfter(frames=40)
    loop, received, _ = make_loop(drive_trace, flags=flags, fast=True)
    flags.loop = loop

    def reload(loop: TeleopLoop) -> None:
        loop.swap_policy(build_policy("stretch"), "stretch")
        loop.apply_settings(replace(loop.settings, stop_repeats=5), status_interval_s=0.5)

    loop.on_reload = reload
    assert loop.run() == 0
    got = received()
    assert max(b.v for b in got[BaseVelocity]) > 0.3, "the Husky must drive before the swap"
    modes = [m.profile for m in got[ModeState]]
    swap = modes.index(ProfileId.STRETCH)
    assert set(modes[:swap]) == {ProfileId.HUSKY_VX300} and set(modes[swap:]) == {ProfileId.STRETCH}
    everything = got[object]
    first_stretch = next(
        i for i, m in enumerate(everything) if getattr(m, "profile", None) == ProfileId.STRETCH
    )
    husky_stop = [m for m in everything[:first_stretch] if isinstance(m, BaseVelocity)][-1]
    assert husky_stop.valid and husky_stop.v == 0.0 and husky_stop.omega == 0.0
    assert loop.profile is ProfileId.STRETCH and loop.profile_name == "stretch"
    assert got[Heartbeat][-1].profile == ProfileId.STRETCH
    assert loop.status_interval_s == 0.5
    assert [m.profile for m in got[ModeState][-5:]] == [ProfileId.STRETCH] * 5
    assert loop.stats.commands_published >= 5

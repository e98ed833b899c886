"""The daemon's hot path, single-threaded: grab -> track -> classify -> policy -> publish.

Each stage is a small object handed in, so the same loop runs on a camera in the field
and on a landmark trace with an in-process transport in the tests:

* ``feed`` (daemon/feeds.py) gives the newest frame, never a queue;
* ``perceive(frame) -> Perceived`` tracks and classifies (daemon/pipeline.py);
* ``policy`` (TeleopPolicy) turns the observation into Commands;
* ``publisher`` stamps and sends them (daemon/publisher.py).

With ``threaded_perception`` the perceive stage runs on a worker thread (daemon/worker.py)
so that a frame slower than the command period does not hold the commands back.

Rate rules: a command set goes out at ``command_rate_hz`` whether or not a hand (or a
frame) is seen. A frame's commands are sent as soon as the frame is processed (minimal
latency) unless the previous new set went out less than 0.8 periods ago; with no new frame
the last commands are repeated while they are younger than ``frame_timeout_s``, and after
that the policy's stop (zero velocity, valid; targets held) is sent and the daemon
reports DEGRADED. A Heartbeat goes out at ``heartbeat_rate_hz``.

Fail safe: ``run()`` is the daemon's top-level guard. Whatever ends the loop (the end of a
source, a stop signal, an exception anywhere in it, a fatal signal raised as
:class:`~gesture_teleop.daemon.signals.FatalSignal`), the policy's stop goes out
``stop_repeats`` times with a STOPPING heartbeat and ``STOPPING=1`` before it returns.

Authority (daemon/robotlink.py, protocol/authority.py): the policy's commands go out only
while the robot says this session holds the control lease and is armed. With no robot
heard (so no nonce to echo) or another operator in control, the loop sends holds (the
policy's `held()`: a stopped base, the held targets; the policy keeps running, so the
preview still shows the operator's gestures); the moment this daemon becomes the holder,
and for as long as the robot awaits a zero/hold (after a watchdog trip, an e-stop reset
or a lease change), it sends the policy's stop, which releases the clutch: motion always
needs a fresh engagement.

Robot feedback: every RobotState heard goes to the policy (`sync_robot_state`, with
whether the robot follows this daemon) and to the MCAP log. The policy seeds its held
targets from the measured joints before the first arm command, and re-seeds them while
the robot does not follow (so after a trip, a lease change or an e-stop reset no target
from before is sent again); a robot that goes silent stops every target mode. What the
robot says is in every Snapshot (STATUS=, the preview's robot panel, `/status.json`).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from gesture_teleop.common.errors import EXIT_FAILURE, EXIT_OK
from gesture_teleop.daemon.config import LoopConfig
from gesture_teleop.daemon.feeds import Feed, wall_us
from gesture_teleop.daemon.perception.types import Perceived, SourceItem
from gesture_teleop.daemon.policy.base import Commands, TeleopPolicy
from gesture_teleop.daemon.publisher import Publisher
from gesture_teleop.daemon.robotlink import STATUS_TEXT, LinkView, RobotLink
from gesture_teleop.daemon.stats import LoopStats
from gesture_teleop.daemon.worker import Done, PerceptionWorker
from gesture_teleop.protocol.authority import NO_KEY_WARNING
from gesture_teleop.protocol.messages import (
    BaseVelocity,
    DaemonState,
    EStopReason,
    Heartbeat,
    LinkStatus,
    ModelVariant,
    ProfileId,
    RobotState,
    TeleopMode,
)
from gesture_teleop.protocol.validation import DURATION_MS, FPS, HANDS_TRACKED, UINT32_MAX

log = logging.getLogger(__name__)

MODEL_VARIANTS = {"full": ModelVariant.FULL, "lite": ModelVariant.LITE}  # Heartbeat.model_variant
EARLY_FRACTION = 0.8  # a frame's commands may go out this early in the command period
ROBOT_WAIT_S = 0.5  # at start, how long the loop waits to hear the robot and take its lease


class Perceive(Protocol):
    def __call__(self, frame: SourceItem) -> Perceived: ...


class PreviewSink(Protocol):
    def offer(
        self, frame: SourceItem, perceived: Perceived, commands: Commands, status: Any
    ) -> None:
        """Hand over references; the preview draws in its own thread, only when watched."""


class Notify(Protocol):
    ready: bool

    def notify_ready(self, status: str = "") -> None: ...
    def status(self, text: str) -> None: ...
    def stopping(self, status: str = "stopping") -> None: ...
    def tick(self, now: float | None = None) -> None: ...


class Flags(Protocol):
    stop_requested: bool

    def take_reload(self) -> bool: ...
    def take_estop(self) -> tuple[bool, bool]: ...


@dataclass(slots=True)
class Snapshot:
    """What the loop reports (Heartbeat, STATUS=, the preview overlay)."""

    state: DaemonState
    profile: ProfileId
    profile_name: str
    mode: TeleopMode
    fps: float
    latency_ms: float
    track_ms: float
    classify_ms: float
    policy_ms: float
    hands_tracked: int
    camera_ok: bool
    dropped_frames: int
    errors: int
    model: str = ""  # the hand model in use: full | lite | auto (still probing) | custom
    link: LinkStatus = LinkStatus.NO_ROBOT
    keyed: bool = False
    robot: LinkView | None = None  # what the robot says (None: no robot link at all)
    hold_reason: str = ""  # why the policy's target modes hold ("" when they may engage)

    @property
    def link_text(self) -> str:
        return STATUS_TEXT[self.link]

    @property
    def model_variant(self) -> ModelVariant:
        return MODEL_VARIANTS.get(self.model, ModelVariant.UNKNOWN)

    def heartbeat(self) -> Heartbeat:
        """The wire form, clamped to the protocol's ranges (an as-fast-as-possible replay
        can exceed the fps field's range; a counter can exceed uint32)."""
        lo_fps, hi_fps = FPS
        lo_ms, hi_ms = DURATION_MS

        def ms(value: float) -> float:
            return min(max(value, lo_ms), hi_ms)

        return Heartbeat(
            state=self.state,
            profile=self.profile,
            mode=self.mode,
            fps=min(max(self.fps, lo_fps), hi_fps),
            latency_ms=ms(self.latency_ms),
            track_ms=ms(self.track_ms),
            classify_ms=ms(self.classify_ms),
            policy_ms=ms(self.policy_ms),
            hands_tracked=min(self.hands_tracked, HANDS_TRACKED[1]),
            camera_ok=self.camera_ok,
            dropped_frames=min(self.dropped_frames, UINT32_MAX),
            errors=min(self.errors, UINT32_MAX),
            link=self.link,
            keyed=self.keyed,
            model_variant=self.model_variant,
            **({} if self.robot is None else self.robot.heartbeat_fields()),
        )

    def status_line(self) -> str:
        robot = f"robot={self.link_text}" if self.robot is None else self.robot.summary()
        line = (
            f"{self.state.name.lower()} {self.profile_name} mode={self.mode.name.lower()} "
            f"fps={self.fps:.1f} latency={self.latency_ms:.0f}ms track={self.track_ms:.0f}ms "
            f"hands={self.hands_tracked} camera={'ok' if self.camera_ok else 'FAULT'} "
            f"dropped={self.dropped_frames} errors={self.errors} {robot}"
            + (f" model={self.model}" if self.model else "")
        )
        if self.robot is None and self.link is LinkStatus.NO_ROBOT:
            line += " (holds only)"
        if self.hold_reason:
            line += f" | targets hold: {self.hold_reason}"
        return line if self.keyed else f"{line} | {NO_KEY_WARNING}"


class _NullFlags:
    stop_requested = False

    def take_reload(self) -> bool:
        return False

    def take_estop(self) -> tuple[bool, bool]:
        return False, False


class _NullNotify:
    ready = False

    def notify_ready(self, status: str = "") -> None:
        self.ready = True

    def status(self, text: str) -> None:
        pass

    def stopping(self, status: str = "stopping") -> None:
        pass

    def tick(self, now: float | None = None) -> None:
        pass


class TeleopLoop:
    def __init__(
        self,
        feed: Feed,
        perceive: Perceive,
        policy: TeleopPolicy,
        publisher: Publisher,
        settings: LoopConfig,
        *,
        profile: ProfileId = ProfileId.NONE,
        profile_name: str = "",
        status_interval_s: float = 1.0,
        notifier: Notify | None = None,
        flags: Flags | None = None,
        preview: PreviewSink | None = None,
        recorder: PreviewSink | None = None,
        on_reload: Callable[[TeleopLoop], None] | None = None,
        ready_timeout_s: float = 5.0,
        threaded_perception: bool = False,
        link: RobotLink | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.feed = feed
        self.perceive = perceive
        self.policy = policy
        self.publisher = publisher
        self.settings = settings
        self.profile = profile
        self.profile_name = profile_name
        self.status_interval_s = status_interval_s
        self.notifier: Notify = notifier or _NullNotify()
        self.flags: Flags = flags or _NullFlags()
        self.preview = preview
        self.recorder = recorder  # the MCAP session log (daemon/mcap_sink.py), same hand-over
        self.on_reload = on_reload
        self.ready_timeout_s = ready_timeout_s
        self.clock = clock
        # None: no robot link (tests and tools that look at the daemon's own output); the
        # service always has one, and then only the lease holder's commands go out
        self.link = link
        self._link_status: LinkStatus | None = None
        self._was_holder = link is None  # no link: nothing to become the holder of
        self._last_sent: Commands | None = None
        self.stats = LoopStats()
        self.state = DaemonState.STARTING
        self.mode = TeleopMode.IDLE
        self.errors = 0
        self._last_commands: Commands | None = None
        self._last_stamp_us = 0
        self._last_frame_at: float | None = None  # monotonic time the last frame was processed
        self._last_frame_t = 0.0  # its source time
        self._started = 0.0
        # Perception on its own thread keeps the command rate when a frame takes longer
        # than a command period (daemon/worker.py); the policy stays on this thread.
        self.worker = PerceptionWorker(perceive) if threaded_perception else None
        self._submitted_at = 0.0
        self._robot_heard = False  # the policy was last told the robot is heard
        if link is not None:
            link.add_listener(self._on_robot_state)

    # -- changes from outside (SIGHUP) -----------------------------------------------------

    def swap_policy(self, policy: TeleopPolicy, profile_name: str) -> None:
        """Hand control to ``policy``: the old one's stop goes out first (its clutch lets
        go, its targets hold), then the Heartbeat names the new profile."""
        self.publisher.publish_commands(self.policy.stop(self.policy_time(self.clock())), wall_us())
        self.policy = policy
        self.profile = policy.profile_id
        self.profile_name = profile_name

    def apply_settings(self, settings: LoopConfig, status_interval_s: float) -> None:
        """New rates, timeouts and stop repeats, from the next iteration on."""
        self.settings = settings
        self.status_interval_s = status_interval_s

    # -- one frame ------------------------------------------------------------------------

    def process(self, frame: SourceItem) -> Commands | None:
        """Perception and policy for one frame; None when a stage failed (counted)."""
        begin = time.perf_counter()
        try:
            perceived = self.perceive(frame)
        except Exception as exc:
            return self._failed(frame, exc)
        return self._decide(frame, perceived, begin)

    def _failed(self, frame: SourceItem, error: BaseException) -> None:
        self.errors += 1
        log.error("frame %d failed; it is skipped", frame.index, exc_info=error)
        return None

    def _decide(self, frame: SourceItem, perceived: Perceived, begin: float) -> Commands | None:
        """The policy step for a perceived frame, and the per-frame statistics."""
        t_policy = time.perf_counter()
        try:
            commands = self.policy.step(perceived.observation)
        except Exception as exc:
            return self._failed(frame, exc)
        done = time.perf_counter()
        stats = self.stats
        stats.frames += 1
        stats.track_ms.add(perceived.track_ms)
        stats.classify_ms.add(perceived.classify_ms)
        stats.policy_ms.add((done - t_policy) * 1e3)
        stats.loop_ms.add((done - begin) * 1e3)
        stats.hands_tracked = len(perceived.observation.hands)
        stats.fps.add(self.clock())
        self.mode = commands.mode.mode
        if self.preview is not None or self.recorder is not None:
            status = self.snapshot(self.clock())
            for sink in (self.preview, self.recorder):
                if sink is not None:
                    sink.offer(frame, perceived, commands, status)
        return commands

    def _next_commands(self, deadline: float) -> tuple[SourceItem | None, Commands | None, bool]:
        """Wait until `deadline` for a frame and decide on it: (frame, commands, ended).

        Synchronously, or with a PerceptionWorker: a new frame is taken from the feed only
        when none is in flight, and the loop wakes at the deadline either way, so commands
        keep their rate while a slow frame is tracked."""
        worker = self.worker
        if worker is None:
            frame = self.feed.wait(deadline)
            if frame is None:
                return None, None, self.feed.exhausted
            return frame, self.process(frame), False
        if not worker.busy:
            frame = self.feed.wait(deadline)
            if frame is not None:
                self._submitted_at = time.perf_counter()
                worker.submit(frame)
            elif self.feed.exhausted:
                done = worker.poll()
                if done is None:
                    return None, None, True
                return self._finish(done)
        done = worker.poll(max(0.0, deadline - self.clock()))
        if done is None:
            return None, None, False
        return self._finish(done)

    def _recent(self, frame: SourceItem) -> bool:
        """Commands from a frame captured longer than frame_timeout_s ago (a tracker that
        slow) are not published: the loop keeps sending the stop instead. An
        as-fast-as-possible replay has no real time, so every frame counts."""
        age_s = (wall_us() - frame.stamp_us) / 1e6
        if self.settings.as_fast_as_possible or age_s <= self.settings.frame_timeout_s:
            return True
        self.errors += 1
        log.warning("frame %d is %.0f ms old when decided: stop instead", frame.index, 1e3 * age_s)
        return False

    def _finish(self, done: Done) -> tuple[SourceItem, Commands | None, bool]:
        if done.error is not None:
            return done.frame, self._failed(done.frame, done.error), False
        return done.frame, self._decide(done.frame, done.result, self._submitted_at), False

    # -- reporting ------------------------------------------------------------------------

    def fresh(self, now: float) -> bool:
        """The last frame is recent and the camera reports no fault."""
        return (
            self._last_frame_at is not None
            and now - self._last_frame_at <= self.settings.frame_timeout_s
            and self.feed.camera_ok
        )

    def link_status(self, now: float) -> LinkStatus:
        """HOLDER when there is no link (nothing to ask), else what the robot says."""
        return LinkStatus.HOLDER if self.link is None else self.link.status()

    def _authority(self, now: float) -> LinkStatus:
        """The link's status, logged when it changes."""
        self._check_silence()
        status = self.link_status(now)
        if status is not self._link_status:
            self._log_link(status)
            self._link_status = status
        return status

    def _on_robot_state(self, state: RobotState) -> None:
        """Each RobotState heard (from the link's poll): into the policy, which seeds its
        held targets from it, with whether the robot follows this daemon; into the log."""
        assert self.link is not None
        following = self.link.status() is LinkStatus.HOLDER
        self._robot_heard = True
        self._sync_policy(state, following)
        robot_state = getattr(self.recorder, "robot_state", None)
        if robot_state is not None:
            robot_state(state)

    def _sync_policy(self, state: RobotState | None, following: bool) -> None:
        try:
            self.policy.sync_robot_state(state, in_control=following)
        except Exception as exc:  # a policy bug: its targets stay blocked, the loop goes on
            self.errors += 1
            log.error("robot state not taken by the policy: %s", exc, exc_info=True)
            self.policy.sync_robot_state(None, in_control=False)

    def _poll_robot(self, timeout: float = 0.0) -> None:
        """Take in what the robot sent; tell the policy when the robot falls silent (its
        target modes stop: nothing it measured is recent)."""
        assert self.link is not None
        self.link.poll(timeout)
        self._check_silence()

    def _check_silence(self) -> None:
        """A robot heard before and silent now: the policy is told (its targets from before
        are stale). Also checked right before each decision, so a loop that was frozen
        (SIGSTOP, a stall) never sends a target from before the silence."""
        if self.link is not None and self._robot_heard and not self.link.heard():
            self._robot_heard = False
            self._sync_policy(None, False)

    def _take_the_lease(self, timeout_s: float = ROBOT_WAIT_S) -> None:
        """Before the first frame: hear the robot and take its lease with a hold, so that
        the operator's first gestures already count (a lease taken later releases the
        clutch). Without a robot within `timeout_s` the loop starts anyway (holds only)."""
        if self.link is None:
            return
        deadline = time.monotonic() + timeout_s
        next_hold = 0.0
        while not self.flags.stop_requested and (left := deadline - time.monotonic()) > 0:
            self._poll_robot(min(left, 0.02))
            status = self._authority(self.clock())
            if status is LinkStatus.HOLDER:
                self._was_holder = True
                return
            if status is not LinkStatus.NO_ROBOT and time.monotonic() >= next_hold:
                # stamp 0: no source frame behind these (latency figures leave them out)
                self._send(self.policy.stop(self.policy_time(self.clock())), 0)
                next_hold = time.monotonic() + 1.0 / self.settings.command_rate_hz

    def _holds(self, now: float) -> Commands:
        """Holds that leave the policy alone: its `held()` (a stopped base, mode idle, the
        held targets, which the policy re-seeds from the robot's state while the robot
        does not follow: when they take a free lease, nothing stale moves)."""
        return self.policy.held()

    def _log_link(self, status: LinkStatus) -> None:
        if self.link is None:
            return
        silent = status is LinkStatus.NO_ROBOT and self.link.latest is not None
        text = {
            LinkStatus.NO_ROBOT: f"no robot heard for {self.link.stale_after_s:g} s (the robot "
            "fell silent): sending holds only, no arm target from before"
            if silent
            else "no robot heard (no nonce): sending holds only",
            LinkStatus.HOLDER: "this daemon holds the control lease",
            LinkStatus.FREE: "the robot's lease is free: taking it with a hold",
            LinkStatus.OTHER_OPERATOR: "another operator has control: sending holds only",
            LinkStatus.AWAITING_ZERO: "the robot awaits a zero/hold: clutch released, "
            "the next motion needs a fresh engagement",
        }[status]
        level = logging.INFO if status in (LinkStatus.HOLDER, LinkStatus.FREE) else logging.WARNING
        log.log(level, "robot link: %s", text)

    def snapshot(self, now: float) -> Snapshot:
        stats = self.stats
        return Snapshot(
            state=self.state,
            profile=self.profile,
            profile_name=self.profile_name,
            mode=self.mode,
            fps=stats.fps.rate(now),
            latency_ms=stats.latency_ms.median,
            track_ms=stats.track_ms.median,
            classify_ms=stats.classify_ms.median,
            policy_ms=stats.policy_ms.median,
            hands_tracked=stats.hands_tracked if self.fresh(now) else 0,
            camera_ok=self.fresh(now),
            dropped_frames=self.feed.dropped,
            errors=self.errors + self.feed.errors + self.publisher.errors,
            model=getattr(self.perceive, "model_variant", ""),
            link=self.link_status(now),
            keyed=self.publisher.transport.keyed,
            robot=None if self.link is None else self.link.view(),
            hold_reason=self.policy.hold_reason,
        )

    def policy_time(self, now: float) -> float:
        if self._last_frame_at is None:
            return now - self._started
        return self._last_frame_t + (now - self._last_frame_at)

    def _send(self, commands: Commands, stamp_us: int, *, first: bool = False) -> None:
        """``first``: this frame's commands are on the wire for the first time, the only
        send that says how old a frame is when it goes out (a repeat is older by design)."""
        self.publisher.publish_commands(commands, stamp_us)
        self._last_sent = commands
        self.stats.commands_published += 1
        if first and stamp_us:
            self.stats.latency_ms.add((wall_us() - stamp_us) / 1e3)

    def _heartbeat(self, now: float) -> None:
        self.publisher.publish(self.snapshot(now).heartbeat(), wall_us())
        self.stats.heartbeats += 1

    # -- the loop -------------------------------------------------------------------------

    def run(self) -> int:
        """Run until a signal or the end of a finite source; always ends with a stop.

        0 after an orderly end; 1 after an exception (the stop was sent, one line says
        why). A BaseException that is not an Exception (a fatal signal, SystemExit) is
        raised again after the stop."""
        try:
            return self._run()
        except BaseException as exc:
            return self.fail_safe(exc)

    def _run(self) -> int:
        self._started = now = self.clock()
        last_publish = -math.inf
        next_heartbeat = now
        next_status = now
        pending = False
        fast = self.settings.as_fast_as_possible
        # A new frame's commands may go out early, counted from the last *new* set (not
        # from a repeat): with frames faster than the rate the rate stays fixed, and with
        # frames slower than the rate (a slow tracker) they never wait behind a repeat.
        last_fresh = -math.inf
        self._take_the_lease()
        while not self.flags.stop_requested:
            if self.link is not None:
                self._poll_robot()
            if self.flags.take_reload() and self.on_reload is not None:
                self.on_reload(self)
            engage, reset = self.flags.take_estop()
            if engage:
                log.warning("e-stop engaged by signal")
                self.engage_estop(EStopReason.SIGNAL)
            elif reset:
                log.warning("e-stop reset by signal")
                commands = self.policy.reset_estop(self.policy_time(self.clock()))
                self._last_commands, self._last_stamp_us = commands, wall_us()
                self._send(commands, self._last_stamp_us)
            period = 1.0 / self.settings.command_rate_hz
            now = self.clock()
            deadline = now if fast else max(now, last_publish + period)
            if pending and not fast:  # held by the early rule: wake when it may go out
                deadline = max(now, min(deadline, last_fresh + EARLY_FRACTION * period))
            frame, commands, ended = self._next_commands(deadline)
            if ended:
                break
            if frame is not None and commands is not None and self._recent(frame):
                self._last_commands = commands
                self._last_stamp_us = frame.stamp_us
                self._last_frame_at = self.clock()
                self._last_frame_t = frame.t
                pending = True
            now = self.clock()
            fresh = self.fresh(now)
            self.state = DaemonState.RUNNING if fresh else DaemonState.DEGRADED
            if fresh and not self.notifier.ready:
                self.notifier.notify_ready(self.snapshot(now).status_line())
            elif not self.notifier.ready and now - self._started >= self.ready_timeout_s:
                # Never let a missing camera make systemd kill and restart us in a loop:
                # report ready, degraded, and keep retrying the camera.
                self.notifier.notify_ready(self.snapshot(now).status_line())
            if fast:
                due = pending
            else:
                due = now >= last_publish + period or (
                    pending and now >= last_fresh + EARLY_FRACTION * period
                )
            if due:
                status = self._authority(now)
                holder = status is LinkStatus.HOLDER
                # the lease taken after the operator's gestures were decided, or the robot
                # asking for a zero: release the clutch
                taken = holder and not self._was_holder and self.stats.frames > 0
                release = status is LinkStatus.AWAITING_ZERO or taken
                self._was_holder = holder or status is LinkStatus.AWAITING_ZERO
                if release:  # the clutch lets go: the next motion needs a fresh onset
                    stop = self.policy.stop(self.policy_time(now))
                    self.mode = stop.mode.mode
                    self._last_commands, self._last_stamp_us = stop, wall_us()
                    self._send(stop, self._last_stamp_us)
                elif not holder:
                    self._send(self._holds(now), wall_us())
                elif fresh and self._last_commands is not None:
                    self._send(self._last_commands, self._last_stamp_us, first=pending)
                else:
                    stop = self.policy.stop(self.policy_time(now))
                    self.mode = stop.mode.mode
                    self._send(stop, wall_us())
                last_publish = now
                if pending:
                    last_fresh = now
                pending = False
            if now >= next_heartbeat:
                self._heartbeat(now)
                next_heartbeat = max(next_heartbeat + 1.0 / self.settings.heartbeat_rate_hz, now)
            if now >= next_status:
                line = self.snapshot(now).status_line()
                self.notifier.status(line)
                log.debug("%s", line)
                next_status = now + self.status_interval_s
            self.notifier.tick(now)
        return self.shutdown()

    def shutdown(self) -> int:
        """Stop (zero velocity, valid; targets held), a final heartbeat, then return 0."""
        reason = "signal" if self.flags.stop_requested else "end of source"
        self._stop_on_the_wire(reason)
        log.info(
            "stopped (%s): %d frames, %d command sets, %d dropped, %d errors",
            reason,
            self.stats.frames,
            self.stats.commands_published,
            self.feed.dropped,
            self.errors + self.feed.errors + self.publisher.errors,
        )
        return EXIT_OK

    def fail_safe(self, error: BaseException) -> int:
        """The guard's path: the stop and STOPPING go out first, then one line says what
        happened (the traceback only at debug level). Never raises anything but ``error``."""
        what = f"{type(error).__name__}: {error}".rstrip(": ")
        try:
            self._stop_on_the_wire(f"error: {what}" if isinstance(error, Exception) else what)
        except BaseException:  # the stop itself failed: the endpoint's watchdog is left
            log.debug("the fail-safe stop failed", exc_info=True)
        if not isinstance(error, Exception):
            log.error("stopped the robot: %s", what)
            raise error
        log.error("internal error, stopped the robot and exiting: %s", what)
        log.debug("the error", exc_info=error)
        return EXIT_FAILURE

    def _stop_on_the_wire(self, reason: str) -> None:
        """STOPPING=1, the policy's stop ``stop_repeats`` times, a STOPPING heartbeat. If the
        policy cannot give its stop, a zero base velocity (valid) goes out instead: arm and
        hand targets are then not sent at all, so the robot holds them."""
        now = self.clock()
        self.state = DaemonState.STOPPING
        try:
            self.notifier.stopping(f"stopping ({reason})")
        except Exception:
            log.debug("STOPPING=1 failed", exc_info=True)
        try:
            stop = self.policy.stop(self.policy_time(now))
            self.mode = stop.mode.mode
        except Exception as exc:
            log.warning("the policy has no stop (%s); sending zero base velocity", exc)
            log.debug("the policy's stop failed", exc_info=True)
            stop = None
        for _ in range(self.settings.stop_repeats):
            if stop is not None:
                self._send(stop, wall_us())
            else:
                self.publisher.publish(BaseVelocity(0.0, 0.0, valid=True), wall_us())
        try:
            self._heartbeat(now)
        except Exception:
            log.debug("the STOPPING heartbeat failed", exc_info=True)
        if self.worker is not None:
            self.worker.close(timeout=0.5)  # a frame in flight finishes; nothing is sent

    def engage_estop(self, reason: EStopReason = EStopReason.SIGNAL) -> None:
        """Latch the policy's e-stop and send it now; until the next frame the e-stop set
        (not the commands from before it) is what gets repeated."""
        commands = self.policy.engage_estop(self.policy_time(self.clock()), int(reason))
        self._last_commands, self._last_stamp_us = commands, wall_us()
        self.mode = commands.mode.mode
        self._send(commands, self._last_stamp_us)

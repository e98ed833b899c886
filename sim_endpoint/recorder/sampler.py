"""The endpoint's side of recording: a narrow hook, cheap on the physics loop.

`Endpoint` calls `on_message(msg)` for every command it accepts and `on_tick(endpoint)`
after every physics step. At the recording rate (a physics tick every physics_hz / fps)
this reads the robot state, the applied targets (`RobotController.targets()`) and every
body's pose, decides about episodes (recorder/episodes.py), and hands a `FrameRecord` to
the worker process over a bounded queue without ever waiting: when the worker is behind,
the frame is dropped and counted (an episode start or end is kept and sent with the next
frame). An endpoint stepping as fast as possible has no wall-clock deadline, so there the
hook waits for the worker instead and nothing is dropped. Rendering, encoding and writing
all happen in the worker (recorder/worker.py), a spawned process: a script that builds a
recording endpoint needs the usual ``if __name__ == "__main__":`` guard.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import queue
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Protocol

from gesture_teleop.protocol.messages import Message, ModeState, WatchdogState
from gesture_teleop.sim_endpoint.recorder.config import RecordConfig
from gesture_teleop.sim_endpoint.recorder.episodes import EpisodeTracker
from gesture_teleop.sim_endpoint.recorder.layout import Layout, build_layout
from gesture_teleop.sim_endpoint.recorder.mirror import PoseReader, Poses
from gesture_teleop.sim_endpoint.robots.base import RobotController, RobotReadout

log = logging.getLogger(__name__)


MAX_BATCHED_MESSAGES = 1000  # commands held for the MCAP log between two frames


class RecorderError(RuntimeError):
    """Recording could not start (the worker failed or did not come up)."""


class TickView(Protocol):
    """What the hook reads from the endpoint after a physics step."""

    robot: RobotController
    world: Any  # World: .client, .tick, .scene, .task_success()
    estop: Any  # EStopLatch: .engaged
    config: Any  # EndpointConfig: .physics_hz, .robot, .scene_name

    @property
    def sim_time(self) -> float: ...

    def watchdog_state(self) -> WatchdogState: ...


@dataclass(slots=True)
class FrameRecord:
    frame: int  # frame number since the recorder started (sim time * fps)
    sim_time: float
    wall_ns: int
    state: list[float]
    action: list[float]
    readout: RobotReadout | None  # for the MCAP log's /sim/state (None: no log)
    poses: Poses
    success: bool
    estop: bool
    watchdog: WatchdogState
    episode: int | None  # the episode this frame belongs to (None: not recording)
    episode_frame: int = 0  # frame number since that episode began
    ended: str | None = None  # set on an episode's last frame: its end reason
    messages: list = field(default_factory=list)  # (msg, sim_time, wall_ns) since the last


@dataclass
class RecorderStats:
    frames_sent: int = 0
    frames_dropped: int = 0  # dataset frames lost because the worker was behind
    messages_dropped: int = 0  # MCAP command messages lost with their frame
    episodes_started: int = 0
    worker_failed: bool = False
    summary: dict = field(default_factory=dict)


class Recorder:
    """Built once the endpoint's world exists (`attach()`), closed after the run."""

    def __init__(self, config: RecordConfig) -> None:
        self.config = config
        self.stats = RecorderStats()
        self.tracker = EpisodeTracker(config.episodes)
        self.layout: Layout | None = None
        self._every = 1
        self._blocking = False  # wait for the worker (as fast as possible) instead of dropping
        self._episode: int | None = None
        self._episode_start_frame = 0
        self._pending: deque[tuple] = deque()
        self._messages: list[tuple] = []  # for the MCAP log, sent with the next frame
        self._poses: PoseReader | None = None
        self._next_alive_check = 0.0
        self._process: Any = None
        self._inbox: Any = None
        self._outbox: Any = None

    # -- set-up ---------------------------------------------------------------------------------

    def attach(self, endpoint: TickView, *, start_worker: bool = True) -> Recorder:
        from gesture_teleop.sim_endpoint.recorder.worker import WorkerSpec, run_worker

        cfg = self.config
        physics_hz = endpoint.config.physics_hz
        cfg.check_against(physics_hz)
        self._every = physics_hz // cfg.fps
        self._blocking = not endpoint.config.realtime
        self.layout = build_layout(endpoint.robot, endpoint.world.scene, cfg.image_size)
        self._poses = PoseReader(endpoint.world.client)
        spec = WorkerSpec(config=cfg, layout=self.layout, physics_hz=physics_hz)
        if start_worker:
            ctx = mp.get_context("spawn")  # a fresh interpreter: no PyBullet state inherited
            self._inbox = ctx.Queue(maxsize=cfg.queue_frames)
            self._outbox = ctx.Queue()
            self._process = ctx.Process(
                target=run_worker,
                args=(spec, self._inbox, self._outbox),
                name="gesture-sim-recorder",
                daemon=True,
            )
            self._process.start()
            self._wait_ready(cfg.start_timeout_s)
        return self

    def _wait_ready(self, timeout_s: float) -> None:
        """The worker has built its world and opened its files: frames can flow. Waiting
        here (before the endpoint goes live) keeps the first episode whole."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                reply = self._outbox.get(timeout=0.5)
                break
            except queue.Empty:
                if not self._process.is_alive() or time.monotonic() > deadline:
                    self._process.kill()
                    raise RecorderError("the recorder's worker did not start") from None
        if not reply.get("ready"):
            self._process.join(timeout=5)
            raise RecorderError(f"the recorder could not start: {reply.get('error', reply)}")

    # -- the hook -------------------------------------------------------------------------------

    def on_message(self, msg: Message, sim_time: float) -> None:
        """A command the endpoint accepted (valid and finite)."""
        if isinstance(msg, ModeState):
            self.tracker.on_mode(msg, sim_time)
        if self.config.mcap_path is not None and len(self._messages) < MAX_BATCHED_MESSAGES:
            self._messages.append((msg, sim_time, time.time_ns()))

    def on_tick(self, endpoint: TickView) -> None:
        tick = endpoint.world.tick
        if tick % self._every:
            return
        self._sample(endpoint, tick // self._every)

    def _sample(self, endpoint: TickView, frame: int) -> None:
        layout = self.layout
        assert layout is not None
        robot = endpoint.robot
        t = endpoint.sim_time
        success = self._task_success(endpoint)
        estop = bool(endpoint.estop.engaged)
        decision = self.tracker.update(t, success=success, estop=estop)
        if decision.started:
            self._episode = self.stats.episodes_started
            self._episode_start_frame = frame
            self.stats.episodes_started += 1
        recording = decision.record and self.config.dataset_dir is not None
        if not recording and self.config.mcap_path is None:
            return
        readout = robot.read_state()
        record = FrameRecord(
            frame=frame,
            sim_time=t,
            wall_ns=time.time_ns(),
            state=layout.state(readout),
            action=layout.action(robot.targets()),
            readout=readout if self.config.mcap_path is not None else None,
            poses=self._poses.read(),
            success=success,
            estop=estop,
            watchdog=endpoint.watchdog_state(),
            episode=self._episode if decision.record else None,
            episode_frame=frame - self._episode_start_frame,
            ended=decision.ended.value if decision.ended is not None else None,
            messages=self._messages,
        )
        self._messages = []
        if decision.ended is not None:
            self._episode = None
        must_arrive = decision.started or decision.ended is not None
        self._offer(("frame", record), droppable=not must_arrive)

    @staticmethod
    def _task_success(endpoint: TickView) -> bool:
        """The scene's check as the endpoint last published it (RobotState.task_success, at
        most one state period old): some scenes' checks cost more than the rest of a frame."""
        state = getattr(endpoint, "last_state", None)
        return state.task_success if state is not None else endpoint.world.task_success()

    def _offer(self, item: tuple, *, droppable: bool) -> None:
        if self._inbox is None or self.stats.worker_failed:
            return
        now = time.monotonic()
        if self._process is not None and now >= self._next_alive_check:
            self._next_alive_check = now + 1.0
            if not self._process.is_alive():
                self.stats.worker_failed = True
                log.error("the recorder's worker has exited: recording stopped (the robot runs on)")
                return
        while self._pending:  # an episode boundary the worker has not received yet goes first
            try:
                self._inbox.put_nowait(self._pending[0])
            except queue.Full:
                break
            self._pending.popleft()
        try:
            if self._pending:
                raise queue.Full
            if self._blocking:
                self._put_waiting(item)
            else:
                self._inbox.put_nowait(item)
        except queue.Full:
            if not droppable:
                self._pending.append(item)
            else:
                self.stats.frames_dropped += 1
                self.stats.messages_dropped += len(item[1].messages)
            return
        self.stats.frames_sent += 1

    def _put_waiting(self, item: tuple) -> None:
        while True:
            try:
                self._inbox.put(item, timeout=0.5)
                return
            except queue.Full:
                if not self._process.is_alive():
                    raise

    # -- the end ----------------------------------------------------------------------------------

    def close(self, timeout_s: float = 120.0) -> dict:
        """Finish the running episode (STOPPED), let the worker write everything, and return
        its summary (episodes, frames, successes, drops)."""
        if self._process is None:
            return {}
        deadline = time.monotonic() + timeout_s
        end = self.tracker.stop()
        items = [*list(self._pending), ("close", end.value if end is not None else None)]
        self._pending.clear()
        for item in items:
            while self._process.is_alive():
                try:
                    self._inbox.put(item, timeout=0.5)
                    break
                except queue.Full:
                    if time.monotonic() > deadline:
                        break
        summary: dict = {}
        while True:
            try:
                summary = self._outbox.get(timeout=0.5)
                break
            except queue.Empty:
                if not self._process.is_alive():
                    log.error("the recorder's worker exited without a summary")
                    break
                if time.monotonic() > deadline:
                    log.error("the recorder's worker did not finish in %.0f s", timeout_s)
                    break
        self._process.join(timeout=5)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=5)
        summary = dict(summary)
        summary["frames_dropped"] = self.stats.frames_dropped
        summary["messages_dropped"] = self.stats.messages_dropped
        self.stats.summary = summary
        self._process = None
        return summary

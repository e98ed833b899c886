"""The recorder's worker process: mirror the world, render, encode and write.

It runs in its own process (spawned, so it starts from a clean interpreter, and niced so
it yields the CPU to the physics loop; its queue holds a backlog of poses, so it catches
up when it can) and reads
`FrameRecord`s and messages from the endpoint's bounded queue. For a frame of an episode it
poses its mirror world (recorder/mirror.py), renders every camera and hands the frame to
the LeRobot writer; with an MCAP log it logs every frame's action, state and scene picture.
A failure here ends recording, never the endpoint: the endpoint sees the process gone and
runs on. At "close" it ends a running episode (``stopped``), finishes the files and sends
back a summary.
"""

from __future__ import annotations

import logging
import os
import queue
import traceback
from dataclasses import dataclass

from gesture_teleop.sim_endpoint.recorder.config import RecordConfig
from gesture_teleop.sim_endpoint.recorder.layout import Layout

log = logging.getLogger("gesture-sim.recorder")


@dataclass(frozen=True)
class WorkerSpec:
    config: RecordConfig
    layout: Layout
    physics_hz: int


class Worker:
    def __init__(self, spec: WorkerSpec) -> None:
        from gesture_teleop.sim_endpoint.recorder.lerobot import LeRobotWriter
        from gesture_teleop.sim_endpoint.recorder.mcap_sink import SimMcapLog
        from gesture_teleop.sim_endpoint.recorder.mirror import MirrorWorld

        cfg, layout = spec.config, spec.layout
        self.layout = layout
        self.mirror = MirrorWorld(layout.robot, layout.scene)
        self.dataset = None
        self.mcap = None
        if cfg.dataset_dir is not None:
            self.dataset = LeRobotWriter(
                cfg.dataset_dir,
                layout,
                fps=cfg.fps,
                task=cfg.task,
                keep_failed=cfg.keep_failed,
                video=cfg.video,
            )
        if cfg.mcap_path is not None:
            self.mcap = SimMcapLog(cfg.mcap_path, layout, cfg.jpeg_quality)
        self.episode: int | None = None
        self.frames = 0

    def message(self, msg, sim_time: float, wall_ns: int) -> None:
        if self.mcap is not None:
            self.mcap.message(msg, wall_ns)

    def frame(self, record) -> None:
        self.frames += 1
        for msg, sim_time, wall_ns in record.messages:
            self.message(msg, sim_time, wall_ns)
        if record.episode != self.episode:
            if self.episode is not None:  # the end frame was lost: close it as stopped
                self._end(record, "stopped", success=False)
            if record.episode is not None:
                self._begin(record)
        cameras = self.layout.cameras
        in_episode = self.dataset is not None and self.episode is not None
        images = {}
        if in_episode or self.mcap is not None:
            self.mirror.apply(record.poses)
            wanted = cameras if in_episode else cameras[:1]
            images = {cam.feature: self.mirror.render(cam) for cam in wanted}
        if in_episode:
            self.dataset.add(record.episode_frame, record.state, record.action, images)
        if self.mcap is not None:
            self.mcap.frame(record, images.get(cameras[0].feature))
        if record.ended is not None and self.episode is not None:
            self._end(record, record.ended, success=record.ended == "success")

    def _begin(self, record) -> None:
        self.episode = record.episode
        if self.dataset is not None:
            self.dataset.begin(record.sim_time)
        if self.mcap is not None:
            self.mcap.episode(record.episode, "start", record.wall_ns, record.sim_time)

    def _end(self, record, reason: str, *, success: bool) -> None:
        if self.dataset is not None:
            self.dataset.end(success, reason)
        if self.mcap is not None and self.episode is not None:
            self.mcap.episode(
                self.episode, "end", record.wall_ns, record.sim_time, reason=reason, success=success
            )
        self.episode = None

    def close(self, end_reason: str | None) -> dict:
        summary: dict = {"frames_received": self.frames}
        if self.dataset is not None:
            if self.dataset.recording:
                self.dataset.end(False, end_reason or "stopped")
            summary.update(self.dataset.close())
        if self.mcap is not None:
            self.mcap.close()
            summary["mcap"] = str(self.mcap.log.path)
            summary["mcap_messages"] = self.mcap.log.messages
        self.mirror.close()
        return summary


WORKER_NICENESS = 5  # below the physics loop (and a daemon on the same machine)


def run_worker(spec: WorkerSpec, inbox, outbox) -> None:
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1: errors only (it logs to stderr itself)
    os.nice(WORKER_NICENESS)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s gesture-sim recorder %(message)s")
    worker = None
    parent = os.getppid()
    try:
        worker = Worker(spec)
        outbox.put({"ready": True})
        while True:
            try:
                item = inbox.get(timeout=1.0)
            except queue.Empty:
                if os.getppid() != parent:  # the endpoint died without closing: finish
                    item = ("close", "stopped")
                else:
                    continue
            kind = item[0]
            if kind == "frame":
                worker.frame(item[1])
            elif kind == "close":
                outbox.put(worker.close(item[1]))
                return
    except Exception as exc:
        log.error("recording failed: %s\n%s", exc, traceback.format_exc())
        summary = {"error": f"{type(exc).__name__}: {exc}"}
        if worker is not None:
            try:
                summary.update(worker.close("stopped"))
            except Exception:
                log.debug("closing after a failure failed", exc_info=True)
        outbox.put(summary)
        raise SystemExit(1) from exc

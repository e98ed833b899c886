"""The robot's view: the scene camera rendered by TinyRenderer, JPEG-encoded, sent back.

PyBullet holds the GIL for the whole of ``getCameraImage`` (35-75 ms at 320x240 on this
kind of machine), so rendering on the physics thread or in a thread of its process would
stall the 240 Hz loop and delay commands. The renderer is therefore a child process
(``spawn``, niced) with its own DIRECT world built from the same robot and scene: the
physics thread only copies every body's pose and joint positions into a pipe when a frame
is due and the child is idle (well under a millisecond), and picks finished JPEGs up
without waiting. Frames are never queued: a frame is requested only when the last one is
out, so a slow renderer lowers the rate instead of building up lag.

Rate: at most ``rate_hz``, and at most ``cpu_budget`` of one core for rendering (the
child's CPU time per frame sets the next due time), so the view cannot starve physics.
Nothing is rendered, and the renderer is not even started, while nobody watches: Zenoh
tells the publisher whether a subscriber matches, and LCM view listeners ask once a second
on ``<prefix>VIEW_REQUEST`` (protocol/view.py).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import multiprocessing
import os
import signal
import time

import pybullet as p
from gesture_teleop.protocol.messages import Heartbeat
from gesture_teleop.protocol.view import ViewFrame, wall_us
from gesture_teleop.sim_endpoint.config import ViewConfig

log = logging.getLogger(__name__)

RENDER_NICENESS = 5
Poses = list[tuple[int, tuple, tuple, tuple[float, ...]]]


def body_poses(client: int) -> Poses:
    """Every body's base pose and joint positions (what the renderer needs to mirror)."""
    poses: Poses = []
    for index in range(p.getNumBodies(physicsClientId=client)):
        uid = p.getBodyUniqueId(index, physicsClientId=client)
        pos, orn = p.getBasePositionAndOrientation(uid, physicsClientId=client)
        n = p.getNumJoints(uid, physicsClientId=client)
        states = p.getJointStates(uid, range(n), physicsClientId=client) if n else ()
        poses.append((uid, pos, orn, tuple(s[0] for s in states)))
    return poses


def apply_poses(client: int, poses: Poses) -> None:
    for uid, pos, orn, joints in poses:
        p.resetBasePositionAndOrientation(uid, pos, orn, physicsClientId=client)
        for joint, angle in enumerate(joints):
            p.resetJointState(uid, joint, angle, physicsClientId=client)


def _render_main(robot: str, scene: str, config: ViewConfig, conn) -> None:
    """The renderer process: mirror the poses it is sent, render, encode, send back."""
    import cv2
    from gesture_teleop.sim_endpoint.robots import make_robot
    from gesture_teleop.sim_endpoint.scenes import make_scene
    from gesture_teleop.sim_endpoint.snapshot import render
    from gesture_teleop.sim_endpoint.world import World

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the endpoint decides when we stop
    with contextlib.suppress(OSError):
        os.nice(RENDER_NICENESS)  # physics first on a busy CPU
    world = World(make_robot(robot), make_scene(scene))
    camera = dataclasses.replace(world.scene.camera(), width=config.width, height=config.height)
    params = [cv2.IMWRITE_JPEG_QUALITY, config.jpeg_quality]
    conn.send(("ready", 0.0))
    try:
        while True:
            try:
                poses = conn.recv()
            except (EOFError, OSError):
                break  # the endpoint is gone
            if poses is None:
                break
            begin = time.process_time()
            apply_poses(world.client, poses)
            rgb = render(world.client, camera)
            ok, jpeg = cv2.imencode(".jpg", rgb[:, :, ::-1], params)
            conn.send((jpeg.tobytes() if ok else b"", time.process_time() - begin))
    finally:
        world.close()


class ViewStreamer:
    """Called from the endpoint's physics loop; never blocks it."""

    def __init__(self, config: ViewConfig, robot: str, scene: str, transport) -> None:
        self.config = config
        self.transport = transport
        self._robot, self._scene = robot, scene
        self._proc = None  # started when someone first watches
        self._conn = None
        self._busy = True  # until the renderer says it is ready
        self._watched = False
        self._next_watch_check = 0.0
        self._next_due = 0.0
        self._requested_at = 0.0
        self._stamp_us = 0
        self._seq = 0
        self._heartbeat: tuple[int, float] | None = None  # (stamp_us, monotonic receipt)
        self.frames = 0
        self.render_cpu_s = 0.0
        self.dead = False

    def on_heartbeat(self, msg: Heartbeat) -> None:
        """Keep the newest Heartbeat: the next frame echoes it (the operator's round trip)."""
        if msg.stamp_us > 0:
            self._heartbeat = (msg.stamp_us, time.monotonic())

    def _start(self) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(
            target=_render_main,
            args=(self._robot, self._scene, self.config, child),
            name="gesture-sim-view",
            daemon=True,
        )
        self._proc.start()
        child.close()

    def watched(self, now: float) -> bool:
        """Someone subscribes (Zenoh matching, LCM view requests); checked 4 times a second."""
        if now >= self._next_watch_check:
            self._next_watch_check = now + 0.25
            self._watched = bool(getattr(self.transport, "view_watched", True))
        return self._watched

    def tick(self, client: int) -> None:
        if self.dead:
            return
        now = time.monotonic()
        if self._proc is None:
            if self.watched(now):
                self._start()
            return
        if self._busy:
            if not self._conn.poll():
                if not self._proc.is_alive():
                    self.dead = True
                    log.warning("the view renderer exited (%s): no robot view", self._proc.exitcode)
                return
            try:
                jpeg, cpu_s = self._conn.recv()
            except (EOFError, OSError):
                self.dead = True
                return
            self._busy = False
            if isinstance(jpeg, bytes) and jpeg:
                self.render_cpu_s += cpu_s
                self._publish(jpeg)
            period = 1.0 / self.config.rate_hz
            self._next_due = self._requested_at + max(period, cpu_s / self.config.cpu_budget)
        if now >= self._next_due and self.watched(now):
            self._requested_at = now
            self._stamp_us = wall_us()
            try:
                self._conn.send(body_poses(client))
            except (BrokenPipeError, OSError):
                self.dead = True
                return
            self._busy = True

    def _publish(self, jpeg: bytes) -> None:
        echo_stamp, echo_hold = 0, 0
        if self._heartbeat is not None:
            stamp, received = self._heartbeat
            echo_stamp, echo_hold = stamp, int((time.monotonic() - received) * 1e6)
        self._seq += 1
        frame = ViewFrame(
            jpeg,
            self.config.width,
            self.config.height,
            seq=self._seq,
            stamp_us=self._stamp_us,
            echo_stamp_us=echo_stamp,
            echo_hold_us=echo_hold,
        )
        try:
            self.transport.publish_view(frame)
        except Exception as error:  # a view must never take the control loop down
            log.debug("view publish failed: %s", error)
            return
        self.frames += 1

    def close(self) -> None:
        if self._proc is None:
            return
        with contextlib.suppress(OSError, BrokenPipeError):
            self._conn.send(None)
        self._proc.join(timeout=2.0)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=1.0)
        self._conn.close()

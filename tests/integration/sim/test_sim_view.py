"""The robot's view (sim_endpoint/view.py): real TinyRenderer frames from a renderer process
that mirrors the physics world, JPEG over the transport's view channel, echoing the
operator's Heartbeat; and over LCM beside the commands without disturbing their receivers."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
import uuid
from dataclasses import fields
from pathlib import Path

import cv2
import numpy as np
import pytest
from gesture_teleop.protocol.messages import BaseVelocity, Heartbeat, RejectCounters, RobotState
from gesture_teleop.protocol.transports import open_transport
from gesture_teleop.sim_endpoint.config import EndpointConfig, ViewConfig
from gesture_teleop.sim_endpoint.endpoint import Endpoint

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[3]


def _wait_frames(endpoint: Endpoint, frames: list, count: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while len(frames) < count and time.monotonic() < deadline:
        endpoint.transport.poll(0.0)
        endpoint.tick()
        time.sleep(endpoint.dt)
    assert len(frames) >= count, f"{len(frames)} view frames in {timeout} s"


def test_view_frames_mirror_the_world_and_echo_the_heartbeat() -> None:
    bus = uuid.uuid4().hex
    operator = open_transport("inproc", bus=bus)
    robot_side = open_transport("inproc", bus=bus)
    frames: list = []
    operator.subscribe_view(frames.append)
    config = EndpointConfig(
        robot="husky_vx300", view=ViewConfig(rate_hz=10.0, cpu_budget=1.0), watchdog_ms=1000
    )
    endpoint = Endpoint(config, robot_side)
    states: list[RobotState] = []
    operator.subscribe(states.append, (RobotState,))
    try:
        while not states:  # like a daemon: hear the robot's nonce, echo it (protocol v2)
            endpoint.tick()
            operator.poll()
        nonce = states[-1].nonce
        beat = Heartbeat(seq=1, stamp_us=time.time_ns() // 1000)
        operator.publish(beat, nonce=nonce)
        _wait_frames(endpoint, frames, 1)
        first = frames[-1]
        image = cv2.imdecode(np.frombuffer(first.jpeg, np.uint8), cv2.IMREAD_COLOR)
        assert image.shape == (240, 320, 3) and (first.width, first.height) == (320, 240)
        assert image.std() > 5  # a rendered scene, not a blank frame
        assert first.echo_stamp_us == beat.stamp_us and first.echo_hold_us >= 0
        assert 0 <= first.round_trip_us(time.time_ns() // 1000) < 60_000_000
        stamp = time.time_ns() // 1000
        heard = len(states)
        while len(states) == heard:  # the nonce now (the renderer's start took a while)
            endpoint.tick()
            operator.poll()
        operator.publish(BaseVelocity(seq=0, stamp_us=stamp), nonce=states[-1].nonce)  # zero
        for seq in range(1, 300):  # drive 1.2 s at 1 m/s: the renderer must show the move
            velocity = BaseVelocity(v=1.0, seq=seq, stamp_us=stamp + seq)
            operator.publish(velocity, nonce=states[-1].nonce)
            operator.poll()
            robot_side.poll()
            endpoint.tick()
        assert endpoint.robot.read_state().base_x > 0.5
        seen = len(frames)
        _wait_frames(endpoint, frames, seen + 2)
        moved = cv2.imdecode(np.frombuffer(frames[-1].jpeg, np.uint8), cv2.IMREAD_COLOR)
        assert np.abs(moved.astype(int) - image.astype(int)).mean() > 1.0
        assert [f.seq for f in frames] == sorted({f.seq for f in frames})
        renderer = endpoint.view._proc
        assert renderer.is_alive()
    finally:
        endpoint.close()
        operator.close()
        robot_side.close()
    assert not renderer.is_alive()  # closing the endpoint ends its renderer


def test_cpu_budget_limits_the_frame_rate() -> None:
    bus = uuid.uuid4().hex
    operator = open_transport("inproc", bus=bus)
    frames: list = []
    operator.subscribe_view(frames.append)
    config = EndpointConfig(robot="stretch", view=ViewConfig(rate_hz=30.0, cpu_budget=0.02))
    endpoint = Endpoint(config, open_transport("inproc", bus=bus))
    try:
        _wait_frames(endpoint, frames, 1)  # the renderer is up
        view = endpoint.view
        start, cpu0, n0 = time.monotonic(), view.render_cpu_s, view.frames
        _wait_frames(endpoint, frames, n0 + 3, timeout=120)
        elapsed = time.monotonic() - start
        used = (view.render_cpu_s - cpu0) / elapsed
        rate = (view.frames - n0) / elapsed
        print(f"\nview at a 2 % budget: {rate:.1f} frames/s, {100 * used:.1f} % of a core")
        assert (view.frames - n0) / elapsed < 30.0 / 2  # far below the asked-for rate
        assert used <= 0.02 * 1.5 + 0.01
    finally:
        endpoint.close()
        operator.close()


@pytest.mark.netns
def test_lcm_view_beside_the_commands_costs_receivers_no_rejects(netns, tmp_path) -> None:
    url = "udpm://239.255.76.67:7667?ttl=0"
    sim = netns.popen(
        [str(BIN / "gesture-sim"), "--transport", "lcm", "--lcm-url", url,
         "--robot", "husky_vx300", "--view-cpu", "0.5"],
        stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
    )  # fmt: skip
    counter = (
        "import sys, time\n"
        "from gesture_teleop.protocol.transports import open_transport\n"
        f"t = open_transport('lcm', url={url!r}); n = []\n"
        "t.subscribe_view(n.append); end = time.monotonic() + 15\n"
        "while len(n) < 6 and time.monotonic() < end:\n"
        "    time.sleep(0.05)\n"
        "print(len(n), n[-1].width if n else 0); t.close()\n"
    )
    try:
        recorder = netns.popen(
            [sys.executable, "-m", "gesture_teleop.tools.bus_recorder", "--transport", "lcm",
             "--lcm-url", url, "--out", str(tmp_path / "bus.jsonl"), "--duration", "15"],
            cwd=ROOT, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        count = netns.run(
            [sys.executable, "-c", counter], capture_output=True, text=True, cwd=ROOT
        ).stdout.split()
        # the recorder heard the frames the counter did (it subscribed first): up to 15 s
        # of them, or 6; then its summary
        recorder.send_signal(signal.SIGTERM)
        stderr = recorder.communicate(timeout=30)[1]
    finally:
        sim.terminate()
        sim.wait(timeout=20)
    assert int(count[0]) >= 3 and count[1] == "320", count
    rejects = re.search(r"rejects (RejectCounters\(.*\))", stderr)
    counts = re.findall(r"=(\d+)", rejects.group(1)) if rejects else []
    assert counts == ["0"] * len(fields(RejectCounters)), stderr


def test_nothing_is_rendered_until_someone_watches(tmp_path) -> None:
    from tests.support.zenoh_router import client, local_router

    with local_router(tmp_path) as router:
        robot_side = client(router, "r1")
        config = EndpointConfig(robot="stretch", view=ViewConfig(rate_hz=10.0, cpu_budget=1.0))
        endpoint = Endpoint(config, robot_side)
        viewer = None
        try:
            for _ in range(240):  # one second of ticks, nobody subscribed to gt/r1/view
                endpoint.tick()
                time.sleep(endpoint.dt)
            assert endpoint.view._proc is None and endpoint.view.frames == 0
            viewer = client(router, "r1")
            frames: list = []
            viewer.subscribe_view(frames.append)
            _wait_frames(endpoint, frames, 2)
            assert endpoint.view._proc is not None and endpoint.view._proc.is_alive()
        finally:
            endpoint.close()
            robot_side.close()
            if viewer is not None:
                viewer.close()

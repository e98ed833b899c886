"""A normal start prints only the daemon's own lines: the real `gesture-daemon` on a real
MJPEG-over-HTTP camera (tests/support/mjpeg_server.py, frames of a real hand video), real
MediaPipe, in the test's private network namespace. MediaPipe, LiteRT and TFLite print
about two dozen lines per start and FFmpeg more at every camera reconnect; they go to the
log at DEBUG (daemon/native_log.py), so ``-v`` still shows them."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.support.notify import NotifyListener

pytestmark = [pytest.mark.netns, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[3]
VIDEO = "videos/mediapipe_samples/hand_landmarker_android_test_video.mp4"
PORT = 8091  # inside the test's own namespace
OWN_LINE = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3} (DEBUG|INFO|WARNING|ERROR) \S+: ")


def _camera(netns, shared_data: Path) -> subprocess.Popen:
    argv = [sys.executable, "-m", "tests.support.mjpeg_server", "--video",
            str(shared_data / VIDEO), "--port", str(PORT), "--fps", "15",
            "--max-frames", "40"]  # fmt: skip
    camera = netns.popen(argv, cwd=REPO, stderr=subprocess.PIPE, text=True)
    assert camera.stderr is not None and "serving" in camera.stderr.readline()
    return camera


def _wait_for(path: Path, text: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while text not in path.read_text(errors="replace"):
        assert time.monotonic() < deadline, f"no {text!r}:\n{path.read_text()}"
        time.sleep(0.05)


def _start(netns, tmp_path: Path, *extra: str) -> tuple[subprocess.Popen, Path, NotifyListener]:
    listener = NotifyListener(tmp_path / f"notify{len(extra)}.sock")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("GESTURE_TELEOP_", "NOTIFY"))}
    env.update(NOTIFY_SOCKET=str(listener.path), PYTHONUNBUFFERED="1")
    err = tmp_path / f"stderr{len(extra)}.txt"
    argv = [sys.executable, "-m", "gesture_teleop.daemon.cli", "run", "--transport", "lcm",
            "--lcm-url", f"file://{tmp_path / 'commands.lcmlog'}?mode=w", "--source",
            f"http://127.0.0.1:{PORT}/stream.mjpg", "--profile", "husky_vx300", "--no-mirror",
            "--no-fetch", "--model-variant", "lite", *extra]  # fmt: skip
    with err.open("w") as handle:
        daemon = netns.popen(argv, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=handle)
    return daemon, err, listener


def test_a_normal_start_and_a_camera_reconnect_print_only_our_lines(
    netns, tmp_path, shared_data
) -> None:
    camera = _camera(netns, shared_data)
    daemon, err, listener = _start(netns, tmp_path)
    try:
        listener.wait_for("READY=1", 90)
        _wait_for(err, "running:", 30)
        time.sleep(1.0)  # tracking frames: the native first-frame warnings come now
        camera.kill()  # the camera goes away ...
        camera.wait(timeout=10)
        _wait_for(err, "camera fault", 20)
        time.sleep(1.0)  # ... FFmpeg fails to reconnect a few times ...
        camera = _camera(netns, shared_data)  # ... and comes back
        _wait_for(err, "camera ok", 30)
        time.sleep(0.5)
        daemon.send_signal(signal.SIGTERM)
        assert daemon.wait(timeout=20) == 0
    finally:
        camera.kill()
        listener.close()
    lines = err.read_text(errors="replace").splitlines()
    foreign = [line for line in lines if not OWN_LINE.match(line)]
    assert foreign == [], foreign
    assert any("running:" in line for line in lines)
    assert len(lines) <= 12, lines  # config, running, camera fault/ok, stopped, ...


def test_verbose_shows_what_the_native_libraries_print(netns, tmp_path, shared_data) -> None:
    camera = _camera(netns, shared_data)
    daemon, err, listener = _start(netns, tmp_path, "-v")
    try:
        listener.wait_for("READY=1", 90)
        daemon.send_signal(signal.SIGTERM)
        assert daemon.wait(timeout=20) == 0
    finally:
        camera.kill()
        listener.close()
    text = err.read_text(errors="replace")
    assert "XNNPACK" in text and "LiteRT" in text  # MediaPipe's inference stack, as printed
    assert "DEBUG gesture_teleop" in text  # and our own debug lines

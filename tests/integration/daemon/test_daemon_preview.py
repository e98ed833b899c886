"""The preview in a real headless Chromium: the page loads, the MJPEG stream shows
annotated frames, and a screenshot is not blank."""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import time
import urllib.request
from pathlib import Path

import cv2
import numpy as np
import pytest
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.tools.tracegen import HandSpec, Trace
from PIL import Image

CHROMIUM = shutil.which("chromium")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def chromium(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    profile = tmp_path / f"chromium-profile-{time.monotonic_ns()}"
    return subprocess.run(
        [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


def wait_http(url: str, timeout: float) -> bytes:
    deadline = time.monotonic() + timeout
    while True:
        try:
            with urllib.request.urlopen(url, timeout=2) as response:
                return response.read()
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def mjpeg_frames(url: str, count: int) -> list[np.ndarray]:
    frames = []
    with urllib.request.urlopen(url, timeout=5) as stream:
        assert stream.headers["Content-Type"].startswith("multipart/x-mixed-replace")
        while len(frames) < count:
            line = stream.readline()
            if line.lower().startswith(b"content-length:"):
                length = int(line.split(b":")[1])
                stream.readline()
                jpeg = stream.read(length)
                frames.append(cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR))
    return frames


@pytest.mark.skipif(CHROMIUM is None, reason="Debian package chromium is not installed")
def test_preview_page_in_headless_chromium(start_daemon, tmp_path: Path) -> None:
    trace = Trace(fps=30)
    # The index tip rests on the stretch menu's "lift" button for longer than the 2 s dwell.
    # The camera faces the operator (the default): the preview is a mirror view, so "lift"
    # (x 0.26-0.46 as the operator sees it) is at camera x 0.54-0.74 in the raw trace.
    trace.move(2.6, right=HandSpec(Gesture.POINTING_UP, (0.645, 0.35), to=(0.635, 0.35)))
    trace.move(2.0, right=HandSpec(Gesture.POINTING_UP, (0.7, 0.35), to=(0.5, 0.5)),
               left=HandSpec(Gesture.OPEN_PALM, (0.25, 0.55)))  # fmt: skip
    path = trace.write_jsonl(tmp_path / "stretch.jsonl")
    port = free_port()
    daemon = start_daemon(
        "--source", str(path), "--loop-source", "--profile", "stretch",
        "--preview-port", str(port), notify=False,
    )  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    page = wait_http(base + "/", timeout=20).decode()
    assert "<img" in page and "/stream.mjpg" in page

    # The stream itself: distinct, decodable, annotated 640x480 frames.
    frames = mjpeg_frames(base + "/stream.mjpg", 6)
    assert all(f is not None and f.shape == (480, 640, 3) for f in frames)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.1  # it moves

    # Dwell progress on the hovered button, then the button selected (Subsystem.LIFT).
    seen, deadline = [], time.monotonic() + 10
    while time.monotonic() < deadline and not any(st["selected"] & 2 for st in seen):
        seen.append(json.loads(wait_http(base + "/status.json", timeout=5)))
        time.sleep(0.1)
    assert any(st["hover_button"] == 1 and 0 < st["dwell_progress"] < 1 for st in seen)
    assert any(st["selected"] & 2 for st in seen), seen[-1]
    assert seen[-1]["image_flipped"] is True

    shot = tmp_path / "preview.png"
    result = chromium(
        tmp_path, "--window-size=1100,560", "--virtual-time-budget=3000",
        f"--screenshot={shot}", base + "/",
    )  # fmt: skip
    assert shot.is_file(), result.stderr[-2000:]
    pixels = np.asarray(Image.open(shot).convert("RGB"), dtype=np.float64)
    assert pixels.shape[0] >= 500 and pixels.shape[1] >= 1000
    stream_region = pixels[20:380, 20:500]  # where the <img> is laid out
    assert stream_region.std() > 20, "the stream area is blank"
    assert len(np.unique(stream_region.reshape(-1, 3), axis=0)) > 200  # drawn, not a flat fill

    dom = chromium(tmp_path, "--virtual-time-budget=3000", "--dump-dom", base + "/").stdout
    assert "gesture-teleop preview" in dom
    assert ">stretch<" in dom and ">MENU<" in dom  # status filled from /status.json
    assert "PointingUp" in dom and "base v=" in dom
    assert "continue" in dom  # the menu buttons from the stretch profile
    code, _, err = daemon.stop()
    assert code == 0, err


def test_preview_binds_localhost_only(start_daemon, tmp_path: Path) -> None:
    trace = Trace(fps=30)
    trace.nothing(1.0)
    path = trace.write_jsonl(tmp_path / "empty.jsonl")
    port = free_port()
    daemon = start_daemon("--source", str(path), "--loop-source", "--preview-port", str(port),
                          notify=False)  # fmt: skip
    wait_http(f"http://127.0.0.1:{port}/status.json", timeout=20)
    out = subprocess.run(["ss", "-ltnH", f"sport = :{port}"], capture_output=True, text=True)
    listening = out.stdout.split()
    assert f"127.0.0.1:{port}" in listening, out.stdout
    code, _, _ = daemon.stop()
    assert code == 0

"""The units set MemoryDenyWriteExecute=yes: both programs must work under that filter.

tests/support/mdwe.py installs the seccomp rules systemd uses for the setting (no W+X
mmap, no mprotect to PROT_EXEC, no SHM_EXEC), then execs the program. The daemon (real
MediaPipe, both trackers' landmarkers, the pose model, the preview's JPEG encoder) drives
the endpoint (PyBullet, TinyRenderer snapshots) over real LCM in a private namespace.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import pytest

REPO = Path(__file__).resolve().parents[3]
MDWE = [sys.executable, str(REPO / "tests/support/mdwe.py")]
BIN = Path(sys.executable).parent
URL = "udpm://239.255.76.67:7667?ttl=0"
FINGER_VIDEO = "videos/dex_retargeting/human_hand_video.mp4"
PROBE = """
import ctypes, mmap
out = []
try:
    mmap.mmap(-1, 4096, prot=mmap.PROT_READ | mmap.PROT_WRITE | mmap.PROT_EXEC)
    out.append("wx-allowed")
except PermissionError:
    out.append("wx-refused")
libc = ctypes.CDLL(None, use_errno=True)
libc.mmap.restype = ctypes.c_void_p
libc.mmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int, ctypes.c_int,
                      ctypes.c_int, ctypes.c_long]
libc.mprotect.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
page = libc.mmap(None, 4096, 3, 0x22, -1, 0)  # PROT_READ|PROT_WRITE, MAP_PRIVATE|ANONYMOUS
out.append("exec-refused" if libc.mprotect(page, 4096, 5) != 0 else "exec-allowed")
out.append("read-ok" if libc.mprotect(page, 4096, 1) == 0 else "read-refused")
print(" ".join(out))
"""


def test_the_filter_refuses_writable_executable_memory() -> None:
    plain = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True)
    assert plain.stdout.split() == ["wx-allowed", "exec-allowed", "read-ok"], plain.stderr
    filtered = subprocess.run([*MDWE, sys.executable, "-c", PROBE], capture_output=True, text=True)
    assert filtered.stdout.split() == ["wx-refused", "exec-refused", "read-ok"], filtered.stderr


def _clip(shared_data: Path, out: Path, frames: int = 45) -> Path:
    capture = cv2.VideoCapture(str(shared_data / FINGER_VIDEO))
    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"MJPG"), 30, (640, 360))
    for _ in range(frames):
        ok, image = capture.read()
        assert ok
        writer.write(cv2.resize(image, (640, 360)))
    writer.release()
    capture.release()
    return out


def _wait_line(proc: subprocess.Popen, text: str, timeout: float) -> str:
    """Read the process's output until a line contains `text`; what was read."""
    seen, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        seen.append(line)
        if text in line:
            return "".join(seen)
    raise AssertionError(f"no {text!r} from the endpoint: {''.join(seen)[-2000:]}")


@pytest.mark.netns
@pytest.mark.parametrize(("profile", "robot"), [("kinova_rh8d", "kinova_rh8d"),
                                                 ("stretch", "stretch")])  # fmt: skip
def test_daemon_drives_the_endpoint_under_the_filter(
    netns, shared_data: Path, tmp_path: Path, profile: str, robot: str
) -> None:
    clip = _clip(shared_data, tmp_path / "clip.avi")
    sim = netns.popen(
        [*MDWE, str(BIN / "gesture-sim"), "--transport", "lcm", "--lcm-url", URL,
         "--robot", robot, "--duration", "60", "--snapshot-every", "1",
         "--snapshot-dir", str(tmp_path / "snapshots")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    # The robot first: a daemon takes the robot's lease and releases its clutch when it
    # first hears it, so the operator's gestures count from then on (docs/PROTOCOL.md).
    started = [_wait_line(sim, " in scene ", 60)]
    daemon = netns.run(
        [*MDWE, str(BIN / "gesture-daemon"), "run", "--transport", "lcm", "--lcm-url", URL,
         "--source", str(clip), "--as-fast-as-possible", "--profile", profile, "--preview-port",
         "18091", "--no-fetch"],
        capture_output=True, text=True, timeout=90, check=False,
    )  # fmt: skip
    time.sleep(0.5)  # the last commands and the stop reach the endpoint
    sim.send_signal(signal.SIGTERM)
    sim_log, _ = sim.communicate(timeout=30)
    sim_log = started[0] + sim_log
    assert daemon.returncode == 0, daemon.stderr[-2000:]
    finished = r"stopped \(end of source\): 45 frames, \d+ command sets, \d+ dropped, 0 errors"
    assert re.search(finished, daemon.stderr), daemon.stderr[-2000:]
    assert sim.returncode == 0, sim_log[-2000:]
    applied = re.search(r"(\d+) commands applied", sim_log)
    assert applied and int(applied.group(1)) > 30, sim_log[-2000:]
    assert len(list((tmp_path / "snapshots").glob("*.png"))) >= 2

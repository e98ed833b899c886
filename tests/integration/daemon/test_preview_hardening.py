"""The preview server against real sockets (issue 12 §6), a real daemon in a private network
namespace with a raw-socket client (tests/support/http_probe.py) beside it: only Host
headers that name the server are answered (DNS rebinding), idle sockets are closed after
the client timeout, connections beyond max_clients are refused without a thread, and a
client that goes away is neither a traceback nor a hiccup of the command stream."""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from gesture_teleop.protocol.messages import BaseVelocity

from tests.integration.daemon.conftest import REPO, read_lcm_log

pytestmark = pytest.mark.netns

PORT = 8765
MAX_CLIENTS = 4
TIMEOUT_S = 1.0


@pytest.fixture
def preview_daemon(netns, tmp_path: Path, husky_trace: Path):
    log_path = tmp_path / "commands.lcmlog"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("GESTURE_TELEOP_", "NOTIFY"))}
    env.update(
        PYTHONUNBUFFERED="1",
        GESTURE_TELEOP_PREVIEW_ALLOWED_HOSTS="robot-edge.local",
        GESTURE_TELEOP_PREVIEW_MAX_CLIENTS=str(MAX_CLIENTS),
        GESTURE_TELEOP_PREVIEW_CLIENT_TIMEOUT_S=str(TIMEOUT_S),
    )
    argv = [
        sys.executable, "-m", "gesture_teleop.daemon.cli",
        "--transport", "lcm", "--lcm-url", f"file://{log_path}?mode=w",
        "--source", str(husky_trace), "--loop-source", "--preview-port", str(PORT),
    ]  # fmt: skip
    err_path = tmp_path / "daemon.err"
    with err_path.open("w") as err:
        proc = netns.popen(argv, env=env, cwd=REPO, stdout=subprocess.DEVNULL, stderr=err)
    deadline = time.monotonic() + 30
    while probe(netns, "get", "--path", "/status.json").get("status") != 200:
        assert proc.poll() is None and time.monotonic() < deadline, err_path.read_text()
        time.sleep(0.3)
    yield proc, log_path, err_path
    proc.terminate()
    assert proc.wait(timeout=10) == 0, err_path.read_text()


def probe(netns, *args: str) -> dict:
    cmd = [sys.executable, "-m", "tests.support.http_probe", *args, "--port", str(PORT)]
    done = netns.run(cmd, cwd=REPO, capture_output=True, text=True, check=False, timeout=30)
    return json.loads(done.stdout) if done.returncode == 0 else {"error": done.stderr}


def threads_of(pid: int) -> int:
    status = Path(f"/proc/{pid}/status").read_text()
    return int(next(line.split()[1] for line in status.splitlines() if line.startswith("Threads")))


def test_only_host_headers_naming_the_server_are_answered(preview_daemon, netns) -> None:
    allowed = [
        f"127.0.0.1:{PORT}",
        f"localhost:{PORT}",
        f"LOCALHOST:{PORT}",
        f"[::1]:{PORT}",
        f"robot-edge.local:{PORT}",
    ]
    refused = [
        f"evil.example:{PORT}",  # a DNS-rebinding page's own name
        f"127.0.0.1.evil.example:{PORT}",
        f"127.0.0.1:{PORT + 1}",  # the right name on another port
        "127.0.0.1",  # no port: port 80
        f"localhost:{PORT}x",
        f"robot-edge.local.:{PORT}x",
    ]
    for path in ("/status.json", "/frame.jpg", "/"):
        for host in allowed:
            result = probe(netns, "get", "--path", path, "--host", host)
            assert result["status"] == 200 and result["length"] > 0, (path, host, result)
        for host in refused:
            assert probe(netns, "get", "--path", path, "--host", host)["status"] == 403, host
        assert probe(netns, "get", "--path", path, "--no-host")["status"] == 403


def test_idle_sockets_time_out_and_cannot_exhaust_the_server(preview_daemon, netns) -> None:
    proc, _, err_path = preview_daemon
    time.sleep(0.5)
    before = threads_of(proc.pid)
    # 10 idle connections: max_clients get a thread and are closed after the timeout, the
    # rest are refused at once (503) without one
    result = probe(netns, "idle", "--count", "10", "--wait", str(3 * TIMEOUT_S))
    assert result["refused"] == 10 - MAX_CLIENTS, result
    assert result["open"] == 0, result  # an idle socket does not hold a thread forever
    closed = result["closed_after"]
    assert len(closed) == MAX_CLIENTS, result
    assert all(TIMEOUT_S - 0.1 <= t <= TIMEOUT_S + 1.0 for t in closed), result
    assert probe(netns, "get")["status"] == 200  # the slots are free again

    cmd = [sys.executable, "-m", "tests.support.http_probe", "idle", "--count", "60"]
    cmd += ["--wait", "2.0", "--port", str(PORT)]
    many = netns.popen(cmd, cwd=REPO, stdout=subprocess.PIPE)
    time.sleep(0.8)
    during = threads_of(proc.pid)
    out, _ = many.communicate(timeout=30)
    assert json.loads(out)["refused"] >= 60 - MAX_CLIENTS
    assert during - before <= MAX_CLIENTS + 1, (before, during)  # bounded, whatever N
    assert proc.poll() is None and "Traceback" not in err_path.read_text()


def test_clients_that_go_away_are_no_traceback_and_no_hiccup(preview_daemon, netns) -> None:
    proc, log_path, err_path = preview_daemon
    start = time.time()
    for path in ("/frame.jpg", "/stream.mjpg", "/status.json", "/"):
        assert probe(netns, "abandon", "--path", path, "--count", "15") == {"sent": 15}
    end = time.time()
    assert probe(netns, "get")["status"] == 200
    assert proc.poll() is None
    text = err_path.read_text()
    assert "Traceback" not in text and "BrokenPipe" not in text and "Exception" not in text, text
    times = [t for t, m in read_lcm_log(log_path) if isinstance(m, BaseVelocity) and t >= start]
    window = [t for t in times if t <= end]
    gaps = [b - a for a, b in itertools.pairwise(window)]
    assert len(window) / (end - start) > 24  # ~30 Hz commands while the clients came and went
    assert max(gaps) < 0.25  # never a gap that would trip the robot's watchdog

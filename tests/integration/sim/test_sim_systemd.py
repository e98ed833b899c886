"""gesture-sim under systemd's Type=notify contract: READY, WATCHDOG from the loop, STOPPING."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time

from tests.support.notify import NotifyListener

SIM = [sys.executable, "-m", "gesture_teleop.sim_endpoint.cli"]


def test_sim_notifies_ready_watchdog_and_stopping(tmp_path) -> None:
    listener = NotifyListener(tmp_path / "notify.sock")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NOTIFY", "WATCHDOG"))}
    env.update(NOTIFY_SOCKET=str(listener.path), WATCHDOG_USEC="400000")
    # inproc: a real endpoint process with no network peer; only the notify socket matters.
    proc = subprocess.Popen(
        [*SIM, "--transport", "inproc", "--robot", "stretch", "--realtime"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        ready = listener.wait_for("READY=1", timeout=60)
        end = time.monotonic() + 10
        pings: list[float] = []
        while len(pings) < 8 and time.monotonic() < end:
            time.sleep(0.05)
            pings = [t for t in listener.times("WATCHDOG=1") if t >= ready]
        assert len(pings) >= 8, listener.messages
        gaps = sorted(b - a for a, b in itertools.pairwise(pings))
        # Half of WATCHDOG_USEC is 0.2 s: a loaded machine may ping late, never much early.
        assert gaps[0] > 0.15 and gaps[len(gaps) // 2] < 0.35, gaps
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0, proc.stderr.read()
        listener.wait_for("STOPPING=1", timeout=2)
        # no key: commands are not authenticated, and the status says so loudly
        assert any("NO KEY" in text for text in listener.texts("STATUS=")), listener.messages
    finally:
        if proc.poll() is None:
            proc.kill()
        listener.close()


def test_sim_with_a_bad_key_file_exits_2_with_one_line(tmp_path) -> None:
    loose = tmp_path / "key"
    loose.write_bytes(os.urandom(32))
    loose.chmod(0o644)
    for key, words in ((loose, "lets others read"), (tmp_path / "missing", "not found")):
        proc = subprocess.run(
            [*SIM, "--transport", "inproc", "--robot", "stretch", "--key-file", str(key)],
            capture_output=True,
            text=True,
            timeout=60,
        )
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        assert proc.returncode == 2 and len(lines) == 1 and words in lines[0], proc.stderr

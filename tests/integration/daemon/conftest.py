"""Helpers for tests that run the real `gesture-daemon` process.

Commands are captured with LCM's own ``file://`` provider (a real LCM stack writing an
event log) and decoded with the protocol's codec, so no network namespace is needed;
sd_notify goes to a datagram socket that the test binds itself.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import lcm
import pytest
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.protocol.lcm_codec import LcmCodec
from gesture_teleop.tools.tracegen import HandSpec, Trace

from tests.support.notify import NotifyListener

REPO = Path(__file__).resolve().parents[3]
DAEMON = [sys.executable, "-m", "gesture_teleop.daemon.cli"]
STALLING = REPO / "tests" / "support" / "stalling_daemon.py"


def stalling_daemon(after_s: float) -> list[str]:
    """The daemon with a trace that blocks ``after_s`` after its first record (the main
    loop hangs in its feed): tests/support/stalling_daemon.py."""
    return [sys.executable, str(STALLING), str(after_s)]


def read_lcm_log(path: Path) -> list[tuple[float, object]]:
    """(log timestamp in s, decoded message) for every event of an LCM log."""
    events = []
    log = lcm.EventLog(str(path), "r")
    for event in log:
        msg, _ = LcmCodec.decode(event.data)
        events.append((event.timestamp / 1e6, msg))
    log.close()
    return events


@dataclass
class Daemon:
    proc: subprocess.Popen
    log_path: Path
    notify: NotifyListener | None

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 5.0) -> tuple[int, float, str]:
        begin = time.monotonic()
        self.proc.send_signal(sig)
        try:
            _, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
        return self.proc.returncode, time.monotonic() - begin, err

    def messages(self, kind: type) -> list:
        return [m for _, m in read_lcm_log(self.log_path) if isinstance(m, kind)]

    def events(self, kind: type) -> list[tuple[float, object]]:
        return [(t, m) for t, m in read_lcm_log(self.log_path) if isinstance(m, kind)]


@pytest.fixture
def start_daemon(tmp_path: Path):
    started: list[Daemon] = []

    def start(
        *args: str,
        env: dict | None = None,
        notify: bool = True,
        watchdog_usec: int = 0,
        program: list[str] = DAEMON,
    ):
        log_path = tmp_path / f"commands{len(started)}.lcmlog"
        environ = {
            k: v for k, v in os.environ.items() if not k.startswith(("GESTURE_TELEOP_", "NOTIFY"))
        }
        environ["PYTHONUNBUFFERED"] = "1"
        listener = None
        if notify:
            listener = NotifyListener(tmp_path / f"notify{len(started)}.sock")
            environ["NOTIFY_SOCKET"] = str(listener.path)
            if watchdog_usec:
                environ["WATCHDOG_USEC"] = str(watchdog_usec)
        environ.update(env or {})
        argv = [
            *program,
            "--transport",
            "lcm",
            "--lcm-url",
            f"file://{log_path}?mode=w",
            *args,
        ]
        proc = subprocess.Popen(
            argv,
            env=environ,
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        daemon = Daemon(proc, log_path, listener)
        started.append(daemon)
        return daemon

    yield start
    for daemon in started:
        if daemon.proc.poll() is None:
            daemon.proc.kill()
            daemon.proc.communicate()
        if daemon.notify is not None:
            daemon.notify.close()


@pytest.fixture(scope="session")
def husky_trace(tmp_path_factory) -> Path:
    """3 s: no hand, a left fist rising (husky base forward), an open right palm."""
    trace = Trace(fps=30)
    trace.nothing(0.5)
    trace.hold(0.5, left=HandSpec(Gesture.CLOSED_FIST, (0.3, 0.6)))
    trace.move(1.0, left=HandSpec(Gesture.CLOSED_FIST, (0.3, 0.6), to=(0.3, 0.45)))
    trace.hold(1.0, right=HandSpec(Gesture.OPEN_PALM, (0.7, 0.5)))
    return trace.write_jsonl(tmp_path_factory.mktemp("traces") / "husky.jsonl")

"""sd_notify through a datagram socket bound by the test, and the watchdog schedule."""

from __future__ import annotations

import logging
import socket
from pathlib import Path

import pytest
from gesture_teleop.common import notify as sd
from gesture_teleop.daemon.logsetup import setup_logging, under_systemd


@pytest.fixture
def notify_socket(tmp_path: Path):
    path = tmp_path / "notify.sock"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(path))
    sock.settimeout(1.0)
    yield path, sock
    sock.close()


def received(sock: socket.socket) -> list[str]:
    messages = []
    sock.settimeout(0.05)
    while True:
        try:
            messages.append(sock.recv(4096).decode())
        except TimeoutError:
            return messages


def test_watchdog_interval_is_half_of_watchdog_usec() -> None:
    assert sd.watchdog_interval({"WATCHDOG_USEC": "2000000"}, pid=5) == 1.0
    assert sd.watchdog_interval({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": "5"}, pid=5) == 1.0
    assert sd.watchdog_interval({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": "6"}, pid=5) is None
    assert sd.watchdog_interval({"WATCHDOG_USEC": "0"}, pid=5) is None
    assert sd.watchdog_interval({}, pid=5) is None


def test_notifier_messages_through_systemd_python(notify_socket, monkeypatch) -> None:
    path, sock = notify_socket
    monkeypatch.setenv("NOTIFY_SOCKET", str(path))
    environ = {"NOTIFY_SOCKET": str(path), "WATCHDOG_USEC": "400000"}
    notifier = sd.Notifier(environ)
    assert notifier.has_systemd_python
    assert notifier.watchdog_s == pytest.approx(0.2)
    notifier.notify_ready("running")
    notifier.notify_ready("again")  # READY is sent once
    notifier.status("fps=30")
    notifier.tick(now=10.0)
    notifier.tick(now=10.1)  # not due yet
    notifier.tick(now=10.2)
    notifier.stopping("bye")
    assert received(sock) == [
        "READY=1\nSTATUS=running",
        "STATUS=fps=30",
        "WATCHDOG=1",
        "WATCHDOG=1",
        "STOPPING=1\nSTATUS=bye",
    ]


def test_builtin_notify_when_systemd_python_is_missing(notify_socket, monkeypatch, caplog) -> None:
    path, sock = notify_socket
    monkeypatch.setattr(sd, "load_notify", lambda: (sd._builtin_notify, False))
    monkeypatch.setattr(sd, "_warned_missing", False)
    monkeypatch.setenv("NOTIFY_SOCKET", str(path))
    with caplog.at_level(logging.WARNING):
        notifier = sd.Notifier({"NOTIFY_SOCKET": str(path)})
    assert "systemd-python is not installed" in caplog.text
    notifier.notify_ready()
    assert received(sock) == ["READY=1"]


def test_no_notify_socket_means_no_messages(notify_socket) -> None:
    _, sock = notify_socket
    notifier = sd.Notifier({})
    notifier.notify_ready()
    notifier.tick(0.0)
    assert not notifier.enabled and notifier.watchdog_s is None
    assert received(sock) == []


def test_journal_under_systemd_stderr_otherwise() -> None:
    assert under_systemd({"INVOCATION_ID": "abc"})
    assert under_systemd({"JOURNAL_STREAM": "8:1234"})
    assert not under_systemd({})
    root = logging.getLogger()
    try:
        assert setup_logging("info", {"INVOCATION_ID": "abc"}) == "journal"
        handlers = [h for h in root.handlers if getattr(h, "_gesture_teleop", False)]
        assert [type(h).__name__ for h in handlers] == ["JournalHandler"]
        assert setup_logging("debug", {}) == "stderr"
        handlers = [h for h in root.handlers if getattr(h, "_gesture_teleop", False)]
        assert [type(h).__name__ for h in handlers] == ["StreamHandler"]
    finally:
        for h in [h for h in root.handlers if getattr(h, "_gesture_teleop", False)]:
            root.removeHandler(h)
        root.setLevel(logging.WARNING)

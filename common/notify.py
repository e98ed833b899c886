"""systemd integration: sd_notify (READY, STATUS, WATCHDOG, STOPPING) and the watchdog clock.

Shared by `gesture-daemon` and `gesture-sim`. Uses systemd-python (``systemd.daemon.notify``,
the ``systemd`` extra). When it is not installed the program still runs: a built-in sd_notify
(one datagram to ``$NOTIFY_SOCKET``) takes over, and this is said once in the log.

The watchdog is pinged **from the main loop** (``Notifier.tick``) at half of
``$WATCHDOG_USEC``, so a hung loop really trips ``WatchdogSec=``.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Callable, Mapping

log = logging.getLogger(__name__)


def _builtin_notify(state: str) -> bool:
    address = os.environ.get("NOTIFY_SOCKET", "")
    if not address:
        return False
    if address.startswith("@"):
        address = "\0" + address[1:]  # abstract namespace
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC) as sock:
        try:
            sock.sendto(state.encode(), address)
        except OSError:
            return False
    return True


_warned_missing = False


def warn_missing_once() -> None:
    """Say once per process that systemd-python is missing (notify and journal share it)."""
    global _warned_missing
    if not _warned_missing:
        _warned_missing = True
        log.warning(
            "systemd-python is not installed: built-in sd_notify, logging to stderr "
            "(for the journal install the `systemd` extra: pip install 'gesture-teleop[systemd]')"
        )


def load_notify() -> tuple[Callable[[str], bool], bool]:
    """The notify function and whether it comes from systemd-python."""
    try:
        from systemd import daemon as sd_daemon
    except ImportError:
        return _builtin_notify, False
    return sd_daemon.notify, True


def watchdog_interval(environ: Mapping[str, str], pid: int) -> float | None:
    """Half of ``WATCHDOG_USEC`` in seconds, or None when the watchdog is off or not ours."""
    usec = environ.get("WATCHDOG_USEC", "")
    if not usec.isdigit() or int(usec) == 0:
        return None
    owner = environ.get("WATCHDOG_PID", "")
    if owner.isdigit() and int(owner) != pid:
        return None
    return int(usec) / 2e6


class Notifier:
    """sd_notify for one daemon run. All methods are cheap no-ops outside systemd."""

    def __init__(self, environ: Mapping[str, str] | None = None) -> None:
        environ = os.environ if environ is None else environ
        self.enabled = bool(environ.get("NOTIFY_SOCKET"))
        self._notify, self.has_systemd_python = load_notify()
        if not self.has_systemd_python:
            warn_missing_once()
        self.watchdog_s = watchdog_interval(environ, os.getpid()) if self.enabled else None
        self._next_ping = 0.0
        self.ready = False

    def send(self, state: str) -> None:
        if self.enabled:
            self._notify(state)

    def notify_ready(self, status: str = "") -> None:
        if not self.ready:
            self.ready = True
            self.send("READY=1" + (f"\nSTATUS={status}" if status else ""))
            self._next_ping = 0.0

    def status(self, text: str) -> None:
        self.send(f"STATUS={text}")

    def stopping(self, status: str = "stopping") -> None:
        self.send(f"STOPPING=1\nSTATUS={status}")

    def reloading(self) -> None:
        self.send("RELOADING=1")

    def reloaded(self) -> None:
        self.send("READY=1")

    def tick(self, now: float | None = None) -> None:
        """Ping the watchdog when it is due. Call once per main-loop iteration."""
        if self.watchdog_s is None:
            return
        now = time.monotonic() if now is None else now
        if now >= self._next_ping:
            self.send("WATCHDOG=1")
            # Keep the schedule (no drift by loop lateness) unless we fell a period behind.
            planned = self._next_ping + self.watchdog_s
            self._next_ping = planned if planned > now else now + self.watchdog_s

"""Signals as flags the main loop reads: SIGTERM/SIGINT stop, SIGHUP reloads,
SIGUSR1 engages the e-stop, SIGUSR2 resets it (``systemctl kill -s USR1 gesture-daemon``).

Handlers only set flags; all work happens in the loop (never inside a handler).

Fatal signals (SIGABRT, systemd's ``WatchdogSignal=`` for a hung loop, and SIGQUIT) would
kill the process with no stop on the wire. Their handler raises :class:`FatalSignal`
instead, in the main thread, out of whatever it was doing (a stalled loop's sleep
included): the loop's guard sends the stop and STOPPING, then the service re-raises the
signal with its default action, so the exit status still says which signal it was.
"""

from __future__ import annotations

import os
import signal
from types import FrameType

FATAL_SIGNALS = (signal.SIGABRT, signal.SIGQUIT)


class FatalSignal(BaseException):
    """Raised by the handler of a fatal signal; not an Exception, so no stage swallows it."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(f"fatal signal {signal.Signals(signum).name}")

    def reraise(self) -> None:
        """Die of the signal, with its default action (after the stop went out)."""
        signal.signal(self.signum, signal.SIG_DFL)
        os.kill(os.getpid(), self.signum)


class SignalFlags:
    def __init__(self) -> None:
        self.stop_requested = False
        self.stop_signal = 0
        self.reload_requested = False
        self.estop_requested = False
        self.estop_reset_requested = False
        self._previous: dict[int, object] = {}

    def install(self) -> SignalFlags:
        for sig in (signal.SIGTERM, signal.SIGINT):
            self._previous[sig] = signal.signal(sig, self._on_stop)
        self._previous[signal.SIGHUP] = signal.signal(signal.SIGHUP, self._on_reload)
        self._previous[signal.SIGUSR1] = signal.signal(signal.SIGUSR1, self._on_estop)
        self._previous[signal.SIGUSR2] = signal.signal(signal.SIGUSR2, self._on_estop_reset)
        for sig in FATAL_SIGNALS:
            self._previous[sig] = signal.signal(sig, self._on_fatal)
        return self

    def restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)  # type: ignore[arg-type]
        self._previous.clear()

    def take_reload(self) -> bool:
        requested, self.reload_requested = self.reload_requested, False
        return requested

    def take_estop(self) -> tuple[bool, bool]:
        """(engage, reset) requested since the last call."""
        engage, reset = self.estop_requested, self.estop_reset_requested
        self.estop_requested = self.estop_reset_requested = False
        return engage, reset

    def _on_estop(self, signum: int, frame: FrameType | None) -> None:
        self.estop_requested = True

    def _on_estop_reset(self, signum: int, frame: FrameType | None) -> None:
        self.estop_reset_requested = True

    def _on_stop(self, signum: int, frame: FrameType | None) -> None:
        self.stop_requested = True
        self.stop_signal = signum

    def _on_reload(self, signum: int, frame: FrameType | None) -> None:
        self.reload_requested = True

    def _on_fatal(self, signum: int, frame: FrameType | None) -> None:
        for sig in FATAL_SIGNALS:  # a second one while stopping: die at once
            signal.signal(sig, signal.SIG_DFL)
        raise FatalSignal(signum)

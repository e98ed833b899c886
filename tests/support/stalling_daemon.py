"""`gesture-daemon` whose landmark trace stops delivering: a hung main loop, for real.

    python tests/support/stalling_daemon.py SECONDS [gesture-daemon arguments...]

The real daemon (its CLI, service, feed and loop, unchanged), except that a ``*.jsonl``
source is a :class:`StallingTraceSource`: ``SECONDS`` after its first record it blocks in
``read()`` for good, as a source on a stuck device or a hung network share would. A paced
trace is read on the main loop's thread, so the loop hangs inside its feed: the systemd
watchdog pings stop, and a fatal signal (systemd's WatchdogSignal) interrupts the read,
so the loop's guard sends the stop before the process dies of the signal.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from gesture_teleop.daemon import cli, sources


class StallingTraceSource(sources.TraceSource):
    """A trace that blocks in ``read()`` once ``stall_after_s`` have passed since the
    first record (counted across the reopenings of ``--loop-source``)."""

    stall_after_s = 0.0
    first_read_at: float | None = None

    def read(self) -> sources.TraceRecord | None:
        now = time.monotonic()
        cls = StallingTraceSource
        if cls.first_read_at is None:
            cls.first_read_at = now
        elif now - cls.first_read_at >= cls.stall_after_s:
            while True:  # blocked, as on a device that never answers
                time.sleep(3600)
        return super().read()


def open_stalling(spec: str | Path, **options: Any) -> sources.FrameSource:
    if str(spec).endswith(".jsonl"):
        return StallingTraceSource(spec, **options)
    return real_open_source(spec, **options)


real_open_source = sources.open_source

if __name__ == "__main__":
    StallingTraceSource.stall_after_s = float(sys.argv[1])
    sources.open_source = open_stalling  # what daemon/service.py opens the source with
    sys.exit(cli.main(sys.argv[2:]))

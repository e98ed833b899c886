"""Logging: the systemd journal when running under systemd, stderr otherwise."""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Mapping

FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


class CurrentStderr:
    """Writes to whatever ``sys.stderr`` is at the time: while daemon/native_log.py points
    fd 2 elsewhere, it points ``sys.stderr`` at the real stderr, and our lines go there."""

    def write(self, text: str) -> int:
        return sys.stderr.write(text)

    def flush(self) -> None:
        sys.stderr.flush()


def under_systemd(environ: Mapping[str, str]) -> bool:
    """systemd sets ``INVOCATION_ID`` for every unit and ``JOURNAL_STREAM`` when
    stdout/stderr go to the journal."""
    return bool(environ.get("INVOCATION_ID") or environ.get("JOURNAL_STREAM"))


def setup_logging(level: str = "info", environ: Mapping[str, str] | None = None) -> str:
    """Configure the root logger once; returns "journal" or "stderr"."""
    environ = os.environ if environ is None else environ
    root = logging.getLogger()
    for installed in list(root.handlers):
        if getattr(installed, "_gesture_teleop", False):
            root.removeHandler(installed)
    target = "stderr"
    handler: logging.Handler
    missing_journal = False
    if under_systemd(environ):
        try:
            from systemd.journal import JournalHandler
        except ImportError:
            missing_journal = True
            handler = logging.StreamHandler(CurrentStderr())
        else:
            handler = JournalHandler(SYSLOG_IDENTIFIER="gesture-daemon")
            handler.setFormatter(logging.Formatter("%(name)s: %(message)s"))
            target = "journal"
    else:
        handler = logging.StreamHandler(CurrentStderr())
    if target == "stderr":
        handler.setFormatter(logging.Formatter(FORMAT))
    handler._gesture_teleop = True  # type: ignore[attr-defined]  # ours: removed on re-setup
    root.addHandler(handler)
    root.setLevel(level.upper())
    if missing_journal:
        from gesture_teleop.common.notify import warn_missing_once

        warn_missing_once()
    return target


def set_level(level: str) -> None:
    logging.getLogger().setLevel(level.upper())

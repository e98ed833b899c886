"""What MediaPipe, LiteRT, TFLite, absl, OpenCV and FFmpeg print goes to our log, at DEBUG.

MediaPipe 1.x, LiteRT and TFLite write straight to the process's stderr (fd 2) from C++:
five lines per landmarker built, two absl warnings on its first frames, one line per
landmarker closed; about two dozen lines on every start. No setting reaches them from
Python or from the environment in mediapipe 1.2.3 (GLOG_minloglevel, GLOG_stderrthreshold,
TF_CPP_MIN_LOG_LEVEL, ABSL_MIN_LOG_LEVEL were tried: no effect; ``MpSetLoggingCallback``
adds an absl sink but does not silence stderr, and LiteRT/TFLite do not log through absl).

So :func:`quiet_native` points fd 2 at a temporary file while the code that prints runs
(building a landmarker, its first frames, closing it) and logs the captured lines through
the ``gesture_teleop.native`` logger when it leaves: at DEBUG, or WARNING for a line that
looks like an error (absl's ``E``/``F`` prefix, ``ERROR``, ``FATAL``, ``Check failed``). It
is scoped rather than process-wide so that a native crash anywhere else still reaches the
terminal or the journal. Our own log lines never go through fd 2 while it is redirected:
``sys.stderr`` points at the real stderr for the time (the log handler writes to whatever
``sys.stderr`` is, see daemon/logsetup.py).

FFmpeg (inside OpenCV) and OpenCV's own logger have switches, set by :func:`configure`
before the first capture is opened: ``OPENCV_FFMPEG_LOGLEVEL=-8`` (quiet) and OpenCV's log
level ERROR. With ``-v`` / ``--log-level debug`` nothing is redirected or silenced.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import re
import sys
import tempfile
import threading
from collections.abc import Iterator

log = logging.getLogger("gesture_teleop.native")

_ERROR_LINE = re.compile(r"^[EF]\d{4} |\bERROR\b|\bFATAL\b|Check failed|terminate called")

_lock = threading.Lock()
_enabled = True
_depth = 0
_saved_fd: int | None = None
_capture = None
_saved_stderr = None
_real_stderr: io.TextIOWrapper | None = None


def configure(*, verbose: bool) -> None:
    """Before the trackers and the source are built: ``verbose`` keeps everything as the
    libraries print it; otherwise native output is captured and FFmpeg/OpenCV are quiet."""
    global _enabled
    _enabled = not verbose
    if verbose:
        return
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # AV_LOG_QUIET; read on first open
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")  # read when OpenCV loads
    cv2 = sys.modules.get("cv2")  # not imported for it: a trace source never loads OpenCV
    if cv2 is not None:
        with contextlib.suppress(Exception):  # an OpenCV without the logging module
            cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)


def level_of(line: str) -> int:
    return logging.WARNING if _ERROR_LINE.search(line) else logging.DEBUG


def _real() -> io.TextIOWrapper:
    """A text stream on a copy of the original fd 2, made once, before any redirection."""
    global _real_stderr
    if _real_stderr is None:
        _real_stderr = io.TextIOWrapper(
            os.fdopen(os.dup(2), "wb", buffering=0), line_buffering=True, errors="replace"
        )
    return _real_stderr


def _enter() -> None:
    global _depth, _saved_fd, _capture, _saved_stderr
    with _lock:
        _depth += 1
        if _depth > 1:
            return
        real = _real()
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        _capture = tempfile.TemporaryFile()  # noqa: SIM115 (closed in _exit)
        _saved_fd = os.dup(2)
        os.dup2(_capture.fileno(), 2)
        if _is_fd2(sys.stderr):  # (under a test's capture, sys.stderr is not fd 2)
            _saved_stderr, sys.stderr = sys.stderr, real


def _exit() -> list[str]:
    global _depth, _saved_fd, _capture, _saved_stderr
    with _lock:
        _depth -= 1
        if _depth > 0 or _capture is None or _saved_fd is None:
            return []
        os.dup2(_saved_fd, 2)
        os.close(_saved_fd)
        _saved_fd = None
        if _saved_stderr is not None:
            sys.stderr, _saved_stderr = _saved_stderr, None
        _capture.seek(0)
        text = _capture.read().decode(errors="replace")
        _capture.close()
        _capture = None
    return [line for line in text.splitlines() if line.strip()]


def _is_fd2(stream) -> bool:
    try:
        return stream.fileno() == 2
    except (AttributeError, OSError, ValueError):
        return False


@contextlib.contextmanager
def quiet_native() -> Iterator[None]:
    """Native stderr output inside goes to the log (see the module docstring)."""
    if not _enabled:
        yield
        return
    _enter()
    try:
        yield
    finally:
        for line in _exit():
            log.log(level_of(line), "%s", line)

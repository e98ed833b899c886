"""daemon/native_log.py: what native code writes to fd 2 inside quiet_native() becomes our
DEBUG log lines (WARNING for error-looking ones); our own log lines are never captured."""

from __future__ import annotations

import logging
import os
import threading

import pytest
from gesture_teleop.daemon import native_log
from gesture_teleop.daemon.logsetup import CurrentStderr


@pytest.fixture(autouse=True)
def _quiet_mode():
    native_log.configure(verbose=False)
    yield
    native_log.configure(verbose=False)


def test_native_output_is_logged_not_printed(capfd, caplog) -> None:
    caplog.set_level(logging.DEBUG, logger="gesture_teleop.native")
    with native_log.quiet_native():
        os.write(2, b"INFO: [environment.cc:36] Creating LiteRT environment\n")
        os.write(2, b"W0000 00:00:1.0 1 calculator.cc:81] a warning\n")
        os.write(2, b"E0000 00:00:1.0 1 graph.cc:12] Check failed: something\n")
    assert capfd.readouterr().err == ""
    records = [(r.getMessage(), r.levelno) for r in caplog.records]
    assert records == [
        ("INFO: [environment.cc:36] Creating LiteRT environment", logging.DEBUG),
        ("W0000 00:00:1.0 1 calculator.cc:81] a warning", logging.DEBUG),
        ("E0000 00:00:1.0 1 graph.cc:12] Check failed: something", logging.WARNING),
    ]
    os.write(2, b"after\n")  # fd 2 is back
    assert capfd.readouterr().err == "after\n"


def test_our_own_lines_are_not_captured(capfd) -> None:
    """The daemon's handler writes to the current sys.stderr, which is the real stderr
    while fd 2 is redirected (here: pytest's fd capture stands in for the terminal)."""
    logger = logging.getLogger("test.native_log.own")
    handler = logging.StreamHandler(CurrentStderr())
    logger.addHandler(handler)
    logger.propagate = False
    try:
        with native_log.quiet_native():
            logger.warning("our line")
            os.write(2, b"native line\n")
    finally:
        logger.removeHandler(handler)
    err = capfd.readouterr().err
    assert "our line" in err and "native line" not in err


def test_verbose_passes_everything_through(capfd, caplog) -> None:
    native_log.configure(verbose=True)
    with native_log.quiet_native():
        os.write(2, b"INFO: straight through\n")
    assert capfd.readouterr().err == "INFO: straight through\n"
    assert not [r for r in caplog.records if r.name == "gesture_teleop.native"]


def test_overlapping_scopes_from_threads_capture_everything(capfd, caplog) -> None:
    caplog.set_level(logging.DEBUG, logger="gesture_teleop.native")
    inside = threading.Barrier(3)

    def work(name: str) -> None:
        with native_log.quiet_native():
            inside.wait(timeout=10)
            os.write(2, f"line from {name}\n".encode())
            inside.wait(timeout=10)

    threads = [threading.Thread(target=work, args=(f"t{i}",)) for i in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert capfd.readouterr().err == ""
    assert sorted(r.getMessage() for r in caplog.records) == [
        "line from t0",
        "line from t1",
        "line from t2",
    ]


@pytest.mark.parametrize(
    ("line", "level"),
    [
        ("INFO: Created TensorFlow Lite XNNPACK delegate for CPU.", logging.DEBUG),
        ("F0000 00:00:1 2 x.cc:1] Check failed: ok", logging.WARNING),
        ("[mjpeg @ 0x1] ERROR: broken frame", logging.WARNING),
        ("WARNING: Logging before InitGoogle() is written to STDERR", logging.DEBUG),
    ],
)
def test_error_looking_lines_are_warnings(line: str, level: int) -> None:
    assert native_log.level_of(line) == level

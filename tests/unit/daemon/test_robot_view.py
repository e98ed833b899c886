"""The preview's robot view: newest frame only, round trip from the frame's echo."""

from __future__ import annotations

import time

from gesture_teleop.daemon.preview.robotview import RobotView
from gesture_teleop.protocol.view import ViewFrame


def test_round_trip_is_the_echo_age_minus_the_robots_hold() -> None:
    view = RobotView("r1")
    assert view.status()["rtt_ms"] is None and view.latest() == (0, b"")
    now = time.time_ns() // 1000
    for i in range(5):  # the Heartbeat left 40 ms ago; the robot held it 25 ms
        view.on_frame(ViewFrame(b"\xff\xd8jpeg%d\xff\xd9" % i, 320, 240, seq=i + 1,
                                echo_stamp_us=now - 40_000, echo_hold_us=25_000))  # fmt: skip
    status = view.status()
    assert 15 <= status["rtt_ms"] < 40  # 15 ms + the time this test took
    assert status["frames"] == 5 and (status["width"], status["height"]) == (320, 240)
    assert view.latest() == (5, b"\xff\xd8jpeg4\xff\xd9")
    view.on_frame(ViewFrame(b"\xff\xd8x\xff\xd9", 320, 240, seq=9))  # no echo: no sample
    assert view.status()["rtt_samples"] == 5

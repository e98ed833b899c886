"""The robot's view on the preview page: the newest frame and the measured round trip.

``on_frame`` is called by the transport's receive thread (protocol/view.py), never by the
main loop: the view costs the control path nothing. It keeps the newest JPEG only.
Round trip: operator Heartbeat -> robot -> view frame back, from the frame's echo (the
Heartbeat's stamp is this host's clock, the robot's hold time is subtracted).
"""

from __future__ import annotations

import statistics
import threading
import time
from collections import deque
from typing import Any

from gesture_teleop.protocol.view import ViewFrame, wall_us

RTT_SAMPLES = 30
MAX_RTT_US = 30_000_000  # an echo older than this is not this session's (clock step, replay)


class RobotView:
    def __init__(self, robot_name: str = "") -> None:
        self.robot_name = robot_name
        self._cond = threading.Condition()
        self._jpeg = b""
        self._size = (0, 0)
        self.frames = 0
        self._arrivals: deque[float] = deque(maxlen=20)
        self._rtt_us: deque[int] = deque(maxlen=RTT_SAMPLES)

    def on_frame(self, frame: ViewFrame) -> None:
        rtt = frame.round_trip_us(wall_us())
        with self._cond:
            self._jpeg = frame.jpeg
            self._size = (frame.width, frame.height)
            self.frames += 1
            self._arrivals.append(time.monotonic())
            if rtt is not None and rtt < MAX_RTT_US:
                self._rtt_us.append(rtt)
            self._cond.notify_all()

    def latest(self) -> tuple[int, bytes]:
        with self._cond:
            return self.frames, self._jpeg

    def status(self) -> dict[str, Any]:
        with self._cond:
            arrivals = list(self._arrivals)
            rtt = sorted(self._rtt_us)
            frames, size = self.frames, self._size
        now = time.monotonic()
        fps = (len(arrivals) - 1) / (arrivals[-1] - arrivals[0]) if len(arrivals) > 2 else 0.0
        return {
            "robot": self.robot_name,
            "frames": frames,
            "width": size[0],
            "height": size[1],
            "fps": round(fps, 2),
            "age_s": round(now - arrivals[-1], 3) if arrivals else None,
            "rtt_ms": round(statistics.median(rtt) / 1000, 2) if rtt else None,
            "rtt_max_ms": round(rtt[-1] / 1000, 2) if rtt else None,
            "rtt_samples": len(rtt),
        }

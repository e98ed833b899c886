"""Perception off the loop thread, one frame at a time, never queued.

When tracking a frame takes longer than a command period (the full hand model with two
hands is ~54 ms on a 2-core board), a loop that waits for it cannot keep its fixed
command rate. `PerceptionWorker` runs `perceive(frame)` on one thread of its own (MediaPipe
releases the GIL while it infers), so the loop keeps publishing at its rate: the newest
commands while they are fresh, the policy's stop when they are not.

It holds at most one frame: `submit` refuses a frame while one is in flight, so the feed
keeps only the newest frame (and counts the rest as dropped) exactly as it does for a
slow synchronous loop. The policy still runs on the loop thread, in frame order.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Any

from gesture_teleop.daemon.perception.types import SourceItem

log = logging.getLogger(__name__)


@dataclass(slots=True)
class Done:
    frame: SourceItem
    result: Any = None  # what perceive returned
    error: BaseException | None = None


class PerceptionWorker:
    def __init__(self, perceive, name: str = "perception") -> None:
        self._perceive = perceive
        self._cond = threading.Condition()
        self._frame: SourceItem | None = None
        self._done: Done | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    @property
    def busy(self) -> bool:
        with self._cond:
            return self._frame is not None

    def submit(self, frame: SourceItem) -> bool:
        """Start perceiving `frame`; False (nothing happens) while another is in flight."""
        with self._cond:
            if self._frame is not None or self._closed:
                return False
            self._frame = frame
            self._cond.notify_all()
            return True

    def poll(self, timeout: float = 0.0) -> Done | None:
        """The finished frame, if any, waiting up to `timeout` s for it."""
        with self._cond:
            if self._done is None and timeout > 0:
                self._cond.wait_for(lambda: self._done is not None or self._closed, timeout)
            done, self._done = self._done, None
            return done

    def close(self, timeout: float = 1.0) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._thread.join(timeout)

    def _run(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._frame is not None or self._closed)
                if self._closed:
                    return
                frame = self._frame
            assert frame is not None
            try:
                done = Done(frame, result=self._perceive(frame))
            except Exception as exc:  # counted and logged by the loop
                done = Done(frame, error=exc)
            with self._cond:
                self._done = done
                self._frame = None
                self._cond.notify_all()

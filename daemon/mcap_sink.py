"""`gesture-daemon run --record-mcap FILE`: the operator's side of a session as MCAP.

A sink like the preview's: the loop calls `offer()` with references once per decided frame
(no copy, no encoding on the hot path); a writer thread turns them into messages and writes
them. The hand-over queue is bounded: when the writer is late the newest offer is dropped
and counted, the loop never waits.

Channels (JSON with a JSON Schema each, camera as foxglove.CompressedImage):

* ``/daemon/hands``: per tracked hand its 21 landmarks (normalized image x, y, z),
  handedness and score, and its gesture (debounced and raw) with the classifier's score;
* ``/daemon/gestures``: the debounced gesture and score per side (for a state plot);
* ``/daemon/mode``: the policy's ModeState (mode, subsystems, menu hover and dwell);
* ``/daemon/command/<Type>``: the command set the policy decided for the frame;
* ``/daemon/status``: fps, latency, stage times, hands, camera state, drops, and what the
  robot says (link status, lease holder, silence, why the targets hold);
* ``/daemon/camera``: the operator camera, JPEG, at most ``image_fps``;
* ``/daemon/robot_state``: every RobotState the daemon's robot link heard (the loop calls
  `robot_state()` from the link's listener: daemon/loop.py).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from pathlib import Path
from typing import Any

from gesture_teleop.protocol.jsonform import message_to_dict
from gesture_teleop.protocol.jsonschema import message_schema
from gesture_teleop.protocol.mcaplog import McapLog, finite_json
from gesture_teleop.protocol.messages import COMMAND_TYPES, ModeState, RobotState

log = logging.getLogger(__name__)

_NUMBER = {"type": "number"}
_GESTURE = {"type": "string"}
HANDS_SCHEMA = {
    "type": "object",
    "title": "gesture_teleop.Hands",
    "properties": {
        "frame_index": {"type": "integer"},
        "t": _NUMBER,
        "image_width": {"type": "integer"},
        "image_height": {"type": "integer"},
        "hands": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "handedness": {"type": "string", "enum": ["Left", "Right"]},
                    "score": _NUMBER,
                    "gesture": _GESTURE,
                    "gesture_score": _NUMBER,
                    "raw_gesture": _GESTURE,
                    "landmarks": {
                        "type": "array",
                        "items": {"type": "array", "items": _NUMBER},
                    },
                },
            },
        },
    },
}
GESTURES_SCHEMA = {
    "type": "object",
    "title": "gesture_teleop.Gestures",
    "properties": {
        "left": _GESTURE,
        "left_score": _NUMBER,
        "right": _GESTURE,
        "right_score": _NUMBER,
    },
}
STATUS_SCHEMA = {
    "type": "object",
    "title": "gesture_teleop.DaemonStatus",
    "properties": {
        "state": {"type": "string"},
        "profile": {"type": "string"},
        "mode": {"type": "string"},
        "fps": _NUMBER,
        "latency_ms": _NUMBER,
        "track_ms": _NUMBER,
        "classify_ms": _NUMBER,
        "policy_ms": _NUMBER,
        "hands_tracked": {"type": "integer"},
        "camera_ok": {"type": "boolean"},
        "dropped_frames": {"type": "integer"},
        "errors": {"type": "integer"},
        "log_dropped": {"type": "integer"},
        # what the robot says (daemon/robotlink.LinkView); "" / null without a robot link
        "link": {"type": "string"},
        "lease": {"type": "string"},
        "robot_silent_s": {"type": ["number", "null"]},
        "hold_reason": {"type": "string"},
    },
}


class McapSink:
    def __init__(
        self,
        path: Path,
        *,
        profile_name: str = "",
        image_fps: float = 10.0,
        jpeg_quality: int = 75,
        queue_size: int = 32,
    ) -> None:
        self.path = Path(path)
        self.profile_name = profile_name
        self.image_period_s = 1.0 / image_fps if image_fps > 0 else None
        self.jpeg_quality = jpeg_quality
        self.dropped = 0
        self.written_frames = 0
        self._queue: queue.Queue = queue.Queue(maxsize=queue_size)
        self._log = McapLog(self.path, profile="gesture-teleop", library="gesture-daemon")
        self._next_image = 0.0
        self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
        self._closed = False
        self._register()

    def _register(self) -> None:
        log_ = self._log
        log_.channel("/daemon/hands", HANDS_SCHEMA["title"], HANDS_SCHEMA)
        log_.channel("/daemon/gestures", GESTURES_SCHEMA["title"], GESTURES_SCHEMA)
        log_.channel("/daemon/mode", "gesture_teleop.ModeState", message_schema(ModeState))
        log_.channel("/daemon/status", STATUS_SCHEMA["title"], STATUS_SCHEMA)
        for kind in COMMAND_TYPES:
            if kind is not ModeState:
                name = kind.__name__
                log_.channel(
                    f"/daemon/command/{name}", f"gesture_teleop.{name}", message_schema(kind)
                )
        log_.channel("/daemon/robot_state", "gesture_teleop.RobotState", message_schema(RobotState))
        log_.image_channel("/daemon/camera")

    def start(self) -> McapSink:
        self._thread.start()
        return self

    # -- called from the daemon's threads (cheap) -----------------------------------------------

    def offer(self, frame: Any, perceived: Any, commands: Any, status: Any) -> None:
        self._put(("frame", time.time_ns(), frame, perceived, commands, status))

    def robot_state(self, state: RobotState) -> None:
        """Hook for the robot link: log a RobotState the daemon accepted."""
        self._put(("state", time.time_ns(), state))

    def _put(self, item: tuple) -> None:
        if self._closed:
            return
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    # -- the writer thread ----------------------------------------------------------------------

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            try:
                if item[0] == "frame":
                    self._write_frame(*item[1:])
                else:
                    self._write_state(*item[1:])
            except Exception:
                log.exception("MCAP log: a message could not be written")

    def _write_state(self, t_ns: int, state: RobotState) -> None:
        self._log.write("/daemon/robot_state", t_ns, finite_json(message_to_dict(state)))

    def _write_frame(self, t_ns: int, frame: Any, perceived: Any, commands: Any, status) -> None:
        obs = perceived.observation
        hands = []
        sides: dict[str, tuple[str, float]] = {}
        for hand in obs.hands:
            hands.append(
                {
                    "handedness": hand.handedness,
                    "score": float(hand.score),
                    "gesture": str(hand.gesture),
                    "gesture_score": float(hand.gesture_score),
                    "raw_gesture": str(hand.raw_gesture),
                    "landmarks": [[float(v) for v in point] for point in hand.landmarks],
                }
            )
            sides[hand.handedness] = (str(hand.gesture), float(hand.gesture_score))
        width, height = obs.image_size
        self._log.write(
            "/daemon/hands",
            t_ns,
            finite_json(
                {
                    "frame_index": int(obs.index),
                    "t": float(obs.t),
                    "image_width": int(width),
                    "image_height": int(height),
                    "hands": hands,
                }
            ),
        )
        left, right = sides.get("Left", ("None", 0.0)), sides.get("Right", ("None", 0.0))
        self._log.write(
            "/daemon/gestures",
            t_ns,
            {"left": left[0], "left_score": left[1], "right": right[0], "right_score": right[1]},
        )
        self._log.write("/daemon/mode", t_ns, finite_json(message_to_dict(commands.mode)))
        for msg in (commands.estop, commands.base, commands.arm, commands.gripper, commands.hand):
            if msg is not None:
                topic = f"/daemon/command/{type(msg).__name__}"
                self._log.write(topic, t_ns, finite_json(message_to_dict(msg)))
        self._write_status(t_ns, status)
        self._write_image(t_ns, getattr(frame, "image", None))
        self.written_frames += 1

    def _write_status(self, t_ns: int, status: Any) -> None:
        body = {
            "state": status.state.name,
            "profile": status.profile_name or self.profile_name,
            "mode": status.mode.name,
            "fps": status.fps,
            "latency_ms": status.latency_ms,
            "track_ms": status.track_ms,
            "classify_ms": status.classify_ms,
            "policy_ms": status.policy_ms,
            "hands_tracked": status.hands_tracked,
            "camera_ok": status.camera_ok,
            "dropped_frames": status.dropped_frames,
            "errors": status.errors,
            "log_dropped": self.dropped,
        }
        robot = getattr(status, "robot", None)
        body["link"] = getattr(status, "link_text", "") if robot is None else robot.status.name
        body["lease"] = "" if robot is None else robot.lease
        body["robot_silent_s"] = None if robot is None else robot.silent_s
        body["hold_reason"] = getattr(status, "hold_reason", "")
        self._log.write("/daemon/status", t_ns, finite_json(body))

    def _write_image(self, t_ns: int, image: Any) -> None:
        if image is None or self.image_period_s is None:
            return
        now = t_ns / 1e9
        if now < self._next_image:
            return
        self._next_image = now + self.image_period_s
        import cv2

        ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if ok:
            self._log.write_image("/daemon/camera", t_ns, jpeg.tobytes(), "jpeg", "camera")

    def close(self, timeout_s: float = 10.0) -> None:
        """Write what is queued, then finish the file (its index and summary)."""
        if self._closed:
            return
        self._closed = True
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join(timeout_s)
        self._log.close()
        log.info(
            "MCAP log %s: %d frames, %d messages, %d dropped",
            self.path,
            self.written_frames,
            self._log.messages,
            self.dropped,
        )

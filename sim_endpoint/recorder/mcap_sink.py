"""The endpoint's MCAP session log (`gesture-sim --record-mcap FILE`), written by the worker.

Channels (JSON with a JSON Schema each; images as foxglove.CompressedImage):

* ``/sim/received/<Type>``: every command the endpoint accepted, as received;
* ``/sim/action``: the command set applied at each recorded frame (after limits), one
  named field per action element (the dataset's ``action``);
* ``/sim/state``: the robot state at each recorded frame (the RobotState fields);
* ``/sim/episode``: episode starts and ends (reason, success);
* ``/sim/camera/scene``: the scene camera, JPEG.

Log times are wall-clock nanoseconds, so a daemon log of the same session lines up.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
from gesture_teleop.protocol.jsonform import message_to_dict
from gesture_teleop.protocol.jsonschema import message_schema
from gesture_teleop.protocol.mcaplog import McapLog, finite_json
from gesture_teleop.protocol.messages import RejectCounters, RobotState
from gesture_teleop.sim_endpoint.recorder.layout import Layout
from gesture_teleop.sim_endpoint.state import build_state

EPISODE_SCHEMA = {
    "type": "object",
    "title": "gesture_teleop.Episode",
    "properties": {
        "episode": {"type": "integer"},
        "event": {"type": "string", "enum": ["start", "end"]},
        "reason": {"type": "string"},
        "success": {"type": "boolean"},
        "sim_time": {"type": "number"},
    },
}


class SimMcapLog:
    def __init__(self, path: Path, layout: Layout, jpeg_quality: int = 80) -> None:
        self.log = McapLog(path, profile="gesture-teleop", library="gesture-sim")
        self.layout = layout
        self.jpeg_quality = jpeg_quality
        self._seq = 0
        action_schema: dict[str, Any] = {
            "type": "object",
            "title": f"gesture_teleop.Action.{layout.robot}",
            "properties": {"sim_time": {"type": "number"}}
            | {name: {"type": "number"} for name in layout.action_names},
        }
        self.log.channel("/sim/action", action_schema["title"], action_schema)
        self.log.channel("/sim/state", "gesture_teleop.RobotState", message_schema(RobotState))
        self.log.channel("/sim/episode", EPISODE_SCHEMA["title"], EPISODE_SCHEMA)
        self.log.image_channel("/sim/camera/scene")

    def message(self, msg, wall_ns: int) -> None:
        kind = type(msg).__name__
        topic = f"/sim/received/{kind}"
        self.log.channel(topic, f"gesture_teleop.{kind}", message_schema(type(msg)))
        self.log.write(topic, wall_ns, finite_json(message_to_dict(msg)))

    def frame(self, record, scene_rgb: np.ndarray | None) -> None:
        t = record.wall_ns
        action = dict(zip(self.layout.action_names, record.action, strict=True))
        self.log.write("/sim/action", t, finite_json({"sim_time": record.sim_time, **action}))
        self._seq += 1
        state = build_state(
            record.readout,
            watchdog=record.watchdog,
            estop_engaged=record.estop,
            task_success=record.success,
            rejected=RejectCounters(),
            seq=self._seq,
            stamp_us=t // 1000,
        )
        self.log.write("/sim/state", t, finite_json(message_to_dict(state)))
        if scene_rgb is not None:
            ok, jpeg = cv2.imencode(
                ".jpg",
                cv2.cvtColor(scene_rgb, cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality],
            )
            if ok:
                self.log.write_image("/sim/camera/scene", t, jpeg.tobytes(), "jpeg", "scene")

    def episode(self, index: int, event: str, t_ns: int, sim_time: float, reason="", success=False):
        self.log.write(
            "/sim/episode",
            t_ns,
            {
                "episode": index,
                "event": event,
                "reason": reason,
                "success": success,
                "sim_time": sim_time,
            },
        )

    def close(self) -> None:
        self.log.close()

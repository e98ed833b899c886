"""The preview page guides an enrolment: the prompt, countdown and progress in
/status.json (``enrol``) and drawn on the served frame."""

from __future__ import annotations

import json
import urllib.request

import numpy as np
from gesture_teleop.daemon.config import PreviewConfig
from gesture_teleop.daemon.perception.types import HandObservation, Observation
from gesture_teleop.daemon.preview.server import PreviewServer


def _get(port: int, path: str) -> bytes:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=5) as response:
        return response.read()


def test_guide_reaches_status_and_frame() -> None:
    server = PreviewServer(PreviewConfig(port=0)).start()
    try:
        page = _get(server.port, "/").decode()
        assert 'id="enrol"' in page and "enrol-progress" in page
        image = np.full((240, 320, 3), 80, np.uint8)
        hand = HandObservation("Right", np.random.default_rng(0).uniform(0.3, 0.7, (21, 3)))
        obs = Observation(0.0, 0, 0, (320, 240), [hand])
        guide = {"step": 2, "steps": 7, "phase": "record", "prompt": "ClosedFist: a fist",
                 "remaining_s": 1.5, "progress": 0.5, "rows": 40}  # fmt: skip
        _get(server.port, "/status.json")  # someone watches
        server.show_guide(image, obs, guide)
        status = json.loads(_get(server.port, "/status.json"))
        assert status["enrol"] == guide and status["hands"][0]["handedness"] == "Right"
        jpeg = _get(server.port, "/frame.jpg")
        import cv2

        drawn = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        assert drawn.shape == image.shape
        assert drawn[:58].mean() < 60  # the banner with the prompt and the progress bar
        bar = drawn[38:48, 20:150, 1].mean(), drawn[38:48, 200:300, 1].mean()
        assert bar[0] > bar[1] + 40  # half of the bar filled (green), the rest not
    finally:
        server.close()

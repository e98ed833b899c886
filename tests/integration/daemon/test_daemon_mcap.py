"""`gesture-daemon run --record-mcap FILE` on a real video with real MediaPipe: the session
log reads back with the `mcap` reader, every channel carries a schema (JSON Schema, the
camera as foxglove.CompressedImage) and the messages are what the daemon decided."""

from __future__ import annotations

import json

import cv2
import numpy as np
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES
from gesture_teleop.protocol.messages import HandJoints, ModeState
from mcap.reader import make_reader

VIDEO = "videos/mediapipe_samples/hand_landmarker_android_test_video.mp4"  # 25 fps, 8 s


def read(path):
    with path.open("rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        messages = [
            (channel.topic, schema, json.loads(message.data))
            for schema, channel, message in reader.iter_messages()
        ]
    return summary, messages


def test_session_log_has_landmarks_gestures_modes_commands_and_camera(
    start_daemon, shared_data, tmp_path
):
    path = tmp_path / "logs" / "session.mcap"
    daemon = start_daemon(
        "--source", str(shared_data / VIDEO), "--profile", "kinova_rh8d",
        "--record-mcap", str(path), notify=False,
    )  # fmt: skip
    _, err = daemon.proc.communicate(timeout=120)
    assert daemon.proc.returncode == 0, err
    summary, messages = read(path)
    topics = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    assert topics["/daemon/camera"].name == "foxglove.CompressedImage"
    assert {s.encoding for s in topics.values()} == {"jsonschema"}
    for topic, schema, body in messages:  # every message is an object of its schema's fields
        assert set(body) <= set(json.loads(schema.data)["properties"]), topic

    by_topic: dict[str, list] = {}
    for topic, _, body in messages:
        by_topic.setdefault(topic, []).append(body)
    hands = [h for body in by_topic["/daemon/hands"] for h in body["hands"]]
    assert hands, "MediaPipe found no hand"
    assert all(np.shape(h["landmarks"]) == (21, 3) for h in hands)
    assert all(0.0 <= h["landmarks"][0][0] <= 1.0 for h in hands)
    # the classifier's output per hand: a class name and its score (0 only if unscored);
    # the clip's open hand is palm up, not upright, so None by the class definitions
    # (docs/GESTURES.md), after the debounce on every frame
    assert {h["raw_gesture"] for h in hands} <= {str(g) for g in GESTURE_CLASSES}
    assert all(0.0 < h["gesture_score"] <= 1.0 for h in hands)
    assert {h["gesture"] for h in hands} == {"None"}

    # one log entry per decided frame: modes, hand commands and status line up, and the
    # commands are the ones that went on the wire (the LCM log of the same run)
    frames = len(by_topic["/daemon/hands"])
    assert len(by_topic["/daemon/mode"]) == len(by_topic["/daemon/status"]) == frames
    logged = by_topic["/daemon/command/HandJoints"]
    assert len(logged) == frames
    wire = daemon.messages(HandJoints)
    wire_positions = {tuple(round(v, 6) for v in m.positions) for m in wire}
    assert {tuple(round(v, 6) for v in c["positions"]) for c in logged} <= wire_positions
    assert {m["mode"] for m in by_topic["/daemon/mode"]} <= {
        m.mode.name for m in daemon.messages(ModeState)
    }
    status = by_topic["/daemon/status"][-1]
    assert status["profile"] == "kinova_rh8d" and status["log_dropped"] == 0

    images = by_topic["/daemon/camera"]
    assert 20 <= len(images) <= 10 * 8 + 2  # at most 10 per second of an 8 s video
    import base64

    picture = cv2.imdecode(
        np.frombuffer(base64.b64decode(images[0]["data"]), np.uint8), cv2.IMREAD_COLOR
    )
    assert picture is not None and images[0]["format"] == "jpeg"
    capture = cv2.VideoCapture(str(shared_data / VIDEO))
    ok, first = capture.read()
    capture.release()
    assert ok and picture.shape == first.shape


def test_an_unwritable_log_path_is_a_config_error(start_daemon, shared_data, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    daemon = start_daemon(
        "--source", str(shared_data / VIDEO), "--record-mcap", str(blocker / "x.mcap"),
        notify=False,
    )  # fmt: skip
    _, err = daemon.proc.communicate(timeout=120)
    assert daemon.proc.returncode == 2, err
    assert "record.mcap" in err.strip().splitlines()[-1]
    assert not daemon.log_path.exists()  # the transport was never opened: nothing sent

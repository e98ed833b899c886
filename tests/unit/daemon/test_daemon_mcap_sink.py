"""The daemon's MCAP sink never makes the loop wait: a late writer drops offers and counts
them; `close()` finishes a file the `mcap` reader opens."""

from __future__ import annotations

import numpy as np
from gesture_teleop.daemon.mcap_sink import McapSink
from gesture_teleop.daemon.perception.types import Frame, HandObservation, Observation, Perceived
from gesture_teleop.daemon.policy.base import Commands
from gesture_teleop.protocol.messages import DaemonState, ModeState, ProfileId, TeleopMode
from mcap.reader import make_reader


class Status:
    state, mode, profile_name = DaemonState.RUNNING, TeleopMode.ACTIVE, "kinova_rh8d"
    fps = latency_ms = track_ms = classify_ms = policy_ms = 1.0
    hands_tracked, camera_ok, dropped_frames, errors = 1, True, 0, 0


def offer(sink: McapSink, index: int) -> None:
    hand = HandObservation("Right", np.full((21, 3), 0.5), gesture_score=0.9)
    obs = Observation(t=index / 30, stamp_us=0, index=index, image_size=(64, 48), hands=[hand])
    commands = Commands(None, None, None, None, ModeState(profile=ProfileId.KINOVA_RH8D))
    frame = Frame(np.zeros((48, 64, 3), np.uint8), index / 30, 0, index)
    sink.offer(frame, Perceived(obs, 1.0, 1.0), commands, Status())


def test_a_late_writer_drops_and_counts(tmp_path):
    sink = McapSink(tmp_path / "s.mcap", queue_size=2)  # writer thread not started: "late"
    for i in range(5):
        offer(sink, i)
    assert sink.dropped == 3
    sink.start()
    sink.close()
    with (tmp_path / "s.mcap").open("rb") as handle:
        summary = make_reader(handle).get_summary()
    counts = summary.statistics.channel_message_counts
    hands = next(cid for cid, c in summary.channels.items() if c.topic == "/daemon/hands")
    assert counts[hands] == 2
    offer(sink, 9)  # after close: ignored, no error


def test_record_settings_are_validated():
    import pytest
    from gesture_teleop.daemon.config import ConfigError, build_config

    layer = {"record": {"mcap_image_fps": (100.0, "test")}}
    with pytest.raises(ConfigError, match=r"record\.mcap_image_fps"):
        build_config(layer)
    config = build_config({"record": {"mcap": ("/tmp/x.mcap", "flag --record-mcap")}})
    assert config.record.mcap == "/tmp/x.mcap" and config.record.mcap_image_fps == 10.0

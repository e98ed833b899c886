"""Traces hold raw camera coordinates: a frame perceived live (real MediaPipe on a real-photo
reel) and the same frame replayed from what ``record`` writes (the tracker's output, before
the operator frame) reach the policy alike, under either ``camera.facing``; and what is
recorded does not depend on ``facing`` at all."""

from __future__ import annotations

import json

import numpy as np
from gesture_teleop.daemon.config import CameraConfig, DaemonConfig, PerceptionConfig
from gesture_teleop.daemon.perception.models import ensure_models
from gesture_teleop.daemon.pipeline import build_perception
from gesture_teleop.daemon.sources import TraceSource, TraceWriter, open_source
from gesture_teleop.tools.reels import ensure_reel

FRAMES = 60  # the switches reel: nothing, then the resting open palm, then the fist


def test_live_and_replayed_frames_reach_the_policy_alike(tmp_path, shared_data):
    models = ensure_models(allow_fetch=False)
    reel = ensure_reel("switches", data_dir=shared_data)
    traces = {}
    for facing in ("operator", "scene"):
        config = DaemonConfig(
            camera=CameraConfig(facing=facing),
            perception=PerceptionConfig(models_dir=str(models.hand.parent), fetch_models=False),
        )
        live = build_perception(config, needs_pose=False, needs_trackers=True)
        traces[facing] = tmp_path / f"recorded_{facing}.jsonl"
        seen = []
        try:
            with open_source(reel.video) as source, TraceWriter(traces[facing]) as writer:
                for _ in range(FRAMES):
                    tracked = live.track(source.read())
                    writer.write(tracked)  # what `record` writes: the tracker's output
                    seen.append(live(tracked).observation)  # the rest of the live path
        finally:
            live.close()
        replay = build_perception(config, needs_pose=False, needs_trackers=False)
        raw = list(TraceSource(traces[facing], restamp=False))
        again = [replay(record).observation for record in raw]
        assert sum(len(o.hands) for o in seen) > 40
        for live_obs, replayed in zip(seen, again, strict=True):
            assert [h.handedness for h in live_obs.hands] == [h.handedness for h in replayed.hands]
            for a, b in zip(live_obs.hands, replayed.hands, strict=True):
                np.testing.assert_allclose(a.landmarks, b.landmarks, atol=1e-6)
                assert (a.gesture, a.raw_gesture) == (b.gesture, b.raw_gesture)
        # the hand's first frame (the filter passes it unchanged): raw -> the operator's frame
        first = next(i for i, record in enumerate(raw) if record.hands)
        x = raw[first].hands[0].landmarks[:, 0]
        expected = 1.0 - x if facing == "operator" else x
        np.testing.assert_allclose(again[first].hands[0].landmarks[:, 0], expected, atol=1e-6)

    def content(path):  # every field but the wall-clock stamp of the recording
        return [{k: v for k, v in json.loads(line).items() if k != "stamp_us"}
                for line in path.read_text().splitlines()]  # fmt: skip

    assert content(traces["operator"]) == content(traces["scene"])

"""A recorded dataset, loaded by the real LeRobot reader (lerobot-dataset's LeRobotDataset,
lerobot's own loading code): layout, shapes, fps, episodes, video frames at the recorded
ticks, and an open-loop replay of the recorded actions that the scene follows."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

pytestmark = pytest.mark.slow

# Open-loop replay tolerance: the replayed arm follows the recorded one within this, at
# every frame (joint targets at 30 Hz through the same rate limits and position motors).
REPLAY_JOINT_TOL = 0.01  # rad (measured: < 1e-6, the physics is deterministic)
REPLAY_HAND_TOL = 0.01  # closure fraction (measured: < 1e-4)


def load(lerobot_env, root):
    return lerobot_env("local/gesture-teleop-test", root=root, video_backend="pyav")


def test_layout_and_metadata_follow_lerobot_v3(kinova_session):
    root = kinova_session.root
    info = json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 30
    assert info["robot_type"] == "kinova_rh8d"
    assert info["total_episodes"] == 1 and info["total_tasks"] == 1
    feats = info["features"]
    assert feats["observation.state"]["shape"] == [14]
    assert feats["action"]["shape"] == [14]
    assert feats["observation.state"]["names"][:2] == ["joint_1", "joint_2"]
    for cam in ("scene", "wrist"):
        assert feats[f"observation.images.{cam}"]["shape"] == [120, 160, 3]
        assert (root / f"videos/observation.images.{cam}/chunk-000/file-000.mp4").is_file()
    assert (root / "data/chunk-000/file-000.parquet").is_file()
    stats = json.loads((root / "meta/stats.json").read_text())
    assert np.array(stats["observation.images.scene"]["mean"]).shape == (3, 1, 1)
    assert len(stats["action"]["q99"]) == 14
    assert not (root / ".recording").exists()


def test_lerobot_reader_loads_shapes_fps_episodes(kinova_session, lerobot_env):
    ds = load(lerobot_env, kinova_session.root)
    summary = kinova_session.summary
    assert ds.fps == 30 and ds.num_episodes == 1
    assert ds.num_frames == summary["frames"] == ds.meta.episodes[0]["length"]
    # driven 3 s, then released: the episode ends 0.5 s (idle_end_s) after the last
    # engaged ModeState, so about 3.5 s at 30 fps, none dropped
    assert 100 <= ds.num_frames <= 110, ds.num_frames
    assert summary["frames_dropped"] == 0 and summary["dropped_frames"] == 0
    episode = ds.meta.episodes[0]
    assert episode["tasks"] == ["wave the arm and flex the fingers"]
    assert episode["success"] is False and episode["end_reason"] == "operator"
    first, last = ds[0], ds[len(ds) - 1]
    assert tuple(first["observation.state"].shape) == (14,)
    assert tuple(first["action"].shape) == (14,)
    assert tuple(first["observation.images.scene"].shape) == (3, 120, 160)
    assert tuple(first["observation.images.wrist"].shape) == (3, 120, 160)
    assert first["task"] == "wave the arm and flex the fingers"
    assert int(last["frame_index"]) == ds.num_frames - 1
    assert float(last["timestamp"]) == pytest.approx((ds.num_frames - 1) / 30, abs=1e-4)


def test_video_frames_are_the_pictures_of_their_ticks(kinova_session, lerobot_env):
    """Each checked frame, decoded by the reader at its timestamp, matches the picture
    rendered from the endpoint's own world at that tick, and, while the arm sweeps (the
    first 3 s), matches it better than the frames 3 ticks before and after."""
    ds = load(lerobot_env, kinova_session.root)

    def decoded(index: int) -> np.ndarray:
        image = ds[index]["observation.images.scene"].numpy()
        return np.transpose(image, (1, 2, 0)) * 255.0

    checked = 0
    for frame, expected in sorted(kinova_session.expected.items()):
        index = frame - kinova_session.start_frame
        if not 3 <= index < ds.num_frames - 3:
            continue
        item = ds[index]
        assert int(item["frame_index"]) == index
        assert float(item["timestamp"]) == pytest.approx(index / 30, abs=1e-4)
        error = np.abs(decoded(index) - expected).mean()
        assert error < 6.0, (index, error)  # AV1 CRF 30 on a 160x120 picture
        if index >= 3 * 30 - 3:
            continue  # released: the arm is at rest, neighbours look the same
        for other in (index - 3, index + 3):
            assert np.abs(decoded(other) - expected).mean() > error, (index, other)
        checked += 1
    assert checked >= 7


def test_replayed_actions_reproduce_the_motion(kinova_session):
    """Open loop: the recorded actions fed to a fresh endpoint (Endpoint.handle, as a
    sender would) make its arm and hand follow the recorded states within the tolerance."""
    from gesture_teleop.sim_endpoint.config import EndpointConfig
    from gesture_teleop.sim_endpoint.endpoint import Endpoint
    from gesture_teleop.sim_endpoint.recorder.replay import read_episode, replay_in_process

    episode = read_episode(kinova_session.root, 0)
    assert episode.layout.n_joints == 7 and episode.layout.n_hand == 7
    assert not episode.layout.has_base and not episode.layout.has_gripper
    recorded = np.array(episode.states)
    endpoint = Endpoint(EndpointConfig(robot="kinova_rh8d", realtime=False))
    replayed = []
    try:
        start = endpoint.publish_state()
        # the recording started from the rest pose the fresh endpoint is in (its first
        # frame is one frame of motion later)
        np.testing.assert_allclose(start.joint_positions[:7], recorded[0][:7], atol=0.05)
        replay_in_process(
            endpoint,
            episode,
            on_frame=lambda k: replayed.append(endpoint.publish_state()),
        )
    finally:
        endpoint.close()
    assert len(replayed) == len(recorded)
    joints = np.array([s.joint_positions[:7] for s in replayed])
    hand = np.array([s.hand_positions[:7] for s in replayed])
    joint_error = np.abs(joints - recorded[:, :7]).max()
    hand_error = np.abs(hand - recorded[:, 7:14]).max()
    assert joint_error < REPLAY_JOINT_TOL, joint_error
    assert hand_error < REPLAY_HAND_TOL, hand_error
    # and the motion was real: joint 1 swept about +-0.5 rad
    assert np.ptp(recorded[:, 0]) > 0.6


def test_a_failed_episode_is_dropped_by_flag(tmp_path):
    from tests.integration.recording.conftest import record_kinova

    session = record_kinova(tmp_path / "ds", None, seconds=1.0, keep_failed=False)
    assert session.summary["episodes"] == 0 and session.summary["discarded"] == 1
    info = json.loads((tmp_path / "ds/meta/info.json").read_text())
    assert info["total_episodes"] == 0 and info["total_frames"] == 0
    assert not list((tmp_path / "ds").glob("data/**/*.parquet"))
    assert not list((tmp_path / "ds").glob("videos/**/*.mp4"))


def test_a_late_worker_drops_frames_counts_them_and_keeps_the_boundaries(tmp_path):
    """Real time with a worker that cannot keep up (frames offered ~10x faster than real
    time, a 0.1 s queue): frames are dropped, never waited for; the dataset shows each as a
    gap in the timestamps, and the episode still ends as the operator ended it."""
    import pyarrow.parquet as pq

    from tests.integration.recording.conftest import record_kinova

    session = record_kinova(tmp_path / "ds", None, seconds=2.0, realtime=True, queue_seconds=0.1)
    summary = session.summary
    assert summary["episodes"] == 1 and summary["frames_dropped"] > 10
    episodes = pq.read_table(tmp_path / "ds/meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert episodes[0]["end_reason"] == "operator"
    stamps = pq.read_table(tmp_path / "ds/data/chunk-000/file-000.parquet")["timestamp"]
    ticks = [round(t * 30) for t in stamps.to_pylist()]
    gaps = sum(b - a - 1 for a, b in itertools.pairwise(ticks))
    assert gaps == episodes[0]["dropped_frames"] == summary["frames_dropped"]
    assert ticks[0] == 0 and ticks[-1] == pytest.approx(2.5 * 30, abs=2)


def test_no_encoder_thread_keeps_a_realtime_priority(tmp_path):
    """SVT-AV1 raises its threads to SCHED_FIFO when it may (as root): the writer puts them
    back, so an encoder never preempts the physics loop."""
    import os
    from pathlib import Path

    from gesture_teleop.sim_endpoint.recorder.video import VideoSettings, VideoWriter

    writer = VideoWriter(tmp_path / "v.mp4", 64, 64, 30, VideoSettings(codec="libsvtav1"))
    try:
        for pts in range(3):
            writer.add(np.full((64, 64, 3), 40 * pts, np.uint8), pts)
        policies = {os.sched_getscheduler(int(t.name)) for t in Path("/proc/self/task").iterdir()}
    finally:
        writer.close()
    assert not policies & {os.SCHED_FIFO, os.SCHED_RR}
    if os.geteuid() == 0:
        assert writer.demoted > 0  # as root SVT-AV1 did raise them

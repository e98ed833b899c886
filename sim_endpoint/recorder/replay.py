"""Replay a recorded episode's actions open loop into an endpoint in this process.

The action rows are the targets that were in force at each frame (after limits and IK),
so replaying them as joint targets, gripper openings, hand positions and the limited base
twist at the dataset's rate reproduces the motion without the operator. Each frame's
messages go through `Endpoint.handle`, as a transport would deliver them, and the physics
steps between frames exactly as in the recording (physics_hz / fps ticks). Over a real
transport the sender is `gesture-daemon replay` (daemon/commands/replay.py), which
publishes the same frames (protocol/recorded.py) through the daemon's Publisher.
"""

from __future__ import annotations

from collections.abc import Callable

from gesture_teleop.protocol.recorded import LEAD_IN_FRAMES, RecordedEpisode, read_episode

__all__ = ["LEAD_IN_FRAMES", "RecordedEpisode", "read_episode", "replay_in_process"]


def replay_in_process(endpoint, episode: RecordedEpisode, on_frame: Callable | None = None) -> None:
    """`on_frame(k)` runs after the physics of recorded frame k (the lead-in excluded)."""
    every = endpoint.config.physics_hz // episode.fps
    for k, messages in enumerate(episode.command_frames()):
        for msg in messages:
            endpoint.handle(msg)
        for _ in range(every):
            endpoint.tick()
        if on_frame is not None and k >= LEAD_IN_FRAMES:
            on_frame(k - LEAD_IN_FRAMES)

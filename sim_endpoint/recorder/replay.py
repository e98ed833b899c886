"""Replay a recorded episode's actions open loop: into an endpoint in this process, or as
a sender on a transport through the daemon's own publishing path.

The action rows are the targets that were in force at each frame (after limits and IK),
so replaying them as joint targets, gripper openings, hand positions and the limited base
twist at the dataset's rate reproduces the motion without the operator. The replay starts
the way a daemon does, with a stopped base for ``LEAD_IN_FRAMES`` (robots with a base), so
a receiver's start-up rules (zero velocity first) hold; every message goes through
`Endpoint.handle` or `Publisher` like a daemon's.

    python -m gesture_teleop.sim_endpoint.recorder.replay DIR [--episode N] --transport lcm
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from gesture_teleop.protocol.messages import BaseVelocity, Message
from gesture_teleop.sim_endpoint.recorder.layout import Layout

LEAD_IN_FRAMES = 3


@dataclass(frozen=True)
class RecordedEpisode:
    layout: Layout
    fps: int
    states: np.ndarray  # (N, state)
    actions: np.ndarray  # (N, action)
    timestamps: np.ndarray  # (N,) s since the episode began


def layout_from_info(info: dict) -> Layout:
    """The replay-relevant part of a layout, from meta/info.json's action names."""
    names = info["features"]["action"]["names"]
    hand = [n for n in names if n.startswith("hand_")]
    joints = [n for n in names if n not in hand and n.endswith("_target") and "gripper" not in n]
    return Layout(
        robot=info["robot_type"],
        scene="",
        n_joints=len(joints),
        has_base="base_v" in names,
        has_gripper="gripper_opening_target" in names,
        n_hand=len(hand),
        cameras=(),
    )


def load_episode(root: Path, episode: int = 0) -> RecordedEpisode:
    import pyarrow.parquet as pq

    root = Path(root)
    info = json.loads((root / "meta/info.json").read_text())
    episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    row = next((e for e in episodes if e["episode_index"] == episode), None)
    if row is None:
        raise ValueError(f"{root} has no episode {episode} ({len(episodes)} episodes)")
    path = root / info["data_path"].format(
        chunk_index=row["data/chunk_index"], file_index=row["data/file_index"]
    )
    table = pq.read_table(path).to_pydict()
    keep = [i for i, e in enumerate(table["episode_index"]) if e == episode]
    return RecordedEpisode(
        layout=layout_from_info(info),
        fps=int(info["fps"]),
        states=np.array([table["observation.state"][i] for i in keep], dtype=np.float64),
        actions=np.array([table["action"][i] for i in keep], dtype=np.float64),
        timestamps=np.array([table["timestamp"][i] for i in keep], dtype=np.float64),
    )


def command_frames(episode: RecordedEpisode) -> Iterator[list[Message]]:
    """Each frame's messages, after the lead-in (the base stopped, nothing else moved)."""
    layout = episode.layout
    stopped: list[Message] = [BaseVelocity(v=0.0, omega=0.0)] if layout.has_base else []
    for _ in range(LEAD_IN_FRAMES):
        yield stopped
    for action in episode.actions:
        yield layout.commands_for_action(action)


def replay_in_process(endpoint, episode: RecordedEpisode, on_frame: Callable | None = None) -> None:
    """Feed `endpoint.handle` frame by frame, stepping the physics between frames exactly as
    the recording did (physics_hz / fps ticks per frame)."""
    every = endpoint.config.physics_hz // episode.fps
    for k, messages in enumerate(command_frames(episode)):
        for msg in messages:
            endpoint.handle(msg)
        for _ in range(every):
            endpoint.tick()
        if on_frame is not None and k >= LEAD_IN_FRAMES:
            on_frame(k - LEAD_IN_FRAMES)


def replay_over(publisher, episode: RecordedEpisode, *, speed: float = 1.0) -> int:
    """Publish the frames in real time (x speed) with the daemon's Publisher; returns the
    number of frames sent."""
    period = 1.0 / (episode.fps * speed)
    start = time.monotonic()
    sent = 0
    for k, messages in enumerate(command_frames(episode)):
        delay = start + k * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        now_us = time.time_ns() // 1000
        for msg in messages:
            publisher.publish(msg, now_us)
        sent += 1
    return sent


def main(argv: list[str] | None = None) -> int:
    from gesture_teleop.daemon.publisher import Publisher
    from gesture_teleop.protocol.transports import add_transport_arguments, transport_from_args

    parser = argparse.ArgumentParser(
        prog="python -m gesture_teleop.sim_endpoint.recorder.replay",
        description="replay a recorded episode's actions open loop to a robot",
    )
    parser.add_argument("dataset", type=Path, help="a dataset written by --record-dataset")
    parser.add_argument("--episode", type=int, default=0)
    parser.add_argument("--speed", type=float, default=1.0, help="replay X times faster")
    add_transport_arguments(parser)
    args = parser.parse_args(argv)
    if not args.speed > 0:
        parser.error("--speed must be > 0")
    try:
        episode = load_episode(args.dataset, args.episode)
    except (OSError, ValueError, KeyError) as exc:
        parser.error(f"cannot read {args.dataset}: {exc}")
    transport = transport_from_args(args)
    publisher = Publisher(transport)
    try:
        sent = replay_over(publisher, episode, speed=args.speed)
    finally:
        publisher.publish(BaseVelocity(v=0.0, omega=0.0), time.time_ns() // 1000)  # end stopped
        transport.close()
    print(f"replayed episode {args.episode}: {sent} frames")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Run a landmark trace through the whole daemon, in this process, and decode what it sent.

The daemon's own parts, end to end: the trace source and feed (every frame, as fast as
possible), the shipped gesture MLP on the trace's landmarks, the One Euro filter, the
debounce, the operator frame (``camera.facing``, ``perception.mirror``), the profile's
policy, the publisher and the LCM codec on the in-process transport; the commands are
decoded by a second transport on the same bus. Scripted ``gesture`` labels in the trace are
not used: gestures come from the classifier, as they would from a camera.

Traces are in raw camera coordinates, as ``record`` writes them. :func:`camera_x` turns a
position in the operator's frame into the raw image x for a given ``facing``.
"""

from __future__ import annotations

import uuid
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gesture_teleop.daemon.config import (
    CameraConfig,
    DaemonConfig,
    LoopConfig,
    PerceptionConfig,
    PolicyConfig,
    SourceConfig,
)
from gesture_teleop.daemon.loop import TeleopLoop
from gesture_teleop.daemon.pipeline import build_perception
from gesture_teleop.daemon.publisher import Publisher
from gesture_teleop.daemon.service import build_feed, build_policy_checked
from gesture_teleop.protocol.messages import (
    ArmTarget,
    BaseVelocity,
    Gripper,
    HandJoints,
    ModeState,
)
from gesture_teleop.protocol.transports import open_transport


@dataclass
class FrameCommands:
    """What the daemon sent for one frame of the trace (None: not sent by this profile)."""

    index: int
    base: BaseVelocity | None
    arm: ArmTarget | None
    gripper: Gripper | None
    hand: HandJoints | None
    mode: ModeState


def camera_x(x: float, facing: str, mirror: bool = False) -> float:
    """Raw image x of a point at ``x`` in the operator's frame (x to their right)."""
    flip = (facing == "operator") != mirror
    return 1.0 - x if flip else x


def run_trace(
    trace: str | Path,
    profile: str,
    *,
    facing: str = "operator",
    mirror: bool = False,
    preset: str = "",
    overrides: dict[str, Any] | None = None,
    assume_start_pose: bool = True,
) -> list[FrameCommands]:
    """No robot here (nothing answers with a RobotState): the arm targets start from the
    profile's start pose (``safety.assume_start_pose``) unless ``assume_start_pose=False``."""
    overrides = {"safety.assume_start_pose": assume_start_pose, **(overrides or {})}
    config = DaemonConfig(
        source=SourceConfig(spec=str(trace)),
        camera=CameraConfig(facing=facing),
        perception=PerceptionConfig(mirror=mirror),
        policy=PolicyConfig(profile=profile, preset=preset, overrides=overrides),
        loop=LoopConfig(as_fast_as_possible=True, stop_repeats=1),
    )
    policy = build_policy_checked(config)
    perceive = build_perception(config, needs_pose=policy.needs_pose, needs_trackers=False)
    bus = uuid.uuid4().hex
    sender = open_transport("inproc", bus=bus)
    receiver = open_transport("inproc", bus=bus)
    by_stamp: dict[int, dict[type, Any]] = defaultdict(dict)
    receiver.subscribe(lambda msg: by_stamp[msg.stamp_us].setdefault(type(msg), msg))
    loop = TeleopLoop(build_feed(config), perceive, policy, Publisher(sender), config.loop)
    try:
        assert loop.run() == 0
        while receiver.poll(0.0):
            pass
        assert receiver.rejects.total == 0, receiver.rejects
    finally:
        sender.close()
        receiver.close()
    stamps = sorted(s for s, msgs in by_stamp.items() if ModeState in msgs)
    frames = stamps[: loop.stats.frames]  # the final stop is stamped later
    assert len(frames) == loop.stats.frames
    return [
        FrameCommands(
            i,
            by_stamp[s].get(BaseVelocity),
            by_stamp[s].get(ArmTarget),
            by_stamp[s].get(Gripper),
            by_stamp[s].get(HandJoints),
            by_stamp[s][ModeState],
        )
        for i, s in enumerate(frames)
    ]

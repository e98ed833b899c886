"""Recording with real PyBullet, real encoders and the real LeRobot reader."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from gesture_teleop.protocol.messages import (
    ArmMode,
    ArmTarget,
    HandJoints,
    ModeState,
    ProfileId,
    Subsystem,
    TeleopMode,
)

ENGAGED = ModeState(
    profile=ProfileId.KINOVA_RH8D,
    mode=TeleopMode.ACTIVE,
    subsystems=int(Subsystem.ARM | Subsystem.HAND),
)
RELEASED = ModeState(profile=ProfileId.KINOVA_RH8D, mode=TeleopMode.IDLE)


@dataclass
class Session:
    root: Path
    mcap: Path | None
    summary: dict
    start_frame: int  # the episode's first frame, in recorder frames
    expected: dict[int, np.ndarray] = field(default_factory=dict)  # frame -> scene picture
    home: tuple[float, ...] = ()


def kinova_motion(t: float) -> list:
    """A sweep the cameras see: joint 1 swings +-0.5 rad, joint 4 bends, the fingers flex."""
    q = [
        0.5 * math.sin(2 * math.pi * t / 2.0),
        0.0,
        0.0,
        0.3 * math.sin(math.pi * t),
        0.0,
        0.0,
        0.0,
    ]
    fingers = 0.5 + 0.5 * math.sin(2 * math.pi * t / 1.5)
    return [
        ArmTarget(mode=ArmMode.JOINT, joint_mask=0b1001, joint_positions=tuple(q)),
        HandJoints(n_channels=7, positions=(fingers,) * 5 + (0.0, 0.0)),
    ]


def record_kinova(
    root: Path,
    mcap: Path | None,
    *,
    seconds: float,
    keep_failed: bool = True,
    realtime: bool = False,
    queue_seconds: float = 30.0,
) -> Session:
    """In this process: an RH8D endpoint (as fast as possible, so the recorder waits for its
    worker and drops nothing; `realtime`: configured for real time, so the recorder drops
    instead, while this loop still steps as fast as it can) driven for `seconds`, released,
    and run until the episode ends; every 10th recorded frame of the episode is also
    rendered here, from the endpoint's own world, as the picture the dataset must hold for
    that tick."""
    from gesture_teleop.sim_endpoint.config import EndpointConfig
    from gesture_teleop.sim_endpoint.endpoint import Endpoint
    from gesture_teleop.sim_endpoint.recorder import RecordConfig, Recorder
    from gesture_teleop.sim_endpoint.recorder.episodes import EpisodeRules
    from gesture_teleop.sim_endpoint.snapshot import render

    config = RecordConfig(
        dataset_dir=root,
        task="wave the arm and flex the fingers",
        mcap_path=mcap,
        keep_failed=keep_failed,
        episodes=EpisodeRules(idle_end_s=0.5),
        queue_seconds=queue_seconds,
    )
    recorder = Recorder(config)
    endpoint_config = EndpointConfig(robot="kinova_rh8d", realtime=realtime)
    endpoint = Endpoint(endpoint_config, recorder=recorder)
    session = Session(root, mcap, {}, start_frame=-1)
    try:
        session.home = endpoint.publish_state().joint_positions[:7]
        scene_cam = recorder.layout.cameras[0].fixed
        every = endpoint.config.physics_hz // config.fps
        for k in range(round((seconds + 1.5) * endpoint.config.physics_hz)):
            t = k / endpoint.config.physics_hz
            if k % every == 0:
                driving = 0.2 <= t < 0.2 + seconds
                endpoint.handle(ENGAGED if driving else RELEASED)
                for msg in kinova_motion(t - 0.2) if driving else []:
                    endpoint.handle(msg)
            endpoint.tick()
            frame, on_frame = divmod(endpoint.world.tick, every)
            if on_frame == 0 and recorder.tracker.running:
                if session.start_frame < 0:
                    session.start_frame = frame
                if (frame - session.start_frame) % 10 == 0:
                    session.expected[frame] = render(endpoint.world.client, scene_cam)
    finally:
        session.summary = recorder.close()
        endpoint.close()
    return session


@pytest.fixture(scope="session")
def kinova_session(tmp_path_factory) -> Session:
    out = tmp_path_factory.mktemp("kinova_rec")
    return record_kinova(out / "dataset", out / "session.mcap", seconds=3.0)

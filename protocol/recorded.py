"""Recorded command streams: a dataset's action rows back as teleop messages.

A dataset written by `gesture-sim --record-dataset` (docs/RECORDING.md) names every action
element in meta/info.json; the names say which message each value belongs to:
``base_v``/``base_omega`` (BaseVelocity), ``<joint>_target`` (an ArmTarget in joint mode,
in the dataset's joint order), ``gripper_opening_target`` (Gripper, position) and
``hand_<channel>_target`` (HandJoints). Both sides use this: the robot side to replay an
episode into an endpoint, the daemon side to send it (`gesture-daemon replay`).
pyarrow (the `record` extra) reads the parquet files.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from gesture_teleop.protocol.messages import (
    HAND_CHANNELS,
    MAX_ARM_JOINTS,
    ArmMode,
    ArmTarget,
    BaseVelocity,
    Gripper,
    GripperAction,
    HandJoints,
    Message,
)

LEAD_IN_FRAMES = 3  # frames of a stopped base before the first recorded action


@dataclass(frozen=True)
class ActionLayout:
    """Where each message's values sit in an action row."""

    has_base: bool
    n_joints: int
    has_gripper: bool
    n_hand: int

    @classmethod
    def from_names(cls, names: Sequence[str]) -> ActionLayout:
        hand = [n for n in names if n.startswith("hand_")]
        joints = [
            n for n in names if n.endswith("_target") and n not in hand and "gripper" not in n
        ]
        if len(joints) > MAX_ARM_JOINTS or len(hand) > len(HAND_CHANNELS):
            raise ValueError(f"not a teleop action layout: {list(names)}")
        return cls("base_v" in names, len(joints), "gripper_opening_target" in names, len(hand))

    def messages(self, action: Sequence[float]) -> list[Message]:
        """The messages that set a robot's targets to this action row."""
        values = [float(v) for v in action]
        out: list[Message] = []
        i = 0
        if self.has_base:
            out.append(BaseVelocity(v=values[0], omega=values[1]))
            i = 2
        joints = values[i : i + self.n_joints]
        i += self.n_joints
        if self.n_joints:
            out.append(
                ArmTarget(
                    mode=ArmMode.JOINT,
                    joint_mask=(1 << self.n_joints) - 1,
                    joint_positions=tuple(joints) + (0.0,) * (MAX_ARM_JOINTS - self.n_joints),
                )
            )
        if self.has_gripper:
            out.append(Gripper(action=GripperAction.POSITION, opening=values[i]))
            i += 1
        if self.n_hand:
            hand = values[i : i + self.n_hand]
            out.append(
                HandJoints(
                    n_channels=self.n_hand,
                    positions=tuple(hand) + (0.0,) * (len(HAND_CHANNELS) - self.n_hand),
                )
            )
        return out


@dataclass(frozen=True)
class RecordedEpisode:
    robot: str
    fps: int
    layout: ActionLayout
    state_names: tuple[str, ...]
    states: list[list[float]]  # one row per frame
    actions: list[list[float]]
    timestamps: list[float]  # s since the episode began

    def command_frames(self) -> Iterator[list[Message]]:
        """Each frame's messages after a lead-in with the base stopped (zero first, as a
        daemon starts); nothing else moves during the lead-in."""
        stopped: list[Message] = [BaseVelocity(v=0.0, omega=0.0)] if self.layout.has_base else []
        for _ in range(LEAD_IN_FRAMES):
            yield stopped
        for action in self.actions:
            yield self.layout.messages(action)


def read_episode(root: Path, episode: int = 0) -> RecordedEpisode:
    """One episode of a dataset directory (its meta, parquet rows)."""
    import pyarrow.parquet as pq

    root = Path(root)
    info = json.loads((root / "meta" / "info.json").read_text())
    table = pq.read_table(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    rows = table.to_pylist()
    row = next((e for e in rows if e["episode_index"] == episode), None)
    if row is None:
        raise ValueError(f"{root} has no episode {episode} ({len(rows)} episodes)")
    path = root / info["data_path"].format(
        chunk_index=row["data/chunk_index"], file_index=row["data/file_index"]
    )
    data = pq.read_table(path).to_pydict()
    keep = [i for i, e in enumerate(data["episode_index"]) if e == episode]
    features = info["features"]
    return RecordedEpisode(
        robot=info["robot_type"],
        fps=int(info["fps"]),
        layout=ActionLayout.from_names(features["action"]["names"]),
        state_names=tuple(features["observation.state"]["names"]),
        states=[list(data["observation.state"][i]) for i in keep],
        actions=[list(data["action"][i]) for i in keep],
        timestamps=[float(data["timestamp"][i]) for i in keep],
    )

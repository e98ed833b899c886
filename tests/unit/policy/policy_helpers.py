"""Shared helpers for the policy tests: run a scripted trace through a policy."""

from __future__ import annotations

from gesture_teleop.daemon.perception.types import Gesture, Observation
from gesture_teleop.daemon.policy import build_policy
from gesture_teleop.daemon.policy.base import Commands, TeleopPolicy
from gesture_teleop.tools.tracegen import HandSpec, Trace

ASPECT = 640 / 480
G = Gesture


def run(policy: TeleopPolicy, trace: Trace) -> list[tuple[Observation, Commands]]:
    return [(obs, policy.step(obs)) for obs in trace.observations()]


def last(policy: TeleopPolicy, trace: Trace) -> Commands:
    return run(policy, trace)[-1][1]


def spec(gesture: Gesture, at, to=None, **kw) -> HandSpec:
    return HandSpec(gesture, at, to, **kw)


def fresh(profile: str, **overrides) -> TeleopPolicy:
    """A profile's policy without a robot: the targets start from the profile's start pose
    (``safety.assume_start_pose``, what these mapping tests measure from). Feedback: the
    robot-feedback tests build theirs with `build_policy` and sync a RobotState."""
    return build_policy(profile, {"safety.assume_start_pose": True, **overrides})


def shrink(value: float, width: float) -> float:
    """The documented deadzone: zero inside +-width, linear (shifted) outside."""
    if abs(value) <= width:
        return 0.0
    return value - width if value > 0 else value + width

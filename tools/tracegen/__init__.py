"""Scripted landmark traces for policy tests, demos and bug reports.

Hands move along known paths with known gestures (a kinematic hand sized from real
MediaPipe hands, or MediaPipe's real test hands), optionally with a real body pose whose
right arm is set by angles. Traces yield :class:`Observation` objects directly or are
written in the project's JSONL trace format.
"""

from gesture_teleop.tools.tracegen.gestures import SHAPES, HandShape, blend, real_hand, real_pose
from gesture_teleop.tools.tracegen.script import (
    HandSpec,
    PoseSpec,
    Trace,
    make_hand,
    observation_to_json,
    read_jsonl,
)

__all__ = [
    "SHAPES",
    "HandShape",
    "HandSpec",
    "PoseSpec",
    "Trace",
    "blend",
    "make_hand",
    "observation_to_json",
    "read_jsonl",
    "real_hand",
    "real_pose",
]

"""The operator's frame: image coordinates turned so that +x is the operator's own right.

Every profile maps "horizontal" hand motion to the robot. What horizontal means depends on
where the camera is and on whether its driver already mirrors the picture:

``camera.facing`` (daemon config)
    ``operator`` (default): a webcam in front of the operator, looking at them. Seen from
    the camera, the operator's right hand side is on the image's *left*.
    ``scene``: a camera behind or above the operator, looking where they look (over the
    shoulder, down at their hands on a desk). Their right is on the image's right.
``perception.mirror``
    The delivered image is already mirrored (a selfie driver or a camera set to flip). A
    mirror swaps left and right in the picture, so it also swaps MediaPipe's hand labels
    (docs/PERCEPTION.md, handedness) and the pose model's left/right body landmarks.

A rotation of the camera (front or back) never changes a hand's chirality, only a mirror
does, so the hand labels depend on ``mirror`` alone, and the operator's right is

=========  ========  ============================  ===========================
facing     mirror    operator's right in image     preview (what the operator sees)
=========  ========  ============================  ===========================
operator   false     -x (image left)               flipped: a mirror view
operator   true      +x (already mirrored)         as delivered (already a mirror)
scene      false     +x                            as delivered
scene      true      -x                            flipped
=========  ========  ============================  ===========================

:class:`OperatorFrame` applies this after tracking, classification and debounce (the
tracker and the classifier see the image as the camera delivered it), so the policy, the
hover menu and the preview work in one frame: x to the operator's right, y down, both
normalized to [0, 1]. Landmark traces (``record``, ``--source X.jsonl``) keep the raw
camera coordinates, so a trace is the same whatever ``facing`` is set to, and replaying it
goes through this same step as the live camera did.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import get_args

import numpy as np
from gesture_teleop.daemon.config import Facing
from gesture_teleop.daemon.perception.types import HandObservation, Observation

FACINGS: tuple[Facing, ...] = get_args(Facing)

# MediaPipe pose landmarks that come in (left, right) pairs: eyes, ear, mouth, shoulders,
# elbows, wrists, hands, hips, knees, ankles, heels, feet.
POSE_PAIRS = (
    (1, 4), (2, 5), (3, 6), (7, 8), (9, 10), (11, 12), (13, 14), (15, 16), (17, 18),
    (19, 20), (21, 22), (23, 24), (25, 26), (27, 28), (29, 30), (31, 32),
)  # fmt: skip
_POSE_SWAP = np.arange(33)
for _left, _right in POSE_PAIRS:
    _POSE_SWAP[[_left, _right]] = _right, _left


@dataclass(frozen=True, slots=True)
class OperatorFrame:
    """Where the camera looks from (``facing``) and whether its image is mirrored."""

    facing: Facing = "operator"
    mirrored: bool = False

    def __post_init__(self) -> None:
        if self.facing not in FACINGS:
            raise ValueError(f"facing must be one of {list(FACINGS)}, got {self.facing!r}")

    @property
    def flip_x(self) -> bool:
        """True when the operator's right is the delivered image's left (x -> 1 - x)."""
        return (self.facing == "operator") != self.mirrored

    def describe(self) -> str:
        mirrored = ", image mirrored" if self.mirrored else ""
        flipped = "flipped" if self.flip_x else "as delivered"
        return f"camera faces the {self.facing}{mirrored}: operator's right = image {flipped}"

    def hand(self, hand: HandObservation) -> HandObservation:
        if not self.flip_x:
            return hand
        landmarks = np.array(hand.landmarks, dtype=float, copy=True)
        landmarks[:, 0] = 1.0 - landmarks[:, 0]
        world = hand.world_landmarks
        if world is not None:
            world = np.array(world, dtype=float, copy=True)
            world[:, 0] = -world[:, 0]  # metres about the hand centre
        return replace(hand, landmarks=landmarks, world_landmarks=world)

    def pose(self, pose: np.ndarray | None) -> np.ndarray | None:
        if pose is None or np.shape(pose) != (33, 4):
            return pose
        out = np.array(pose, dtype=float, copy=True)
        if self.mirrored:  # the model saw a mirror image: its "right" arm is the operator's left
            out = out[_POSE_SWAP]
        if self.flip_x:
            out[:, 0] = 1.0 - out[:, 0]
        return out

    def apply(self, obs: Observation) -> Observation:
        """The observation in the operator's frame (a copy; ``obs`` is not changed)."""
        if not self.flip_x and not (self.mirrored and obs.pose is not None):
            return obs
        return replace(obs, hands=[self.hand(h) for h in obs.hands], pose=self.pose(obs.pose))


__all__ = ["FACINGS", "Facing", "OperatorFrame"]

"""The project's kinematic hand: joint angles -> the 21 MediaPipe landmarks, and a pinhole camera.

Two skeletons, one forward kinematics (lengths in any unit, landmarks in the same):

- ``Skeleton.sample(rng)``: adult right hands (mm, after Buryanov & Kotiuk 2010 and
  MediaPipe's own world landmarks), each with its own bone-length and palm-shape jitter.
  ``datasets.synthesize`` poses them for the classes without real photos here (ThumbUp,
  FingerGun) and for the negatives of the ``None`` class.
- ``Skeleton.planar(lengths)`` with ``HandPose.planar(angles)``: every digit starts along its
  rest ray and flexes in one plane through it, so the flexion ``geometry.finger_flexions``
  measures is the sum of its joint angles. The trace generator sizes it from MediaPipe's
  real test hands (m): the ground truth of the retargeting tests.

Hand frame (right hand): x radial (towards the thumb), y distal (wrist -> fingers),
z palmar (the direction the palm faces). A camera frame is x right, y down, z forward,
so "palm towards the camera, fingers up" is ``rotation(0, 0, 0)`` = diag(1, -1, -1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

# Landmark indices (MediaPipe order).
WRIST = 0
THUMB = (1, 2, 3, 4)  # CMC, MCP, IP, TIP
FINGERS = ((5, 6, 7, 8), (9, 10, 11, 12), (13, 14, 15, 16), (17, 18, 19, 20))  # MCP..TIP
CHAINS = tuple((WRIST, *digit) for digit in (THUMB, *FINGERS))  # wrist -> tip, thumb first

# Rest skeleton (mm). MCP heads in the palm plane, phalanx lengths proximal/middle/distal.
MCP_POSITIONS = np.array(
    [[24.0, 86.0, 0.0], [4.0, 90.0, 0.0], [-14.0, 84.0, 0.0], [-30.0, 74.0, 0.0]]
)
FINGER_SPLAY = np.radians([8.0, 0.0, -8.0, -16.0])  # rest direction of each finger in the palm
PHALANGES = np.array(
    [[40.0, 24.0, 20.0], [44.0, 28.0, 21.0], [41.0, 27.0, 21.0], [32.0, 19.0, 19.0]]
)
THUMB_CMC = np.array([22.0, 26.0, 8.0])
THUMB_BONES = np.array([38.0, 32.0, 26.0])  # metacarpal, proximal, distal
# Planar skeleton: rest ray of each digit (wrist -> base), degrees from distal towards radial.
PLANAR_RAYS_DEG = (55.0, 12.0, 0.0, -11.0, -23.0)

PALMAR = np.array([0.0, 0.0, 1.0])
ULNAR = np.array([-1.0, 0.0, 0.0])


@dataclass(slots=True)
class HandPose:
    """Joint angles in radians. Flexion is positive towards the palm.

    ``finger_flex`` (4, 3): MCP, PIP, DIP flexion of index, middle, ring, pinky.
    ``finger_abduction`` (4,): sideways spread at the MCP (positive = radial).
    ``thumb_spread``: angle of the thumb metacarpal from the distal axis towards radial
    (0 = along the index, 90 deg = straight out sideways) in the palm plane.
    ``thumb_palmar``: lift of the thumb metacarpal out of the palm plane towards palmar.
    ``thumb_flex`` (2,): MCP and IP flexion; ``thumb_bend_dir``: how far the thumb's
    flexion plane tips from ulnar (0) towards palmar (pi/2), before it is made
    perpendicular to the metacarpal. ``thumb_cmc_flex``: flexion of the metacarpal itself
    in that plane, away from the direction that spread and lift give it.
    """

    finger_flex: np.ndarray
    finger_abduction: np.ndarray = field(default_factory=lambda: np.zeros(4))
    thumb_spread: float = np.radians(45.0)
    thumb_palmar: float = np.radians(20.0)
    thumb_flex: np.ndarray = field(default_factory=lambda: np.zeros(2))
    thumb_bend_dir: float = np.radians(40.0)
    thumb_cmc_flex: float = 0.0

    @classmethod
    def planar(cls, angles: Sequence[Sequence[float]]) -> HandPose:
        """For ``Skeleton.planar``: joint angles per digit, thumb (CMC, MCP, IP) first, then
        fingers (MCP, PIP, DIP). The thumb flexes across the palm tipped 45 degrees towards
        palmar: with its ray ``spread`` off distal, ``arctan(cos spread)`` is that split."""
        thumb = np.asarray(angles[0], dtype=float)
        spread = float(np.radians(PLANAR_RAYS_DEG[0]))
        return cls(
            finger_flex=np.asarray(angles[1:], dtype=float),
            thumb_spread=spread,
            thumb_palmar=0.0,
            thumb_flex=thumb[1:],
            thumb_bend_dir=float(np.arctan(np.cos(spread))),
            thumb_cmc_flex=float(thumb[0]),
        )


@dataclass(slots=True)
class Skeleton:
    mcp_positions: np.ndarray = field(default_factory=lambda: MCP_POSITIONS.copy())
    phalanges: np.ndarray = field(default_factory=lambda: PHALANGES.copy())
    thumb_cmc: np.ndarray = field(default_factory=lambda: THUMB_CMC.copy())
    thumb_bones: np.ndarray = field(default_factory=lambda: THUMB_BONES.copy())
    finger_splay: np.ndarray = field(default_factory=lambda: FINGER_SPLAY.copy())

    @classmethod
    def sample(cls, rng: np.random.Generator, jitter: float = 0.08) -> Skeleton:
        """A plausible individual hand: per-bone length and palm-shape jitter."""

        def scale(a: np.ndarray) -> np.ndarray:
            return a * rng.normal(1.0, jitter, a.shape).clip(1 - 2 * jitter, 1 + 2 * jitter)

        overall = rng.uniform(0.85, 1.15)
        mcp = MCP_POSITIONS + rng.normal(0.0, 3.0, MCP_POSITIONS.shape) * [1, 1, 0.5]
        return cls(
            mcp_positions=mcp * overall,
            phalanges=scale(PHALANGES) * overall,
            thumb_cmc=(THUMB_CMC + rng.normal(0.0, 3.0, 3)) * overall,
            thumb_bones=scale(THUMB_BONES) * overall,
        )

    @classmethod
    def planar(cls, lengths: np.ndarray) -> Skeleton:
        """A skeleton whose digits start along ``PLANAR_RAYS_DEG``; ``lengths`` (5, 4) per
        digit, thumb first: the base bone (wrist -> CMC / MCP), then the three others."""
        lengths = np.asarray(lengths, dtype=float)
        rays = np.radians(PLANAR_RAYS_DEG)
        bases = np.stack([np.sin(rays), np.cos(rays), np.zeros(5)], axis=1) * lengths[:, :1]
        return cls(
            mcp_positions=bases[1:],
            phalanges=lengths[1:, 1:],
            thumb_cmc=bases[0],
            thumb_bones=lengths[0, 1:],
            finger_splay=rays[1:],
        )


def bone_lengths(landmarks: np.ndarray) -> np.ndarray:
    """(..., 5, 4) bone lengths per digit (wrist -> tip, thumb first) of (..., 21, 3) landmarks."""
    chains = np.array(CHAINS)
    bones = landmarks[..., chains[:, 1:], :] - landmarks[..., chains[:, :-1], :]
    return np.linalg.norm(bones, axis=-1)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _chain(base: np.ndarray, direction: np.ndarray, bend: np.ndarray, lengths, angles):
    """Points of a planar chain bending from ``direction`` towards ``bend``."""
    points, total, position = [], 0.0, base
    for length, angle in zip(lengths, angles, strict=True):
        total += angle
        position = position + length * (np.cos(total) * direction + np.sin(total) * bend)
        points.append(position)
    return points


def forward_kinematics(pose: HandPose, skeleton: Skeleton | None = None) -> np.ndarray:
    """21 landmarks of a right hand in the hand frame (the skeleton's unit)."""
    sk = skeleton or Skeleton()
    out = np.zeros((21, 3))
    for f, idx in enumerate(FINGERS):
        angle = sk.finger_splay[f] + pose.finger_abduction[f]
        direction = np.array([np.sin(angle), np.cos(angle), 0.0])
        out[idx[0]] = sk.mcp_positions[f]
        chain = _chain(sk.mcp_positions[f], direction, PALMAR, sk.phalanges[f], pose.finger_flex[f])
        out[list(idx[1:])] = chain
    # Thumb: metacarpal direction from spread (in palm) and palmar lift, then CMC/MCP/IP flex.
    s, p = pose.thumb_spread, pose.thumb_palmar
    meta = _unit(np.array([np.sin(s) * np.cos(p), np.cos(s) * np.cos(p), np.sin(p)]))
    bend = np.cos(pose.thumb_bend_dir) * ULNAR + np.sin(pose.thumb_bend_dir) * PALMAR
    bend = _unit(bend - (bend @ meta) * meta)
    out[THUMB[0]] = sk.thumb_cmc
    angles = (pose.thumb_cmc_flex, *pose.thumb_flex)
    out[list(THUMB[1:])] = _chain(sk.thumb_cmc, meta, bend, sk.thumb_bones, angles)
    return out


def rotation(roll: float, yaw: float, pitch: float) -> np.ndarray:
    """Camera-from-hand rotation: palm to the camera, fingers up, then pitch (about the
    camera x axis), yaw (about y) and roll (in the image plane, about z; positive turns
    "up" towards image right)."""
    cr, sr, cy, sy, cp, sp = (
        np.cos(roll),
        np.sin(roll),
        np.cos(yaw),
        np.sin(yaw),
        np.cos(pitch),
        np.sin(pitch),
    )
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    return rz @ ry @ rx @ np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True, slots=True)
class Camera:
    width: int = 640
    height: int = 480
    focal_px: float = 600.0

    def project(self, points_cam_mm: np.ndarray, depth_gain: float = 0.6) -> np.ndarray:
        """Pinhole projection to MediaPipe-style pixel landmarks (u, v, z).

        z is depth relative to the wrist in the same pixel scale as u, multiplied by
        ``depth_gain``: MediaPipe's image-space z is compressed (measured ~0.6 on the
        real images in ../shared/data, 10-90 % range 0.4-0.9)."""
        depth = points_cam_mm[:, 2]
        u = self.focal_px * points_cam_mm[:, 0] / depth + self.width / 2
        v = self.focal_px * points_cam_mm[:, 1] / depth + self.height / 2
        z = depth_gain * self.focal_px * (depth - depth[WRIST]) / depth[WRIST]
        return np.stack([u, v, z], axis=1)

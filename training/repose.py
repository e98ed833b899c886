"""Re-posing real hands: the same recorded landmarks seen at another camera roll.

Turning a hand in the image plane about its wrist is exactly what a camera roll does to
it (x and y rotate, z stays), so a turned real hand is a real hand of another pose:

- a real ThumbUp turned by 180 deg is a real thumbs-down (None); by 90 deg a sideways
  thumb (None);
- a real L-shaped "Gun" (index up, thumb out to the side) turned by 90 deg the way that
  brings the thumb up is a real FingerGun;
- any real hand turned by a random angle and relabelled by the orientation rules
  (rules.py) teaches which directions each class allows.

Hands with depth (the photos' MediaPipe landmarks) can also be **tilted** out of the
image plane (:func:`tilted`): turned about the wrist in 3D by a pitch and a yaw within
what an operator in front of a camera does, and seen from the other side (the back of
the hand instead of the palm, or the other way round) by a half turn about the vertical
axis, then projected orthographically. A 2D view of the back of a hand is, to first
order, the mirror image of the palm's view, with the depth reversed; the tilt adds the
foreshortened views (a palm leaning towards the camera, a fist with its knuckles to it)
that the photos, taken square to the camera, lack. MediaPipe's image z is compressed
(about 0.6 of the true depth, measured on the photos by how well the bones keep their
lengths), so each hand's depth is first rescaled by its own fitted gain
(:func:`depth_gain`). The image chirality of the tilted hand is what it looks like (a
right hand seen from the back looks like a left one: MediaPipe's raw label follows the
shape in the image), and the label comes from the shape by the orientation rules.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gesture_teleop.training import handmodel as hm
from gesture_teleop.training.datasets import LandmarkSet
from gesture_teleop.training.rules import angle_from_up, label_by_rules


def turn_points(points: np.ndarray, degrees) -> np.ndarray:
    """Hands (N, 21, 3) turned about their wrists by ``degrees`` (scalar or (N,))
    counter-clockwise on screen (image y points down)."""
    p = np.array(points, dtype=np.float64, copy=True)
    a = np.radians(np.broadcast_to(np.asarray(degrees, float), (len(p),)))[:, None]
    c, s = np.cos(a), np.sin(a)
    v = p[:, :, :2] - p[:, :1, :2]
    # counter-clockwise on screen with y down: x' = c x + s y, y' = -s x + c y
    p[:, :, 0] = p[:, :1, 0] + c * v[..., 0] + s * v[..., 1]
    p[:, :, 1] = p[:, :1, 1] - s * v[..., 0] + c * v[..., 1]
    return p


def turned(
    data: LandmarkSet, degrees, *, tag: str | None = None, origin: str = "turned"
) -> LandmarkSet:
    """``data`` turned by ``degrees`` and relabelled from its shapes by the orientation
    rules; ambiguous hands are dropped."""
    points = turn_points(data.points, degrees)
    out = LandmarkSet(
        points, data.right, data.has_depth, data.labels, data.source,
        data.person, data.tag if tag is None else tag, data.variant, origin, data.shapes,
        data.key,
    )  # fmt: skip
    return out.relabel(label_by_rules(points, data.shapes))


def thumb_up_angle(points: np.ndarray) -> np.ndarray:
    """Of +90 and -90 deg, the turn that brings each hand's thumb (MCP -> tip) nearer to up."""
    plus = angle_from_up(turn_points(points, 90.0)[:, 4, :2] - turn_points(points, 90.0)[:, 2, :2])
    minus = angle_from_up(
        turn_points(points, -90.0)[:, 4, :2] - turn_points(points, -90.0)[:, 2, :2]
    )
    return np.where(plus <= minus, 90.0, -90.0)


def random_rolls(data: LandmarkSet, copies: int, seed: int) -> LandmarkSet:
    """``copies`` copies of every hand turned by uniform random angles (-180..180),
    relabelled by the rules (so most gestures become None when far from up)."""
    rng = np.random.default_rng(seed)
    sets = []
    for _ in range(copies):
        sets.append(turned(data, rng.uniform(-180.0, 180.0, len(data)), origin="rolled"))
    return LandmarkSet.concat(sets)


# The kinematic hand's bone lengths at rest (thumb first, wrist -> tip per digit): the
# template that the depth gain is fitted against.
_BONES = hm.bone_lengths(hm.forward_kinematics(hm.HandPose(finger_flex=np.zeros((4, 3)))))
_GAINS = np.linspace(0.3, 1.5, 61)


def depth_gain(points: np.ndarray) -> np.ndarray:
    """Per hand (N, 21, 3), the factor by which its z is compressed: the gain g for
    which the bones of (x, y, z / g), scaled as one, best match the kinematic hand's
    proportions (a grid over 0.3..1.5; flat hands, whose z says little, land anywhere
    near the median 0.6 and are barely changed by the tilt's depth anyway)."""
    p = np.asarray(points, float) - np.asarray(points, float)[:, :1]
    template = _BONES.reshape(-1)
    errors = []
    for g in _GAINS:
        lengths = hm.bone_lengths(p * np.array([1.0, 1.0, 1.0 / g])).reshape(len(p), -1)
        scale = lengths @ template / (template @ template)
        errors.append(((lengths - scale[:, None] * template) ** 2).sum(axis=1) / scale**2)
    return _GAINS[np.argmin(np.array(errors), axis=0)]


@dataclass(frozen=True, slots=True)
class TiltConfig:
    copies: int = 2  # tilted copies of every hand with depth
    pitch_deg: float = 40.0  # about the image x axis, uniform +-
    yaw_deg: float = 40.0  # about the image y axis, uniform +-
    other_side: float = 0.5  # share of copies seen from the other side (a half turn in yaw)

    def __post_init__(self) -> None:
        if self.copies < 0 or not 0.0 <= self.other_side <= 1.0:
            raise ValueError("tilt copies must be >= 0 and other_side in [0, 1]")
        if not 0.0 <= self.pitch_deg <= 90.0 or not 0.0 <= self.yaw_deg <= 90.0:
            raise ValueError("tilt pitch and yaw must be in [0, 90] degrees")


def _signed_palm_area(p: np.ndarray) -> np.ndarray:
    """> 0 for a hand that looks right in the image (thumb side on the image right when
    the fingers point up), from the wrist, index and pinky knuckles."""
    a, b = p[:, 5, :2] - p[:, 0, :2], p[:, 17, :2] - p[:, 0, :2]
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def tilt_points(
    points: np.ndarray, pitch_deg, yaw_deg, gain: np.ndarray | None = None
) -> np.ndarray:
    """Hands (N, 21, 3) turned about their wrists by ``pitch`` (about the image x axis)
    then ``yaw`` (about the image y axis), degrees, projected orthographically; z is
    divided by ``gain`` before the turn and multiplied by it after (MediaPipe's scale)."""
    p = np.array(points, dtype=np.float64, copy=True)
    n = len(p)
    g = np.ones(n) if gain is None else np.asarray(gain, float)
    wrist = p[:, :1].copy()
    v = (p - wrist) * np.stack([np.ones(n), np.ones(n), 1.0 / g], axis=1)[:, None]
    a = np.radians(np.broadcast_to(np.asarray(pitch_deg, float), (n,)))
    b = np.radians(np.broadcast_to(np.asarray(yaw_deg, float), (n,)))
    ca, sa, cb, sb = np.cos(a)[:, None], np.sin(a)[:, None], np.cos(b)[:, None], np.sin(b)[:, None]
    y = ca * v[..., 1] - sa * v[..., 2]
    z = sa * v[..., 1] + ca * v[..., 2]
    x = cb * v[..., 0] + sb * z
    z = -sb * v[..., 0] + cb * z
    out = np.stack([x, y, z * g[:, None]], axis=-1)
    return out + wrist


def tilted(data: LandmarkSet, cfg: TiltConfig, seed: int) -> LandmarkSet:
    """``cfg.copies`` tilted copies (origin ``reposed``) of every hand with depth,
    labelled by the orientation rules from their shapes, chirality as they look."""
    base = data.take(data.has_depth)
    if cfg.copies == 0 or not len(base):
        return LandmarkSet.empty()
    rng = np.random.default_rng(seed)
    gain = depth_gain(base.points)
    sets = []
    for _ in range(cfg.copies):
        n = len(base)
        yaw = rng.uniform(-cfg.yaw_deg, cfg.yaw_deg, n)
        yaw = yaw + np.where(rng.random(n) < cfg.other_side, 180.0, 0.0)
        points = tilt_points(base.points, rng.uniform(-cfg.pitch_deg, cfg.pitch_deg, n), yaw, gain)
        flipped = np.sign(_signed_palm_area(points)) != np.sign(_signed_palm_area(base.points))
        out = LandmarkSet(
            points, base.right != flipped, base.has_depth, base.labels, base.source,
            base.person, base.tag, base.variant, "reposed", base.shapes, base.key,
        )  # fmt: skip
        sets.append(out.relabel(label_by_rules(points, base.shapes)))
    return LandmarkSet.concat(sets)

"""Re-posing real hands: the same recorded landmarks seen at another camera roll.

Turning a hand in the image plane about its wrist is exactly what a camera roll does to
it (x and y rotate, z stays), so a turned real hand is a real hand of another pose:

- a real ThumbUp turned by 180 deg is a real thumbs-down (None); by 90 deg a sideways
  thumb (None);
- a real L-shaped "Gun" (index up, thumb out to the side) turned by 90 deg the way that
  brings the thumb up is a real FingerGun;
- any real hand turned by a random angle and relabelled by the orientation rules
  (rules.py) teaches which directions each class allows.
"""

from __future__ import annotations

import numpy as np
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

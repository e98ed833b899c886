"""The trackers' per-frame geometry in its fast form is the plain definition, bit for bit."""

from __future__ import annotations

import numpy as np
from gesture_teleop.daemon.perception.hands import hand_centre
from gesture_teleop.daemon.perception.parallel_hands import Box, hand_box


def _hands(n: int):
    rng = np.random.default_rng(17)
    for i in range(n):
        kind = i % 3
        if kind == 0:  # anywhere, a little outside the image too
            lm = rng.uniform(-0.2, 1.2, (21, 3))
        elif kind == 1:  # on the pixel grid: where a rounding would show
            lm = rng.integers(0, 640, (21, 3)) / 640
        else:
            lm = rng.normal(0.5, 0.1, (21, 3))
        yield lm.astype(np.float32 if i % 5 else np.float64)


def test_hand_box_and_centre_are_the_plain_definitions() -> None:
    sizes = [(640, 480), (1280, 720), (1920, 1080), (320, 240)]
    for i, lm in enumerate(_hands(1000)):
        width, height = sizes[i % len(sizes)]
        x, y = lm[:, 0] * width, lm[:, 1] * height
        plain = Box(int(x.min()), int(y.min()), int(np.ceil(x.max())) + 1,
                    int(np.ceil(y.max())) + 1)  # fmt: skip
        assert hand_box(lm, width, height) == plain
        centre, mean = hand_centre(lm), lm[:, :2].mean(axis=0)
        assert centre.dtype == mean.dtype and np.array_equal(centre, mean)


def test_the_pair_drops_a_hand_tracked_twice() -> None:
    """The serial tracker's pair keeps the surer of two overlapping hands (as the slots
    do), and the pair's order when nothing overlaps."""
    from gesture_teleop.daemon.perception.parallel_hands import _distinct, _Hand

    def hand(score: float, box: Box) -> _Hand:
        return _Hand(np.zeros((21, 3), np.float32), None, "Left", score, box)

    left, twice, right = (hand(0.9, Box(0, 0, 100, 100)), hand(0.8, Box(10, 10, 105, 105)),
                          hand(0.95, Box(300, 0, 400, 100)))  # fmt: skip
    assert _distinct([twice, left], 0.4) == [left]
    assert _distinct([left, right], 0.4) == [left, right]
    assert _distinct([twice, left, right], 0.4) == [right, left]

"""Temporal debounce of per-frame gestures, one instance per hand.

A new gesture must be seen ``enter_frames`` frames in a row before it becomes the
output. While a gesture is the output, other frames are tolerated:

- a run of ``enter_frames`` frames of another real gesture switches to it **directly**
  (palm -> fist is a switch, never a detour through ``None``);
- anything else (``None``, a mix) is held through ``exit_frames - 1`` frames and left to
  ``NONE`` on the ``exit_frames``-th.

A frame whose raw gesture differs from the output is a *pending change*: the output is
still the old gesture, but the hand is no longer showing it (``raw_gesture != gesture``
on the observation). The policies stop following the hand on such a frame (they hold),
so the old mode never follows the hand while it changes shape.

Latency at 30 fps (33.3 ms per frame), defaults enter=2, exit=3:
- entering a gesture, or switching to another one: (enter_frames - 1) frames = 33 ms;
- leaving to None (the robot stops following on the first frame already): 67 ms.
Entering is kept short because gesture onset -> first command must stay under 100 ms
at 30 fps (issue 7); a one-frame flicker still never switches anything, and the
classifier's None class and score threshold reject mid-transition shapes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from gesture_teleop.daemon.perception.types import Gesture, Handedness, HandObservation

DEFAULT_ENTER_FRAMES = 2
DEFAULT_EXIT_FRAMES = 3


@dataclass(frozen=True, slots=True)
class DebounceConfig:
    enter_frames: int = DEFAULT_ENTER_FRAMES
    exit_frames: int = DEFAULT_EXIT_FRAMES

    def __post_init__(self) -> None:
        for name in ("enter_frames", "exit_frames"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")

    def latency_ms(self, fps: float = 30.0) -> dict[str, float]:
        frame = 1000.0 / fps
        return {
            "enter": (self.enter_frames - 1) * frame,
            "exit": (self.exit_frames - 1) * frame,
            "switch": (self.enter_frames - 1) * frame,
        }

    def build(self) -> GestureDebouncer:
        return GestureDebouncer(self.enter_frames, self.exit_frames)


class GestureDebouncer:
    def __init__(
        self, enter_frames: int = DEFAULT_ENTER_FRAMES, exit_frames: int = DEFAULT_EXIT_FRAMES
    ) -> None:
        self.config = DebounceConfig(enter_frames, exit_frames)
        self.reset()

    def reset(self) -> None:
        """Forget all history (call when the hand is lost or re-acquired)."""
        self.current = Gesture.NONE
        self.current_score = 0.0
        self._candidate = Gesture.NONE  # the run of one raw gesture other than `current`
        self._candidate_count = 0
        self._away_count = 0  # frames in a row whose raw gesture is not `current`

    def update(self, raw: Gesture, score: float) -> tuple[Gesture, float]:
        """Feed one frame's classifier output; returns the debounced (gesture, score)."""
        raw = Gesture(raw)
        cfg = self.config
        if raw is self.current:
            self._away_count = 0
            self._candidate, self._candidate_count = Gesture.NONE, 0
            if raw is Gesture.NONE:
                return Gesture.NONE, float(score)
            self.current_score = float(score)
            return self.current, self.current_score
        self._away_count += 1
        if raw is Gesture.NONE:
            self._candidate, self._candidate_count = Gesture.NONE, 0
        elif raw is self._candidate:
            self._candidate_count += 1
        else:
            self._candidate, self._candidate_count = raw, 1
        if self._candidate_count >= cfg.enter_frames:  # entered, or switched directly
            self.current, self.current_score = raw, float(score)
            self._away_count = 0
            self._candidate, self._candidate_count = Gesture.NONE, 0
            return self.current, self.current_score
        if self.current is not Gesture.NONE and self._away_count >= cfg.exit_frames:
            self.current, self.current_score = Gesture.NONE, 0.0  # left; a run keeps counting
        if self.current is Gesture.NONE:
            return Gesture.NONE, 0.0
        return self.current, self.current_score  # a pending change: the old gesture, held


@dataclass(slots=True)
class HandDebouncers:
    """One debouncer per operator hand. ``apply`` writes ``raw_gesture`` and the
    debounced ``gesture``/``gesture_score`` into each observation; a hand that is not
    seen in a frame has its debouncer reset, so it re-enters from scratch."""

    config: DebounceConfig = field(default_factory=DebounceConfig)
    _by_hand: dict[Handedness, GestureDebouncer] = field(default_factory=dict)

    def reset(self) -> None:
        self._by_hand.clear()

    def apply(
        self, hands: list[HandObservation], raw: list[tuple[Gesture, float]]
    ) -> list[HandObservation]:
        seen = set()
        for hand, (gesture, score) in zip(hands, raw, strict=True):
            debouncer = self._by_hand.setdefault(hand.handedness, self.config.build())
            hand.raw_gesture = gesture
            hand.gesture, hand.gesture_score = debouncer.update(gesture, score)
            seen.add(hand.handedness)
        for side in list(self._by_hand):
            if side not in seen:
                del self._by_hand[side]
        return hands

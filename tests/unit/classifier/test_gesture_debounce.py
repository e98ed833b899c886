"""Temporal debounce: enter after N equal frames, switch directly after N frames of another
gesture, leave to None after M others."""

from __future__ import annotations

import numpy as np
import pytest
from gesture_teleop.daemon.perception.debounce import (
    DebounceConfig,
    GestureDebouncer,
    HandDebouncers,
)
from gesture_teleop.daemon.perception.types import Gesture, HandObservation

P, F, N = Gesture.OPEN_PALM, Gesture.CLOSED_FIST, Gesture.NONE


def _run(debouncer: GestureDebouncer, seq: list[Gesture]) -> list[Gesture]:
    return [debouncer.update(g, 0.9)[0] for g in seq]


def test_enter_needs_n_consecutive_frames() -> None:
    d = GestureDebouncer(enter_frames=3, exit_frames=2)
    assert _run(d, [P, P, F, P, P, P, P]) == [N, N, N, N, N, P, P]


def test_exit_after_m_other_frames_and_flicker_is_ignored() -> None:
    d = GestureDebouncer(enter_frames=2, exit_frames=3)
    out = _run(d, [F, F, N, N, F, N, N, N, N])
    assert out == [N, F, F, F, F, F, F, N, N]


def test_switch_is_direct_after_the_enter_frames() -> None:
    # Issue 14: a change between two real gestures no longer detours through None (which
    # cost exit + enter frames); it takes the enter frames, like entering from None.
    d = GestureDebouncer(enter_frames=3, exit_frames=3)
    out = _run(d, [P, P, P] + [F] * 6)
    assert out == [N, N, P, P, P, F, F, F, F]
    assert out.index(F) - 3 == DebounceConfig(3, 3).latency_ms(30)["switch"] / (1000 / 30)
    d = GestureDebouncer(enter_frames=2, exit_frames=3)
    assert _run(d, [P, P, F, F, F]) == [N, P, P, F, F]


def test_a_pending_change_holds_the_old_gesture_until_it_resolves() -> None:
    d = GestureDebouncer(enter_frames=2, exit_frames=3)
    # one frame of the classifier's None between palm and fist (a shape in transition)
    assert _run(d, [P, P, N, F, F]) == [N, P, P, P, F]
    # a one-frame flicker of another gesture never switches
    d = GestureDebouncer(enter_frames=2, exit_frames=3)
    assert _run(d, [P, P, F, P, F, P]) == [N, P, P, P, P, P]
    # a mix that never settles on one gesture leaves to None after the exit frames
    d = GestureDebouncer(enter_frames=2, exit_frames=3)
    assert _run(d, [P, P, F, N, Gesture.THUMB_UP, N]) == [N, P, P, P, N, N]


def test_enter_longer_than_exit_leaves_first_then_enters() -> None:
    d = GestureDebouncer(enter_frames=5, exit_frames=3)
    out = _run(d, [P] * 5 + [F] * 6)
    assert out == [N, N, N, N, P, P, P, N, N, F, F]


def test_one_frame_settings_pass_through() -> None:
    d = GestureDebouncer(1, 1)
    seq = [P, F, N, P, Gesture.THUMB_UP]
    assert _run(d, seq) == seq


def test_reset_and_score() -> None:
    d = GestureDebouncer(2, 2)
    d.update(P, 0.7)
    assert d.update(P, 0.8) == (P, 0.8)
    d.reset()
    assert d.update(P, 0.9) == (N, 0.0)


def test_latency_numbers_at_30_fps() -> None:
    lat = DebounceConfig(3, 3).latency_ms(30.0)
    assert lat == pytest.approx({"enter": 66.67, "exit": 66.67, "switch": 66.67}, abs=0.01)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "3"])
def test_config_validation(bad) -> None:
    with pytest.raises(ValueError):
        DebounceConfig(enter_frames=bad)
    with pytest.raises(ValueError):
        GestureDebouncer(3, bad)


def test_per_hand_bank_resets_a_lost_hand() -> None:
    bank = HandDebouncers(DebounceConfig(2, 2))

    def frame(*sides: str) -> list[HandObservation]:
        return [HandObservation(s, np.zeros((21, 3))) for s in sides]

    hands = bank.apply(frame("Left", "Right"), [(P, 0.9), (F, 0.9)])
    assert [h.gesture for h in hands] == [N, N]
    hands = bank.apply(frame("Left", "Right"), [(P, 0.9), (F, 0.9)])
    assert [h.gesture for h in hands] == [P, F]
    assert [h.raw_gesture for h in hands] == [P, F]
    bank.apply(frame("Left"), [(P, 0.9)])  # right hand lost -> its state is dropped
    hands = bank.apply(frame("Left", "Right"), [(P, 0.9), (F, 0.9)])
    assert [h.gesture for h in hands] == [P, N]

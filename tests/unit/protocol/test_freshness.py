"""Freshness rules: stale and repeated counters are refused, restarts resync, and nothing
depends on comparing clocks or on one session's stamps against another's."""

from __future__ import annotations

import pytest
from gesture_teleop.protocol.errors import StaleCounter
from gesture_teleop.protocol.freshness import (
    RESYNC_FRAMES,
    SESSIONS_KEPT,
    E2EReceiver,
    SessionFreshness,
)


def test_session_seq_must_advance_and_may_wrap() -> None:
    f = SessionFreshness()
    f.accept(7, 1)
    f.accept(7, 2)
    for stale in (2, 1, 0):
        with pytest.raises(StaleCounter):
            f.accept(7, stale)
    f.accept(7, 5)  # gaps are fine (lost messages)
    w = SessionFreshness()
    w.accept(1, 2**32 - 1)
    w.accept(1, 0)  # wraps


def test_sessions_are_independent_so_no_sender_can_lock_another_out() -> None:
    """The old rule retired a session as soon as another one was seen with a newer stamp:
    one future-stamped datagram locked every later sender out. Now each session only has
    to keep its own seq moving."""
    f = SessionFreshness()
    f.accept(1, 100)
    f.accept(666, 0)  # a forged/skewed sender appears
    f.accept(1, 101)  # the live sender is not affected
    f.accept(2, 0)  # a restarted sender starts at 0
    f.accept(1, 102)
    f.accept(2, 1)
    with pytest.raises(StaleCounter):
        f.accept(1, 100)  # a replay within a session is still refused


def test_the_number_of_sessions_remembered_is_bounded() -> None:
    f = SessionFreshness()
    for session in range(1, SESSIONS_KEPT + 10):
        f.accept(session, 5)
    assert f.last(1) is None  # the least recently heard were forgotten
    assert f.last(SESSIONS_KEPT + 9) == 5


def _stream(rx: E2EReceiver, counters) -> list[bool]:
    results = []
    for c in counters:
        try:
            rx.check(c % 16)
        except StaleCounter:
            results.append(False)
        else:
            rx.commit(c % 16)
            results.append(True)
    return results


def test_e2e_accepts_in_order_and_small_gaps() -> None:
    rx = E2EReceiver()
    assert _stream(rx, [0, 1, 2, 4, 7, 8]) == [True] * 6


def test_e2e_refuses_repeats_and_counters_out_of_the_window() -> None:
    rx = E2EReceiver()
    rx.check(3)
    rx.commit(3)
    with pytest.raises(StaleCounter):
        rx.check(3)  # exact repeat
    with pytest.raises(StaleCounter):
        rx.check(12)  # too far ahead (or behind): an old frame


def test_e2e_check_does_not_move_the_state_only_commit_does() -> None:
    """A frame that passes the check but is never authenticated (forged) must not advance
    the stream: the real sender's next frame still fits."""
    rx = E2EReceiver()
    assert _stream(rx, [5])
    rx.check(6)  # a forged frame with the next counter: not committed
    rx.check(6)  # the real one with the same counter still passes
    rx.commit(6)


def test_e2e_restart_resyncs_within_the_bound() -> None:
    rx = E2EReceiver()
    assert all(_stream(rx, range(5, 12)))
    after = _stream(rx, range(0, 6))  # the sender restarted: counter 0.. again
    assert after[RESYNC_FRAMES - 1 :] == [True] * (6 - RESYNC_FRAMES + 1)
    assert not any(after[: RESYNC_FRAMES - 1])


def test_e2e_single_replayed_frames_cannot_hijack_a_live_stream() -> None:
    rx = E2EReceiver()
    recorded = [c % 16 for c in range(40)]
    accepted_live = 0
    for i in range(40):
        live = (60 + i) % 16
        try:
            rx.check(live)
        except StaleCounter:
            continue
        rx.commit(live)
        accepted_live += 1
        replayed = recorded[(7 * i) % 40]  # one old frame between two live ones
        if (replayed - live) % 16 not in (1, 2, 3):
            with pytest.raises(StaleCounter):
                rx.check(replayed)
    assert accepted_live == 40

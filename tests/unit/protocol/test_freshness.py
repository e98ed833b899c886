"""Freshness rules: stale and repeated counters are refused, restarts resync, and nothing
depends on comparing clocks or on one session's stamps against another's."""

from __future__ import annotations

import pytest
from gesture_teleop.protocol.errors import StaleCounter
from gesture_teleop.protocol.freshness import SESSIONS_KEPT, E2EReceiver, SessionFreshness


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


def test_e2e_refuses_a_repeated_counter_and_tolerates_gaps() -> None:
    rx = E2EReceiver()
    rx.check(3)  # the first message of a sender: nothing to compare with
    rx.commit(3)
    with pytest.raises(StaleCounter):
        rx.check(3)
    for counter, delta in ((4, 1), (9, 5), (2, 9)):  # lost messages (a flood, an outage)
        assert rx.delta(counter) == delta
        rx.check(counter)
        rx.commit(counter)


def test_e2e_check_does_not_move_the_state_only_commit_does() -> None:
    rx = E2EReceiver()
    rx.commit(5)
    rx.check(6)  # checked, never committed (its cycle did not verify)
    rx.check(6)  # the real one with the same counter still passes
    rx.commit(6)

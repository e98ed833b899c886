"""Freshness rules: which sequence counters a receiver accepts. No clocks are compared.

Replays across time are refused by the robot's nonce (protocol/authority.py): a message
is taken only if it echoes a nonce issued in the last second. What is left here is the
order *within* one sender's stream:

* `SessionFreshness` (LCM, inproc): the header carries a random per-run `session` id and
  the 32-bit `seq`. Per message type and per session, `seq` must move forward
  (serial-number arithmetic, so it wraps): repeats and older seqs are refused. Sessions
  are independent of each other: a new session is neither compared with an old one nor
  does it replace it (who may command is the lease's business, not freshness'), so a
  future-stamped datagram or a sender with a skewed clock cannot lock anyone out.
  Stamps are for latency only.

* `E2EReceiver` (CAN): the 4-bit alive counter per sender session and message type,
  checked when the cycle's authenticator has verified (so the session is known and a
  forged frame cannot move it): a repeat of the last applied counter is refused, gaps
  are fine. Replays of whole cycles are refused by the authenticator itself (a cycle
  counter is used once per session and nonce, authority.UsedCycles). The 16-bit ms stamp
  on CAN is for latency only.
"""

from __future__ import annotations

from collections import OrderedDict

from gesture_teleop.protocol.errors import StaleCounter

SEQ_MODULUS = 2**32
SESSIONS_KEPT = 64  # per message type; the least recently heard beyond this is forgotten

COUNTER_MODULUS = 16


class SessionFreshness:
    """Per message type (LCM): the last accepted seq of each sender session."""

    __slots__ = ("_last", "kept")

    def __init__(self, kept: int = SESSIONS_KEPT) -> None:
        self._last: OrderedDict[int, int] = OrderedDict()
        self.kept = kept

    def accept(self, session: int, seq: int) -> None:
        """Take the message or raise StaleCounter. Call only for authentic messages."""
        last = self._last.get(session)
        if last is not None:
            delta = (seq - last) % SEQ_MODULUS
            if not 0 < delta < SEQ_MODULUS // 2:
                raise StaleCounter(f"seq {seq} not after {last} (session {session:#x})")
        self._last[session] = seq
        self._last.move_to_end(session)
        if len(self._last) > self.kept:
            self._last.popitem(last=False)

    def last(self, session: int) -> int | None:
        return self._last.get(session)


class E2EReceiver:
    """Per sender session and message type (CAN): the E2E alive counter of the last applied
    message. Applied are only messages of an authenticated cycle, and a cycle is used once
    (authority.UsedCycles), so the counter's job is what AUTOSAR E2E does for faults: a
    message repeating the last counter is refused; a jump (lost messages) is fine."""

    __slots__ = ("counter", "started")

    def __init__(self) -> None:
        self.counter = 0
        self.started = False

    def check(self, counter: int) -> None:
        if self.started and counter == self.counter:
            raise StaleCounter(f"repeated counter {counter}")

    def delta(self, counter: int) -> int:
        """Messages since the last applied one (1 = the next; 0 before the first)."""
        return (counter - self.counter) % COUNTER_MODULUS if self.started else 0

    def commit(self, counter: int) -> None:
        self.counter = counter
        self.started = True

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

* `E2EReceiver` (CAN): AUTOSAR-E2E-style check of the 4-bit alive counter per frame id
  stream. A frame is in sequence when its counter advances by 1..`max_delta_counter` from
  the last *committed* one (committed only when the cycle's authenticator verified, so
  a forged frame cannot move the state); a repeat or an out-of-window counter is refused,
  and after `resync_frames` consecutive in-order frames (a restarted sender) the stream
  is followed again. The 16-bit ms stamp on CAN is for latency only.
"""

from __future__ import annotations

from collections import OrderedDict

from gesture_teleop.protocol.errors import StaleCounter

SEQ_MODULUS = 2**32
SESSIONS_KEPT = 64  # per message type; the least recently heard beyond this is forgotten

COUNTER_MODULUS = 16
MAX_DELTA_COUNTER = 3  # up to 2 lost messages in between are tolerated
RESYNC_FRAMES = 2  # consecutive in-order frames that re-establish a lost/restarted stream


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
    """Per message type (CAN): E2E alive-counter state machine.

    `check` decides whether a frame's counter is in sequence (and advances the resync
    chain); `commit` records a message that was applied. Multi-frame messages call
    `check` on their first frame and `commit` once the set is authenticated.
    """

    __slots__ = (
        "_cand_counter",
        "_cand_run",
        "counter",
        "max_delta_counter",
        "resync_frames",
        "started",
    )

    def __init__(
        self, max_delta_counter: int = MAX_DELTA_COUNTER, resync_frames: int = RESYNC_FRAMES
    ) -> None:
        self.max_delta_counter = max_delta_counter
        self.resync_frames = resync_frames
        self.counter = 0
        self.started = False
        self._cand_counter = 0
        self._cand_run = 0

    def check(self, counter: int) -> None:
        """Raise StaleCounter unless the counter is in sequence (or ends a resync chain)."""
        if not self.started:
            return  # first message ever: nothing to compare with
        delta = (counter - self.counter) % COUNTER_MODULUS
        if 1 <= delta <= self.max_delta_counter:
            return
        if delta == 0:
            raise StaleCounter(f"repeated counter {counter}")
        in_order = self._cand_run and (counter - self._cand_counter) % COUNTER_MODULUS == 1
        self._cand_run = self._cand_run + 1 if in_order else 1
        self._cand_counter = counter
        if self._cand_run < self.resync_frames:
            raise StaleCounter(
                f"counter {counter} after {self.counter}: resync {self._cand_run}/"
                f"{self.resync_frames}"
            )

    def commit(self, counter: int) -> None:
        self.counter = counter
        self.started = True
        self._cand_run = 0

"""Typed rejections: every way a receiver refuses a message, and the tally of them.

Each exception names the `RejectCounters` field it is counted in. Codecs raise
them; transports catch them in `poll`, count them and drop the message, so
nothing rejected is applied and no exception escapes the receive loop.
Publishers raise them too (a NaN or out-of-range command is a sender bug).
"""

from __future__ import annotations

from gesture_teleop.protocol.messages import REJECT_FIELDS, RejectCounters


class RejectedMessage(ValueError):
    """Base class: the message was refused. `counter` is the RejectCounters field."""

    counter = "malformed"


class BadCrc(RejectedMessage):
    counter = "bad_crc"


class StaleCounter(RejectedMessage):
    """Repeated, replayed or out-of-order sequence counter / timestamp."""

    counter = "stale_counter"


class UnknownType(RejectedMessage):
    """Unknown CAN id, unknown channel, or a wrong LCM fingerprint."""

    counter = "wrong_type"


class Malformed(RejectedMessage):
    """Wrong length, truncated, oversized or otherwise undecodable."""

    counter = "malformed"


class OutOfRange(RejectedMessage):
    """NaN, inf, or a value outside the field's stated range."""

    counter = "out_of_range"


class BadMac(RejectedMessage):
    """No MAC, a wrong MAC, or a nonce that is not one of the robot's current ones."""

    counter = "bad_mac"


class NotHolder(RejectedMessage):
    """A command from a session that does not hold the control lease."""

    counter = "not_holder"


class AwaitingZero(RejectedMessage):
    """Motion refused: the robot waits for a zero/hold command from the lease holder."""

    counter = "awaiting_zero"


class RejectTally:
    """Mutable counts of rejections by reason; `snapshot()` gives a RejectCounters."""

    __slots__ = REJECT_FIELDS

    def __init__(self) -> None:
        for name in REJECT_FIELDS:
            setattr(self, name, 0)

    def count(self, error: RejectedMessage) -> None:
        setattr(self, error.counter, getattr(self, error.counter) + 1)

    def snapshot(self) -> RejectCounters:
        return RejectCounters(**{name: getattr(self, name) for name in REJECT_FIELDS})

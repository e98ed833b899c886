"""One small interface for every transport: publish / subscribe / poll / close.

A transport owns its codec, so callers only ever see semantic messages
(`gesture_teleop.protocol.messages`). It signs what it publishes (the key given at open,
or the empty-key MAC without one; see protocol/authority.py) and echoes the robot nonce
the caller passes. Everything a receiver refuses (bad CRC, stale counter, unknown type,
malformed, out of range, bad MAC, not the lease holder, awaiting zero) is counted in
`rejects` and never reaches a callback; no exception escapes `poll`. What is admitted is
decided by the transport's gate: `MacGate` (authentic messages only) unless the robot
installs its `RobotAuthority` with `set_gate`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Self

from gesture_teleop.protocol.authority import Gate, Mac, MacGate
from gesture_teleop.protocol.messages import Message, RejectCounters
from gesture_teleop.protocol.view import ViewCallback, ViewFrame

MessageCallback = Callable[[Message], None]


class Transport(ABC):
    name: str
    #: whether `publish_view` / `subscribe_view` work on this wire (LCM, Zenoh, inproc)
    carries_view: bool = False
    mac: Mac
    gate: Gate

    def _init_authority(self, key: bytes | None) -> None:
        self.mac = Mac(key)
        self.gate = MacGate()

    @property
    def keyed(self) -> bool:
        """True when a key signs and verifies; False: the empty-key MAC (no authenticity)."""
        return self.mac.keyed

    def set_gate(self, gate: Gate) -> None:
        """Decide admission with `gate` (the robot's RobotAuthority) instead of MAC only."""
        self.gate = gate

    @property
    @abstractmethod
    def session(self) -> int:
        """This sender run's session id, as receivers see it (LCM 62 bits, CAN 16 bits)."""

    @abstractmethod
    def publish(self, msg: Message, *, nonce: int = 0) -> None:
        """Encode, sign and send one message echoing `nonce` (non-blocking as far as the
        stack allows)."""

    def publish_cycle(self, msgs: Sequence[Message], *, nonce: int = 0) -> None:
        """Send several messages as one cycle (CAN: one authenticator frame for them all)."""
        for msg in msgs:
            self.publish(msg, nonce=nonce)

    @abstractmethod
    def subscribe(self, callback: MessageCallback, types: tuple[type, ...] | None = None) -> None:
        """Call `callback(msg)` from `poll` for every accepted message of `types` (all if None)."""

    @abstractmethod
    def poll(self, timeout: float = 0.0) -> int:
        """Receive and dispatch what is waiting, waiting up to `timeout` s for the first
        message. Returns how many messages were accepted and dispatched."""

    @abstractmethod
    def fileno(self) -> int:
        """A file descriptor that becomes readable when `poll` has work (for select/epoll)."""

    @property
    @abstractmethod
    def rejects(self) -> RejectCounters:
        """Counts of refused messages since the transport was opened."""

    @abstractmethod
    def close(self) -> None: ...

    def publish_view(self, frame: ViewFrame) -> None:
        """Send one robot-view frame (protocol/view.py): dropped, never queued, when busy."""
        raise NotImplementedError(f"the {self.name} transport carries no robot view")

    def subscribe_view(self, callback: ViewCallback) -> None:
        """Call `callback(frame)` for every newer view frame, from the transport's own
        receive thread (never from `poll`): a view neither waits for nor delays commands."""
        raise NotImplementedError(f"the {self.name} transport carries no robot view")

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

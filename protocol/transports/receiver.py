"""What every transport does with what it receives: reject, count, or dispatch.

`Subscriptions` holds the callbacks; `LcmReceiver` turns (channel, bytes) from
LCM or the in-process bus (and, later, any transport that carries the LCM encoding)
into semantic messages: it decodes and validates, checks the MAC, applies the
per-type, per-session freshness rule to authentic messages, asks the gate
(protocol/authority.py), counts every refusal and dispatches the rest.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from gesture_teleop.protocol.authority import UNAUTHENTICATED, Origin
from gesture_teleop.protocol.channels import channel_map
from gesture_teleop.protocol.errors import Malformed, RejectedMessage, RejectTally, UnknownType
from gesture_teleop.protocol.freshness import SessionFreshness
from gesture_teleop.protocol.lcm_codec import LcmCodec
from gesture_teleop.protocol.messages import Message
from gesture_teleop.protocol.transports.base import MessageCallback, Transport

log = logging.getLogger(__name__)


class Subscriptions:
    def __init__(self) -> None:
        self._entries: list[tuple[MessageCallback, tuple[type, ...] | None]] = []
        self._wanted: set[type] = set()
        self._wants_all = False

    def add(self, callback: MessageCallback, types: tuple[type, ...] | None) -> None:
        self._entries.append((callback, None if types is None else tuple(types)))
        if types is None:
            self._wants_all = True
        else:
            self._wanted.update(types)

    def __bool__(self) -> bool:
        return bool(self._entries)

    def wants(self, msg_type: type) -> bool:
        return self._wants_all or msg_type in self._wanted

    def dispatch(self, msg: Message) -> None:
        for callback, types in self._entries:
            if types is None or type(msg) in types:
                callback(msg)


class LcmReceiver:
    """Receive side of the LCM encoding (used by the lcm and inproc transports).

    Types this node publishes itself are not received (a node is either the
    sender or a receiver of a type), so its own looped-back traffic is ignored.
    """

    def __init__(
        self,
        prefix: str,
        subscriptions: Subscriptions,
        tally: RejectTally,
        published: set[type],
        transport: Transport,
        codec: LcmCodec,
        on_reject: Callable[[RejectedMessage], None] | None = None,
    ) -> None:
        self._channels = channel_map(prefix)
        self._subscriptions = subscriptions
        self._tally = tally
        self._published = published
        self._transport = transport  # its gate decides admission (set_gate may replace it)
        self._codec = codec  # its key verifies the MACs
        self._freshness: dict[type, SessionFreshness] = {}
        self._on_reject = on_reject

    def handle(self, channel: str, data: bytes) -> bool:
        """Process one received message; True if it was accepted and dispatched."""
        msg_type = self._channels.get(channel)
        if msg_type is not None and (
            msg_type in self._published or not self._subscriptions.wants(msg_type)
        ):
            return False
        try:
            if msg_type is None:
                raise UnknownType(f"unknown channel {channel!r}")
            frame = LcmCodec.unpack(data, msg_type)
            msg = frame.msg
            if self._codec.verify(frame, channel):
                # only an authentic message may move its session's seq (a forged one
                # must not be able to push the real sender's counter out of reach)
                freshness = self._freshness.get(msg_type)
                if freshness is None:
                    freshness = self._freshness[msg_type] = SessionFreshness()
                freshness.accept(frame.session, msg.seq)
                origin = Origin(session=frame.session, nonce=frame.nonce, authentic=True)
            else:
                origin = UNAUTHENTICATED
            self._transport.gate.admit(msg, origin)
        except RejectedMessage as error:
            self._reject(error)
            return False
        except Exception as error:  # a decoder bug must not kill the receive loop
            self._reject(Malformed(f"{type(error).__name__}: {error}"))
            return False
        self._subscriptions.dispatch(msg)
        return True

    def _reject(self, error: RejectedMessage) -> None:
        self._tally.count(error)
        log.debug("rejected: %s", error)
        if self._on_reject is not None:
            self._on_reject(error)

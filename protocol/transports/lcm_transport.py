"""LCM transport: any LCM URL (udpm multicast by default), channels named by prefix.

The URL comes from the `url` option, else `$LCM_DEFAULT_URL`, else
`udpm://239.255.76.67:7667?ttl=0` (ttl=0: the host only). `fileno()` is LCM's
own socket, so the transport drops into select/epoll loops.
"""

from __future__ import annotations

import os
import re
import select

import lcm
from gesture_teleop.protocol.channels import DEFAULT_CHANNEL_PREFIX, channel_name
from gesture_teleop.protocol.errors import RejectTally
from gesture_teleop.protocol.lcm_codec import LcmCodec
from gesture_teleop.protocol.messages import Message, RejectCounters
from gesture_teleop.protocol.transports import DEFAULT_LCM_URL
from gesture_teleop.protocol.transports.base import MessageCallback, Transport
from gesture_teleop.protocol.transports.receiver import LcmReceiver, Subscriptions

MAX_MESSAGES_PER_POLL = 10_000  # a flood cannot keep poll() from returning


def default_lcm_url() -> str:
    return os.environ.get("LCM_DEFAULT_URL") or DEFAULT_LCM_URL


class LcmTransport(Transport):
    name = "lcm"

    def __init__(
        self,
        url: str | None = None,
        channel_prefix: str = DEFAULT_CHANNEL_PREFIX,
        key: bytes | None = None,
    ) -> None:
        self.url = url or default_lcm_url()
        self.channel_prefix = channel_prefix
        try:
            self._lc = lcm.LCM(self.url)
        except RuntimeError as error:
            raise OSError(
                f"cannot open LCM at {self.url!r} ({error}); udpm needs a multicast route, "
                "e.g. `ip route add 224.0.0.0/4 dev lo` for a single host"
            ) from error
        self._init_authority(key)
        self._codec = LcmCodec(mac=self.mac)
        self._tally = RejectTally()
        self._subscriptions = Subscriptions()
        self._published: set[type] = set()
        self._receiver = LcmReceiver(
            channel_prefix, self._subscriptions, self._tally, self._published, self, self._codec
        )
        self._lcm_subscription = None
        self._accepted = 0
        self._channels = {}

    @property
    def session(self) -> int:
        """This sender's random per-run session id (in every header it publishes)."""
        return self._codec.session

    def publish(self, msg: Message, *, nonce: int = 0) -> None:
        msg_type = type(msg)
        channel = self._channels.get(msg_type)
        if channel is None:
            channel = self._channels[msg_type] = channel_name(msg_type, self.channel_prefix)
            self._published.add(msg_type)
        self._lc.publish(channel, self._codec.encode(msg, nonce=nonce, channel=channel))

    def publish_raw(self, channel: str, data: bytes) -> None:
        """Send arbitrary bytes on a channel (tests and the flood tool)."""
        self._lc.publish(channel, bytes(data))

    def subscribe(self, callback: MessageCallback, types: tuple[type, ...] | None = None) -> None:
        self._subscriptions.add(callback, types)
        if self._lcm_subscription is None:
            pattern = re.escape(self.channel_prefix) + ".*"
            self._lcm_subscription = self._lc.subscribe(pattern, self._on_message)

    def _on_message(self, channel: str, data: bytes) -> None:
        self._accepted += self._receiver.handle(channel, data)

    def poll(self, timeout: float = 0.0) -> int:
        self._accepted = 0
        fd = self._lc.fileno()
        ready, _, _ = select.select([fd], [], [], max(timeout, 0.0))
        handled = 0
        while ready and handled < MAX_MESSAGES_PER_POLL:
            self._lc.handle()
            handled += 1
            ready, _, _ = select.select([fd], [], [], 0.0)
        return self._accepted

    def fileno(self) -> int:
        return self._lc.fileno()

    @property
    def rejects(self) -> RejectCounters:
        return self._tally.snapshot()

    def close(self) -> None:
        if self._lc is None:
            return
        if self._lcm_subscription is not None:
            self._lc.unsubscribe(self._lcm_subscription)
            self._lcm_subscription = None
        self._lc = None

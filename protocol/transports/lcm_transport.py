"""LCM transport: any LCM URL (udpm multicast by default), channels named by prefix.

The URL comes from the `url` option, else `$LCM_DEFAULT_URL`, else
`udpm://239.255.76.67:7667?ttl=0` (ttl=0: the host only). `fileno()` is LCM's
own socket, so the transport drops into select/epoll loops.
"""

from __future__ import annotations

import contextlib
import os
import re
import select
import threading
import time

import lcm
from gesture_teleop.protocol.channels import DEFAULT_CHANNEL_PREFIX, channel_name
from gesture_teleop.protocol.errors import RejectTally
from gesture_teleop.protocol.lcm_codec import LcmCodec
from gesture_teleop.protocol.messages import Message, RejectCounters
from gesture_teleop.protocol.transports import DEFAULT_LCM_URL
from gesture_teleop.protocol.transports.base import MessageCallback, Transport
from gesture_teleop.protocol.transports.receiver import LcmReceiver, Subscriptions
from gesture_teleop.protocol.view import (
    VIEW_CHANNEL,
    VIEW_REQUEST,
    VIEW_REQUEST_CHANNEL,
    VIEW_REQUEST_PERIOD_S,
    VIEW_WATCH_TIMEOUT_S,
    ViewCallback,
    ViewFrame,
    ViewReceiver,
    encode_view,
)

MAX_MESSAGES_PER_POLL = 10_000  # a flood cannot keep poll() from returning


def default_lcm_url() -> str:
    return os.environ.get("LCM_DEFAULT_URL") or DEFAULT_LCM_URL


class LcmTransport(Transport):
    name = "lcm"
    carries_view = True

    def __init__(
        self,
        url: str | None = None,
        channel_prefix: str = DEFAULT_CHANNEL_PREFIX,
        key: bytes | None = None,
    ) -> None:
        self.url = url or default_lcm_url()
        self.channel_prefix = channel_prefix
        try:
            self._lc: lcm.LCM | None = lcm.LCM(self.url)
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
        self._lcm_subscription: lcm.LCMSubscription | None = None
        self._accepted = 0
        self._channels: dict[type, str] = {}
        self._view_channel = channel_prefix + VIEW_CHANNEL
        self._view_request_channel = channel_prefix + VIEW_REQUEST_CHANNEL
        self._view_requested = -float("inf")  # monotonic time of the last view request heard
        self._view_listener: _ViewListener | None = None

    @property
    def _open(self) -> lcm.LCM:
        """The LCM instance (a closed transport has none)."""
        if self._lc is None:
            raise OSError(f"the LCM transport on {self.url} is closed")
        return self._lc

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
        self._open.publish(channel, self._codec.encode(msg, nonce=nonce, channel=channel))

    def publish_raw(self, channel: str, data: bytes) -> None:
        """Send arbitrary bytes on a channel (tests and the flood tool)."""
        self._open.publish(channel, bytes(data))

    def subscribe(self, callback: MessageCallback, types: tuple[type, ...] | None = None) -> None:
        self._subscriptions.add(callback, types)
        if self._lcm_subscription is None:
            pattern = re.escape(self.channel_prefix) + ".*"
            self._lcm_subscription = self._open.subscribe(pattern, self._on_message)

    def _on_message(self, channel: str, data: bytes) -> None:
        if channel == self._view_channel:
            return  # the robot's view has its own listener (subscribe_view), never poll()
        if channel == self._view_request_channel:
            if data == VIEW_REQUEST:
                self._view_requested = time.monotonic()
            return
        self._accepted += self._receiver.handle(channel, data)

    @property
    def view_watched(self) -> bool:
        """Whether a view listener asked for frames lately (heard while polling commands)."""
        return time.monotonic() - self._view_requested < VIEW_WATCH_TIMEOUT_S

    def publish_view(self, frame: ViewFrame) -> None:
        self._open.publish(self._view_channel, encode_view(frame, self.session))

    def subscribe_view(self, callback: ViewCallback) -> None:
        if self._view_listener is None:
            self._view_listener = _ViewListener(
                self.url, self._view_channel, self._view_request_channel
            )
        self._view_listener.receiver.add(callback)

    def poll(self, timeout: float = 0.0) -> int:
        self._accepted = 0
        lc = self._open
        fd = lc.fileno()
        ready, _, _ = select.select([fd], [], [], max(timeout, 0.0))
        handled = 0
        while ready and handled < MAX_MESSAGES_PER_POLL:
            lc.handle()
            handled += 1
            ready, _, _ = select.select([fd], [], [], 0.0)
        return self._accepted

    def fileno(self) -> int:
        return self._open.fileno()

    @property
    def rejects(self) -> RejectCounters:
        return self._tally.snapshot()

    def close(self) -> None:
        if self._lc is None:
            return
        if self._view_listener is not None:
            self._view_listener.close()
            self._view_listener = None
        if self._lcm_subscription is not None:
            self._lc.unsubscribe(self._lcm_subscription)
            self._lcm_subscription = None
        self._lc = None


class _ViewListener:
    """The view channel on its own LCM instance and thread, so a 12 KB frame is never
    handled inside the command `poll()` and views arrive whether or not anyone polls. It
    asks for frames once a second (the robot renders only while someone asks)."""

    def __init__(self, url: str, channel: str, request_channel: str) -> None:
        self.receiver = ViewReceiver()
        self._request_channel = request_channel
        self._lc = lcm.LCM(url)
        self._subscription = self._lc.subscribe(re.escape(channel), self._on_message)
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lcm-view", daemon=True)
        self._thread.start()

    def _on_message(self, channel: str, data: bytes) -> None:
        self.receiver.handle(data)

    def _run(self) -> None:
        fd = self._lc.fileno()
        next_request = 0.0
        while not self._closed.is_set():
            if time.monotonic() >= next_request:
                with contextlib.suppress(OSError):
                    self._lc.publish(self._request_channel, VIEW_REQUEST)
                next_request = time.monotonic() + VIEW_REQUEST_PERIOD_S
            ready, _, _ = select.select([fd], [], [], 0.2)
            if ready and not self._closed.is_set():
                with contextlib.suppress(OSError):
                    self._lc.handle_timeout(0)

    def close(self) -> None:
        self._closed.set()
        self._thread.join(timeout=1.0)
        self._lc.unsubscribe(self._subscription)

"""In-process transport: a named bus shared by every transport opened with the same name.

Messages go through the LCM codec and the same receive path as the `lcm`
transport (validation, freshness, reject counts), so unit tests exercise the
real wire format without a network. `fileno()` is a pipe that becomes readable
when something is queued.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
from collections import deque

from gesture_teleop.protocol.channels import DEFAULT_CHANNEL_PREFIX, channel_name
from gesture_teleop.protocol.errors import RejectTally
from gesture_teleop.protocol.lcm_codec import LcmCodec
from gesture_teleop.protocol.messages import Message, RejectCounters
from gesture_teleop.protocol.transports.base import MessageCallback, Transport
from gesture_teleop.protocol.transports.receiver import LcmReceiver, Subscriptions
from gesture_teleop.protocol.view import ViewCallback, ViewFrame, ViewReceiver, encode_view

_BUSES: dict[str, list[InprocTransport]] = {}
_BUSES_LOCK = threading.Lock()


class InprocTransport(Transport):
    name = "inproc"
    carries_view = True

    def __init__(
        self,
        bus: str = "default",
        channel_prefix: str = DEFAULT_CHANNEL_PREFIX,
        key: bytes | None = None,
    ) -> None:
        self.bus = bus
        self.channel_prefix = channel_prefix
        self._init_authority(key)
        self._codec = LcmCodec(mac=self.mac)
        self._tally = RejectTally()
        self._subscriptions = Subscriptions()
        self._published: set[type] = set()
        self._receiver = LcmReceiver(
            channel_prefix, self._subscriptions, self._tally, self._published, self, self._codec
        )
        self._queue: deque[tuple[str, bytes]] = deque()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._view = ViewReceiver()
        self._closed = False
        with _BUSES_LOCK:
            _BUSES.setdefault(bus, []).append(self)

    @property
    def session(self) -> int:
        return self._codec.session

    def publish(self, msg: Message, *, nonce: int = 0) -> None:
        channel = channel_name(type(msg), self.channel_prefix)
        data = self._codec.encode(msg, nonce=nonce, channel=channel)
        self._published.add(type(msg))
        self.publish_raw(channel, data)

    def publish_raw(self, channel: str, data: bytes) -> None:
        """Put arbitrary bytes on a channel (tests: malformed and replayed input)."""
        with _BUSES_LOCK:
            members = list(_BUSES.get(self.bus, ()))
        for member in members:
            member._deliver(channel, bytes(data))

    def _deliver(self, channel: str, data: bytes) -> None:
        if self._closed:
            return
        self._queue.append((channel, data))
        with contextlib.suppress(BlockingIOError):  # the pipe is already full of wake-ups
            os.write(self._wake_w, b"\0")

    def publish_view(self, frame: ViewFrame) -> None:
        """Handed to every other member's view callbacks at once, on this thread."""
        data = encode_view(frame, self._codec.session)
        with _BUSES_LOCK:
            members = [m for m in _BUSES.get(self.bus, ()) if m is not self and m._view]
        for member in members:
            member._view.handle(data)

    def subscribe_view(self, callback: ViewCallback) -> None:
        self._view.add(callback)

    def subscribe(self, callback: MessageCallback, types: tuple[type, ...] | None = None) -> None:
        self._subscriptions.add(callback, types)

    def poll(self, timeout: float = 0.0) -> int:
        if not self._queue and timeout > 0:
            select.select([self._wake_r], [], [], timeout)
        try:
            while os.read(self._wake_r, 4096):
                pass
        except BlockingIOError:
            pass
        accepted = 0
        while self._queue:
            channel, data = self._queue.popleft()
            accepted += self._receiver.handle(channel, data)
        return accepted

    def fileno(self) -> int:
        return self._wake_r

    @property
    def rejects(self) -> RejectCounters:
        return self._tally.snapshot()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        with _BUSES_LOCK:
            members = _BUSES.get(self.bus, [])
            if self in members:
                members.remove(self)
            if not members:
                _BUSES.pop(self.bus, None)
        os.close(self._wake_r)
        os.close(self._wake_w)

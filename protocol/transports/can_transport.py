"""CAN transport: any python-can interface/channel, frames laid out by teleop.dbc.

Real hardware: `interface="socketcan", channel="can0"` (the default). Tests use
`udp_multicast` (channel = an IPv4 multicast group; the `can0` default is replaced
by python-can's 239.74.163.2) inside a private network namespace, or `virtual`
in one process. `fileno()` is the bus socket where python-can exposes one
(socketcan, udp_multicast); for other buses (virtual, vendor USB adapters) a
reader thread queues frames and signals a pipe, so `fileno()` still works.
"""

from __future__ import annotations

import contextlib
import logging
import os
import select
import socket
import threading
from collections import deque
from collections.abc import Sequence
from typing import Any

import can
from gesture_teleop.protocol.authority import CycleCounters, Gate
from gesture_teleop.protocol.can_codec import (
    MAX_CYCLE_FRAMES,
    CanCodec,
    CycleReceiver,
    Received,
    auth_specs,
    encode_cycle,
    new_can_session,
)
from gesture_teleop.protocol.errors import (
    BadMac,
    Malformed,
    RejectedMessage,
    RejectTally,
    UnknownType,
)
from gesture_teleop.protocol.messages import BaseVelocity, Message, RejectCounters, RobotState
from gesture_teleop.protocol.transports import DEFAULT_CAN_CHANNEL, DEFAULT_CAN_INTERFACE
from gesture_teleop.protocol.transports.base import MessageCallback, Transport
from gesture_teleop.protocol.transports.receiver import Subscriptions

log = logging.getLogger(__name__)

UDP_MULTICAST_DEFAULT_GROUP = "239.74.163.2"
MAX_FRAMES_PER_POLL = 10_000


class CanTransport(Transport):
    name = "can"

    def __init__(
        self,
        interface: str = DEFAULT_CAN_INTERFACE,
        channel: str = DEFAULT_CAN_CHANNEL,
        channel_prefix: str | None = None,  # LCM only; CAN uses fixed ids (one bus per robot)
        key: bytes | None = None,
        **bus_options: Any,
    ) -> None:
        if interface == "udp_multicast" and channel == DEFAULT_CAN_CHANNEL:
            channel = UDP_MULTICAST_DEFAULT_GROUP
        if interface == "udp_multicast":
            bus_options.setdefault("fd", False)
        self.interface = interface
        self.channel = channel
        try:
            self._bus = can.Bus(interface=interface, channel=channel, **bus_options)
        except (can.CanError, OSError, ImportError, ValueError) as error:
            raise OSError(
                f"cannot open CAN bus {interface}:{channel} ({error}); for real hardware bring "
                "the interface up first, e.g. `ip link set can0 up type can bitrate 500000`"
            ) from error
        if interface == "udp_multicast":
            _enlarge_receive_buffer(self._bus)
        self._init_authority(key)
        self._codec = CanCodec()
        self._session = new_can_session()
        self._auth = auth_specs(self._codec)
        self._cycles = CycleCounters()
        self._receiver = CycleReceiver(self._codec, self.mac, lambda: self.gate.nonces())
        self._tally = RejectTally()
        self._subscriptions = Subscriptions()
        self._published_ids: set[int] = set()
        self._published_types: set[type] = set()
        self._auth_ids = {spec.frame_id for spec in self._auth.values()}
        self._skipped = False  # frames of our own types arrived since the last authenticator
        # None: undecodable bus input (counted as malformed)
        self._queue: deque[can.Message | None] = deque()
        self._closed = threading.Event()
        self._thread: threading.Thread | None = None
        bus_fd = self._bus_fileno()
        if bus_fd is None:  # no descriptor to wait on: a reader thread wakes a pipe
            self._wake_r, self._wake_w = os.pipe()
            os.set_blocking(self._wake_r, False)
            os.set_blocking(self._wake_w, False)
            self._thread = threading.Thread(target=self._read_loop, name="can-rx", daemon=True)
            self._thread.start()
        self._fd = bus_fd if bus_fd is not None else self._wake_r  # what poll() waits on

    def _bus_fileno(self) -> int | None:
        try:
            fd = self._bus.fileno()
        except NotImplementedError:
            return None
        return fd if isinstance(fd, int) and fd >= 0 else None

    # --- send -------------------------------------------------------------------

    @property
    def session(self) -> int:
        """This sender run's 16-bit session id (in every authenticator frame it sends)."""
        return self._session

    def set_gate(self, gate: Gate) -> None:
        super().set_gate(gate)
        self._receiver.early_stop = gate.honours_unauthenticated_stop

    def publish(self, msg: Message, *, nonce: int = 0) -> None:
        self.publish_cycle((msg,), nonce=nonce)

    def publish_cycle(self, msgs: Sequence[Message], *, nonce: int = 0) -> None:
        """The messages' frames back to back, then one authenticator frame covering them.
        A BaseVelocity closes its cycle (the base twist must not wait for the arm and hand
        frames behind it: it costs one authenticator frame more per command set), and a
        cycle wider than 15 frames is split."""
        for chunk in self._chunks(msgs):
            role = "robot" if any(isinstance(m, RobotState) for m in chunk) else "daemon"
            auth = self._auth[role]
            frames = encode_cycle(
                self._codec,
                chunk,
                mac=self.mac,
                session=self._session,
                nonce=nonce,
                counter=self._cycles.next(nonce),
                auth=auth,
            )
            for msg in chunk:
                if type(msg) not in self._published_types:
                    self._published_types.add(type(msg))
                    self._published_ids.update(self._codec.frame_ids(type(msg)))
            for frame_id, data in frames:
                message = can.Message(arbitration_id=frame_id, data=data, is_extended_id=False)
                try:
                    self._bus.send(message)
                except can.CanError as error:  # bus-off, a full queue, no route: as OSError
                    raise OSError(f"CAN send failed: {error}") from error

    def _chunks(self, msgs: Sequence[Message]) -> list[list[Message]]:
        chunks: list[list[Message]] = [[]]
        size = 0
        for msg in msgs:
            n = len(self._codec.frames[type(msg)])
            if size + n > MAX_CYCLE_FRAMES and chunks[-1]:
                chunks.append([])
                size = 0
            chunks[-1].append(msg)
            size += n
            if isinstance(msg, BaseVelocity):
                chunks.append([])
                size = 0
        return [c for c in chunks if c]

    def publish_raw(self, frame_id: int, data: bytes, is_extended_id: bool = False) -> None:
        """Send an arbitrary frame (tests and the flood tool)."""
        self._bus.send(
            can.Message(arbitration_id=frame_id, data=bytes(data), is_extended_id=is_extended_id)
        )

    # --- receive ----------------------------------------------------------------

    def subscribe(self, callback: MessageCallback, types: tuple[type, ...] | None = None) -> None:
        self._subscriptions.add(callback, types)

    def _read_loop(self) -> None:
        while not self._closed.is_set():
            try:
                frame = self._bus.recv(timeout=0.05)
            except can.CanError:
                frame = None  # a garbled datagram; counted as malformed below
                self._queue.append(None)
            except Exception:
                if self._closed.is_set():
                    return
                raise
            if frame is not None:
                self._queue.append(frame)
            if frame is not None or self._queue:
                with contextlib.suppress(BlockingIOError):
                    os.write(self._wake_w, b"\0")

    def _next_frame(self) -> tuple[bool, can.Message | None]:
        """(got_something, frame); frame None with got_something True = undecodable input."""
        if self._thread is not None:
            if not self._queue:
                return False, None
            return True, self._queue.popleft()
        ready, _, _ = select.select([self._fd], [], [], 0.0)
        if not ready:
            return False, None
        try:
            return True, self._bus.recv(timeout=0.0)
        except can.CanError:
            return True, None

    def poll(self, timeout: float = 0.0) -> int:
        if timeout > 0 and not self._queue:
            select.select([self._fd], [], [], timeout)
        if self._thread is not None:
            with contextlib.suppress(BlockingIOError):
                while os.read(self._wake_r, 4096):
                    pass
        accepted = 0
        for _ in range(MAX_FRAMES_PER_POLL):
            got, frame = self._next_frame()
            if not got:
                break
            accepted += self.handle_frame(frame)
        return accepted

    def handle_frame(self, frame: can.Message | None) -> int:
        """Process one received frame as `poll` does (None: undecodable bus input); returns
        how many messages it dispatched (an authenticator frame releases its cycle)."""
        try:
            received = self._receive(frame)
        except RejectedMessage as error:
            self._count(error)
            return 0
        except Exception as error:  # a decoder bug must not kill the receive loop
            self._tally.count(Malformed(f"{type(error).__name__}: {error}"))
            return 0
        if received is None:
            return 0
        for _ in range(received.dropped):
            self._tally.count(BadMac("a frame set no authenticator covered"))
        for refused in received.refused:
            self._count(refused)
        dispatched = 0
        for msg, origin in received.messages:
            if not self._subscriptions.wants(type(msg)):
                continue
            try:
                self.gate.admit(msg, origin)
            except RejectedMessage as error:
                self._count(error)
                continue
            self._subscriptions.dispatch(msg)
            dispatched += 1
        return dispatched

    def _receive(self, frame: can.Message | None) -> Received | None:
        if frame is None:
            raise Malformed("undecodable frame from the bus")
        if frame.is_error_frame or frame.is_remote_frame:
            raise Malformed("error or remote frame")
        if frame.is_extended_id or frame.is_fd:
            raise UnknownType(f"extended or FD frame id {frame.arbitration_id:#x}")
        frame_id, data = frame.arbitration_id, bytes(frame.data)
        if frame_id in self._published_ids:
            self._skipped = True
            return None  # our own traffic looped back (or another sender of our types)
        if frame_id not in self._auth_ids:
            return self._receiver.feed(frame_id, data)
        skipped, self._skipped = self._skipped, False
        if len(data) == 8 and data[2] | data[3] << 8 == self._session:
            return None  # our own authenticator looped back
        try:
            return self._receiver.feed(frame_id, data)
        except BadMac:
            if skipped:  # another sender's cycle of types we send ourselves: not ours
                return None
            raise

    def _count(self, error: RejectedMessage) -> None:
        self._tally.count(error)
        log.debug("rejected: %s", error)

    def fileno(self) -> int:
        return self._fd

    @property
    def rejects(self) -> RejectCounters:
        return self._tally.snapshot()

    def close(self) -> None:
        if self._closed.is_set():
            return
        self._closed.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            os.close(self._wake_r)
            os.close(self._wake_w)
        self._bus.shutdown()


RECEIVE_BUFFER_BYTES = 4 << 20


def _enlarge_receive_buffer(bus: can.BusABC) -> None:
    """A bigger socket buffer, so a burst (or a flood) while we are busy drops nothing."""
    sock = getattr(getattr(bus, "_multicast", None), "_socket", None)
    if sock is None:
        return
    force = getattr(socket, "SO_RCVBUFFORCE", None)
    for option in (force, socket.SO_RCVBUF):  # FORCE (root) may exceed net.core.rmem_max
        if option is None:
            continue
        try:
            sock.setsockopt(socket.SOL_SOCKET, option, RECEIVE_BUFFER_BYTES)
            return
        except OSError:
            continue

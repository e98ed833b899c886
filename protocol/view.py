"""The robot's view: JPEG frames from the robot's camera back to the operator.

A view frame is not a command. It has its own LCM type (``view_frame_t``, no
``header_t``), its own channel (``<prefix>VIEW``) and Zenoh key
(``gt/<robot>/view``), and it never passes through the command receive path, the
freshness rules of commands or any authority gate. Transports that carry it
(``Transport.carries_view``) deliver it on their own receive thread, so a frame never
waits in front of a command and a slow reader never holds one back.

"Dropped when late": the sender renders only when the previous frame is out, the wire
drops rather than queues (Zenoh ``CongestionControl.DROP``), and ``ViewReceiver`` keeps
the newest frame only, refusing any frame that is not newer than the last one taken from
its sender (a higher seq within its session; ``SessionFreshness``, which never compares
clocks).

Round trip: each frame echoes the stamp of the newest Heartbeat the robot had received
(``echo_stamp_us``, the operator's wall clock when it sent it) and how long the robot
held it (``echo_hold_us``, the robot's own clock). The operator's side computes
``now - echo_stamp_us - echo_hold_us``: a round trip over the command path and back over
the view path that needs no clock synchronisation between the two hosts.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from gesture_teleop.protocol import lcmtypes as lt
from gesture_teleop.protocol.errors import Malformed, RejectedMessage, StaleCounter, UnknownType
from gesture_teleop.protocol.freshness import SessionFreshness

VIEW_CHANNEL = "VIEW"  # LCM channel = prefix + this; Zenoh key = gt/<robot>/view
# LCM has no subscriber discovery: a view listener says so on this channel once a second
# (payload VIEW_REQUEST), and the robot renders only while it hears it (Zenoh: matching).
VIEW_REQUEST_CHANNEL = "VIEW_REQUEST"
VIEW_REQUEST = b"gesture-teleop view request"
VIEW_REQUEST_PERIOD_S = 1.0
VIEW_WATCH_TIMEOUT_S = 3.0
MAX_VIEW_BYTES = 512 * 1024  # one JPEG frame; 320x240 at quality 70 is ~12 KB
MAX_VIEW_SIDE = 4096
FINGERPRINT = lt.view_frame_t._get_packed_fingerprint()
JPEG_SOI = b"\xff\xd8"
JPEG_EOI = b"\xff\xd9"

ViewCallback = Callable[["ViewFrame"], None]


@dataclass(frozen=True, slots=True)
class ViewFrame:
    jpeg: bytes
    width: int
    height: int
    seq: int = 0
    stamp_us: int = 0
    echo_stamp_us: int = 0  # the newest Heartbeat's stamp the robot had seen, 0 none
    echo_hold_us: int = 0  # how long the robot held that Heartbeat before this frame went out
    session: int = 0  # filled by the decoder (the sender's run)

    def round_trip_us(self, now_us: int) -> int | None:
        """Operator -> robot -> operator time, for the host whose clock stamped the echo."""
        if self.echo_stamp_us <= 0:
            return None
        rtt = now_us - self.echo_stamp_us - self.echo_hold_us
        return rtt if rtt >= 0 else None


def check_view(frame: ViewFrame) -> None:
    if not (0 < frame.width <= MAX_VIEW_SIDE and 0 < frame.height <= MAX_VIEW_SIDE):
        raise Malformed(f"view frame size {frame.width}x{frame.height}")
    if not 0 < len(frame.jpeg) <= MAX_VIEW_BYTES:
        raise Malformed(f"view frame of {len(frame.jpeg)} bytes (max {MAX_VIEW_BYTES})")
    if not (frame.jpeg.startswith(JPEG_SOI) and frame.jpeg.endswith(JPEG_EOI)):
        raise Malformed("view frame is not a JPEG image")
    if frame.echo_hold_us < 0 or frame.echo_stamp_us < 0 or frame.seq < 0:
        raise Malformed("negative view frame stamp")


def encode_view(frame: ViewFrame, session: int) -> bytes:
    check_view(frame)
    wire = lt.view_frame_t()
    wire.session = session
    wire.seq = frame.seq
    wire.stamp_us = frame.stamp_us
    wire.width = frame.width
    wire.height = frame.height
    wire.echo_stamp_us = frame.echo_stamp_us
    wire.echo_hold_us = frame.echo_hold_us
    wire.jpeg_size = len(frame.jpeg)
    wire.jpeg = frame.jpeg
    return bytes(wire.encode())


def decode_view(data: bytes) -> ViewFrame:
    """Decode one view frame or raise a RejectedMessage."""
    if len(data) > MAX_VIEW_BYTES + 256:
        raise Malformed(f"{len(data)} bytes: larger than a view frame may be")
    if bytes(data[:8]) != FINGERPRINT:
        raise UnknownType("not a view_frame_t")
    try:
        wire = lt.view_frame_t.decode(bytes(data))
    except (ValueError, struct.error) as error:
        raise Malformed(f"undecodable view frame: {error}") from None
    frame = ViewFrame(
        jpeg=bytes(wire.jpeg),
        width=wire.width,
        height=wire.height,
        seq=wire.seq,
        stamp_us=wire.stamp_us,
        echo_stamp_us=wire.echo_stamp_us,
        echo_hold_us=wire.echo_hold_us,
        session=wire.session,
    )
    check_view(frame)
    return frame


class ViewReceiver:
    """Decode, drop what is not newer than the last frame taken, hand the rest on.

    Thread-safe: transports call ``handle`` from their receive thread(s)."""

    def __init__(self) -> None:
        self._callbacks: list[ViewCallback] = []
        self._freshness = SessionFreshness()
        self._lock = threading.Lock()
        self.accepted = 0
        self.late = 0  # out of order or replayed
        self.bad = 0  # undecodable or invalid

    def add(self, callback: ViewCallback) -> None:
        self._callbacks.append(callback)

    def __bool__(self) -> bool:
        return bool(self._callbacks)

    def handle(self, data: bytes) -> bool:
        try:
            frame = decode_view(data)
        except RejectedMessage:
            self.bad += 1
            return False
        with self._lock:  # accept and hand on in one step: callbacks see frames in order
            try:
                self._freshness.accept(frame.session, frame.seq)
            except StaleCounter:
                self.late += 1
                return False
            self.accepted += 1
            for callback in self._callbacks:
                callback(frame)
        return True


def wall_us() -> int:
    return time.time_ns() // 1000

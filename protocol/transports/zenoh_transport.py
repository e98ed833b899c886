"""Zenoh transport: the LCM encoding carried as Zenoh payloads, through peers, routers,
NAT and TLS, so an operator can drive a robot from anywhere.

Key expressions: ``gt/<robot>/<message>`` (``gt/r1/base_velocity``, ``gt/r1/robot_state``,
``gt/r1/view``); one robot name is one key space, so robots and operators sharing a router
never see each other's traffic. The payload is exactly the LCM message the ``lcm`` transport
sends, signed the same way, and what arrives goes through the same ``LcmReceiver``
(fingerprint, validation, MAC, freshness, the gate: the robot's nonce, lease and zero-first
rules, protocol/authority.py; reject counts) as LCM and inproc: nothing about what is
accepted lives here. The MAC covers the LCM channel name (``GT_...``), not the robot name;
a command is bound to its robot by the nonce it echoes, which only that robot issued.

Order. Within a session the messages of one type are never delivered out of order, and
commands (one priority) reach ``poll()`` in the order they were sent, across types:

* each type has one publisher with one priority (commands ``REAL_TIME``, express; state and
  heartbeats ``INTERACTIVE_HIGH``; the view ``DATA_LOW``), reliable, and Zenoh keeps the order
  of one priority on a link (TCP underneath);
* ``CongestionControl.DROP``: a full queue drops (the next command supersedes it), it never
  blocks the sender and never reorders; only the e-stop blocks (it must not be dropped);
  queues hold 16 batches per priority (``LINK_DEFAULTS``), not Zenoh's 2;
* the Zenoh callback runs on the thread that reads the link (``indirect=False``: not
  zenoh-python's default of one Python thread per subscriber, which reorders types), only
  appends ``(channel, payload)`` to one FIFO and writes a byte to a pipe; ``poll()``
  drains that FIFO in order on the caller's thread, and ``fileno()`` is the pipe's read
  end, so select/epoll loops work as with LCM;
* the receiver's per-session sequence check refuses anything that would still arrive out
  of order (counted as ``stale_counter``), so it is never dispatched.

Configuration: ``ZenohOptions`` (validated; ``.build()`` gives the ``zenoh.Config``). With no
``config_file`` the defaults are ours: peer mode, host-local (listen on 127.0.0.1, multicast
scouting on ``lo``, like LCM's ttl=0) unless endpoints are given, a 250 ms-1 s reconnect
backoff and no failure when the router is not up yet. A native Zenoh JSON5 file
(``--zenoh-config``) is used as it is, except for what is given explicitly
(mode, connect, listen).

Robots announce themselves with a liveliness token ``gt/<robot>/alive/<profile>/<holder>``
(``announce``; the holder is the lease holder's session in hex, or ``none``); ``live_robots``
lists them (``gesture-daemon robots``).
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import re
import select
import threading
import weakref
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import zenoh
from gesture_teleop.protocol.channels import CHANNEL_NAMES, DEFAULT_CHANNEL_PREFIX, channel_name
from gesture_teleop.protocol.errors import RejectTally
from gesture_teleop.protocol.lcm_codec import LcmCodec
from gesture_teleop.protocol.messages import EStop, Heartbeat, Message, RejectCounters, RobotState
from gesture_teleop.protocol.transports import DEFAULT_ROBOT_NAME
from gesture_teleop.protocol.transports import ZENOH_MODES as MODES
from gesture_teleop.protocol.transports.base import MessageCallback, Transport
from gesture_teleop.protocol.transports.receiver import LcmReceiver, Subscriptions
from gesture_teleop.protocol.view import ViewCallback, ViewFrame, ViewReceiver, encode_view

KEY_ROOT = "gt"
MESSAGE_KEYS: dict[type, str] = {t: name.lower() for t, name in CHANNEL_NAMES.items()}
VIEW_KEY = "view"
ALIVE_KEY = "alive"
NO_HOLDER = "none"
LINK_PROTOCOLS = ("tcp", "tls", "quic", "udp", "ws", "unixsock-stream")
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,62}")
ENDPOINT_PATTERN = re.compile(r"(?P<proto>[a-z-]+)/(?P<address>[^\s#?]+)(?:[#?]\S*)?")
HOST_LOCAL_LISTEN = "tcp/127.0.0.1:0"
MAX_QUEUED = 10_000  # received and not yet polled; beyond this the oldest are dropped
RECONNECT = {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}
# Shared by sessions and gesture-router. Zenoh's default of 2 batches per priority drops
# part of a command set (6 express messages) when the link thread is late on a busy CPU.
LINK_DEFAULTS: dict[str, object] = {
    "transport/link/tx/lease": 3000,  # a silent (black-holed) link is declared dead after 3 s
    "transport/link/tx/queue/size/real_time": 16,
    "transport/link/tx/queue/size/interactive_high": 16,
    "transport/shared_memory/enabled": False,
}


class _Qos(NamedTuple):
    priority: zenoh.Priority
    express: bool
    congestion: zenoh.CongestionControl = zenoh.CongestionControl.DROP


COMMAND_QOS = _Qos(zenoh.Priority.REAL_TIME, express=True)
# An e-stop waits for queue space rather than being dropped by a full local queue.
ESTOP_QOS = _Qos(zenoh.Priority.REAL_TIME, express=True, congestion=zenoh.CongestionControl.BLOCK)
STATUS_QOS = _Qos(zenoh.Priority.INTERACTIVE_HIGH, express=True)
VIEW_QOS = _Qos(zenoh.Priority.DATA_LOW, express=False)
QOS: dict[type, _Qos] = {
    t: STATUS_QOS if t in (Heartbeat, RobotState) else COMMAND_QOS for t in MESSAGE_KEYS
} | {EStop: ESTOP_QOS}


class ZenohConfigError(ValueError):
    """A bad Zenoh option; the message is one line naming it."""


def check_name(what: str, value: str) -> str:
    if not NAME_PATTERN.fullmatch(value):
        raise ZenohConfigError(
            f"{what} {value!r}: use 1-63 letters, digits, '_', '-' or '.', starting with a "
            "letter or digit (it is one chunk of a Zenoh key expression)"
        )
    return value


def check_endpoint(flag: str, endpoint: str) -> str:
    match = ENDPOINT_PATTERN.fullmatch(endpoint)
    if not match or match["proto"] not in LINK_PROTOCOLS:
        raise ZenohConfigError(
            f"{flag} {endpoint!r}: expected PROTOCOL/ADDRESS with PROTOCOL one of "
            f"{', '.join(LINK_PROTOCOLS)}, e.g. tcp/192.168.1.10:7447 or tls/router.example:7447"
        )
    return endpoint


@dataclass(frozen=True, slots=True)
class ZenohOptions:
    """Where the session goes. `build()` returns the `zenoh.Config`."""

    robot_name: str = DEFAULT_ROBOT_NAME
    mode: str | None = None  # None: peer, or the config file's
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: str | None = None

    def __post_init__(self) -> None:
        check_name("--robot-name", self.robot_name)
        if self.mode is not None and self.mode not in MODES:
            raise ZenohConfigError(f"--zenoh-mode {self.mode!r}: choose one of {', '.join(MODES)}")
        for endpoint in self.connect:
            check_endpoint("--zenoh-connect", endpoint)
        for endpoint in self.listen:
            check_endpoint("--zenoh-listen", endpoint)
        if self.mode == "client" and self.listen:
            raise ZenohConfigError("--zenoh-listen: a client does not listen (use peer mode)")
        if self.config_file is not None and not Path(self.config_file).is_file():
            raise ZenohConfigError(f"--zenoh-config {self.config_file}: no such file")

    def build(self) -> zenoh.Config:
        if self.config_file is not None:
            try:
                config = zenoh.Config.from_file(self.config_file)
            except Exception as error:  # zenoh raises its own ZError with the parser's text
                first = str(error).strip().splitlines()[0] if str(error).strip() else ""
                raise ZenohConfigError(f"--zenoh-config {self.config_file}: {first}") from None
        else:
            config = zenoh.Config()
            for key, value in self._defaults().items():
                config.insert_json5(key, json.dumps(value))
        explicit: dict[str, object] = {}
        if self.mode is not None:
            explicit["mode"] = self.mode
        if self.connect:
            explicit["connect/endpoints"] = list(self.connect)
        if self.listen:
            explicit["listen/endpoints"] = list(self.listen)
        for key, value in explicit.items():
            config.insert_json5(key, json.dumps(value))
        return config

    def _defaults(self) -> dict[str, object]:
        mode = self.mode or "peer"
        explicit_topology = bool(self.connect or self.listen) or mode == "client"
        defaults: dict[str, object] = {
            "mode": mode,
            "connect/retry": RECONNECT,
            "connect/exit_on_failure": False,
            "connect/timeout_ms": 0,
            **LINK_DEFAULTS,
        }
        if explicit_topology:
            defaults["scouting/multicast/enabled"] = False
        else:  # host-local discovery, as LCM's default ttl=0
            defaults["listen/endpoints"] = [HOST_LOCAL_LISTEN]
            defaults["scouting/multicast/interface"] = "lo"
        if mode == "peer" and self.connect and not self.listen:
            defaults["listen/endpoints"] = []  # not Zenoh's tcp/[::]:0 on every interface
        return defaults


def robot_key(robot: str, leaf: str) -> str:
    return f"{KEY_ROOT}/{robot}/{leaf}"


def holder_id(session: int) -> str:
    """The lease holder as a liveliness token names it: its session in hex, as RobotState's
    `lease_holder` (and the daemon's log) give it, or "none"."""
    return f"{session:x}" if session else NO_HOLDER


@dataclass(frozen=True, slots=True)
class RobotAnnouncement:
    name: str
    profile: str
    holder: str = NO_HOLDER  # holder_id(): the lease holder's session in hex, or "none"

    @property
    def holder_session(self) -> int | None:
        """The holder's session (0: nobody), None if the token's holder is not one."""
        if self.holder == NO_HOLDER:
            return 0
        try:
            return int(self.holder, 16)
        except ValueError:
            return None

    @property
    def key(self) -> str:
        return robot_key(self.name, f"{ALIVE_KEY}/{self.profile}/{self.holder}")

    @classmethod
    def from_key(cls, key: str) -> RobotAnnouncement | None:
        parts = key.split("/")
        if len(parts) != 5 or parts[0] != KEY_ROOT or parts[2] != ALIVE_KEY:
            return None
        return cls(name=parts[1], profile=parts[3], holder=parts[4])


_OPEN_SESSIONS: weakref.WeakSet[ZenohTransport] = weakref.WeakSet()


@atexit.register
def _close_open_sessions() -> None:
    """A Zenoh session still open when the interpreter exits can hang the exit."""
    for transport in list(_OPEN_SESSIONS):
        with contextlib.suppress(Exception):
            transport.close()


class ZenohTransport(Transport):
    name = "zenoh"
    carries_view = True

    def __init__(
        self,
        robot_name: str = DEFAULT_ROBOT_NAME,
        mode: str | None = None,
        connect: Sequence[str] = (),
        listen: Sequence[str] = (),
        config_file: str | None = None,
        channel_prefix: str | None = None,  # LCM only; Zenoh keys are gt/<robot>/<message>
        key: bytes | None = None,
    ) -> None:
        self.options = ZenohOptions(
            robot_name=robot_name,
            mode=mode,
            connect=tuple(connect),
            listen=tuple(listen),
            config_file=config_file,
        )
        self.robot_name = robot_name
        config = self.options.build()
        try:
            self._session = zenoh.open(config)
        except Exception as error:
            raise OSError(f"cannot open a Zenoh session ({error})") from error
        _OPEN_SESSIONS.add(self)
        # The wire-independent part, as in lcm_transport.py and inproc.py: one codec,
        # one LcmReceiver (decode, validate, freshness, reject counting).
        # The MAC covers the logical LCM channel name, so a message signed for Zenoh is the
        # same bytes as over LCM, and the robot's gate (nonce, lease, zero first) applies.
        prefix = DEFAULT_CHANNEL_PREFIX
        self._init_authority(key)
        self._codec = LcmCodec(mac=self.mac)
        self._tally = RejectTally()
        self._subscriptions = Subscriptions()
        self._published: set[type] = set()
        self._receiver = LcmReceiver(
            prefix, self._subscriptions, self._tally, self._published, self, self._codec
        )
        self._channel_of_type = {t: channel_name(t, prefix) for t in MESSAGE_KEYS}
        self._channel_of_key = {
            robot_key(robot_name, leaf): channel_name(t, prefix) for t, leaf in MESSAGE_KEYS.items()
        }
        # Zenoh side
        self._publishers: dict[type, zenoh.Publisher] = {}
        self._subscribers: dict[type, zenoh.Subscriber[None]] = {}  # callback subscribers
        self._view_publisher: zenoh.Publisher | None = None
        self._view_subscriber: zenoh.Subscriber[None] | None = None
        self._view = ViewReceiver()
        self._token: zenoh.LivelinessToken | None = None
        self.announcement: RobotAnnouncement | None = None
        self._lock = threading.Lock()
        self._queue: deque[tuple[str, bytes]] = deque()
        self.overflow = 0  # received but dropped because nobody polled (oldest first)
        self._wake_r, self._wake_w = os.pipe()
        # On the thread that receives from the link, not zenoh-python's default of one Python
        # thread per subscriber: those threads reorder types (a STOPPING heartbeat, which
        # releases the lease, could pass the stops sent before it). `_on_sample` only queues.
        self._in_arrival_order = zenoh.handlers.Callback(self._on_sample, indirect=False)
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._closed = False
        # Declared now, not on first use: a client learns where subscribers are only after
        # a publisher is declared (writer-side filtering), and would drop the first puts.
        for msg_type in MESSAGE_KEYS:
            self._publisher(msg_type)
        self._published.clear()  # a type counts as ours (not received) once we publish it

    @property
    def session(self) -> int:
        """This sender's random per-run session id (in every header it publishes)."""
        return self._codec.session

    @property
    def zenoh_session(self) -> zenoh.Session:
        return self._session

    # --- send -------------------------------------------------------------------------

    def _publisher(self, msg_type: type) -> zenoh.Publisher:
        publisher = self._publishers.get(msg_type)
        if publisher is None:
            qos = QOS[msg_type]
            publisher = self._session.declare_publisher(
                robot_key(self.robot_name, MESSAGE_KEYS[msg_type]),
                priority=qos.priority,
                express=qos.express,
                congestion_control=qos.congestion,
                reliability=zenoh.Reliability.RELIABLE,
            )
            self._publishers[msg_type] = publisher
        return publisher

    def publish(self, msg: Message, *, nonce: int = 0) -> None:
        msg_type = type(msg)
        data = self._codec.encode(msg, nonce=nonce, channel=self._channel_of_type[msg_type])
        self._publisher(msg_type).put(data)
        self._published.add(msg_type)

    def publish_raw(self, leaf: str, data: bytes) -> None:
        """Put arbitrary bytes on gt/<robot>/<leaf> (tests: malformed and replayed input)."""
        self._session.put(
            robot_key(self.robot_name, leaf),
            bytes(data),
            priority=COMMAND_QOS.priority,
            express=True,
            congestion_control=zenoh.CongestionControl.DROP,
        )

    def _view_pub(self) -> zenoh.Publisher:
        if self._view_publisher is None:
            self._view_publisher = self._session.declare_publisher(
                robot_key(self.robot_name, VIEW_KEY),
                priority=VIEW_QOS.priority,
                express=VIEW_QOS.express,
                congestion_control=zenoh.CongestionControl.DROP,
            )
        return self._view_publisher

    def publish_view(self, frame: ViewFrame) -> None:
        self._view_pub().put(encode_view(frame, self.session))

    @property
    def view_watched(self) -> bool:
        """Whether any subscriber matches the view key (the robot renders only then)."""
        # zenoh's stub types matching_status as bool; it is a MatchingStatus (.matching)
        return bool(self._view_pub().matching_status.matching)  # type: ignore[attr-defined]

    # --- receive ----------------------------------------------------------------------

    def subscribe(self, callback: MessageCallback, types: tuple[type, ...] | None = None) -> None:
        self._subscriptions.add(callback, types)
        for msg_type in MESSAGE_KEYS if types is None else types:
            if msg_type in self._subscribers or msg_type not in MESSAGE_KEYS:
                continue
            self._subscribers[msg_type] = self._session.declare_subscriber(
                robot_key(self.robot_name, MESSAGE_KEYS[msg_type]),
                self._in_arrival_order,
                allowed_origin=zenoh.Locality.REMOTE,
            )

    def _on_sample(self, sample: zenoh.Sample) -> None:
        """Zenoh's receive thread: queue in arrival order and wake poll(); nothing else."""
        channel = self._channel_of_key.get(str(sample.key_expr), "")
        with self._lock:
            if self._closed:
                return
            if len(self._queue) >= MAX_QUEUED:
                self._queue.popleft()
                self.overflow += 1
            self._queue.append((channel, sample.payload.to_bytes()))
            with contextlib.suppress(BlockingIOError):  # the pipe is already full of wake-ups
                os.write(self._wake_w, b"\0")

    def subscribe_view(self, callback: ViewCallback) -> None:
        self._view.add(callback)
        if self._view_subscriber is None:
            self._view_subscriber = self._session.declare_subscriber(
                robot_key(self.robot_name, VIEW_KEY),
                lambda sample: self._view.handle(sample.payload.to_bytes()),
                allowed_origin=zenoh.Locality.REMOTE,
            )

    def poll(self, timeout: float = 0.0) -> int:
        if not self._queue and timeout > 0:
            select.select([self._wake_r], [], [], timeout)
        with contextlib.suppress(BlockingIOError):
            while os.read(self._wake_r, 4096):
                pass
        accepted = 0
        for _ in range(MAX_QUEUED):  # bounded: a flood cannot keep poll() from returning
            try:
                channel, data = self._queue.popleft()
            except IndexError:
                break
            accepted += self._receiver.handle(channel, data)
        if self._queue:  # more than one poll's worth: stay readable
            with contextlib.suppress(BlockingIOError):
                os.write(self._wake_w, b"\0")
        return accepted

    def fileno(self) -> int:
        return self._wake_r

    @property
    def rejects(self) -> RejectCounters:
        return self._tally.snapshot()

    # --- robots on the network ----------------------------------------------------------

    def announce(self, profile: str, holder: int = 0) -> RobotAnnouncement:
        """Declare this robot's liveliness token, naming `profile` and the session that holds
        its control lease (0: nobody); re-declare it when either changes (the endpoint does
        on every lease change). The new token is up before the old one goes, so the robot
        never disappears from `gesture-daemon robots` in between."""
        check_name("profile", profile)
        announcement = RobotAnnouncement(self.robot_name, profile, holder_id(holder))
        if announcement != self.announcement:
            old = self._token
            self._token = self._session.liveliness().declare_token(announcement.key)
            if old is not None:
                old.undeclare()  # type: ignore[no-untyped-call]  # unannotated in zenoh's stub
            self.announcement = announcement
        return announcement

    def live_robots(self, timeout: float = 1.0) -> list[RobotAnnouncement]:
        """Every robot announced on the network right now (all names), sorted."""
        return live_robots(self._session, timeout)

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
        _OPEN_SESSIONS.discard(self)
        with contextlib.suppress(Exception):
            self._session.close()  # type: ignore[no-untyped-call]  # unannotated in zenoh's stub
        os.close(self._wake_r)
        os.close(self._wake_w)


def live_robots(session: zenoh.Session, timeout: float = 1.0) -> list[RobotAnnouncement]:
    found: set[RobotAnnouncement] = set()
    selector = f"{KEY_ROOT}/*/{ALIVE_KEY}/*/*"
    for reply in session.liveliness().get(selector, timeout=timeout):
        if reply.ok is None:
            continue
        announcement = RobotAnnouncement.from_key(str(reply.ok.key_expr))
        if announcement is not None:
            found.add(announcement)
    return sorted(found, key=lambda a: (a.name, a.profile, a.holder))

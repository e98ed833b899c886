"""Command authority: who may move the robot. One module for every wire (LCM, inproc, CAN,
and later Zenoh carrying the LCM encoding) and for any robot-side node that reuses it.

Four rules (docs/PROTOCOL.md, "Authority"; docs/SECURITY.md):

* **Nonce.** The robot draws a random 32-bit nonce, rotates it every ``NONCE_PERIOD_S`` and
  publishes it in RobotState. A command is taken only if it echoes one of the nonces issued
  in the last ``NONCE_WINDOW_S`` (`NonceWindow`). A recorded run, replayed later, echoes
  nonces the robot never issued (or no longer accepts). Freshness never compares clocks:
  stamps are for latency only.
* **Lease.** One session (a sender run) holds control. It keeps it while its commands
  arrive; another session gets it only after the holder was silent for the lease timeout
  (the robot's watchdog period) or released it (a STOPPING Heartbeat) (`Lease`).
* **Zero first.** After a watchdog trip, an e-stop reset or a lease change the robot
  refuses motion until the holder has sent a zero/hold command (`ZeroFirst`).
* **MAC.** Every message carries a MAC: HMAC-SHA256 with the configured key (32 bytes),
  truncated to 128 bits on LCM (`Mac.lcm`) and to 28 bits in the CAN authenticator frame
  that closes each cycle of frames (`Mac.can`). With no key the MAC is computed with an
  empty key: it still binds the nonce and the payload (replays and corruption are refused)
  but anyone on the bus can compute it (no authenticity). Loud warnings say so.

`RobotAuthority` is the robot-side gate the transports call for every received message
(`admit`); `MacGate` is the gate of every other receiver (MAC only). Refusals raise the
`RejectedMessage` subclasses that transports count: `BadMac`, `NotHolder`, `AwaitingZero`
(and `StaleCounter` for a session that ended). Anyone may *stop* the robot: a valid
``EStop(engaged=True)`` is admitted from any sender, authenticated or not.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
import struct
import time
from collections import OrderedDict, deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from gesture_teleop.protocol.errors import AwaitingZero, BadMac, NotHolder, StaleCounter
from gesture_teleop.protocol.messages import (
    COMMAND_TYPES,
    ArmTarget,
    BaseVelocity,
    DaemonState,
    EStop,
    Gripper,
    HandJoints,
    Heartbeat,
    Message,
    ModeState,
    TeleopMode,
)

KEY_BYTES = 32
KEY_CREDENTIAL = "gesture-teleop.key"  # the systemd credential name (LoadCredential=)
LCM_MAC_BYTES = 16
CAN_MAC_BITS = 28
NONCE_PERIOD_S = 0.2  # a new nonce this often (the issue asks for at least every second)
NONCE_WINDOW_S = 1.0  # a nonce is accepted this long after it was replaced
NONCE_INDEX_BITS = 3  # CAN echoes a nonce by its low 3 bits (unique within the window)
NONCE_INDEX_MASK = (1 << NONCE_INDEX_BITS) - 1
CYCLES_PER_NONCE = 32  # CAN: authenticated cycles per (session, nonce), counter 0..31
LCM_DOMAIN = b"gesture-teleop/2 lcm\0"
CAN_DOMAIN = b"gesture-teleop/2 can\0"
SESSIONS_KEPT = 256  # CAN: (session, nonce) pairs whose used cycle counters are remembered
RETIRED_KEPT = 64
_CAN_HEAD = struct.Struct(">HIB")  # session, nonce, cycle counter
_CAN_ID = struct.Struct(">H")
_ZERO_TAG = bytes(LCM_MAC_BYTES)


class KeyFileError(ValueError):
    """A key file that cannot be used; the message is one line naming the file."""


# --- the key -------------------------------------------------------------------------------


def generate_key() -> bytes:
    return secrets.token_bytes(KEY_BYTES)


def write_key(path: str | Path, *, force: bool = False) -> Path:
    """Write a new random key to `path` with mode 0600; refuse to overwrite unless `force`."""
    path = Path(path)
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if force else os.O_EXCL)
    try:
        fd = os.open(path, flags, 0o600)
    except FileExistsError:
        raise KeyFileError(f"{path} exists (use --force to replace it)") from None
    except OSError as exc:
        raise KeyFileError(f"cannot write {path}: {exc.strerror}") from None
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, generate_key())
    finally:
        os.close(fd)
    return path


def load_key(path: str | Path) -> bytes:
    """The 32-byte key in `path`. The file must be a regular file that only its owner can
    read (mode 0600 or 0400, as keygen and systemd's LoadCredential= make it)."""
    path = Path(path)
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise KeyFileError(f"key file {path}: not a regular file")
        if info.st_mode & 0o077:
            mode = stat.S_IMODE(info.st_mode)
            raise KeyFileError(
                f"key file {path}: mode {mode:04o} lets others read it (chmod 600 {path})"
            )
        key = path.read_bytes()
    except FileNotFoundError:
        raise KeyFileError(
            f"key file {path}: not found (create one: gesture-daemon keygen)"
        ) from None
    except PermissionError:
        raise KeyFileError(f"key file {path}: permission denied") from None
    except OSError as exc:
        raise KeyFileError(f"key file {path}: {exc.strerror}") from None
    if len(key) != KEY_BYTES:
        raise KeyFileError(f"key file {path}: {len(key)} bytes, expected {KEY_BYTES}")
    if not any(key):
        raise KeyFileError(f"key file {path}: all zeros (create one: gesture-daemon keygen)")
    return key


def resolve_key_file(
    configured: str | None, environ: Mapping[str, str] | None = None
) -> Path | None:
    """The key file to use: the configured path, else the systemd credential
    ``$CREDENTIALS_DIRECTORY/gesture-teleop.key`` when it exists, else None (no key)."""
    if configured:
        return Path(configured)
    environ = os.environ if environ is None else environ
    directory = environ.get("CREDENTIALS_DIRECTORY")
    if directory and (Path(directory) / KEY_CREDENTIAL).is_file():
        return Path(directory) / KEY_CREDENTIAL
    return None


NO_KEY_WARNING = (
    "NO KEY: commands are not authenticated; anyone on the bus can forge them "
    "(create one with `gesture-daemon keygen`, see docs/SECURITY.md)"
)


# --- MACs ----------------------------------------------------------------------------------


class HmacState(Protocol):
    """What the MACs need of an HMAC object (``hmac.HMAC`` and OpenSSL's both have it)."""

    def copy(self) -> HmacState: ...
    def update(self, data: bytes, /) -> None: ...
    def digest(self) -> bytes: ...


def _hmac_state(key: bytes) -> HmacState:
    """A keyed HMAC-SHA256 state with copy/update/digest. The stdlib's own OpenSSL HMAC
    object (what `hmac.new` wraps) when there is one: without the Python wrapper around
    every call a message's MAC costs 1.2 us instead of 3.3 us (bench/protocol_codec.py);
    else `hmac.new` itself. Same bytes either way (tests/unit/protocol/test_authority.py)."""
    try:
        import _hashlib

        return _hashlib.hmac_new(key, digestmod="sha256")
    except (ImportError, AttributeError, ValueError):
        return hmac.new(key, digestmod=hashlib.sha256)


class Mac:
    """HMAC-SHA256 with the configured key, or with an empty key when there is none
    (integrity and nonce binding only). One instance per process."""

    __slots__ = ("_base", "_can", "_channels", "keyed")

    def __init__(self, key: bytes | None = None) -> None:
        if key is not None and len(key) != KEY_BYTES:
            raise KeyFileError(f"a key has {KEY_BYTES} bytes, not {len(key)}")
        if key is not None and not any(key):
            # HMAC pads keys with zeros: an all-zero key is the empty (public) key
            raise KeyFileError("an all-zero key is no key at all")
        self.keyed = key is not None
        # One keyed state, copied per message (the key schedule is not redone), and per
        # LCM channel the state after its domain and name (one update per message).
        self._base = _hmac_state(key or b"")
        self._channels: dict[str, HmacState] = {}
        self._can = self._base.copy()
        self._can.update(CAN_DOMAIN)

    def _channel(self, channel: str) -> HmacState:
        state = self._base.copy()
        state.update(LCM_DOMAIN + channel.encode() + b"\0")
        if len(self._channels) < 256:
            self._channels[channel] = state
        return state

    def lcm(self, channel: str, zeroed: bytes) -> bytes:
        """The 16-byte tag of an LCM message: over the channel name and the whole encoding
        (fingerprint = type, header = session, seq, stamp, valid, nonce; payload) with the
        mac field zeroed."""
        h = (self._channels.get(channel) or self._channel(channel)).copy()
        h.update(zeroed)
        return h.digest()[:LCM_MAC_BYTES]

    def lcm_spliced(self, channel: str, head: bytes, tail: bytes) -> bytes:
        """`lcm` of ``head + 16 zero bytes + tail`` without building that copy."""
        h = (self._channels.get(channel) or self._channel(channel)).copy()
        h.update(head)
        h.update(_ZERO_TAG)
        h.update(tail)
        return h.digest()[:LCM_MAC_BYTES]

    def can(
        self, session: int, nonce: int, counter: int, frames: Iterable[tuple[int, bytes]]
    ) -> int:
        """The 28-bit tag of a CAN cycle: session, nonce, cycle counter and every covered
        frame (id + 8 data bytes, which carry each message's E2E counter), in send order."""
        h = self._can.copy()
        h.update(_CAN_HEAD.pack(session, nonce, counter))
        for fid, data in frames:
            h.update(_CAN_ID.pack(fid))
            h.update(data)
        return int.from_bytes(h.digest()[:4], "big") >> (32 - CAN_MAC_BITS)

    def check_lcm(self, channel: str, tag: bytes, zeroed: bytes) -> bool:
        return hmac.compare_digest(self.lcm(channel, zeroed), tag)


# --- what a receiver knows about a message's sender ----------------------------------------


@dataclass(frozen=True, slots=True)
class Origin:
    """Where a received message came from, as the transport established it."""

    session: int  # the sender run (LCM header; CAN: the authenticator frame's 16 bits)
    nonce: int  # the robot nonce it echoes (0: none)
    authentic: bool  # its MAC verified with this receiver's key


UNAUTHENTICATED = Origin(session=0, nonce=0, authentic=False)


def stops_the_robot(msg: Message) -> bool:
    """An e-stop engage: admitted from anyone (like a wired e-stop button)."""
    return isinstance(msg, EStop) and msg.engaged and msg.valid


def is_zero(msg: Message) -> bool:
    """A zero/hold command, the one that re-arms a robot after a trip: a stopped base, or a
    ModeState saying the operator drives nothing."""
    if not msg.valid:
        return False
    if isinstance(msg, BaseVelocity):
        return msg.v == 0.0 and msg.omega == 0.0
    if isinstance(msg, ModeState):
        return msg.subsystems == 0 and msg.mode != TeleopMode.ACTIVE
    return False


def is_motion(msg: Message) -> bool:
    """A command that can move something: a base twist that is not zero, or any valid arm,
    gripper or hand target (position targets are refused while the robot awaits zero: it
    holds where it is)."""
    if not msg.valid:
        return False
    if isinstance(msg, BaseVelocity):
        return not (msg.v == 0.0 and msg.omega == 0.0)
    return isinstance(msg, ArmTarget | Gripper | HandJoints)


class Gate(Protocol):
    """What a transport asks about every decoded, fresh message before dispatching it."""

    honours_unauthenticated_stop: bool

    def admit(self, msg: Message, origin: Origin) -> None:
        """Return to dispatch, or raise a RejectedMessage (counted by the transport)."""

    def nonces(self) -> Iterable[int]:
        """Nonces this receiver accepts (CAN looks up the one a cycle echoes)."""


class MacGate:
    """Every receiver that is not the robot: authentic messages only."""

    honours_unauthenticated_stop = False

    def admit(self, msg: Message, origin: Origin) -> None:
        if not origin.authentic:
            raise BadMac(f"{type(msg).__name__}: MAC does not verify")

    def nonces(self) -> Iterable[int]:
        return ()


# --- the robot side ------------------------------------------------------------------------


class NonceWindow:
    """The robot's nonces: a new random one every `period_s`; a nonce is accepted until
    `window_s` after it was replaced. Values are non-zero uint32 whose low 3 bits differ
    from those of every other nonce in the window (CAN echoes them by those 3 bits)."""

    def __init__(
        self,
        period_s: float = NONCE_PERIOD_S,
        window_s: float = NONCE_WINDOW_S,
        rng: Callable[[int], int] = secrets.randbits,
    ) -> None:
        if not 0 < period_s <= 1.0:
            raise ValueError(f"nonce period must be in (0, 1] s, got {period_s}")
        if (window_s / period_s) + 2 > 1 << NONCE_INDEX_BITS:
            raise ValueError("the nonce window holds more nonces than CAN can tell apart")
        self.period_s = period_s
        self.window_s = window_s
        self._rng = rng
        self._issued: deque[tuple[int, float]] = deque()  # (nonce, replaced at), oldest first
        self._current = 0
        self._since: float | None = None

    def current(self, now: float) -> int:
        """The nonce to publish now (rotated when its period is over)."""
        if self._since is None or now - self._since >= self.period_s:
            self._rotate(now)
        return self._current

    def _rotate(self, now: float) -> None:
        self._expire(now)
        if self._current:
            self._issued.append((self._current, now))
        taken = {n & NONCE_INDEX_MASK for n, _ in self._issued}
        while True:
            nonce = self._rng(32)
            if nonce and (nonce & NONCE_INDEX_MASK) not in taken:
                break
        self._current, self._since = nonce, now

    def _expire(self, now: float) -> None:
        while self._issued and now - self._issued[0][1] > self.window_s:
            self._issued.popleft()

    def accepts(self, nonce: int, now: float) -> bool:
        if not nonce:
            return False
        if nonce == self._current:
            return True
        self._expire(now)
        return any(n == nonce for n, _ in self._issued)

    def valid(self, now: float) -> list[int]:
        """Every nonce accepted now, newest first."""
        self._expire(now)
        return ([self._current] if self._current else []) + [n for n, _ in reversed(self._issued)]


class Lease:
    """Which session holds control. The holder keeps it while its commands arrive; it ends
    after `timeout_s` of silence or an explicit release."""

    def __init__(self, timeout_s: float) -> None:
        if not timeout_s > 0:
            raise ValueError(f"lease timeout must be > 0, got {timeout_s}")
        self.timeout_s = timeout_s
        self._holder: int | None = None
        self._heard = 0.0
        self.changes = 0  # how often the lease went to another session (or was taken)

    def holder(self, now: float) -> int | None:
        if self._holder is not None and now - self._heard > self.timeout_s:
            self._holder = None
        return self._holder

    def claim(self, session: int, now: float) -> bool | None:
        """A command of `session` arrived. True: it took the free lease (a change); False:
        it already held it (refreshed); None: another session holds the lease."""
        holder = self.holder(now)
        if holder is not None and holder != session:
            return None
        self._heard = now
        if holder is None:
            self._holder = session
            self.changes += 1
            return True
        return False

    def release(self, session: int) -> bool:
        if self._holder == session:
            self._holder = None
            return True
        return False


class ZeroFirst:
    """Motion is refused until a zero/hold command after every `require`."""

    def __init__(self) -> None:
        self.awaiting = True  # a fresh robot has never been armed
        self.reason = "start"
        self.count = 0  # how often it was required

    def require(self, reason: str) -> None:
        self.awaiting = True
        self.reason = reason
        self.count += 1

    def check(self, msg: Message) -> None:
        if not self.awaiting:
            return
        if is_zero(msg):
            self.awaiting = False
            self.reason = ""
        elif is_motion(msg):
            raise AwaitingZero(f"{type(msg).__name__}: waiting for a zero/hold after {self.reason}")


@dataclass(frozen=True, slots=True)
class AuthorityState:
    """What the robot publishes about its authority (RobotState fields)."""

    nonce: int
    lease_holder: int
    awaiting_zero: bool
    keyed: bool


class RobotAuthority:
    """The robot-side gate: nonce, lease, zero-first, MAC (checked by the transport).

    `clock` is the robot's own time in seconds for the lease (the endpoint passes its
    simulation time, in step with its watchdog; a robot bridge time.monotonic);
    `lease_timeout_s` is the robot's watchdog period. Nonces rotate on `nonce_clock`
    (time.monotonic): their window is a property of the wire, in real time.
    The robot calls `require_zero` after a watchdog trip or an e-stop release, and
    `state(now)` for each RobotState it publishes."""

    honours_unauthenticated_stop = True

    def __init__(
        self,
        *,
        keyed: bool,
        lease_timeout_s: float,
        clock: Callable[[], float] = time.monotonic,
        nonce_clock: Callable[[], float] | None = None,
        nonce_period_s: float = NONCE_PERIOD_S,
        nonce_window_s: float = NONCE_WINDOW_S,
    ) -> None:
        self.keyed = keyed
        self.clock = clock
        self.nonce_clock = nonce_clock or clock
        self.window = NonceWindow(nonce_period_s, nonce_window_s)
        self.lease = Lease(lease_timeout_s)
        self.zero = ZeroFirst()
        self._retired: deque[int] = deque(maxlen=RETIRED_KEPT)
        self.window.current(self.nonce_clock())

    # -- the gate -------------------------------------------------------------------------

    def admit(self, msg: Message, origin: Origin) -> None:
        if stops_the_robot(msg):
            return
        if not origin.authentic:
            raise BadMac(f"{type(msg).__name__}: MAC does not verify")
        if not self.window.accepts(origin.nonce, self.nonce_clock()):
            raise BadMac(f"{type(msg).__name__}: nonce {origin.nonce:#x} is not current")
        now = self.clock()
        if origin.session in self._retired:
            raise StaleCounter(f"session {origin.session:#x} released the lease and ended")
        if isinstance(msg, Heartbeat):
            if msg.state == DaemonState.STOPPING and self.lease.release(origin.session):
                self._retired.append(origin.session)
            return
        if not isinstance(msg, COMMAND_TYPES):
            return
        claimed = self.lease.claim(origin.session, now)
        if claimed is None:
            raise NotHolder(f"{type(msg).__name__} from {origin.session:#x}: not the holder")
        if claimed:
            self.zero.require("lease change")
        if isinstance(msg, EStop):
            return  # a reset from the holder: the robot releases its latch and requires zero
        self.zero.check(msg)

    def nonces(self) -> list[int]:
        return self.window.valid(self.nonce_clock())

    # -- robot events ---------------------------------------------------------------------

    def require_zero(self, reason: str) -> None:
        self.zero.require(reason)

    def state(self, now: float | None = None) -> AuthorityState:
        now = self.clock() if now is None else now
        holder = self.lease.holder(now)
        return AuthorityState(
            nonce=self.window.current(self.nonce_clock()),
            lease_holder=holder or 0,
            awaiting_zero=self.zero.awaiting,
            keyed=self.keyed,
        )


# --- CAN: cycle counters per (session, nonce) ----------------------------------------------


class CycleCounters:
    """Sender side of a CAN authenticator: the cycle counter restarts at 0 for every new
    nonce and may be used once per (session, nonce); at most CYCLES_PER_NONCE cycles."""

    def __init__(self) -> None:
        self._nonce: int | None = None
        self._next = 0

    def next(self, nonce: int) -> int:
        if nonce != self._nonce:
            self._nonce, self._next = nonce, 0
        counter = self._next % CYCLES_PER_NONCE
        self._next += 1
        return counter


class UsedCycles:
    """Receiver side: the cycle counters already seen per (session, nonce). A cycle whose
    counter was used with that nonce is a replay (StaleCounter)."""

    def __init__(self, kept: int = SESSIONS_KEPT) -> None:
        self._used: OrderedDict[tuple[int, int], int] = OrderedDict()
        self._kept = kept

    def take(self, session: int, nonce: int, counter: int) -> None:
        key = (session, nonce)
        mask = self._used.get(key, 0)
        bit = 1 << counter
        if mask & bit:
            raise StaleCounter(f"cycle {counter} of session {session:#x} already used")
        self._used[key] = mask | bit
        self._used.move_to_end(key)
        while len(self._used) > self._kept:
            self._used.popitem(last=False)

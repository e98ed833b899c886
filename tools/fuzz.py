"""Bad input for receivers: malformed, corrupted and replayed messages, by category.

`lcm_cases` / `can_cases` turn a recording of good traffic into a stream of bad
cases, each tagged with the RejectCounters field it must land in (None for pure
random bytes on CAN, which a CRC-8 lets through with probability 1/256 before
the range and freshness checks). A replayed CAN data frame whose 4-bit counter
happens to look in sequence is not counted at once: it waits, never applied, for an
authenticator that never covers it. Used by the test suite, bench/fuzz_protocol.py
and the HIL flood process.
"""

from __future__ import annotations

import random
import struct
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace

from gesture_teleop.protocol.authority import CycleCounters, Mac
from gesture_teleop.protocol.can_codec import CanCodec, auth_specs, encode_cycle
from gesture_teleop.protocol.crc import crc8h2f_profile2
from gesture_teleop.protocol.lcm_codec import (
    BINDINGS,
    FINGERPRINT_SIZE,
    MAC_OFFSET,
    PAYLOAD_OFFSET,
)
from gesture_teleop.protocol.messages import REJECT_FIELDS

LcmCase = tuple[str, str, bytes, str | None]  # (category, channel, data, expected counter)
# (category, frame id, data, expected counter or counters)
CanCase = tuple[str, int, bytes, str | tuple[str, ...] | None]

# A CAN data frame that passes its own checks waits, never applied, for an authenticator
# that never covers it ("held": not counted at once; dropped and counted at the next
# verified cycle); a later frame of a set with no set in progress is an orphan.
HELD = "held"
HELD_OR_ORPHAN = (HELD, "stale_counter")

# header: fingerprint, session, seq, stamp_us, valid, nonce, mac[16]; then the payload
LCM_PAYLOAD_OFFSET = PAYLOAD_OFFSET
FINGERPRINTS = [b.fingerprint for b in BINDINGS.values()]


def lcm_cases(rng: random.Random, recorded: Sequence[tuple[str, bytes]]) -> Iterator[LcmCase]:
    """Endless bad LCM input derived from `recorded` (already delivered) messages."""
    categories = (
        "replay",
        "truncated",
        "oversized",
        "fingerprint",
        "random",
        "nan",
        "range",
        "mac",
    )
    while True:
        channel, good = rng.choice(recorded)
        kind = rng.choice(categories)
        if kind == "replay":
            yield kind, channel, good, "stale_counter"
        elif kind == "mac":  # one bit of the MAC (or the echoed nonce) flipped
            flipped = bytearray(good)
            bit = rng.randrange((MAC_OFFSET - 4) * 8, PAYLOAD_OFFSET * 8)
            flipped[bit // 8] ^= 1 << (bit % 8)
            yield kind, channel, bytes(flipped), "bad_mac"
        elif kind == "truncated":
            yield kind, channel, good[: rng.randrange(len(good))], "malformed"
        elif kind == "oversized":
            yield kind, channel, good + rng.randbytes(rng.randint(1, 64)), "malformed"
        elif kind == "fingerprint":
            other = [f for f in FINGERPRINTS if f != good[:FINGERPRINT_SIZE]]
            wrong = rng.choice(other) if rng.random() < 0.5 else rng.randbytes(8)
            yield kind, channel, wrong + good[FINGERPRINT_SIZE:], "wrong_type"
        elif kind == "random":
            yield kind, channel, rng.randbytes(rng.randint(0, 300)), None
        else:  # overwrite the first double of the payload with NaN/inf or a huge value
            value = (
                rng.choice((float("nan"), float("inf"), -float("inf")))
                if kind == "nan"
                else rng.choice((1e6, -1e6, 1e300))
            )
            offset = _first_double_offset(good)
            if offset is None:
                continue
            data = good[:offset] + struct.pack(">d", value) + good[offset + 8 :]
            yield kind, channel, data, "out_of_range"


def _first_double_offset(good: bytes) -> int | None:
    """Byte offset of the first double (scalar or array element) of an LCM message."""
    binding = next((b for b in BINDINGS.values() if b.fingerprint == good[:8]), None)
    if binding is None:
        return None
    wire = binding.wire_type.decode(good)
    marker = 12345.678
    for name, typename, dims in zip(
        wire.__slots__, wire.__typenames__, wire.__dimensions__, strict=True
    ):
        if typename == "double":
            value = getattr(wire, name)
            setattr(wire, name, marker if dims is None else (marker, *value[1:]))
            offset = wire.encode().find(struct.pack(">d", marker), LCM_PAYLOAD_OFFSET)
            return offset if offset >= 0 else None
    return None


def can_cases(
    rng: random.Random, recorded: Sequence[tuple[int, bytes]], codec: CanCodec | None = None
) -> Iterator[CanCase]:
    """Endless bad CAN input derived from `recorded` (already delivered) frames."""
    codec = codec or CanCodec()
    known_ids = sorted(codec.by_id)
    auth_ids = {spec.frame_id: spec for spec in auth_specs(codec).values()}
    categories = (
        "replay",
        "bitflip",
        "short",
        "long",
        "unknown_id",
        "wrong_id",
        "range",
        "random",
        "mac",
    )
    while True:
        frame_id, good = rng.choice(recorded)
        kind = rng.choice(categories)
        if kind == "replay":
            # an authenticator is refused: its frames are gone (bad_mac) or, replayed with
            # them, its cycle counter was used (stale_counter); a data frame waits,
            # unapplied, for an authenticator that never covers it (or is an orphan part)
            # (or, meeting a set in progress with its counter, fails that set's stamp binding)
            expected = (
                ("bad_mac", "stale_counter")
                if frame_id in auth_ids
                else _unless_orphan(codec, frame_id, HELD)
            )
            yield kind, frame_id, good, expected
        elif kind == "mac":  # an authenticator with one MAC bit flipped and a good CRC
            if frame_id not in auth_ids:
                continue
            data = bytearray(good)
            bit = rng.randrange(36, 64)
            data[bit // 8] ^= 1 << (bit % 8)
            data[0] = crc8h2f_profile2(data, auth_ids[frame_id].data_id)
            yield kind, frame_id, bytes(data), "bad_mac"
        elif kind == "bitflip":  # CRC-8 catches every error of up to 3 bits in 8 bytes
            data = bytearray(good)
            for bit in rng.sample(range(8, 64), rng.randint(1, 3)):
                data[bit // 8] ^= 1 << (bit % 8)
            yield kind, frame_id, bytes(data), _unless_orphan(codec, frame_id, "bad_crc")
        elif kind == "short":
            yield kind, frame_id, good[: rng.randrange(8)], "malformed"
        elif kind == "long":  # more than 8 bytes: CAN FD sized
            yield kind, frame_id, good + rng.randbytes(rng.choice((4, 8, 16, 56))), "malformed"
        elif kind == "unknown_id":
            unused = [i for i in range(0x800) if i not in codec.by_id and i not in auth_ids]
            other = rng.choice(unused[:512])
            yield kind, other, good, "wrong_type"
        elif kind == "wrong_id":  # a valid frame under another id: its data id breaks the CRC
            other = rng.choice([i for i in known_ids if i != frame_id])
            data = bytearray(good)
            data[0] = (
                (data[0] + 1) & 0xFF
                if crc8h2f_profile2(data, codec.by_id[other].data_id) == data[0]
                else data[0]
            )
            yield kind, other, bytes(data), _unless_orphan(codec, other, "bad_crc")
        elif kind == "range":
            if frame_id in auth_ids:
                continue
            forged = _forge_out_of_range(rng, codec, frame_id, good)
            if forged is not None:
                yield kind, frame_id, forged, _unless_orphan(codec, frame_id, "out_of_range")
        else:
            yield kind, rng.choice(known_ids), rng.randbytes(8), None


def _unless_orphan(codec: CanCodec, frame_id: int, counter: str) -> str | tuple[str, ...]:
    """Later frames of a set arriving with no set in progress are refused as orphans first;
    with a set in progress (a held replay) they reach the CRC check, which binds them to
    that set's stamp."""
    spec = codec.by_id.get(frame_id)
    if spec is not None and spec.index:
        return (*HELD_OR_ORPHAN, "bad_crc", counter)
    return counter


def _forge_out_of_range(rng: random.Random, codec: CanCodec, frame_id: int, good: bytes):
    """A frame with a correct CRC but one signal's raw value beyond its stated range."""
    spec = codec.by_id[frame_id]
    candidates = []
    for signal in spec.db_message.signals:
        if signal.maximum is None:  # teleop.dbc states every range (FrameSpec checks)
            continue
        bits = signal.length - (1 if signal.is_signed else 0)
        raw_max = round((signal.maximum - signal.offset) / signal.scale)
        if raw_max < 2**bits - 1:
            candidates.append((signal, raw_max, 2**bits - 1))
    if not candidates:
        return None
    signal, raw_max, raw_limit = rng.choice(candidates)
    raw = spec.unpack(bytes(good)[::-1])
    raw[signal.name] = rng.randint(raw_max + 1, raw_limit)
    data = bytearray(spec.pack(raw)[::-1])
    data[0] = crc8h2f_profile2(data, spec.data_id)
    return bytes(data)


@dataclass
class FuzzReport:
    wire: str
    cases: int = 0
    by_category: dict[str, int] = field(default_factory=dict)
    misfiled: int = 0  # rejected, but under another counter than expected
    accepted_bad: int = 0  # a bad case that was applied (only possible for random CAN bytes)
    escaped: int = 0  # exceptions out of the receive loop (must stay 0)
    good_sent: int = 0
    good_lost: int = 0  # good messages between the bad ones that were not applied
    seconds: float = 0.0
    first_problem: str | None = None

    @property
    def ok(self) -> bool:
        return not (self.misfiled or self.escaped or self.good_lost or self.accepted_bad > 0)


def _rejects_delta(before, after) -> list[str]:
    return [name for name in REJECT_FIELDS if getattr(after, name) != getattr(before, name)]


def fuzz_lcm(n_cases: int, seed: int = 0, good_every: int = 20) -> FuzzReport:
    """Feed `n_cases` bad LCM messages through a real in-process transport's receive loop."""
    from gesture_teleop.protocol.channels import channel_name
    from gesture_teleop.protocol.lcm_codec import LcmCodec
    from gesture_teleop.protocol.transports.inproc import InprocTransport
    from gesture_teleop.tools.roundtrip import sample_messages

    rng = random.Random(seed)
    bus = f"fuzz-{seed}-{rng.getrandbits(32)}"
    report = FuzzReport("lcm")
    sender_codec = LcmCodec()
    with InprocTransport(bus=bus) as tx, InprocTransport(bus=bus) as rx:
        rx.subscribe(lambda msg: None)
        good_stream = iter(sample_messages(n_cases // good_every + 10))
        recorded: list[tuple[str, bytes]] = []

        def send_good() -> None:
            msg = next(good_stream)
            data = sender_codec.encode(msg)
            channel = channel_name(type(msg))
            tx.publish_raw(channel, data)
            report.good_sent += 1
            if rx.poll() != 1:
                report.good_lost += 1
            recorded.append((channel, data))

        for _ in range(len(BINDINGS)):
            send_good()
        cases = lcm_cases(rng, recorded)
        start = time.perf_counter()
        for i in range(n_cases):
            if i % good_every == good_every - 1:
                send_good()
            kind, channel, data, expected = next(cases)

            def deliver(c: str = channel, d: bytes = data) -> int:
                tx.publish_raw(c, d)
                return rx.poll()

            _feed(report, kind, expected, deliver, rx)
        report.seconds = time.perf_counter() - start
    return report


def fuzz_can(n_cases: int, seed: int = 0, good_every: int = 20) -> FuzzReport:
    """Feed `n_cases` bad CAN frames through a real CanTransport's receive loop."""
    import can
    from gesture_teleop.protocol.transports.can_transport import CanTransport
    from gesture_teleop.tools.roundtrip import sample_messages

    rng = random.Random(seed)
    report = FuzzReport("can")
    codec = CanCodec()
    channel = f"fuzz-{seed}-{rng.getrandbits(32)}"
    with CanTransport(interface="virtual", channel=channel) as rx:
        rx.subscribe(lambda msg: None)
        good_stream = iter(sample_messages(n_cases // good_every + 10))
        recorded: list[tuple[int, bytes]] = []
        clock = [time.time_ns() // 1000]

        def frame(frame_id: int, data: bytes) -> can.Message:
            return can.Message(arbitration_id=frame_id, data=data, is_extended_id=False)

        mac, cycles, auth = Mac(), CycleCounters(), auth_specs(codec)
        # like a robot: each RobotState announces a new nonce, every cycle echoes it (so
        # each cycle is good once: a replayed one is refused as used)
        nonce = [0]

        def send_good() -> None:
            msg = next(good_stream)
            clock[0] += 1000  # 1 ms apart
            msg = replace(msg, stamp_us=clock[0])
            role = "daemon"
            if type(msg).__name__ == "RobotState":
                role, nonce[0] = "robot", rng.randrange(1, 2**32)
                msg = replace(msg, nonce=nonce[0])
            frames = encode_cycle(
                codec,
                [msg],
                mac=mac,
                session=7,
                nonce=nonce[0],
                counter=cycles.next(nonce[0]),
                auth=auth[role],
            )
            report.good_sent += 1
            accepted = sum(rx.handle_frame(frame(f, d)) for f, d in frames)
            if accepted != 1:
                report.good_lost += 1
            recorded.extend(frames)

        for _ in range(len(BINDINGS)):
            send_good()
        cases = can_cases(rng, recorded, codec)
        start = time.perf_counter()
        for i in range(n_cases):
            if i % good_every == good_every - 1:
                send_good()
            kind, frame_id, data, expected = next(cases)
            _feed(
                report, kind, expected, lambda f=frame_id, d=data: rx.handle_frame(frame(f, d)), rx
            )
        report.seconds = time.perf_counter() - start
    return report


def _feed(
    report: FuzzReport, kind: str, expected: str | tuple[str, ...] | None, deliver, rx
) -> None:
    report.cases += 1
    report.by_category[kind] = report.by_category.get(kind, 0) + 1
    before = rx.rejects
    try:
        accepted = deliver()
    except Exception as error:  # must never happen: the receive loop swallows bad input
        report.escaped += 1
        report.first_problem = report.first_problem or f"{kind}: {error!r}"
        return
    delta = _rejects_delta(before, rx.rejects)
    if accepted:
        if expected is not None:
            report.accepted_bad += 1
            report.first_problem = report.first_problem or f"{kind}: accepted ({expected})"
        else:
            report.by_category["random_accepted"] = report.by_category.get("random_accepted", 0) + 1
    elif expected is not None:
        allowed = expected if isinstance(expected, tuple) else (expected,)
        if (len(delta) == 1 and delta[0] in allowed) or (not delta and HELD in allowed):
            return
        report.misfiled += 1
        report.first_problem = report.first_problem or f"{kind}: counted {delta}, not {expected}"

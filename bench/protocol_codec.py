"""Codec speed: encode + decode per message type, without and with the MAC, on both codecs.

    .venv/bin/python bench/protocol_codec.py [--iterations N]

Prints the median over batches of one round trip, in microseconds of CPU time of this
process (not inflated by other processes on a shared machine), per message type:

* LCM plain: encode (mac field zeroed) + decode; LCM signed: encode + HMAC-SHA256/128 +
  decode + MAC check, what every LCM message costs since protocol version 2;
* CAN plain: encode + stateless decode of the frames (CRC, ranges, set checks); CAN signed:
  the frames plus the authenticator frame (HMAC-SHA256/28 over the cycle) and the full
  receive path (`CycleReceiver`: CRC, sets, MAC check, E2E counter per sender), one
  message per cycle (a daemon's cycle carries 4-6: the authenticator is shared).

Targets: BaseVelocity round trip < 20 us on either codec; the MAC adds <= 5 us to it.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import os
import platform
import statistics
import time

from gesture_teleop.protocol.authority import Mac
from gesture_teleop.protocol.can_codec import CanCodec, CycleReceiver, auth_specs, encode_cycle
from gesture_teleop.protocol.channels import channel_name
from gesture_teleop.protocol.lcm_codec import LcmCodec
from gesture_teleop.protocol.messages import RobotState
from gesture_teleop.tools.roundtrip import sample_messages

TARGET_US = 20.0
MAC_TARGET_US = 5.0
BATCH = 50
KEY = bytes(range(1, 33))


def median_us(fn, iterations: int) -> tuple[float, float]:
    """(CPU-time median, best batch) of one call, in us, over batches of BATCH calls."""
    for _ in range(BATCH):  # warm up
        fn()
    cpu = []
    for _ in range(max(1, iterations // BATCH)):
        c0 = time.process_time_ns()
        for _ in range(BATCH):
            fn()
        cpu.append((time.process_time_ns() - c0) / BATCH / 1000)
    return statistics.median(cpu), min(cpu)


def lcm_round_trips(msg):
    plain, signed = LcmCodec(), LcmCodec(mac=Mac(KEY))
    channel = channel_name(type(msg))

    def unsigned() -> None:
        LcmCodec.unpack(plain.encode_unsigned(msg, nonce=0x1234))

    def with_mac() -> None:
        frame = LcmCodec.unpack(signed.encode(msg, nonce=0x1234, channel=channel))
        assert signed.verify(frame, channel)

    return unsigned, with_mac


def can_round_trips(msg):
    codec, mac = CanCodec(), Mac(KEY)
    auth = auth_specs(codec)["robot" if isinstance(msg, RobotState) else "daemon"]
    receiver = CycleReceiver(codec, mac)
    # the E2E counter must move from one cycle to the next: messages with seq 0..15
    msgs = itertools.cycle([dataclasses.replace(msg, seq=seq) for seq in range(16)])
    now_us = msg.stamp_us

    def unsigned() -> None:
        codec.decode(codec.encode(msg), now_us)

    def with_mac() -> None:
        m = next(msgs)
        frames = encode_cycle(codec, [m], mac=mac, session=7, nonce=0, counter=0, auth=auth)
        for frame_id, data in frames:
            received = receiver.feed(frame_id, data, now_us)
        assert len(received.messages) == 1

    return unsigned, with_mac


def can_hmac_round_trip(msg):
    """The CAN MAC alone: the sender's tag and the receiver's check over the cycle's frames."""
    codec, mac = CanCodec(), Mac(KEY)
    frames = codec.encode(msg)

    def sign_and_verify() -> None:
        tag = mac.can(7, 0x1234, 0, frames)
        assert mac.can(7, 0x1234, 0, frames) == tag

    return sign_and_verify


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=20_000)
    args = parser.parse_args()
    lcm_codec, can_codec = LcmCodec(), CanCodec()
    print(
        f"python {platform.python_version()} on {platform.machine()}, {args.iterations} "
        "iterations, CPU us per round trip (median of batches)"
    )
    print(
        f"{'message':<14} {'LCM plain':>9} {'signed':>7} {'MAC':>5} {'bytes':>6}   "
        f"{'CAN plain':>9} {'signed':>7} {'MAC':>5} {'frames':>6}"
    )
    results, best = {}, {}
    for msg in sample_messages(1):
        (lcm_plain, lp), (lcm_signed, ls) = (
            median_us(f, args.iterations) for f in lcm_round_trips(msg)
        )
        (can_plain, cp), (can_signed, cs) = (
            median_us(f, args.iterations) for f in can_round_trips(msg)
        )
        name = type(msg).__name__
        results[name] = (lcm_plain, lcm_signed, can_plain, can_signed)
        best[name] = (lp, ls, cp, cs)
        print(
            f"{name:<14} {lcm_plain:>9.1f} {lcm_signed:>7.1f} {lcm_signed - lcm_plain:>5.1f} "
            f"{len(lcm_codec.encode(msg)):>6}   {can_plain:>9.1f} {can_signed:>7.1f} "
            f"{can_signed - can_plain:>5.1f} {len(can_codec.encode(msg)) + 1:>6}"
        )
    lcm_plain, lcm_signed, can_plain, can_signed = results["BaseVelocity"]

    def verdict(ok: bool) -> str:
        return "met" if ok else "MISSED"

    print(
        f"BaseVelocity signed round trip < {TARGET_US:.0f} us: LCM {lcm_signed:.1f} "
        f"({verdict(lcm_signed < TARGET_US)}), CAN {can_signed:.1f} "
        f"({verdict(can_signed < TARGET_US)}); the MAC adds <= {MAC_TARGET_US:.0f} us: LCM "
        f"{lcm_signed - lcm_plain:.1f} ({verdict(lcm_signed - lcm_plain <= MAC_TARGET_US)}), "
        f"CAN with its authenticator frame {can_signed - can_plain:.1f} "
        f"({verdict(can_signed - can_plain <= MAC_TARGET_US)})"
    )
    can_hmac, _ = median_us(can_hmac_round_trip(sample_messages(1)[0]), args.iterations)
    print(
        f"CAN BaseVelocity: the HMAC itself (tag + check) {can_hmac:.1f} us "
        f"({verdict(can_hmac <= MAC_TARGET_US)}); the rest of the authenticated cycle "
        f"(its authenticator frame with CRC, the stateful receiver: sets, E2E counters, "
        f"nonce candidates) {can_signed - can_plain - can_hmac:.1f} us"
    )
    lp, ls, cp, cs = best["BaseVelocity"]
    print(
        f"best batches (the least disturbed by other processes): BaseVelocity LCM "
        f"{lp:.1f} -> {ls:.1f} (MAC {ls - lp:.1f}), CAN {cp:.1f} -> {cs:.1f} (MAC {cs - cp:.1f})"
    )
    print(f"load average: {' '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

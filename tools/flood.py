"""Flood a live bus with malformed and replayed traffic (the HIL flood test's third process).

    python -m gesture_teleop.tools.flood --duration 5 --rate 2000 [transport flags]

It records the real traffic on the bus (raw LCM messages under the prefix, or raw
CAN frames) and keeps sending bad cases derived from it (`fuzz.lcm_cases` /
`fuzz.can_cases`: replays, truncation, bit flips, wrong ids/fingerprints, NaN/inf,
out-of-range values). Pure random CAN payloads are left out unless
`--include-random` (a CRC-8 passes 1/256 of them). Prints a JSON summary at the end.
"""

from __future__ import annotations

import argparse
import json
import random
import re
import select
import socket
import sys
import time
from collections import deque
from typing import Any

from gesture_teleop.protocol.transports import add_transport_arguments
from gesture_teleop.protocol.transports.can_transport import UDP_MULTICAST_DEFAULT_GROUP
from gesture_teleop.protocol.transports.lcm_transport import default_lcm_url
from gesture_teleop.tools.fuzz import can_cases, lcm_cases

RECORD_KEPT = 2000


class _Recorder:
    """Raw traffic heard on the bus, minus what this process sent itself."""

    def __init__(self) -> None:
        self.recorded: deque = deque(maxlen=RECORD_KEPT)
        self._sent: deque[bytes] = deque(maxlen=20_000)
        self._sent_set: set[bytes] = set()

    def sent(self, key: bytes) -> None:
        if len(self._sent) == self._sent.maxlen:
            self._sent_set.discard(self._sent[0])
        self._sent.append(key)
        self._sent_set.add(key)

    def heard(self, key: bytes, item) -> None:
        if key not in self._sent_set:
            self.recorded.append(item)


def _flood_lcm(args, rng: random.Random) -> dict:
    import lcm

    lc = lcm.LCM(args.lcm_url or default_lcm_url())
    rec = _Recorder()
    pattern = re.escape(args.channel_prefix) + ".*"
    lc.subscribe(pattern, lambda ch, data: rec.heard(ch.encode() + data, (ch, data)))

    def pump(timeout: float) -> None:
        while select.select([lc.fileno()], [], [], timeout)[0]:
            lc.handle()
            timeout = 0.0

    def send(case) -> None:
        _, channel, data, _ = case
        rec.sent(channel.encode() + data)
        lc.publish(channel, data)

    return _run(args, rng, rec, pump, send, lambda recorded: lcm_cases(rng, recorded))


def _flood_can(args, rng: random.Random) -> dict:
    import can

    channel = args.can_channel
    options: dict[str, Any] = {}
    if args.can_interface == "udp_multicast":
        options["fd"] = True  # also send FD-sized frames; receivers must refuse them
        if channel == "can0":
            channel = UDP_MULTICAST_DEFAULT_GROUP
    bus = can.Bus(interface=args.can_interface, channel=channel, **options)
    rec = _Recorder()

    def pump(timeout: float) -> None:
        while True:
            try:
                frame = bus.recv(timeout)
            except can.CanError:
                continue
            if frame is None:
                return
            data = bytes(frame.data)
            rec.heard(frame.arbitration_id.to_bytes(4, "big") + data, (frame.arbitration_id, data))
            timeout = 0.0

    garbage = _udp_garbage_sender(channel) if args.can_interface == "udp_multicast" else None

    def send(case) -> None:
        kind, frame_id, data, _ = case
        if kind == "datagram":
            garbage(data)
            return
        rec.sent(frame_id.to_bytes(4, "big") + data)
        is_fd = len(data) > 8
        bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False, is_fd=is_fd))

    def cases(recorded):
        for case in can_cases(rng, recorded):
            if garbage is not None and rng.random() < 0.05:  # not even a python-can frame
                yield "datagram", 0, rng.randbytes(rng.randint(1, 80)), "malformed"
            if case[3] is not None or args.include_random:
                yield case

    try:
        return _run(args, rng, rec, pump, send, cases)
    finally:
        bus.shutdown()


def _udp_garbage_sender(group: str, port: int = 43113):
    """Raw datagrams to python-can's udp_multicast group (hop limit 1, like python-can)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
    return lambda data: sock.sendto(data, (group, port))


def _run(args, rng, rec: _Recorder, pump, send, make_cases) -> dict:
    deadline = time.monotonic() + args.capture
    while not rec.recorded and time.monotonic() < deadline + 30:
        pump(0.05)
    if not rec.recorded:
        return {"error": "heard no traffic to derive bad cases from"}
    by_category: dict[str, int] = {}
    start = time.monotonic()
    period = 1.0 / args.rate
    sent = 0
    cases = make_cases(rec.recorded)
    while time.monotonic() - start < args.duration:
        pump(0.0)
        case = next(cases)
        send(case)
        sent += 1
        by_category[case[0]] = by_category.get(case[0], 0) + 1
        lag = start + sent * period - time.monotonic()
        if lag > 0:
            time.sleep(lag)
    return {"sent": sent, "seconds": time.monotonic() - start, "by_category": by_category}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gesture_teleop.tools.flood")
    add_transport_arguments(parser)
    parser.add_argument("--duration", type=float, default=5.0, help="s of flooding")
    parser.add_argument("--rate", type=float, default=1000.0, help="bad messages per s")
    parser.add_argument("--capture", type=float, default=0.5, help="s of listening first")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--include-random", action="store_true", help="CAN: random payloads")
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    if args.transport == "lcm":
        summary = _flood_lcm(args, rng)
    elif args.transport == "can":
        summary = _flood_can(args, rng)
    else:
        parser.error("flood needs a real bus: --transport lcm or can")
    print(json.dumps(summary), flush=True)
    return 1 if "error" in summary else 0


if __name__ == "__main__":
    sys.exit(main())

"""Scripted senders and state recorders for tests that cross process boundaries.

A script is JSON::

    {"rate_hz": 50,
     "segments": [
       {"duration": 2.0, "messages": [{"type": "BaseVelocity", "v": 0.4, "omega": 0.0}]},
       {"duration": 1.0, "once": true, "messages": [{"type": "Gripper", "action": "CLOSE"}]},
       {"duration": 0.5, "messages": []}
     ]}

Each segment repeats its messages at ``rate_hz`` for ``duration`` seconds (wall
time), or sends them once and then waits when ``once`` is true. Message dicts
name a type from `protocol.messages` plus its fields; enums may be given by name,
tuples as lists. ``seq`` (per type, counting from 1) and ``stamp_us`` (now) are
filled in unless the dict sets them, so tests can also send stale counters.

Bad input for rejection tests (LCM and inproc transports, which can send raw bytes):

* ``{"raw_hex": "00ff...", "channel_of": "BaseVelocity"}``: arbitrary bytes on a type's channel;
* ``{"encode": {...message...}, "channel_of": "ArmTarget"}``: a well-formed message of one
  type on another type's channel;
* ``{"replay": "BaseVelocity"}``: the exact bytes of the first message of that type this
  sender published (a replayed frame).

Every message echoes the nonce of the latest RobotState heard (as a daemon does; 0 before
the first one), signed with ``--key-file`` if given: a robot takes commands only from the
lease holder with a current nonce, and only after a zero/hold (protocol/authority.py), so
a script that moves something starts with a stop. ``"nonce": N`` in an entry forces that
nonce (forged or stale input).

CLI (one process sends the script and, optionally, records every RobotState)::

    python -m tests.support.script_sender --transport lcm --lcm-url URL SCRIPT.json \
        [--record OUT.jsonl] [--settle S]
    python -m tests.support.script_sender --record-only OUT.jsonl --duration S ...
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TextIO

from gesture_teleop.protocol import messages as M
from gesture_teleop.protocol.jsonform import (
    MESSAGE_TYPES,
    message_from_dict,
    message_to_dict,
)


@dataclasses.dataclass(frozen=True)
class Segment:
    duration: float
    messages: tuple[dict[str, Any], ...]
    once: bool = False


@dataclasses.dataclass(frozen=True)
class Script:
    rate_hz: float
    segments: tuple[Segment, ...]

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Script:
        rate = float(data.get("rate_hz", 50.0))
        if not rate > 0:
            raise ValueError("rate_hz must be > 0")
        segments = []
        for seg in data["segments"]:
            for m in seg.get("messages", []):
                if not is_raw(m):
                    message_from_dict({k: v for k, v in m.items() if k != "nonce"})
            segments.append(
                Segment(
                    float(seg["duration"]), tuple(seg.get("messages", [])), bool(seg.get("once"))
                )
            )
        return cls(rate, tuple(segments))

    @classmethod
    def load(cls, path: str | Path) -> Script:
        return cls.from_dict(json.loads(Path(path).read_text()))

    @property
    def duration(self) -> float:
        return sum(s.duration for s in self.segments)


class Stamper:
    """Fills seq (per message type, from 1) and stamp_us (wall clock) unless set explicitly."""

    def __init__(self) -> None:
        self._seq: dict[str, int] = {}

    def stamp(self, data: dict[str, Any]) -> M.Message:
        data = dict(data)
        type_name = data["type"]
        if "seq" not in data:
            self._seq[type_name] = (self._seq.get(type_name, 0) + 1) & 0xFFFFFFFF
            data["seq"] = self._seq[type_name]
        data.setdefault("stamp_us", time.time_ns() // 1000)
        return message_from_dict(data)


class RawSender:
    """Raw-byte sends for the bad-input entries, encoded with the transport's own session
    and key."""

    def __init__(self, transport, nonce: Callable[[], int] = lambda: 0) -> None:
        from gesture_teleop.protocol.channels import channel_name
        from gesture_teleop.protocol.lcm_codec import LcmCodec

        session = getattr(transport, "session", None)
        if session is None:
            session = getattr(getattr(transport, "_codec", None), "session", None)
        if transport.name not in ("lcm", "inproc") or session is None:
            raise TypeError(f"{transport.name}: raw frames need the LCM encoding (lcm, inproc)")
        self.transport = transport
        self.codec = LcmCodec(session, getattr(transport, "mac", None))
        self.nonce = nonce
        self.channel_name = channel_name
        self.first_frames: dict[str, bytes] = {}

    def channel(self, type_name: str) -> str:
        return self.channel_name(MESSAGE_TYPES[type_name], self.transport.channel_prefix)

    def record(self, msg: M.Message, nonce: int) -> None:
        name = type(msg).__name__
        if name not in self.first_frames:
            channel = self.channel(name)
            self.first_frames[name] = self.codec.encode(msg, nonce=nonce, channel=channel)

    def send(self, entry: dict[str, Any], stamper: Stamper) -> None:
        if "raw_hex" in entry:
            self.transport.publish_raw(
                self.channel(entry["channel_of"]), bytes.fromhex(entry["raw_hex"])
            )
        elif "encode" in entry:
            channel = self.channel(entry["channel_of"])
            msg = stamper.stamp(entry["encode"])
            data = self.codec.encode(msg, nonce=self.nonce(), channel=channel)
            self.transport.publish_raw(channel, data)
        elif "replay" in entry:
            self.transport.publish_raw(
                self.channel(entry["replay"]), self.first_frames[entry["replay"]]
            )
        else:
            raise ValueError(f"not a raw entry: {entry}")


def is_raw(entry: dict[str, Any]) -> bool:
    return "type" not in entry


class StateRecorder:
    """Writes every received RobotState as one JSON line: the message plus ``recv_wall``."""

    def __init__(self, out: TextIO) -> None:
        self.out = out
        self.count = 0
        self.last: M.RobotState | None = None

    def __call__(self, msg: M.Message) -> None:
        if not isinstance(msg, M.RobotState):
            return
        self.last = msg
        self.count += 1
        self.out.write(json.dumps({**message_to_dict(msg), "recv_wall": time.time()}) + "\n")
        self.out.flush()


def run_script(
    transport,
    script: Script,
    *,
    on_tick: Callable[[], None] | None = None,
    log: Callable[[M.Message], None] | None = None,
    nonce: Callable[[], int] = lambda: 0,
) -> int:
    """Publish `script` on `transport` in wall time, echoing `nonce()`; poll the transport
    between ticks (so subscribers such as a `StateRecorder` keep receiving). Returns
    messages sent."""
    stamper = Stamper()
    raw: RawSender | None = None
    raw_capable = True
    period = 1.0 / script.rate_hz
    sent = 0
    next_tick = time.monotonic()
    for seg in script.segments:
        seg_end = next_tick + seg.duration
        first = True
        while True:
            if first or not seg.once:
                for data in seg.messages:
                    if raw is None and raw_capable:
                        try:
                            raw = RawSender(transport, nonce)
                        except TypeError:
                            raw_capable = False
                    if is_raw(data):
                        if raw is None:
                            raise ValueError(f"{transport.name} cannot send raw LCM frames")
                        raw.send(data, stamper)
                    else:
                        data = dict(data)
                        echo = data.pop("nonce", None)
                        echo = nonce() if echo is None else int(echo)
                        msg = stamper.stamp(data)
                        transport.publish(msg, nonce=echo)
                        if raw is not None:
                            raw.record(msg, echo)
                        if log is not None:
                            log(msg)
                    sent += 1
            first = False
            if on_tick is not None:
                on_tick()
            next_tick += period
            if next_tick >= seg_end - 1e-9:
                _pump(transport, seg_end)
                next_tick = seg_end
                break
            _pump(transport, next_tick)
    return sent


def _pump(transport, until: float) -> None:
    while (remaining := until - time.monotonic()) > 0:
        transport.poll(remaining)


def read_states(path: str | Path) -> list[dict[str, Any]]:
    """The JSONL a `StateRecorder` wrote, one dict per RobotState."""
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def build_parser() -> argparse.ArgumentParser:
    from gesture_teleop.protocol.transports import add_transport_arguments

    parser = argparse.ArgumentParser(
        prog="script_sender", description="Publish a timed JSON script of teleop messages."
    )
    add_transport_arguments(parser)
    parser.add_argument("script", nargs="?", help="script JSON (omit with --record-only)")
    parser.add_argument("--record", metavar="OUT.jsonl", help="also record every RobotState")
    parser.add_argument("--record-only", metavar="OUT.jsonl", help="only record RobotState")
    parser.add_argument("--duration", type=float, default=5.0, help="--record-only time, s")
    parser.add_argument(
        "--sent-log", metavar="OUT.jsonl", help="log every sent message with its send wall time"
    )
    parser.add_argument("--settle", type=float, default=0.0, help="keep recording after, s")
    parser.add_argument(
        "--sniff-nonce",
        action="store_true",
        help="read the robot's nonce from the raw traffic, MAC unchecked (an attacker "
        "without the key; tests.support.sniffer)",
    )
    parser.add_argument(
        "--wait-state",
        type=float,
        default=0.0,
        metavar="S",
        help="before sending, wait up to S s for the first RobotState (endpoint up)",
    )
    return parser


def main(argv: Iterable[str] | None = None) -> int:
    from gesture_teleop.protocol.transports import transport_from_args

    args = build_parser().parse_args(list(argv) if argv is not None else None)
    record_path = args.record_only or args.record
    if not args.record_only and not args.script:
        print("script_sender: a SCRIPT is required unless --record-only", file=sys.stderr)
        return 2
    transport = transport_from_args(args)
    out = open(record_path, "w") if record_path else None  # noqa: SIM115
    sniffer = None
    try:
        # always listen: the nonce to echo comes from the latest RobotState
        recorder = StateRecorder(out or open("/dev/null", "w"))  # noqa: SIM115
        transport.subscribe(recorder, (M.RobotState,))
        if args.sniff_nonce:
            from gesture_teleop.protocol.transports import zenoh_options

            from tests.support.sniffer import NonceSniffer

            sniffer = NonceSniffer(
                args.transport,
                lcm_url=args.lcm_url,
                can_channel=args.can_channel,
                prefix=args.channel_prefix,
                zenoh_options=zenoh_options(args),
            )
        if args.wait_state > 0:
            deadline = time.monotonic() + args.wait_state
            while time.monotonic() < deadline:
                transport.poll(0.05)
                if sniffer is not None:
                    sniffer.poll()
                if (sniffer.heard if sniffer is not None else recorder.count) > 0:
                    break
            else:
                print("script_sender: no RobotState received", file=sys.stderr)
                return 3
        if args.record_only:
            _pump(transport, time.monotonic() + args.duration)
        else:
            sent_log = open(args.sent_log, "w") if args.sent_log else None  # noqa: SIM115

            def log_sent(msg: M.Message) -> None:
                if sent_log is not None:
                    line = {**message_to_dict(msg), "send_wall": time.time()}
                    sent_log.write(json.dumps(line) + "\n")

            def heard_nonce() -> int:
                if sniffer is not None:
                    sniffer.poll()
                    return sniffer.nonce
                return recorder.last.nonce if recorder.last else 0

            try:
                sent = run_script(
                    transport, Script.load(args.script), log=log_sent, nonce=heard_nonce
                )
            finally:
                if sent_log is not None:
                    sent_log.close()
            _pump(transport, time.monotonic() + args.settle)
            print(f"script_sender: sent {sent} messages", file=sys.stderr)
        return 0
    finally:
        if sniffer is not None:
            sniffer.close()
        transport.close()
        if out:
            out.close()


if __name__ == "__main__":
    sys.exit(main())

"""Capture and replay raw Zenoh traffic, as anyone who can join the router can.

    python -m tests.support.zenoh_capture record OUT.jsonl [zenoh flags]
    python -m tests.support.zenoh_capture replay OUT.jsonl [--speed S] [zenoh flags]

`record` subscribes to every message key of one robot (``gt/<robot>/*``) and writes each
sample as one JSON line: arrival time (s since the first), key and payload (hex). It
checks nothing: the bytes are what the router forwarded, MACs and nonces included.
`replay` puts every sample back on its key at its original pace (``--speed`` times
faster). The replay test's capture tool: Zenoh ships no record/replay for Python (its
storages keep the latest value per key, not a timed stream), and this is 60 lines.
Stop `record` with SIGTERM; it flushes each line as it goes. Subscribing to ``*`` also
matches the view key: run the robot with ``--view-rate 0`` or it renders for the recorder.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time

import zenoh
from gesture_teleop.protocol.transports import add_zenoh_arguments, zenoh_options
from gesture_teleop.protocol.transports.zenoh_transport import (
    COMMAND_QOS,
    ZenohOptions,
    robot_key,
)


def _session(args: argparse.Namespace) -> tuple[zenoh.Session, str]:
    options = ZenohOptions(**zenoh_options(args))
    return zenoh.open(options.build()), options.robot_name


def record(args: argparse.Namespace) -> int:
    session, robot = _session(args)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    lock = threading.Lock()
    start = time.monotonic()
    count = 0
    with open(args.file, "w") as out:

        def on_sample(sample: zenoh.Sample) -> None:
            nonlocal count
            line = {
                "t": time.monotonic() - start,
                "key": str(sample.key_expr),
                "hex": sample.payload.to_bytes().hex(),
            }
            with lock:
                out.write(json.dumps(line) + "\n")
                out.flush()
                count += 1

        subscriber = session.declare_subscriber(
            robot_key(robot, "*"), zenoh.handlers.Callback(on_sample, indirect=False)
        )
        print("zenoh_capture: recording", file=sys.stderr, flush=True)
        stop.wait(args.duration)
        subscriber.undeclare()
    session.close()
    print(f"zenoh_capture: {count} samples", file=sys.stderr)
    return 0


def replay(args: argparse.Namespace) -> int:
    session, _ = _session(args)
    with open(args.file) as f:
        samples = [json.loads(line) for line in f if line.strip()]
    publishers: dict[str, zenoh.Publisher] = {}
    for sample in samples:
        if sample["key"] not in publishers:
            publishers[sample["key"]] = session.declare_publisher(
                sample["key"], priority=COMMAND_QOS.priority, express=True
            )
    time.sleep(args.settle)  # declarations reach the router before the first put
    start = time.monotonic()
    first = samples[0]["t"] if samples else 0.0
    for sample in samples:
        delay = (sample["t"] - first) / args.speed - (time.monotonic() - start)
        if delay > 0:
            time.sleep(delay)
        publishers[sample["key"]].put(bytes.fromhex(sample["hex"]))
    time.sleep(args.settle)  # let the last puts leave before the session closes
    session.close()
    print(f"zenoh_capture: replayed {len(samples)} samples", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="zenoh_capture", description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("record", "replay"))
    parser.add_argument("file")
    parser.add_argument("--speed", type=float, default=1.0, help="replay this much faster")
    parser.add_argument("--duration", type=float, default=300.0, help="record at most S s")
    parser.add_argument("--settle", type=float, default=0.5, help="replay: wait S s around it")
    add_zenoh_arguments(parser)
    args = parser.parse_args(argv)
    return record(args) if args.action == "record" else replay(args)


if __name__ == "__main__":
    sys.exit(main())

"""`gesture-daemon replay DATASET`: send a recorded episode's actions to a robot, open loop.

The sender side of a dataset written by `gesture-sim --record-dataset` (docs/RECORDING.md):
each frame's messages (protocol/recorded.py: the targets in force at that frame, after a
lead-in with the base stopped) go out at the dataset's rate through the daemon's own
Publisher (sequence numbers, stamps, and whatever the publishing path adds), and a stop
ends it. Needs the `record` extra (pyarrow).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

HELP = "send a recorded dataset episode's actions to a robot, open loop"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from gesture_teleop.protocol.transports import add_transport_arguments

    parser.add_argument("dataset", type=Path, help="a dataset written by --record-dataset")
    parser.add_argument("--episode", type=int, default=0, help="episode index (0)")
    parser.add_argument("--speed", type=float, default=1.0, help="replay X times faster (1)")
    add_transport_arguments(parser)


def replay_over(publisher, episode, *, speed: float = 1.0) -> int:
    """Publish the frames in real time (x speed); returns the number of frames sent."""
    period = 1.0 / (episode.fps * speed)
    start = time.monotonic()
    sent = 0
    for k, messages in enumerate(episode.command_frames()):
        delay = start + k * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        now_us = time.time_ns() // 1000
        for msg in messages:
            publisher.publish(msg, now_us)
        sent += 1
    return sent


def run(args: argparse.Namespace) -> int:
    import sys

    from gesture_teleop.daemon.publisher import Publisher
    from gesture_teleop.protocol.messages import BaseVelocity
    from gesture_teleop.protocol.recorded import read_episode
    from gesture_teleop.protocol.transports import transport_from_args

    if not args.speed > 0:
        print("gesture-daemon replay: --speed must be > 0", file=sys.stderr)
        return 2
    try:
        episode = read_episode(args.dataset, args.episode)
    except ImportError:
        print("gesture-daemon replay: needs the `record` extra (pyarrow)", file=sys.stderr)
        return 2
    except (OSError, ValueError, KeyError) as exc:
        print(f"gesture-daemon replay: cannot read {args.dataset}: {exc}", file=sys.stderr)
        return 2
    transport = transport_from_args(args)
    publisher = Publisher(transport)
    try:
        sent = replay_over(publisher, episode, speed=args.speed)
    finally:
        publisher.publish(BaseVelocity(v=0.0, omega=0.0), time.time_ns() // 1000)
        transport.close()
    print(f"replayed episode {args.episode} of {args.dataset}: {sent} frames")
    return 0

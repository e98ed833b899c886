"""`gesture-daemon replay DATASET`: send a recorded episode's actions to a robot, open loop.

The sender side of a dataset written by `gesture-sim --record-dataset` (docs/RECORDING.md):
each frame's messages (protocol/recorded.py: the targets in force at that frame, after a
lead-in with the base stopped) go out at the dataset's rate through the daemon's own
Publisher (sequence numbers, stamps, signing) and under the same authority rules as the
live daemon (protocol/authority.py): every message echoes the robot's current nonce (a
`RobotLink` hears its RobotState), the replay first takes the control lease with a
zero/hold and starts only once the robot says it follows this session, and it stops the
moment the robot no longer does (silent, another operator, a watchdog trip, an e-stop).
It always ends with the stop, ``STOP_REPEATS`` times, and a STOPPING heartbeat that
releases the lease. Needs the `record` extra (pyarrow).

Exit statuses (docs/SERVICE.md): 0 the episode was sent; 1 no robot heard, the lease not
had, or the robot stopped following mid-replay (the stop went out); 2 a bad flag or
dataset (nothing sent).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence
from pathlib import Path

HELP = "send a recorded dataset episode's actions to a robot, open loop"
PROG = "gesture-daemon replay"
STOP_REPEATS = 3
WAIT_ROBOT_S = 5.0  # default --wait: for the robot's first RobotState, then for its lease


class ReplayAborted(RuntimeError):
    """The robot does not (or no longer) take this replay's commands; one line says why."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from gesture_teleop.protocol.transports import add_transport_arguments

    parser.add_argument("dataset", type=Path, help="a dataset written by --record-dataset")
    parser.add_argument("--episode", type=int, default=0, help="episode index (0)")
    parser.add_argument("--speed", type=float, default=1.0, help="replay X times faster (1)")
    parser.add_argument(
        "--wait",
        type=float,
        default=WAIT_ROBOT_S,
        metavar="S",
        help="seconds to wait for the robot and for its control lease (%(default)s)",
    )
    add_transport_arguments(parser)


def _now_us() -> int:
    return time.time_ns() // 1000


def _stopped(episode) -> list:
    """The first lead-in frame: a stopped base (nothing for a robot without a base)."""
    return next(iter(episode.command_frames()))


def _hold_frame(episode) -> list:
    """The zero/hold that takes the lease and arms the robot (protocol/authority.is_zero):
    a stopped base, and a ModeState that drives nothing (a fixed arm's zero)."""
    from gesture_teleop.protocol.messages import ModeState, TeleopMode

    return [*_stopped(episode), ModeState(mode=TeleopMode.IDLE, subsystems=0)]


def take_the_lease(
    publisher, link, episode, *, wait_s: float, period: float, clock: Callable[[], float]
) -> None:
    """Hear the robot, then send zeros/holds at the command rate until it says this session
    holds its lease and is armed (no zero awaited). ReplayAborted when it does not."""
    from gesture_teleop.protocol.messages import LinkStatus

    deadline = clock() + wait_s
    while not link.heard():
        if clock() > deadline:
            raise ReplayAborted(f"no robot heard within {wait_s:g} s (nothing sent but a stop)")
        link.poll(0.02)
    deadline = clock() + wait_s
    next_hold = 0.0
    while (status := link.status()) is not LinkStatus.HOLDER:
        if clock() > deadline:
            raise ReplayAborted(f"the robot's lease was not had within {wait_s:g} s: {status.name}")
        if clock() >= next_hold and status is not LinkStatus.OTHER_OPERATOR:
            publish_frame(publisher, _hold_frame(episode))
            next_hold = clock() + period
        link.poll(0.01)


def publish_frame(publisher, messages: Sequence) -> None:
    now_us = _now_us()
    for msg in messages:
        publisher.publish(msg, now_us)


def replay_over(
    publisher,
    episode,
    *,
    speed: float = 1.0,
    link=None,
    wait_s: float = WAIT_ROBOT_S,
    clock: Callable[[], float] = time.monotonic,
) -> int:
    """Publish the frames in real time (x speed); returns the number of frames sent. With
    a `link` (the robot's RobotState), first take the lease with zeros and stop (raising
    ReplayAborted) as soon as the robot no longer follows this session."""
    from gesture_teleop.protocol.messages import LinkStatus

    period = 1.0 / (episode.fps * speed)
    if link is not None:
        take_the_lease(publisher, link, episode, wait_s=wait_s, period=period, clock=clock)
    start = clock()
    sent = 0
    for k, messages in enumerate(episode.command_frames()):
        due = start + k * period
        if link is not None:
            link.poll(0.0)
            while (left := due - clock()) > 0:  # poll returns on any message: wait it out
                link.poll(left)
            status = link.status()
            if status is not LinkStatus.HOLDER:
                raise ReplayAborted(
                    f"the robot stopped following the replay at frame {k}: {status.name}"
                )
        elif (left := due - clock()) > 0:
            time.sleep(left)
        publish_frame(publisher, messages)
        sent += 1
    return sent


def stop(publisher, episode) -> None:
    """The stop, STOP_REPEATS times, then a STOPPING heartbeat (the robot frees the lease)."""
    from gesture_teleop.protocol.messages import BaseVelocity, DaemonState, Heartbeat

    frame = [m for m in _stopped(episode) if isinstance(m, BaseVelocity)] or [
        BaseVelocity(v=0.0, omega=0.0)
    ]
    for _ in range(STOP_REPEATS):
        publish_frame(publisher, frame)
    publisher.publish(Heartbeat(state=DaemonState.STOPPING), _now_us())


def run(args: argparse.Namespace) -> int:
    from gesture_teleop.common.errors import EXIT_FAILURE, EXIT_USAGE, report
    from gesture_teleop.daemon.publisher import Publisher
    from gesture_teleop.daemon.robotlink import RobotLink
    from gesture_teleop.protocol.authority import KeyFileError
    from gesture_teleop.protocol.recorded import read_episode
    from gesture_teleop.protocol.transports import transport_from_args

    if not args.speed > 0:
        return report("--speed: must be > 0", PROG)
    if not args.wait > 0:
        return report("--wait: must be > 0", PROG)
    try:
        episode = read_episode(args.dataset, args.episode)
    except ImportError:
        return report("needs the `record` extra (pyarrow)", PROG)
    except (OSError, ValueError, KeyError) as exc:
        return report(f"{args.dataset}: cannot read: {exc}", PROG)
    try:
        transport = transport_from_args(args)
    except KeyFileError as exc:
        return report(f"--key-file: {exc}", PROG, EXIT_USAGE)
    except Exception as exc:  # the wire cannot open (no multicast route, no CAN link)
        return report(f"--transport {args.transport}: {exc}", PROG, EXIT_FAILURE)
    link = RobotLink(transport)
    publisher = Publisher(transport, link)
    try:
        try:
            sent = replay_over(publisher, episode, speed=args.speed, link=link, wait_s=args.wait)
        finally:
            stop(publisher, episode)
    except ReplayAborted as exc:
        return report(exc, PROG, EXIT_FAILURE)
    finally:
        transport.close()
    print(f"replayed episode {args.episode} of {args.dataset}: {sent} frames")
    return 0

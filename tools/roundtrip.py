"""Protocol smoke tool: real processes exchanging every message type over a transport.

    python -m gesture_teleop.tools.roundtrip receive --count N [transport flags]
    python -m gesture_teleop.tools.roundtrip publish --rounds R [transport flags]
    python -m gesture_teleop.tools.roundtrip echo    [transport flags]   (latency peer)
    python -m gesture_teleop.tools.roundtrip ping    --rounds R [transport flags]

`receive` prints READY once subscribed, then one JSON line: what arrived (type,
seq, in order), the reject counters and whether every payload matched what
`sample_messages` defines. `publish` sends `sample_messages(R)`. `ping` sends
BaseVelocity and times the Gripper that `echo` answers with (round trip); with
`--cycle` the BaseVelocity goes out first in a daemon-like command cycle (base, arm,
hand, mode: on CAN one authenticator covers all of it, so the echo sees the base only
once the cycle is complete).
Used by `make demo`, the two-process tests and bench/protocol_latency.py.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import sys
import threading
import time

from gesture_teleop.protocol.messages import (
    ALL_MESSAGE_TYPES,
    ArmMode,
    ArmTarget,
    BaseVelocity,
    DaemonState,
    EStop,
    EStopReason,
    Gripper,
    GripperAction,
    HandJoints,
    Heartbeat,
    Message,
    ModeState,
    ProfileId,
    RejectCounters,
    RobotState,
    TeleopMode,
    WatchdogState,
)
from gesture_teleop.protocol.transports import add_transport_arguments, transport_from_args

# What survives the coarsest wire (CAN) unchanged: values on the CAN grid.
CAN_GRID = 0.001


def _grid(x: float) -> float:
    return round(x / CAN_GRID) * CAN_GRID


def sample_round(i: int) -> list[Message]:
    """One message of every type; payloads depend on i (headers are filled by the caller)."""
    s = math.sin(i / 5.0)
    c = math.cos(i / 7.0)
    return [
        BaseVelocity(v=_grid(0.8 * s), omega=_grid(-1.2 * c)),
        ArmTarget(
            mode=ArmMode.JOINT if i % 2 else ArmMode.CARTESIAN,
            joint_mask=(i * 13) % 128,
            joint_positions=tuple(_grid(0.3 * (k + 1) * s) for k in range(7)),
            ee_position=(_grid(0.4 + 0.1 * s), _grid(-0.2 * c), _grid(0.3)),
        ),
        Gripper(action=GripperAction(i % 3), opening=_grid(0.5 + 0.5 * s)),
        HandJoints(
            n_channels=1 + i % 7,
            positions=(*(_grid(0.5 + 0.4 * s) for _ in range(5)), _grid(0.2 * c), 0.0),
        ),
        ModeState(
            profile=ProfileId(i % 5),
            mode=TeleopMode(i % 4),
            subsystems=i % 64,
            selected=(i * 3) % 64,
            hover_button=(i % 17) - 1,
            dwell_progress=round((i % 11) / 10, 2),
        ),
        EStop(engaged=bool(i % 2), reason=EStopReason(i % 5)),
        Heartbeat(
            state=DaemonState.RUNNING,
            profile=ProfileId.HUSKY_VX300,
            mode=TeleopMode.ACTIVE,
            fps=30.0 + i % 10,
            latency_ms=round(20 + (i % 50) / 10, 1),
            track_ms=25.0,
            classify_ms=0.5,
            policy_ms=0.2,
            hands_tracked=i % 3,
            camera_ok=True,
            dropped_frames=i,
            errors=0,
            robot_heard=i > 0,
            robot_age_s=round((i % 40) * 0.05, 2),
            robot_watchdog=WatchdogState(i % 3),
            robot_estop=bool(i % 5 == 0),
            lease_holder=(i * 977) % 65536,
            holds_lease=bool(i % 2),
            task_success=bool(i % 7 == 0),
            robot_rejected=RejectCounters(bad_mac=i, not_holder=i % 4, awaiting_zero=3 * i),
        ),
        RobotState(
            base_x=_grid(i * 0.01),
            base_y=_grid(-0.5 * s),
            base_yaw=_grid(0.3 * c),
            base_v=_grid(0.5 * s),
            base_omega=_grid(0.1 * c),
            n_joints=5,
            joint_positions=tuple(_grid(0.1 * k * c) for k in range(8)),
            gripper_opening=_grid(0.5),
            hand_positions=(0.0,) * 7,
            watchdog=WatchdogState.OK,
            estop_engaged=False,
            ik_clamped=bool(i % 2),
            task_success=False,
            rejected=RejectCounters(bad_crc=i, stale_counter=2 * i),
        ),
    ]


def sample_messages(rounds: int, stamp_us: int | None = None) -> list[Message]:
    """`rounds` rounds of every type, seq 1..rounds per type, stamps 1 ms apart."""
    base = time.time_ns() // 1000 if stamp_us is None else stamp_us
    out: list[Message] = []
    for i in range(rounds):
        for msg in sample_round(i):
            out.append(dataclasses.replace(msg, seq=i + 1, stamp_us=base + i * 1000))
    return out


def payload_key(msg: Message) -> tuple:
    """The payload without the header, rounded to the CAN grid (for comparisons)."""
    fields = dataclasses.asdict(msg)
    for name in ("seq", "stamp_us", "valid"):
        fields.pop(name)

    def norm(value):
        if isinstance(value, float):
            return round(value, 3)
        if isinstance(value, (tuple, list)):
            return tuple(norm(v) for v in value)
        if isinstance(value, dict):
            return tuple(sorted((k, norm(v)) for k, v in value.items()))
        return value

    return (type(msg).__name__, norm(fields))


def _receive(args: argparse.Namespace) -> int:
    transport = transport_from_args(args)
    got: list[Message] = []
    transport.subscribe(got.append)
    print("READY", flush=True)
    deadline = time.monotonic() + args.timeout
    while len(got) < args.count and time.monotonic() < deadline:
        transport.poll(0.05)
    expected = {payload_key(m) for m in sample_messages(args.rounds, 0)} if args.rounds else set()
    mismatched = [payload_key(m) for m in got if expected and payload_key(m) not in expected]
    result = {
        "received": [[type(m).__name__, m.seq] for m in got],
        "rejects": dataclasses.asdict(transport.rejects),
        "payload_mismatches": len(mismatched),
        "first_mismatch": str(mismatched[0]) if mismatched else None,
    }
    transport.close()
    print(json.dumps(result), flush=True)
    return 0


def _publish(args: argparse.Namespace) -> int:
    transport = transport_from_args(args)
    for msg in sample_messages(args.rounds):
        transport.publish(msg)
        time.sleep(args.interval)
    transport.close()
    return 0


def _echo(args: argparse.Namespace) -> int:
    """Answer each BaseVelocity with a Gripper; stop after --count answers (0: never) or
    --timeout, then print {"answered", "cpu_s"} (this process' CPU while answering)."""
    transport = transport_from_args(args)
    answered = 0

    def answer(msg: Message) -> None:
        nonlocal answered
        transport.publish(Gripper(opening=0.5, seq=msg.seq, stamp_us=msg.stamp_us))
        answered += 1

    transport.subscribe(answer, (BaseVelocity,))
    print("READY", flush=True)
    cpu0 = time.process_time()
    deadline = time.monotonic() + args.timeout
    while time.monotonic() < deadline and not (args.count and answered >= args.count):
        transport.poll(0.05)
    cpu_s = time.process_time() - cpu0
    transport.close()
    print(json.dumps({"answered": answered, "cpu_s": cpu_s}), flush=True)
    return 0


def _ping(args: argparse.Namespace) -> int:
    """Time BaseVelocity -> the echo's Gripper. The answers are taken by a second transport
    on its own thread (a short GIL switch interval), so an answer that arrives while this
    thread still sends the rest of a cycle is timed when it arrives."""
    transport = transport_from_args(args)
    receiver = transport_from_args(args)
    answers: dict[int, int] = {}
    receiver.subscribe(lambda m: answers.__setitem__(m.seq, time.perf_counter_ns()), (Gripper,))
    stop = threading.Event()

    def receive() -> None:
        while not stop.is_set():
            receiver.poll(0.01)

    sys.setswitchinterval(1e-4)
    thread = threading.Thread(target=receive, daemon=True)
    thread.start()
    rtts_us: list[float] = []
    lost = 0
    warmup_deadline = time.monotonic() + 10.0  # routes (Zenoh) settle before timing starts
    seq = 0
    while args.warmup and time.monotonic() < warmup_deadline:
        seq += 1
        transport.publish_cycle([BaseVelocity(v=0.1, seq=seq, stamp_us=time.time_ns() // 1000)])
        time.sleep(0.1)
        if len(answers) >= args.warmup:
            break
    first = seq + 1
    cpu0 = time.process_time()
    for seq in range(first, first + args.rounds):
        stamp = time.time_ns() // 1000
        cycle: list[Message] = [BaseVelocity(v=0.1, seq=seq, stamp_us=stamp)]
        if args.cycle:
            cycle += [
                ArmTarget(mode=ArmMode.CARTESIAN, ee_position=(0.4, 0.0, 0.3), seq=seq),
                HandJoints(seq=seq),
                ModeState(mode=TeleopMode.ACTIVE, subsystems=1, seq=seq),
            ]
        sent = time.perf_counter_ns()
        transport.publish_cycle(cycle)
        deadline = time.monotonic() + 0.5
        while seq not in answers and time.monotonic() < deadline:
            time.sleep(0.0002)
        if seq in answers:
            rtts_us.append((answers[seq] - sent) / 1000)
        else:
            lost += 1
        time.sleep(args.interval)
    cpu_s = time.process_time() - cpu0  # this process: sender and receiver thread
    stop.set()
    thread.join(timeout=1.0)
    rtts_us.sort()
    p99 = rtts_us[int(0.99 * (len(rtts_us) - 1))] if rtts_us else None
    summary = {
        "transport": transport.name,
        "cycle": args.cycle,
        "rounds": args.rounds,
        "lost": lost,
        "rtt_median_us": statistics.median(rtts_us) if rtts_us else None,
        "rtt_p99_us": p99,
        "one_way_median_us": statistics.median(rtts_us) / 2 if rtts_us else None,
        "one_way_p99_us": p99 / 2 if p99 is not None else None,
        "cpu_s": cpu_s,
        "rejects": dataclasses.asdict(receiver.rejects),
    }
    receiver.close()
    transport.close()
    print(json.dumps(summary), flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gesture_teleop.tools.roundtrip")
    sub = parser.add_subparsers(dest="role", required=True)
    for role in ("receive", "publish", "echo", "ping"):
        p = sub.add_parser(role)
        add_transport_arguments(p)
        p.add_argument("--rounds", type=int, default=10, help="rounds of every message type")
        p.add_argument("--count", type=int, default=0, help="receive: stop after N messages")
        p.add_argument("--timeout", type=float, default=10.0, help="receive/echo: give up after")
        p.add_argument("--interval", type=float, default=0.001, help="publish: s between sends")
        p.add_argument("--warmup", type=int, default=0, help="ping: untimed answered rounds first")
        p.add_argument(
            "--cycle", action="store_true", help="ping: the base in a full command cycle"
        )
    args = parser.parse_args(argv)
    return {"receive": _receive, "publish": _publish, "echo": _echo, "ping": _ping}[args.role](args)


assert len(sample_round(0)) == len(ALL_MESSAGE_TYPES)

if __name__ == "__main__":
    sys.exit(main())

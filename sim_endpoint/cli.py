"""`gesture-sim`: the PyBullet endpoint process.

It consumes teleop commands over LCM or CAN, emulates the robot (limits,
watchdog, e-stop) and publishes RobotState back at a fixed rate.

Snapshots: besides --snapshot-every, send the process SIGUSR1 (`kill -USR1 PID`)
to write one PNG of the scene's fixed camera into --snapshot-dir at the next
tick. SIGUSR2 releases a latched e-stop locally (an operator at the robot; the lease
holder must still send a zero/hold before anything moves). SIGTERM / SIGINT stop it
cleanly (exit status 0). `--key-file` (or the systemd credential gesture-teleop.key)
makes it verify every command's MAC; without one it warns that commands are not
authenticated.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
from pathlib import Path

from gesture_teleop.sim_endpoint.robots import ROBOTS
from gesture_teleop.sim_endpoint.scenes import DEFAULT_SCENE, SCENES

log = logging.getLogger("gesture-sim")


def build_parser() -> argparse.ArgumentParser:
    from gesture_teleop.protocol.transports import add_transport_arguments

    parser = argparse.ArgumentParser(
        prog="gesture-sim",
        description="PyBullet endpoint: consumes teleop commands over LCM or CAN and emulates "
        "the robot (speed/acceleration limits, watchdog, e-stop, command authority), "
        "publishing RobotState back. SIGUSR1 writes a snapshot PNG; SIGUSR2 releases a "
        "latched e-stop locally; SIGTERM/SIGINT exit cleanly.",
        epilog="Default scenes: "
        + ", ".join(f"{robot} -> {scene}" for robot, scene in DEFAULT_SCENE.items())
        + ". See docs/SIM.md.",
    )
    add_transport_arguments(parser)
    sim = parser.add_argument_group("simulation")
    sim.add_argument("--robot", required=True, choices=sorted(ROBOTS), help="robot to emulate")
    sim.add_argument(
        "--scene", choices=sorted(SCENES), default=None, help="scene (default: the robot's own)"
    )
    sim.add_argument("--gui", action="store_true", help="open the PyBullet GUI (needs a display)")
    pace = sim.add_mutually_exclusive_group()
    pace.add_argument(
        "--realtime",
        dest="realtime",
        action="store_true",
        default=True,
        help="pace physics to the wall clock (default; what hardware-in-the-loop needs)",
    )
    pace.add_argument(
        "--as-fast-as-possible",
        dest="realtime",
        action="store_false",
        help="step as fast as the CPU allows (sim time runs ahead of wall time)",
    )
    sim.add_argument(
        "--state-rate", type=float, default=50.0, metavar="HZ", help="RobotState rate (50)"
    )
    sim.add_argument(
        "--watchdog-ms",
        type=float,
        default=250.0,
        metavar="MS",
        help="no valid base command for this long: base ramps to zero, arms hold (250)",
    )
    sim.add_argument(
        "--watchdog-feed",
        choices=("auto", "base", "any"),
        default="auto",
        help="commands that refresh the watchdog: BaseVelocity only, any command, or auto "
        "(base for mobile robots, any for fixed arms; default)",
    )
    sim.add_argument(
        "--watchdog-stop",
        choices=("brake", "ramp"),
        default="brake",
        help="on a watchdog trip: brake the base at once (deadman, default) or ramp it down "
        "at the acceleration limit",
    )
    sim.add_argument(
        "--snapshot-every",
        type=float,
        default=None,
        metavar="S",
        help="write a snapshot PNG every S seconds of sim time",
    )
    sim.add_argument(
        "--snapshot-dir", type=Path, default=Path("snapshots"), metavar="DIR", help="(snapshots)"
    )
    sim.add_argument(
        "--duration", type=float, default=None, metavar="S", help="stop after S sim seconds"
    )
    parser.add_argument("--pidfile", type=Path, default=None, help="write the process id here")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s gesture-sim %(levelname)s %(message)s",
    )
    from gesture_teleop.protocol.authority import NO_KEY_WARNING, KeyFileError
    from gesture_teleop.protocol.transports import key_from_args, transport_from_args

    try:  # before anything loads PyBullet (it prints its banner): a bad key is one line
        key_from_args(args)
    except KeyFileError as exc:
        print(f"gesture-sim: {exc}", file=sys.stderr)
        return 2
    from gesture_teleop.daemon.systemd import Notifier
    from gesture_teleop.sim_endpoint.config import EndpointConfig
    from gesture_teleop.sim_endpoint.endpoint import Endpoint

    if args.gui and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        parser.error("--gui needs a display (DISPLAY is not set)")
    try:
        config = EndpointConfig(
            robot=args.robot,
            scene=args.scene,
            realtime=args.realtime,
            gui=args.gui,
            state_rate_hz=args.state_rate,
            watchdog_ms=args.watchdog_ms,
            watchdog_feed=args.watchdog_feed,
            watchdog_stop=args.watchdog_stop,
            snapshot_every_s=args.snapshot_every,
            snapshot_dir=args.snapshot_dir,
            duration_s=args.duration,
        )
    except ValueError as exc:
        parser.error(str(exc))
    try:
        transport = transport_from_args(args)
    except KeyFileError as exc:
        print(f"gesture-sim: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        log.error("cannot open the %s transport: %s", args.transport, exc)
        return 2
    endpoint = None
    notifier = Notifier()
    try:
        endpoint = Endpoint(config, transport)
        signal.signal(signal.SIGTERM, lambda *_: endpoint.request_stop())
        signal.signal(signal.SIGINT, lambda *_: endpoint.request_stop())
        signal.signal(signal.SIGUSR1, lambda *_: endpoint.request_snapshot())
        signal.signal(signal.SIGUSR2, lambda *_: endpoint.request_local_release())
        if args.pidfile:
            args.pidfile.write_text(f"{os.getpid()}\n")
        log.info(
            "%s in scene %s, %s, %d Hz physics, state at %g Hz, watchdog %g ms",
            config.robot,
            config.scene_name,
            "realtime" if config.realtime else "as fast as possible",
            config.physics_hz,
            config.state_rate_hz,
            config.watchdog_ms,
        )
        status = f"{config.robot} in {config.scene_name}"
        if not transport.keyed:
            log.warning("%s", NO_KEY_WARNING)
            status += f"; {NO_KEY_WARNING}"
        notifier.notify_ready(status)
        stats = endpoint.run(on_tick=notifier.tick)
        notifier.stopping()
        log.info(
            "stopped after %.2f s sim time: %d commands applied, %d invalid ignored, "
            "%d held back by watchdog/e-stop, rejected %s, %d overruns, %d snapshots",
            endpoint.sim_time,
            stats.applied,
            stats.ignored_invalid,
            stats.ignored_safety,
            transport.rejects,
            stats.overruns,
            len(stats.snapshots),
        )
        return 0
    finally:
        if endpoint is not None:
            endpoint.close()
        transport.close()
        if args.pidfile:
            with contextlib.suppress(OSError):
                args.pidfile.unlink()


if __name__ == "__main__":
    sys.exit(main())

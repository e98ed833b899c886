"""`gesture-sim`: the PyBullet endpoint process.

It consumes teleop commands over LCM or CAN, emulates the robot (limits,
watchdog, e-stop) and publishes RobotState back at a fixed rate.

Snapshots: besides --snapshot-every, send the process SIGUSR1 (`kill -USR1 PID`)
to write one PNG of the scene's fixed camera into --snapshot-dir at the next
tick. SIGUSR2 releases a latched e-stop locally (an operator at the robot; the lease
holder must still send a zero/hold before anything moves). SIGTERM / SIGINT stop it
cleanly (exit status 0). `--key-file` (or the systemd credential gesture-teleop.key)
makes it verify every command's MAC; without one it warns that commands are not
authenticated. A bad flag is one line naming it and exit status 2; a transport that
cannot open is one line and exit status 1.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import logging
import os
import signal
import sys
import time
from pathlib import Path

from gesture_teleop.common.errors import EXIT_FAILURE, EXIT_USAGE, OneLineParser, report
from gesture_teleop.sim_endpoint.config import WATCHDOG_FEEDS, WATCHDOG_STOPS, EndpointConfig
from gesture_teleop.sim_endpoint.robots import ROBOTS
from gesture_teleop.sim_endpoint.scenes import DEFAULT_SCENE, SCENES

log = logging.getLogger("gesture-sim")
PROG = "gesture-sim"
# EndpointConfig key -> the flag that sets it (the source a ConfigError names)
CONFIG_FLAGS = {
    "robot": "--robot",
    "scene": "--scene",
    "realtime": "--realtime",
    "gui": "--gui",
    "state_rate_hz": "--state-rate",
    "watchdog_ms": "--watchdog-ms",
    "watchdog_feed": "--watchdog-feed",
    "watchdog_stop": "--watchdog-stop",
    "snapshot_every_s": "--snapshot-every",
    "snapshot_dir": "--snapshot-dir",
    "duration_s": "--duration",
    "view.rate_hz": "--view-rate",
    "view.size": "--view-size",
    "view.width": "--view-size",
    "view.height": "--view-size",
    "view.jpeg_quality": "--view-quality",
    "view.cpu_budget": "--view-cpu",
}


def build_parser() -> argparse.ArgumentParser:
    from gesture_teleop.common.version import version_line
    from gesture_teleop.protocol.transports import add_transport_arguments

    parser = OneLineParser(
        prog=PROG,
        description="PyBullet endpoint: consumes teleop commands over LCM, CAN or Zenoh and "
        "emulates the robot (speed/acceleration limits, watchdog, e-stop, command authority), "
        "publishing RobotState and its camera view back. SIGUSR1 writes a snapshot PNG; "
        "SIGUSR2 releases a latched e-stop locally; SIGTERM/SIGINT exit cleanly.",
        epilog="Default scenes: "
        + ", ".join(f"{robot} -> {scene}" for robot, scene in DEFAULT_SCENE.items())
        + ". See docs/SIM.md.",
    )
    parser.add_argument("--version", action="version", version=version_line("gesture-sim"))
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
        choices=WATCHDOG_FEEDS,
        default="auto",
        help="commands that refresh the watchdog: BaseVelocity only, any command, or auto "
        "(base for mobile robots, any for fixed arms; default)",
    )
    sim.add_argument(
        "--watchdog-stop",
        choices=WATCHDOG_STOPS,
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
    view = parser.add_argument_group("robot view (sent back to the operator over LCM/Zenoh)")
    view.add_argument(
        "--view-rate",
        type=float,
        default=10.0,
        metavar="HZ",
        help="camera frames per second, 0 = off (10; lower when rendering exceeds --view-cpu)",
    )
    view.add_argument(
        "--view-size", default="320x240", metavar="WxH", help="frame size in px (320x240)"
    )
    view.add_argument("--view-quality", type=int, default=70, metavar="Q", help="JPEG quality (70)")
    view.add_argument(
        "--view-cpu",
        type=float,
        default=0.1,
        metavar="FRACTION",
        help="share of one core the renderer may use (0.1)",
    )
    add_record_arguments(parser)
    parser.add_argument("--pidfile", type=Path, default=None, help="write the process id here")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    return parser


def add_record_arguments(parser: argparse.ArgumentParser) -> None:
    rec = parser.add_argument_group("recording (docs/RECORDING.md; needs the `record` extra)")
    rec.add_argument(
        "--record-dataset",
        type=Path,
        metavar="DIR",
        help="write a LeRobot v3 dataset of the operator's episodes into DIR (new or empty)",
    )
    rec.add_argument("--task", metavar="TEXT", default="", help="the dataset's task text")
    rec.add_argument(
        "--record-mcap", type=Path, metavar="FILE", help="write an MCAP session log (Foxglove)"
    )
    rec.add_argument("--record-fps", type=int, default=30, metavar="N", help="frame rate (30)")
    rec.add_argument(
        "--record-image-size", default="160x120", metavar="WxH", help="camera images (160x120)"
    )
    rec.add_argument(
        "--keep-failed",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="keep episodes that end without the scene's success (default: keep)",
    )
    rec.add_argument(
        "--drop-failed", dest="keep_failed", action="store_false", help="= --no-keep-failed"
    )
    rec.add_argument(
        "--episode-timeout", type=float, default=120.0, metavar="S", help="end an episode after S"
    )
    rec.add_argument(
        "--episode-end-idle",
        type=float,
        default=3.0,
        metavar="S",
        help="end an episode when the operator has not been engaged for S (3)",
    )
    rec.add_argument(
        "--video-codec", choices=("h264", "libsvtav1", "hevc"), default="h264", help="(h264)"
    )


def endpoint_config(args: argparse.Namespace) -> EndpointConfig:
    """The run configuration from the flags; a ConfigError names the key and the flag."""
    from gesture_teleop.common.config import ConfigError, from_dict

    width, _, height = args.view_size.partition("x")
    if not (width.isdigit() and height.isdigit()):
        message = f"{args.view_size!r}: expected WIDTHxHEIGHT, e.g. 320x240"
        raise ConfigError("view.size", message, "flag --view-size")
    values = {
        "robot": args.robot,
        "scene": args.scene,
        "realtime": args.realtime,
        "gui": args.gui,
        "state_rate_hz": args.state_rate,
        "watchdog_ms": args.watchdog_ms,
        "watchdog_feed": args.watchdog_feed,
        "watchdog_stop": args.watchdog_stop,
        "snapshot_every_s": args.snapshot_every,
        "snapshot_dir": args.snapshot_dir,
        "duration_s": args.duration,
        "view": {
            "rate_hz": args.view_rate,
            "width": int(width),
            "height": int(height),
            "jpeg_quality": args.view_quality,
            "cpu_budget": args.view_cpu,
        },
    }
    sources = {key: f"flag {flag}" for key, flag in CONFIG_FLAGS.items()}
    return from_dict(EndpointConfig, values, sources=sources)


def record_config(args: argparse.Namespace):
    """The recorder settings from the flags, or None; ValueError names what is wrong."""
    if args.record_dataset is None and args.record_mcap is None:
        if args.task:
            raise ValueError("--task needs --record-dataset")
        return None
    missing = [m for m in ("pyarrow", "av", "mcap") if importlib.util.find_spec(m) is None]
    if missing:
        raise ValueError(
            f"recording needs the `record` extra (missing: {', '.join(missing)}): "
            "pip install 'gesture-teleop[record]'"
        )
    from gesture_teleop.sim_endpoint.recorder import RecordConfig
    from gesture_teleop.sim_endpoint.recorder.config import parse_size
    from gesture_teleop.sim_endpoint.recorder.episodes import EpisodeRules
    from gesture_teleop.sim_endpoint.recorder.video import VideoSettings

    config = RecordConfig(
        dataset_dir=args.record_dataset,
        task=args.task,
        mcap_path=args.record_mcap,
        fps=args.record_fps,
        image_size=parse_size(args.record_image_size),
        keep_failed=args.keep_failed,
        episodes=EpisodeRules(timeout_s=args.episode_timeout, idle_end_s=args.episode_end_idle),
        video=VideoSettings(codec=args.video_codec),
    )
    config.check_paths()
    return config


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s gesture-sim %(levelname)s %(message)s",
    )
    from gesture_teleop.common.config import ConfigError
    from gesture_teleop.common.notify import Notifier
    from gesture_teleop.protocol.authority import NO_KEY_WARNING, KeyFileError
    from gesture_teleop.protocol.transports import key_from_args, transport_from_args

    try:  # before anything loads PyBullet (it prints its banner): a bad key is one line
        key_from_args(args)
    except KeyFileError as exc:
        return report(exc, PROG, EXIT_USAGE)

    if args.gui and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        parser.error("--gui needs a display (DISPLAY is not set)")
    try:
        config = endpoint_config(args)
        recording = record_config(args)
        if recording is not None:
            recording.check_against(config.physics_hz)
    except ConfigError as exc:
        return report(exc, PROG, EXIT_USAGE)
    except ValueError as exc:
        parser.error(str(exc))
    check_transport_flags(parser, args)
    try:
        transport = transport_from_args(args)
    except KeyFileError as exc:
        return report(exc, PROG, EXIT_USAGE)
    except Exception as exc:  # the network or bus is not there (yet): worth a restart
        return report(f"--transport {args.transport}: {exc}", PROG, EXIT_FAILURE)
    announce = getattr(transport, "announce", None)
    if announce is not None:  # Zenoh: a liveliness token gt/<name>/alive/<profile>/<holder>
        announce(profile=config.robot)
    endpoint = None
    recorder = None
    notifier = Notifier()
    try:
        from gesture_teleop.sim_endpoint.endpoint import Endpoint  # PyBullet: after the checks
        from gesture_teleop.sim_endpoint.recorder.sampler import Recorder, RecorderError

        if recording is not None:
            recorder = Recorder(recording)
        try:
            endpoint = Endpoint(config, transport, recorder=recorder)
        except RecorderError as exc:
            recorder = None
            return report(exc, PROG, EXIT_FAILURE)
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
        started = time.monotonic()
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
        age = stats.latency_summary_ms("wire")
        if age:
            log.info(
                "command age (sender stamp -> received): median %.1f ms, p99 %.1f ms, "
                "max %.1f ms over %d",
                age["median"],
                age["p99"],
                age["max"],
                age["n"],
            )
        if endpoint.view is not None:
            view = endpoint.view
            log.info(
                "view: %d frames, renderer CPU %.2f s (%.1f %% of one core)",
                view.frames,
                view.render_cpu_s,
                100 * view.render_cpu_s / max(time.monotonic() - started, 1e-9),
            )
        return 0
    finally:
        if recorder is not None:
            log_recording(recorder.close())
        if endpoint is not None:
            endpoint.close()
        transport.close()
        if args.pidfile:
            with contextlib.suppress(OSError):
                args.pidfile.unlink()


def check_transport_flags(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """A bad --lcm-url or an unknown --can-interface is a usage error (exit 2)."""
    from gesture_teleop.protocol.transports.checks import check_can_interface, check_lcm_url

    checks = []
    if args.transport == "lcm" and args.lcm_url:
        checks.append(("--lcm-url", check_lcm_url, args.lcm_url))
    if args.transport == "can":
        checks.append(("--can-interface", check_can_interface, args.can_interface))
    for flag, check, value in checks:
        try:
            check(value)
        except ValueError as exc:
            parser.error(f"argument {flag}: {exc}")


def log_recording(summary: dict) -> None:
    if "episodes" in summary:
        log.info(
            "dataset %s: %d episodes (%d succeeded, %d discarded), %d frames at %d fps, "
            "%d frames dropped",
            summary["root"],
            summary["episodes"],
            summary["successes"],
            summary["discarded"],
            summary["frames"],
            summary["fps"],
            summary.get("frames_dropped", 0) + summary.get("dropped_frames", 0),
        )
    if "mcap" in summary:
        log.info("session log %s: %d messages", summary["mcap"], summary["mcap_messages"])
    if "error" in summary:
        log.error("recording failed: %s", summary["error"])


if __name__ == "__main__":
    sys.exit(main())

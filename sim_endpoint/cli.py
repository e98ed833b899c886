"""`gesture-sim`: the PyBullet endpoint process.

It consumes teleop commands over LCM or CAN, emulates the robot (limits,
watchdog, e-stop) and publishes RobotState back at a fixed rate.

Snapshots: besides --snapshot-every, send the process SIGUSR1 (`kill -USR1 PID`)
to write one PNG of the scene's fixed camera into --snapshot-dir at the next
tick. SIGTERM / SIGINT stop it cleanly (exit status 0).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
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
        "the robot (speed/acceleration limits, watchdog, e-stop), publishing RobotState back. "
        "SIGUSR1 writes a snapshot PNG; SIGTERM/SIGINT exit cleanly.",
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
    from gesture_teleop.daemon.systemd import Notifier
    from gesture_teleop.protocol.transports import transport_from_args
    from gesture_teleop.sim_endpoint.config import EndpointConfig
    from gesture_teleop.sim_endpoint.endpoint import Endpoint
    from gesture_teleop.sim_endpoint.recorder.sampler import Recorder, RecorderError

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
        recording = record_config(args)
        if recording is not None:
            recording.check_against(config.physics_hz)
    except ValueError as exc:
        parser.error(str(exc))
    try:
        transport = transport_from_args(args)
    except Exception as exc:
        log.error("cannot open the %s transport: %s", args.transport, exc)
        return 2
    endpoint = None
    recorder = None
    notifier = Notifier()
    try:
        if recording is not None:
            recorder = Recorder(recording)
        try:
            endpoint = Endpoint(config, transport, recorder=recorder)
        except RecorderError as exc:
            log.error("%s", exc)
            recorder = None
            return 1
        signal.signal(signal.SIGTERM, lambda *_: endpoint.request_stop())
        signal.signal(signal.SIGINT, lambda *_: endpoint.request_stop())
        signal.signal(signal.SIGUSR1, lambda *_: endpoint.request_snapshot())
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
        notifier.notify_ready(f"{config.robot} in {config.scene_name}")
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
        if recorder is not None:
            log_recording(recorder.close())
        if endpoint is not None:
            endpoint.close()
        transport.close()
        if args.pidfile:
            with contextlib.suppress(OSError):
                args.pidfile.unlink()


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

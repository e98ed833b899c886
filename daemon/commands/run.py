"""`gesture-daemon run` (the default subcommand): the edge service.

Settings come from the config file, then ``GESTURE_TELEOP_<SECTION>_<KEY>`` environment
variables, then these flags (see daemon/config.py and docs/SERVICE.md). Every flag
defaults to "not given", so it only overrides what it names.
"""

from __future__ import annotations

import argparse

from gesture_teleop.common.config import merge
from gesture_teleop.daemon.config import Layer, parse_override

HELP = "run the teleop service: camera -> gestures -> policy -> LCM/CAN (the default)"

# flag dest -> (section, key); values of None mean "flag not given".
FLAG_KEYS: dict[str, tuple[str, str]] = {
    "transport": ("transport", "name"),
    "lcm_url": ("transport", "lcm_url"),
    "can_interface": ("transport", "can_interface"),
    "can_channel": ("transport", "can_channel"),
    "channel_prefix": ("transport", "channel_prefix"),
    "robot_name": ("transport", "robot_name"),
    "zenoh_mode": ("transport", "zenoh_mode"),
    "zenoh_connect": ("transport", "zenoh_connect"),
    "zenoh_listen": ("transport", "zenoh_listen"),
    "zenoh_config": ("transport", "zenoh_config"),
    "key_file": ("transport", "key_file"),
    "source": ("source", "spec"),
    "width": ("source", "width"),
    "height": ("source", "height"),
    "fps": ("source", "fps"),
    "loop_source": ("source", "loop"),
    "replay_speed": ("source", "replay_speed"),
    "models_dir": ("perception", "models_dir"),
    "model_variant": ("perception", "model_variant"),
    "hand_model": ("perception", "hand_model"),
    "pose_model": ("perception", "pose_model"),
    "camera_facing": ("camera", "facing"),
    "mirror": ("perception", "mirror"),
    "hand_tracker": ("perception", "hand_tracker"),
    "operator": ("perception", "operator"),
    "profile": ("policy", "profile"),
    "preset": ("policy", "preset"),
    "command_rate": ("loop", "command_rate_hz"),
    "heartbeat_rate": ("loop", "heartbeat_rate_hz"),
    "as_fast_as_possible": ("loop", "as_fast_as_possible"),
    "preview_port": ("preview", "port"),
    "preview_bind": ("preview", "bind"),
    "record_mcap": ("record", "mcap"),
    "log_level": ("service", "log_level"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from gesture_teleop.daemon.perception.models import add_model_arguments
    from gesture_teleop.protocol.transports import add_transport_arguments

    parser.add_argument("--config", metavar="FILE", help="TOML config (default: /etc/...)")
    before = {action.dest for action in parser._actions}
    add_transport_arguments(parser)
    add_model_arguments(parser, auto=True)
    shared = [a.dest for a in parser._actions if a.dest not in before and a.dest != "help"]
    parser.set_defaults(**dict.fromkeys(shared))  # "not given": the config decides

    group = parser.add_argument_group("service")
    group.add_argument(
        "--source",
        metavar="SPEC",
        help="camera:N, /dev/videoN, an http(s):// or rtsp:// camera URL, FILE, DIR, *.jsonl",
    )
    group.add_argument("--width", type=int, help="camera width (px)")
    group.add_argument("--height", type=int, help="camera height (px)")
    group.add_argument("--fps", type=float, help="camera frame rate")
    group.add_argument(
        "--loop-source",
        action="store_const",
        const=True,
        help="replay a finite source forever (demos, soak tests)",
    )
    group.add_argument(
        "--replay-speed", type=float, metavar="X", help="finite sources: replay X times faster"
    )
    group.add_argument(
        "--as-fast-as-possible",
        action="store_const",
        const=True,
        help="finite sources: process every frame without pacing, then exit",
    )
    group.add_argument(
        "--camera-facing",
        choices=("operator", "scene"),
        help="operator: a webcam in front of you (default; mirror view, your right is your "
        "right); scene: a camera behind/above you looking where you look",
    )
    group.add_argument(
        "--mirror",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="the camera image is already mirrored (a selfie driver): swap hand labels",
    )
    group.add_argument(
        "--hand-tracker",
        choices=("parallel", "single"),
        help="parallel: one landmarker per hand, run concurrently (default); "
        "single: the same one after the other on one thread (single-core boards)",
    )
    group.add_argument(
        "--operator",
        metavar="NAME",
        help="use the gesture weights enrolled for NAME (`gesture-daemon enrol NAME`)",
    )
    group.add_argument("--profile", metavar="NAME", help="teleop profile (e.g. husky_vx300)")
    group.add_argument(
        "--preset",
        metavar="NAME",
        help="a named mapping of the profile: natural (default) or paper (the seed's own "
        "equations on image axes; docs/POLICIES.md)",
    )
    group.add_argument(
        "--gain",
        action="append",
        metavar="KEY=VALUE",
        help="profile override, repeatable (e.g. --gain base.v_max=0.5)",
    )
    group.add_argument("--command-rate", type=float, metavar="HZ", help="command rate (30)")
    group.add_argument("--heartbeat-rate", type=float, metavar="HZ", help="heartbeat rate (5)")
    group.add_argument(
        "--preview-port", type=int, metavar="PORT", help="serve the preview (0 = off, default)"
    )
    group.add_argument("--preview-bind", metavar="ADDR", help="preview address (127.0.0.1)")
    group.add_argument(
        "--record-mcap",
        metavar="FILE",
        help="write an MCAP session log: landmarks, gestures, modes, commands, camera "
        "(docs/RECORDING.md; needs the `record` extra)",
    )
    group.add_argument(
        "--log-level",
        choices=("debug", "info", "warning", "error"),
        help="info by default; debug also shows what MediaPipe, LiteRT and FFmpeg print",
    )
    group.add_argument(
        "-v",
        "--verbose",
        dest="log_level",
        action="store_const",
        const="debug",
        help="the same as --log-level debug",
    )
    group.add_argument(
        "--check-config",
        action="store_true",
        help="validate the settings (values, profile and gains) and exit: 0 ok, 2 bad",
    )


def flag_layer(args: argparse.Namespace) -> Layer:
    """The flags that were given, as a config layer."""
    layer: Layer = {}
    for dest, (section, key) in FLAG_KEYS.items():
        value = getattr(args, dest, None)
        if value is None:
            continue
        if hasattr(value, "__fspath__"):
            value = str(value)
        layer.setdefault(section, {})[key] = (value, f"flag --{dest.replace('_', '-')}")
    if getattr(args, "no_fetch", None):
        layer.setdefault("perception", {})["fetch_models"] = (False, "flag --no-fetch")
    overrides: dict = {}
    for assignment in getattr(args, "gain", None) or ():
        overrides = merge(overrides, parse_override(assignment))
    if overrides:
        layer.setdefault("policy", {})["overrides"] = (overrides, "flag --gain")
    return layer


def run(args: argparse.Namespace) -> int:
    from gesture_teleop.daemon.service import run_service

    if getattr(args, "check_config", False):
        from gesture_teleop.daemon.service import check_config

        return check_config(args.config, flag_layer(args))
    return run_service(args.config, flag_layer(args))

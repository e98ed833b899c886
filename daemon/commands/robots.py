"""`gesture-daemon robots`: the robots announced on the Zenoh network right now."""

from __future__ import annotations

import argparse
import json
import sys
import time

from gesture_teleop.daemon.config import ConfigError, Layer, load_config

HELP = "list the robots announced on Zenoh (name, profile, lease holder)"

ZENOH_FLAGS = ("robot_name", "zenoh_mode", "zenoh_connect", "zenoh_listen", "zenoh_config")
PEER_DISCOVERY_S = 0.5  # peer mode finds its peers by scouting first


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from gesture_teleop.protocol.transports import add_zenoh_arguments

    parser.add_argument("--config", metavar="FILE", help="daemon TOML: its [transport] zenoh keys")
    add_zenoh_arguments(parser)
    parser.add_argument(
        "--timeout", type=float, default=2.0, metavar="S", help="wait this long for answers (2)"
    )
    parser.add_argument("--json", action="store_true", help="one JSON object per robot")


def _flags(args: argparse.Namespace) -> Layer:
    section = {
        key: (getattr(args, key), f"flag --{key.replace('_', '-')}")
        for key in ZENOH_FLAGS
        if getattr(args, key, None) is not None
    }
    section["name"] = ("zenoh", "gesture-daemon robots")
    return {"transport": section}


def run(args: argparse.Namespace) -> int:
    from gesture_teleop.protocol.transports import open_transport

    if not args.timeout > 0:
        print("gesture-daemon robots: --timeout must be > 0", file=sys.stderr)
        return 2
    try:
        config = load_config(args.config, _flags(args))
    except ConfigError as exc:
        print(f"gesture-daemon robots: {exc}", file=sys.stderr)
        return 2
    options = config.transport.zenoh_options()
    try:
        transport = open_transport("zenoh", **options)
    except OSError as exc:
        print(f"gesture-daemon robots: {exc}", file=sys.stderr)
        return 1
    try:
        if options.get("mode") != "client":
            time.sleep(PEER_DISCOVERY_S)
        robots = transport.live_robots(args.timeout)
    finally:
        transport.close()
    if args.json:
        for robot in robots:
            print(
                json.dumps({"name": robot.name, "profile": robot.profile, "holder": robot.holder})
            )
        return 0
    if not robots:
        print("no robots announced", file=sys.stderr)
        return 0
    width = max(len("NAME"), *(len(r.name) for r in robots))
    print(f"{'NAME':<{width}}  {'PROFILE':<16}  LEASE HOLDER")
    for robot in robots:
        print(f"{robot.name:<{width}}  {robot.profile:<16}  {robot.holder}")
    return 0

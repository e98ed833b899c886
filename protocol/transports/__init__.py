"""Transports by name: `open_transport("lcm" | "can" | "zenoh" | "inproc", **options)`.

The daemon and the sim endpoint share one set of CLI flags:
`add_transport_arguments(parser)` adds them and `transport_from_args(args)`
opens what they say. One module per backend, in a registry (common/registry.py): a
backend is imported only when it is opened.
"""

from __future__ import annotations

import argparse
from typing import Any

from gesture_teleop.common.registry import Registry
from gesture_teleop.protocol.channels import DEFAULT_CHANNEL_PREFIX
from gesture_teleop.protocol.transports.base import MessageCallback, Transport

TRANSPORTS: Registry[Transport] = Registry(
    "transport",
    {
        "lcm": "gesture_teleop.protocol.transports.lcm_transport:LcmTransport",
        "can": "gesture_teleop.protocol.transports.can_transport:CanTransport",
        "zenoh": "gesture_teleop.protocol.transports.zenoh_transport:ZenohTransport",
        "inproc": "gesture_teleop.protocol.transports.inproc:InprocTransport",
    },
    base=Transport,
)
DEFAULT_TRANSPORT = "lcm"
DEFAULT_LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
DEFAULT_CAN_INTERFACE = "socketcan"
DEFAULT_CAN_CHANNEL = "can0"
DEFAULT_ROBOT_NAME = "robot"
ZENOH_MODES = ("peer", "client")

__all__ = [
    "DEFAULT_CHANNEL_PREFIX",
    "TRANSPORTS",
    "MessageCallback",
    "Transport",
    "add_transport_arguments",
    "add_zenoh_arguments",
    "key_from_args",
    "open_transport",
    "transport_from_args",
    "zenoh_options",
]


def open_transport(name: str, **options: Any) -> Transport:
    """Open a transport by name.

    lcm:    url=None (-> $LCM_DEFAULT_URL or udpm://239.255.76.67:7667?ttl=0), channel_prefix="GT_"
    can:    interface="socketcan", channel="can0", plus any python-can Bus keyword
    zenoh:  robot_name="robot", mode=None (peer), connect=(), listen=(), config_file=None
    inproc: bus="default", channel_prefix="GT_"
    every:  key=None (32 bytes: sign and verify with it; None: the empty-key MAC, no
            authenticity, see protocol/authority.py)
    """
    return TRANSPORTS.load(name)(**options)


def add_transport_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("transport")
    group.add_argument(
        "--transport",
        choices=sorted(TRANSPORTS),
        default=DEFAULT_TRANSPORT,
        help="wire to the robot (default: %(default)s)",
    )
    group.add_argument(
        "--lcm-url",
        metavar="URL",
        default=None,
        help=f"LCM URL (default: $LCM_DEFAULT_URL or {DEFAULT_LCM_URL})",
    )
    group.add_argument(
        "--can-interface",
        metavar="NAME",
        default=DEFAULT_CAN_INTERFACE,
        help="python-can interface: socketcan, udp_multicast, virtual, ... (default: %(default)s)",
    )
    group.add_argument(
        "--can-channel",
        metavar="CH",
        default=DEFAULT_CAN_CHANNEL,
        help="python-can channel (default: %(default)s)",
    )
    group.add_argument(
        "--channel-prefix",
        metavar="P",
        default=DEFAULT_CHANNEL_PREFIX,
        help="prefix of the LCM channel names, one per robot (default: %(default)s)",
    )
    group.add_argument(
        "--key-file",
        metavar="PATH",
        default=None,
        help="32-byte key (mode 0600, `gesture-daemon keygen`) that signs and verifies every "
        "message (default: the systemd credential gesture-teleop.key if present, else none: "
        "NOT authenticated)",
    )

    add_zenoh_arguments(parser)


def add_zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("zenoh (--transport zenoh)")
    group.add_argument(
        "--zenoh-connect",
        metavar="ENDPOINT",
        action="append",
        default=None,
        help="connect to this router or peer, e.g. tcp/10.0.0.2:7447 or tls/router.example:7447 "
        "(repeatable)",
    )
    group.add_argument(
        "--zenoh-listen",
        metavar="ENDPOINT",
        action="append",
        default=None,
        help="listen here for peers (peer mode; repeatable; default: 127.0.0.1 only)",
    )
    group.add_argument(
        "--zenoh-mode",
        choices=ZENOH_MODES,
        default=None,
        help="peer (default; finds local peers) or client (through one router)",
    )
    group.add_argument(
        "--zenoh-config",
        metavar="FILE",
        default=None,
        help="a native Zenoh JSON5 config (TLS, routers, ...); the flags above override it",
    )
    group.add_argument(
        "--robot-name",
        metavar="NAME",
        default=None,
        help=f"the robot's key space gt/NAME/... (default: {DEFAULT_ROBOT_NAME})",
    )


def zenoh_options(args: argparse.Namespace) -> dict[str, Any]:
    """The `open_transport("zenoh", ...)` options the zenoh flags give."""
    return {
        "robot_name": getattr(args, "robot_name", None) or DEFAULT_ROBOT_NAME,
        "mode": getattr(args, "zenoh_mode", None),
        "connect": tuple(getattr(args, "zenoh_connect", None) or ()),
        "listen": tuple(getattr(args, "zenoh_listen", None) or ()),
        "config_file": getattr(args, "zenoh_config", None),
    }


def key_from_args(args: argparse.Namespace) -> bytes | None:
    """The key named by --key-file (or the systemd credential); None for no key. Raises
    authority.KeyFileError with a one-line message."""
    from gesture_teleop.protocol.authority import load_key, resolve_key_file

    path = resolve_key_file(getattr(args, "key_file", None))
    return None if path is None else load_key(path)


def transport_from_args(args: argparse.Namespace) -> Transport:
    key = key_from_args(args)
    if args.transport == "lcm":
        return open_transport("lcm", url=args.lcm_url, channel_prefix=args.channel_prefix, key=key)
    if args.transport == "can":
        return open_transport(
            "can", interface=args.can_interface, channel=args.can_channel, key=key
        )
    if args.transport == "zenoh":
        return open_transport("zenoh", key=key, **zenoh_options(args))
    return open_transport("inproc", channel_prefix=args.channel_prefix, key=key)

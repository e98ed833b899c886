"""`gesture-daemon`: the edge service and its tools, one module per subcommand.

`gesture-daemon [run options]` (no subcommand) runs the service; the other
subcommands live in daemon/commands/<name>.py, each with `HELP`,
`add_arguments(parser)` and `run(args) -> int`.
"""

from __future__ import annotations

import argparse
import importlib
import sys

SUBCOMMANDS = ("run", "models", "record", "classify", "train", "enrol", "calibrate")
DEFAULT_SUBCOMMAND = "run"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gesture-daemon",
        description=(
            "Gesture teleoperation edge daemon: camera -> MediaPipe hands/pose -> gesture MLP "
            "-> teleop policy -> LCM or CAN. Without a subcommand it runs the service "
            "(same as `gesture-daemon run`)."
        ),
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"gesture_teleop.daemon.commands.{name}")
        sub = subparsers.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(sub)
        sub.set_defaults(handler=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help")):
        argv.insert(0, DEFAULT_SUBCOMMAND)
    args = build_parser().parse_args(argv)
    return int(args.handler(args) or 0)


if __name__ == "__main__":
    sys.exit(main())

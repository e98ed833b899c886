"""`gesture-daemon`: the edge service and its tools, one module per subcommand.

`gesture-daemon [run options]` (no subcommand) runs the service; the other
subcommands live in daemon/commands/<name>.py, each with `HELP`,
`add_arguments(parser)` and `run(args) -> int`. `gesture-daemon --help` shows the
subcommands and then the run options.

A :class:`~gesture_teleop.common.errors.UsageError` (a ConfigError included) that escapes
a subcommand is one line on stderr and exit status 2 (common/errors.py).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from gesture_teleop.common.errors import OneLineParser, UsageError, report
from gesture_teleop.common.version import version_line

SUBCOMMANDS = (
    "run",
    "models",
    "record",
    "classify",
    "train",
    "enrol",
    "calibrate",
    "keygen",
    "protocol",
    "robots",
    "replay",
)
DEFAULT_SUBCOMMAND = "run"
TOP_LEVEL_FLAGS = ("-h", "--help", "--version")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="gesture-daemon",
        description=(
            "Gesture teleoperation edge daemon: camera -> MediaPipe hands/pose -> gesture MLP "
            "-> teleop policy -> LCM, CAN or Zenoh. Without a subcommand it runs the service "
            "(same as `gesture-daemon run`)."
        ),
    )
    parser.add_argument("--version", action="version", version=version_line("gesture-daemon"))
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"gesture_teleop.daemon.commands.{name}")
        sub = subparsers.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(sub)
        sub.set_defaults(handler=module.run)
    parser.set_defaults(run_parser=subparsers.choices[DEFAULT_SUBCOMMAND])
    return parser


def full_help(parser: argparse.ArgumentParser) -> str:
    """The top-level help, then the run options (what `gesture-daemon` alone accepts)."""
    run_parser: argparse.ArgumentParser = parser.get_default("run_parser")
    return (
        parser.format_help()
        + f"\nrun options (`gesture-daemon [{DEFAULT_SUBCOMMAND}] [options]`):\n\n"
        + run_parser.format_help()
    )


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv == ["--version"]:  # without building the parser (which imports every command)
        print(version_line("gesture-daemon"))
        return 0
    parser = build_parser()
    if argv and argv[0] in ("-h", "--help"):
        sys.stdout.write(full_help(parser))
        return 0
    if not argv or (argv[0] not in SUBCOMMANDS and argv[0] not in TOP_LEVEL_FLAGS):
        argv.insert(0, DEFAULT_SUBCOMMAND)
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except UsageError as exc:
        return report(exc)


if __name__ == "__main__":
    sys.exit(main())

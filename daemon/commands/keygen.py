"""`gesture-daemon keygen [PATH] [--force]`: a new random 32-byte command key, mode 0600.

The same key goes to the daemon and to the robot (gesture-sim or a robot bridge), both
reading it with `--key-file PATH` or, under systemd, as the credential gesture-teleop.key
(`LoadCredential=`, see deploy/). With it every message carries an HMAC-SHA256 the robot
checks; without one, commands are not authenticated (docs/SECURITY.md).
Exit status: 0 written, 2 the file exists (no --force) or the path is unusable, 1 a
write error.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "write a new random 32-byte key that authenticates commands (mode 0600)"
DEFAULT_KEY_PATH = Path("/etc/gesture-teleop/gesture-teleop.key")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "path",
        nargs="?",
        type=Path,
        default=DEFAULT_KEY_PATH,
        help=f"where to write it (default: {DEFAULT_KEY_PATH})",
    )
    parser.add_argument("--force", action="store_true", help="replace an existing key file")


def run(args: argparse.Namespace) -> int:
    from gesture_teleop.protocol.authority import KeyFileError, write_key

    path: Path = args.path
    if path.is_dir():
        print(f"gesture-daemon keygen: {path} is a folder, not a key file", file=sys.stderr)
        return 2
    if path.exists() and not args.force:
        print(f"gesture-daemon keygen: {path} exists (use --force to replace it)", file=sys.stderr)
        return 2
    if not path.parent.is_dir():
        print(f"gesture-daemon keygen: no such folder: {path.parent}", file=sys.stderr)
        return 2
    try:
        write_key(path, force=args.force)
    except KeyFileError as exc:
        print(f"gesture-daemon keygen: {exc}", file=sys.stderr)
        return 1
    print(f"wrote a new key to {path} (mode 0600); give the same file to the robot side")
    return 0

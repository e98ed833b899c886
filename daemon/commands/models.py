"""`gesture-daemon models`: provision and check the MediaPipe models.

gesture-daemon models fetch [--models-dir DIR]   download, build, verify (idempotent); progress
                                                 bars on a terminal (-q: none)
gesture-daemon models verify [--models-dir DIR]  check the cache; exit 1 if incomplete
gesture-daemon models path [--models-dir DIR]    print the cache folder
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "fetch, verify or locate the MediaPipe hand/pose models (from the mediapipe 0.10.21 wheel)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", nargs="?", choices=("fetch", "verify", "path"), default="fetch")
    parser.add_argument("--models-dir", type=Path, default=None, help="model cache folder")
    parser.add_argument(
        "--force",
        action="store_true",
        help="fetch: download and rebuild even if the cache verifies (replaced atomically)",
    )
    parser.add_argument(
        "--wheel", type=Path, default=None, help="fetch: use this mediapipe 0.10.21 wheel file"
    )
    parser.add_argument(
        "-q", "--quiet", action="store_true", help="fetch: no progress bars or messages"
    )


def run(args: argparse.Namespace) -> int:
    from gesture_teleop.daemon.perception import models

    models_dir = Path(args.models_dir) if args.models_dir else models.default_models_dir()
    if args.action == "path":
        print(models_dir)
        return 0
    if args.action == "verify":
        ok = True
        for spec in models.BUNDLES.values():
            path = models_dir / spec.filename
            good = path.is_file() and models.sha256_file(path) == spec.sha256
            ok &= good
            print(f"{'ok' if good else 'MISSING/BAD'}  {path}")
        return 0 if ok else 1
    from gesture_teleop.common.progress import wants_progress

    progress = wants_progress(args.quiet)
    if not args.quiet and not progress and (args.force or not models.cached_models_ok(models_dir)):
        print(f"fetching {models.WHEEL_REQUIREMENT} and building the models ...", file=sys.stderr)
    try:
        models.fetch_models(models_dir, wheel=args.wheel, force=args.force, progress=progress)
    except models.ModelError as exc:
        print(f"gesture-daemon models fetch: {exc}", file=sys.stderr)
        return 1
    for spec in models.BUNDLES.values():
        print(f"ok  {models_dir / spec.filename}  sha256 {spec.sha256}")
    return 0

"""``python -m gesture_teleop.tools.reels``: build reels, list scripts, annotate sources.

python -m gesture_teleop.tools.reels build husky_drive --out /tmp/husky.avi
python -m gesture_teleop.tools.reels build path/to/my_reel.toml --out reel.mp4
python -m gesture_teleop.tools.reels ensure stretch_menu     # cached build, prints path
python -m gesture_teleop.tools.reels list
python -m gesture_teleop.tools.reels annotate                # refresh sources.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gesture_teleop.tools.reels.builder import build_reel, ensure_reel
from gesture_teleop.tools.reels.script import ReelScriptError, load_script, script_names
from gesture_teleop.tools.reels.sources import (
    SOURCES_FILE,
    ReelDataError,
    annotate,
    default_annotation_paths,
    default_data_dir,
)
from gesture_teleop.tools.reels.truth import read_truth, truth_path_for


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gesture_teleop.tools.reels")
    sub = parser.add_subparsers(dest="command", required=True)

    build = sub.add_parser("build", help="render a reel script to a video + truth sidecar")
    build.add_argument("script", help="a committed reel name or a path to a .toml script")
    build.add_argument("--out", type=Path, required=True, help="video file (.avi or .mp4)")
    build.add_argument("--truth", type=Path, help="sidecar path (default: OUT.truth.json)")
    build.add_argument(
        "--data", type=Path, help="shared data folder (default: $GESTURE_TELEOP_DATA)"
    )

    ensure = sub.add_parser("ensure", help="build into the cache unless already there")
    ensure.add_argument("script")
    ensure.add_argument("--cache-dir", type=Path)
    ensure.add_argument("--data", type=Path)
    ensure.add_argument("--suffix", choices=[".avi", ".mp4"], default=".avi")

    check = sub.add_parser("check", help="track a built reel and compare with its truth")
    check.add_argument("video", type=Path)
    check.add_argument("--truth", type=Path, help="sidecar (default: VIDEO.truth.json)")
    check.add_argument("--stride", type=int, default=1, help="check every N-th frame")
    check.add_argument("--hand-model", type=Path, help="hand .task (default: cache)")

    sub.add_parser("list", help="list the committed reel scripts")

    annotate_cmd = sub.add_parser("annotate", help="run MediaPipe on the source photos")
    annotate_cmd.add_argument("--data", type=Path)
    annotate_cmd.add_argument("--out", type=Path, default=SOURCES_FILE)
    annotate_cmd.add_argument("--hand-model", type=Path, help="hand .task (default: cache)")

    args = parser.parse_args(argv)
    try:
        return _run(args)
    except (ReelScriptError, ReelDataError, ValueError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def _run(args: argparse.Namespace) -> int:
    if args.command == "list":
        for name in script_names():
            script = load_script(name)
            print(f"{name}\t{script.duration:.1f} s\t{script.description}")
        return 0
    if args.command == "build":
        result = build_reel(
            load_script(args.script), args.out, truth_out=args.truth, data_dir=args.data
        )
        print(f"{result.video}\t{result.truth}\t{result.n_frames} frames\t{result.seconds:.2f} s")
        return 0
    if args.command == "ensure":
        result = ensure_reel(
            args.script, cache_dir=args.cache_dir, data_dir=args.data, suffix=args.suffix
        )
        print(f"{result.video}\t{result.truth}")
        return 0
    if args.command == "check":
        from gesture_teleop.daemon.perception.models import ensure_models
        from gesture_teleop.tools.reels.check import check_reel

        model = args.hand_model or ensure_models().hand
        truth = read_truth(args.truth or truth_path_for(args.video))
        classify = _classifier(mirrored_image=truth.daemon_mirror)
        report = check_reel(
            args.video, truth, hand_model=model, stride=args.stride, classify=classify
        )
        print(report.summary())
        return 0
    if args.command == "annotate":
        from gesture_teleop.daemon.perception.models import ensure_models

        data_dir = args.data or default_data_dir()
        model = args.hand_model or ensure_models().hand
        paths = default_annotation_paths(data_dir)
        extra = {track.source for name in script_names() for track in load_script(name).tracks}
        document = annotate(data_dir, sorted(set(paths) | extra), model)
        args.out.write_text(json.dumps(document, indent=1) + "\n")
        n_hands = sum(len(image["hands"]) for image in document["images"])
        print(f"{args.out}: {len(document['images'])} photos, {n_hands} hands")
        return 0
    raise AssertionError(args.command)


def _classifier(*, mirrored_image: bool):
    """The daemon's gesture classifier's classify(), if it is there and trained; else None."""
    try:
        from gesture_teleop.daemon.perception.classifier import GestureClassifier

        return GestureClassifier.load(mirrored_image=mirrored_image).classify
    except (ImportError, ValueError) as exc:  # GestureModelError is a ValueError
        print(f"gesture check skipped: {exc}", file=sys.stderr)
        return None


if __name__ == "__main__":
    sys.exit(main())

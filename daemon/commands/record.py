"""`gesture-daemon record`: track hands (and optionally pose) and write a landmark trace.

    gesture-daemon record --source camera:0 --out trace.jsonl [--max-frames N] [--pose]

Works from any image source (camera, video, folder/glob of images). The trace (JSONL, see
gesture_teleop.daemon.sources.trace) replays without camera or model via
``--source trace.jsonl`` in `run`, `classify` or tests. Ctrl-C stops a camera recording;
everything written so far is kept (one flushed line per frame). A trace holds the raw
camera coordinates the tracker produced: ``camera.facing`` (which way is the operator's
right) is applied when it is replayed, as for the live camera (docs/POLICIES.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "record hand/pose landmarks from a camera, video or images to a JSONL trace"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from gesture_teleop.daemon.perception.models import add_model_arguments

    parser.add_argument(
        "--source", required=True, help="camera:N, /dev/videoN, camera URL, video, folder, glob"
    )
    parser.add_argument("--out", required=True, type=Path, help="trace file to write (.jsonl)")
    parser.add_argument("--max-frames", type=int, default=0, help="stop after N frames (0: all)")
    parser.add_argument("--width", type=int, default=None, help="camera: request; files: resize")
    parser.add_argument("--height", type=int, default=None, help="camera: request; files: resize")
    parser.add_argument("--fps", type=float, default=None, help="camera rate / image-folder rate")
    parser.add_argument(
        "--mirror",
        action="store_true",
        help="the images are mirrored (selfie view): swap MediaPipe's handedness",
    )
    parser.add_argument("--num-hands", type=int, default=2, choices=(1, 2))
    parser.add_argument("--pose", action="store_true", help="also record the body pose")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_model_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from gesture_teleop.daemon.perception.hands import HandTracker
    from gesture_teleop.daemon.perception.models import ModelError, models_from_args
    from gesture_teleop.daemon.perception.pose import PoseTracker
    from gesture_teleop.daemon.perception.types import Frame, Observation
    from gesture_teleop.daemon.sources import (
        CorruptFrame,
        SourceError,
        TraceWriter,
        open_source,
    )

    def say(text: str) -> None:
        if not args.quiet:
            print(text, file=sys.stderr)

    try:
        paths = models_from_args(args, need_pose=args.pose)
    except ModelError as exc:
        print(f"gesture-daemon record: {exc}", file=sys.stderr)
        return 2
    options = {"width": args.width, "height": args.height, "fps": args.fps}
    if args.source.endswith(".jsonl"):
        options = {}
    try:
        source = open_source(args.source, **options)
    except SourceError as exc:
        print(f"gesture-daemon record: {exc}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    hands = HandTracker(paths.hand, num_hands=args.num_hands, mirror=args.mirror)
    pose = PoseTracker(paths.pose) if args.pose else None
    bad = 0
    status = 0
    with source, hands, TraceWriter(args.out) as writer:
        try:
            while not args.max_frames or writer.count < args.max_frames:
                try:
                    item = source.read()
                except CorruptFrame as exc:
                    bad += 1
                    say(f"skipped: {exc}")
                    continue
                if item is None:
                    break
                if not isinstance(item, Frame):  # a trace: copy it
                    writer.write(item)
                    continue
                t_ms = round(item.t * 1000)
                height, width = item.image.shape[:2]
                writer.write(
                    Observation(
                        t=item.t,
                        stamp_us=item.stamp_us,
                        index=item.index,
                        image_size=(width, height),
                        hands=hands.detect(item.image, t_ms),
                        pose=pose.detect(item.image, t_ms) if pose else None,
                    )
                )
                if writer.count % 100 == 0:
                    say(f"{writer.count} frames")
        except KeyboardInterrupt:
            say("interrupted")
        except SourceError as exc:
            print(f"gesture-daemon record: {exc}", file=sys.stderr)
            status = 1
        finally:
            if pose:
                pose.close()
    say(
        f"wrote {writer.count} frames to {args.out}"
        + (f" ({bad} unreadable skipped)" if bad else "")
    )
    return status

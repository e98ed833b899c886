"""`gesture-daemon record`: track hands (and optionally pose) and write a landmark trace.

    gesture-daemon record --source camera:0 --out trace.jsonl [--max-frames N] [--pose]

Works from any image source (camera, video, folder/glob of images). The trace (JSONL, see
gesture_teleop.daemon.sources.trace) replays without camera or model via
``--source trace.jsonl`` in `run`, `classify` or tests. Ctrl-C stops a camera recording;
everything written so far is kept (one line per frame, each written whole). A write that
fails (a full disk) is one line and exit status 1; the file keeps only the complete lines
before it, so every line in it parses. A trace holds the raw camera coordinates the
tracker produced: ``camera.facing`` (which way is the operator's right) is applied when it
is replayed, as for the live camera (docs/POLICIES.md).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from gesture_teleop.common.errors import EXIT_FAILURE, EXIT_USAGE, report

PROG = "gesture-daemon record"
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
    parser.add_argument(
        "-q", "--quiet", action="store_true", help="no progress on stderr (a bar on a terminal)"
    )
    add_model_arguments(parser)


def expected_frames(source: object, max_frames: int) -> int | None:
    """How many frames the recording will have, if known (the progress bar's total)."""
    from gesture_teleop.daemon.sources.files import ImageFilesSource, VideoFileSource

    known = None
    if isinstance(source, VideoFileSource) and source.frame_count > 0:
        known = source.frame_count
    elif isinstance(source, ImageFilesSource):
        known = len(source.paths)
    if max_frames:
        return min(known, max_frames) if known else max_frames
    return known


def run(args: argparse.Namespace) -> int:
    from gesture_teleop.common.progress import progress_bar, wants_progress
    from gesture_teleop.daemon.perception.hands import HandTracker
    from gesture_teleop.daemon.perception.models import ModelError, models_from_args
    from gesture_teleop.daemon.perception.pose import PoseTracker
    from gesture_teleop.daemon.perception.types import Frame, Observation
    from gesture_teleop.daemon.sources import (
        CorruptFrame,
        SourceError,
        TraceWriteError,
        TraceWriter,
        open_source,
    )
    from tqdm import tqdm

    show_bar = wants_progress(args.quiet)

    def say(text: str) -> None:
        if not args.quiet:
            tqdm.write(text, file=sys.stderr)  # above the bar, if there is one

    is_trace = args.source.endswith(".jsonl")  # a trace is copied: no model needed
    paths = None
    if not is_trace:
        try:
            paths = models_from_args(args, need_pose=args.pose)
        except ModelError as exc:
            return report(exc, PROG, EXIT_USAGE)
    options = {} if is_trace else {"width": args.width, "height": args.height, "fps": args.fps}
    bad = 0
    status = 0
    with contextlib.ExitStack() as stack:
        try:
            source = stack.enter_context(open_source(args.source, **options))
        except SourceError as exc:
            return report(f"--source: {exc}", PROG, EXIT_USAGE)
        try:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            writer = stack.enter_context(TraceWriter(args.out))
        except OSError as exc:
            reason = exc.strerror or exc
            return report(f"--out: cannot write {args.out}: {reason}", PROG, EXIT_USAGE)
        hands = pose = None
        if paths is not None:
            try:
                hands = stack.enter_context(
                    HandTracker(paths.hand, num_hands=args.num_hands, mirror=args.mirror)
                )
                if args.pose:
                    pose = PoseTracker(paths.pose)
                    stack.callback(pose.close)
            except (ValueError, RuntimeError, OSError) as exc:  # MediaPipe: not a valid model
                return report(f"--hand-model/--pose-model: cannot load: {exc}", PROG, EXIT_USAGE)
        bar = stack.enter_context(
            progress_bar(
                show_bar,
                total=expected_frames(source, args.max_frames),
                desc="record",
                unit="frame",
            )
        )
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
                bar.update()
                if not isinstance(item, Frame):  # a trace: copy it
                    writer.write(item)
                    continue
                assert hands is not None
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
                if writer.count % 100 == 0 and not show_bar:
                    say(f"{writer.count} frames")
        except KeyboardInterrupt:
            say("interrupted")
        except SourceError as exc:
            status = report(f"--source: {exc}", PROG, EXIT_FAILURE)
        except TraceWriteError as exc:  # a full disk: the file holds only complete lines
            status = report(f"--out: {exc}", PROG, EXIT_FAILURE)
    if status == 0:  # after an error, its one line says it all
        skipped = f" ({bad} unreadable skipped)" if bad else ""
        say(f"wrote {writer.count} frames to {args.out}{skipped}")
    return status

"""`gesture-daemon enrol NAME`: record a new operator's gestures and fine-tune the weights.

The terminal (and, with ``--preview-port``, the preview page) says which gesture to
hold, counts down, and shows a progress bar while about 3 s of each class are recorded
(a few None poses among them). The shipped weights (or ``--weights``) are then
fine-tuned on those hands mixed with a replay of the shared training data, checked on
the shared None sets, and written to ``$XDG_DATA_HOME/gesture-teleop/operators/NAME.npz``
(or ``--out``) only if None did not get worse. Use them with ``--operator NAME`` or the
config key ``perception.operator``.

Exit status: 0 saved; 1 not saved (no hands recorded, or the enrolled model was worse on
None); 2 bad usage (name, source, data folder, weights); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

HELP = "enrol an operator: record each gesture for a few seconds, fine-tune, check, save"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from gesture_teleop.daemon.perception.models import add_model_arguments

    parser.add_argument("name", help="operator name (letters, digits, '.', '_', '-')")
    parser.add_argument("--source", default="camera:0", help="camera:N, a video file, ...")
    parser.add_argument(
        "--out", type=Path, default=None, help="weights file (default: the operators folder)"
    )
    parser.add_argument("--weights", type=Path, default=None, help="start from these weights")
    parser.add_argument(
        "--mirror",
        action="store_true",
        help="the camera image is mirrored (selfie view), as in `run --mirror`",
    )
    parser.add_argument("--seconds", type=float, default=3.0, help="recording per class (3)")
    parser.add_argument("--countdown", type=float, default=3.0, help="seconds to get ready (3)")
    parser.add_argument(
        "--classes",
        default="OpenPalm,ClosedFist,PointingUp,FingerGun,ThumbUp,None",
        help="the gestures to record, comma-separated (None = a few None poses)",
    )
    parser.add_argument("--preview-port", type=int, default=0, help="guide on the preview page")
    parser.add_argument("--preview-bind", default="127.0.0.1")
    parser.add_argument(
        "--data", type=Path, default=None, help="shared data folder (replay and None check)"
    )
    parser.add_argument(
        "--replay-synthetic",
        type=int,
        default=None,
        metavar="N",
        help="synthetic hands per class in the replay (default: the weights' own recipe)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_model_arguments(parser)


def _fail(message: str, status: int) -> int:
    print(f"gesture-daemon enrol: {message}", file=sys.stderr)
    return status


def _record(args, steps, tracker, source, preview, progress: bool, base):
    """Run the session on the source's frames; returns the Session. The hands on the
    preview carry what the starting weights read (so the operator sees them)."""
    from gesture_teleop.daemon.perception.types import Observation
    from gesture_teleop.daemon.sources import CorruptFrame
    from gesture_teleop.training.enrol import Session
    from tqdm import tqdm

    session = Session(steps, countdown_s=args.countdown)
    shown_step, bar, last_count = -1, None, -1
    while True:
        try:
            frame = source.read()
        except CorruptFrame:
            continue
        if frame is None:
            break
        hands = tracker.detect(frame.image, round(frame.t * 1000.0))
        size = (frame.image.shape[1], frame.image.shape[0])
        state = session.update(frame.t, hands, size)
        if preview is not None:
            for hand, (gesture, score) in zip(hands, base.classify_batch(hands, size), strict=True):
                hand.gesture = hand.raw_gesture = gesture
                hand.gesture_score = score
        if preview is not None:
            obs = Observation(frame.t, frame.stamp_us, frame.index, size, hands)
            preview.show_guide(frame.image, obs, state.as_dict(len(steps)))
        if state.step != shown_step:
            if bar is not None:
                bar.close()
            shown_step, last_count = state.step, -1
            if state.phase == "done":
                break
            print(f"\nstep {state.step + 1}/{len(steps)}: {state.prompt}", flush=True)
            bar = tqdm(total=100, unit="%", disable=not progress, leave=True,
                       bar_format="{desc} |{bar}| {n_fmt}%")  # fmt: skip
        if state.phase == "countdown":
            count = math.ceil(max(0.0, state.remaining_s - session.settle_s))
            if count != last_count:
                bar.set_description(f"  get ready {count}" if count else "  hold still")
                last_count = count
        else:
            bar.set_description(f"  hold it ({state.rows} hands)")
            bar.update(round(100 * state.fraction) - bar.n)
    if bar is not None:
        bar.close()
    return session


def run(args: argparse.Namespace) -> int:
    try:
        return _run(args)
    except KeyboardInterrupt:
        print("\ngesture-daemon enrol: interrupted, nothing saved", file=sys.stderr)
        return 130


def _run(args: argparse.Namespace) -> int:
    from gesture_teleop.daemon.perception.classifier import (
        GestureClassifier,
        GestureModelError,
        operator_weights,
    )
    from gesture_teleop.daemon.perception.models import ModelError, models_from_args
    from gesture_teleop.daemon.perception.types import Gesture
    from gesture_teleop.daemon.sources import SourceError, open_source

    try:
        out = args.out or operator_weights(args.name)
        base = GestureClassifier.load(args.weights, mirrored_image=args.mirror)
        classes = [Gesture(c.strip()) for c in args.classes.split(",") if c.strip()]
    except (GestureModelError, ValueError) as e:
        return _fail(str(e), 2)
    if not classes or args.seconds <= 0 or args.countdown < 0:
        return _fail("--classes must name gestures; --seconds > 0, --countdown >= 0", 2)
    if args.replay_synthetic is not None and args.replay_synthetic < 0:
        return _fail("--replay-synthetic must be >= 0", 2)
    # training code only from here on (the service never imports it)
    from gesture_teleop.daemon.perception.hands import HandTracker
    from gesture_teleop.training import enrol, sources
    from gesture_teleop.training.train import MODELS, TrainingOptions, expand
    from tqdm import tqdm

    data = args.data or sources.data_dir()
    if not (data / "MANIFEST.tsv").is_file():
        return _fail(f"shared data not found at {data} (give --data or $GESTURE_TELEOP_DATA)", 2)
    model_name = base.metadata.get("model", "seed000")
    if model_name not in MODELS:
        return _fail(f"{args.weights}: no training recipe recorded for these weights", 2)
    steps = enrol.default_steps(classes, args.seconds)
    try:
        hand_model = models_from_args(args, need_pose=False).hand
        source = open_source(args.source)
    except (ModelError, SourceError, OSError, ValueError) as e:
        return _fail(str(e), 2)
    preview = None
    if args.preview_port:
        from gesture_teleop.daemon.config import PreviewConfig
        from gesture_teleop.daemon.preview.server import PreviewServer

        preview = PreviewServer(PreviewConfig(port=args.preview_port, bind=args.preview_bind))
        preview.start()
        print(f"guide on http://{args.preview_bind}:{preview.port}/", flush=True)
    progress = not args.no_progress
    try:
        with source, HandTracker(hand_model, mirror=args.mirror) as tracker:
            session = _record(args, steps, tracker, source, preview, progress, base)
    except SourceError as e:
        return _fail(str(e), 2)
    finally:
        if preview is not None:
            preview.close()
    rows = session.rows(f"operator:{args.name}", mirrored_image=args.mirror)
    counts = {str(g): int((rows.labels == k).sum()) for k, g in enumerate(base.classes)}
    print(f"\nrecorded hands per class (after the orientation rules): {counts}", flush=True)
    if not len(rows):
        return _fail("no hand was seen while recording: nothing to learn, nothing saved", 1)

    print("loading the shared training data for the replay and the None check...", flush=True)
    corpus = sources.corpus(data)
    synthetic = base.metadata.get("synthetic_per_class", 2000)
    if args.replay_synthetic is not None:
        synthetic = args.replay_synthetic
    replay = expand(corpus, TrainingOptions(model=model_name, synthetic_per_class=synthetic))
    total = len(base.model.members) * enrol.EnrolOptions().epochs
    bar = tqdm(total=total, desc="fine-tuning", unit="epoch", disable=not progress)
    nones = enrol.none_rows(corpus)

    def step(_epoch: int) -> None:
        bar.update()
        if bar.n >= bar.total:  # a next attempt with a smaller operator share
            bar.reset()

    try:
        tuned, before, attempts = enrol.enrol_model(base, rows, replay, nones, progress=step)
    finally:
        bar.close()
    summary = {
        "operator": args.name,
        "rows": counts,
        "none_before": before.as_dict(),
        "attempts": [
            {
                "operator_share": a.share,
                "none_after": a.score.as_dict(),
                "accepted": a.accepted,
                "reason": a.reason,
            }
            for a in attempts
        ],
        "saved": str(out) if tuned is not None else None,
    }
    if tuned is None:
        print(json.dumps(summary, indent=2))
        reasons = "; ".join(f"share {a.share}: {a.reason}" for a in attempts)
        return _fail(f"not saved: worse on the shared None sets ({reasons})", 1)
    tuned.metadata = {
        **base.metadata,
        "operator": args.name,
        "enrolled_rows": counts,
        "none_before": before.as_dict(),
        "none_check": summary["attempts"][-1],
    }
    tuned.save(out)
    print(json.dumps(summary, indent=2))
    return 0

"""Gesture accuracy for people the classifier has never seen: leave-one-person-out (LOPO).

Every person of ../shared/data (training/sources.py lists them: Kazuhito00, each
community source_repo, subhih, each sign-language-digits block, MediaPipe's test
photos) is held out in turn: the model is trained with the shipped recipe on everyone
else and tested on that person's real rows (and the rows turned from them: thumbs-down
from their ThumbUp, FingerGun from their L-shaped Gun rows). 2D rows go through the
classifier's 2D mode; photo hands are tested with the landmarks of the full and of the
lite hand model. Prints, for each table (full, lite): accuracy per class, the hard
negatives taken for ClosedFist / OpenPalm, and accuracy per person and class.

    nice -n 10 .venv/bin/python bench/accuracy.py lopo --model ensemble --save /tmp/e.npz
    nice -n 10 .venv/bin/python bench/accuracy.py lopo --model seed000 --save /tmp/s.npz
    .venv/bin/python bench/accuracy.py report /tmp/e.npz          # tables again, no training
    .venv/bin/python bench/accuracy.py photos --model-variant lite  # secondary, see below

``photos`` is the old in-distribution check: the shipped weights (trained on every
person, so these photos included) through real MediaPipe on the labelled photos.
Exit status 1 if a target is missed (see TARGETS).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES, Gesture

ROOT = Path(__file__).resolve().parents[1]
GESTURE_TARGET = 0.97
NONE_TARGET = 0.97
HARD_TARGETS = {"ClosedFist": 0.01, "OpenPalm": 0.02}


def _fmt(cell: tuple[int, int] | None) -> str:
    if not cell or not cell[1]:
        return "-"
    return f"{cell[0] / cell[1]:.3f} ({cell[1]})"


def report(p: dict[str, np.ndarray], out=sys.stdout) -> dict:
    """Print the LOPO tables; returns the numbers (and whether every target is met)."""
    from gesture_teleop.training import lopo

    summary: dict = {"tables": {}, "passed": True}
    for variant in lopo.VARIANTS:
        print(
            f"\n== LOPO, {variant} landmarks for the photos (2D rows in the 2D mode) ==", file=out
        )
        classes = lopo.class_table(p, variant)
        print(f"  {'class':12} {'accuracy (rows)':>18}  target", file=out)
        table = {"classes": {}, "hard_negatives": {}, "persons": {}}
        for name, (hit, n) in classes.items():
            if not n:
                print(f"  {name:12} {'no rows':>18}", file=out)
                continue
            target = NONE_TARGET if name == "None" else GESTURE_TARGET
            ok = hit / n >= target
            summary["passed"] &= ok
            table["classes"][name] = {"correct": hit, "rows": n, "accuracy": hit / n}
            print(f"  {name:12} {_fmt((hit, n)):>18}  >= {target:.2f} "
                  f"{'ok' if ok else 'MISSED'}", file=out)  # fmt: skip
        print("\n  None rows by what the hand does (share taken for ClosedFist / OpenPalm / "
              "any gesture; hard negatives: targets <= 1 % / <= 2 %):", file=out)  # fmt: skip
        for tag, r in lopo.hard_negative_table(p, variant).items():
            hard = tag in lopo.HARD_NEGATIVES
            ok = r["ClosedFist"] <= HARD_TARGETS["ClosedFist"] and (
                r["OpenPalm"] <= HARD_TARGETS["OpenPalm"]
            )
            if hard:
                summary["passed"] &= ok
            mark = ("ok" if ok else "MISSED") if hard else ""
            table["hard_negatives"][tag] = r
            print(f"  {tag:24} {r['rows']:5d} rows {len(r['persons']):2d} persons  "
                  f"fist {r['ClosedFist']:6.1%}  palm {r['OpenPalm']:6.1%}  "
                  f"any {r['any gesture']:6.1%}  {mark}", file=out)  # fmt: skip
        missing = [t for t in lopo.HARD_NEGATIVES if t not in table["hard_negatives"]]
        if missing:
            print(f"  (no data for: {', '.join(missing)})", file=out)
        print("\n  per person (accuracy (rows) per class):", file=out)
        names = [str(g) for g in GESTURE_CLASSES]
        print("  " + f"{'person':44}" + "".join(f"{n:>17}" for n in names), file=out)
        for person, cells in lopo.person_table(p, variant).items():
            table["persons"][person] = {k: list(v) for k, v in cells.items()}
            print("  " + f"{person[:44]:44}" + "".join(f"{_fmt(cells.get(n)):>17}" for n in names),
                  file=out)  # fmt: skip
        summary["tables"][variant] = table
    print("\nall targets met" if summary["passed"] else "\nTARGETS MISSED", file=out)
    return summary


def plot(p: dict[str, np.ndarray], variant: str, path: Path, title: str) -> None:
    """The LOPO confusion matrix of one table as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = p["variant"] == variant
    n = len(GESTURE_CLASSES)
    matrix = np.zeros((n, n))
    np.add.at(matrix, (p["label"][m], p["predicted"][m]), 1)
    rows = [k for k in range(n) if matrix[k].sum()]
    share = matrix[rows] / matrix[rows].sum(axis=1, keepdims=True)
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
    for i, k in enumerate(rows):
        for j in range(n):
            if matrix[k, j]:
                color = "white" if share[i, j] > 0.5 else "black"
                ax.text(j, i, f"{int(matrix[k, j])}", ha="center", va="center", color=color)
    names = [str(g) for g in GESTURE_CLASSES]
    ax.set_xticks(range(n), names, rotation=25, ha="right")
    ax.set_yticks(range(len(rows)), [names[k] for k in rows])
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plots(p: dict[str, np.ndarray], model: str, folder: Path) -> None:
    from gesture_teleop.training import lopo

    for variant in lopo.VARIANTS:
        path = folder / f"gesture_lopo_{model}_{variant}.png"
        plot(p, variant, path, f"leave-one-person-out, {model}, {variant} landmarks")
        print(f"confusion plot: {path}")


def run_lopo(args: argparse.Namespace) -> int:
    from gesture_teleop.training import lopo, sources
    from gesture_teleop.training.train import TrainingOptions

    options = TrainingOptions(
        model=args.model, seed=args.seed, epochs=args.epochs or None,
        thumb_over_fists=args.thumb_over_fists, check_middle_finger=args.check_middle_finger,
        registry_data=args.registry_data,
    )  # fmt: skip
    begin = time.monotonic()
    corpus = sources.corpus(
        args.data, check_middle_finger=args.check_middle_finger, registry_data=args.registry_data
    )
    pool = lopo.Pool.build(corpus, options)
    persons = args.persons.split(",") if args.persons else lopo.test_persons(corpus)
    print(f"model {args.model}: {len(corpus)} corpus rows, training pool {len(pool.data)}, "
          f"{len(persons)} persons", flush=True)  # fmt: skip

    def on_fold(person: str, result) -> None:
        r = result.arrays()
        acc = float((r["predicted"] == r["label"]).mean()) if len(r["label"]) else float("nan")
        print(f"  fold {person}: {len(r['label'])} rows, accuracy {acc:.3f} "
              f"({time.monotonic() - begin:.0f} s)", flush=True)  # fmt: skip

    predictions = lopo.run(
        corpus, options, persons, pool=pool, on_fold=on_fold, jobs=args.jobs
    ).arrays()
    if args.save:
        np.savez_compressed(args.save, model=np.array(args.model), **predictions)
    summary = report(predictions)
    summary["model"] = args.model
    summary["seconds"] = time.monotonic() - begin
    print(f"{summary['seconds']:.0f} s")
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    if args.png_dir:
        plots(predictions, args.model, args.png_dir)
    return 0 if summary["passed"] else 1


def run_report(args: argparse.Namespace) -> int:
    with np.load(args.predictions, allow_pickle=False) as data:
        p = {k: data[k] for k in data.files}
    model = str(p.pop("model", "model"))
    print(f"model {model}")
    summary = report(p)
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    if args.png_dir:
        plots(p, model, args.png_dir)
    return 0 if summary["passed"] else 1


def run_photos(args: argparse.Namespace) -> int:
    """In-distribution: the shipped weights on the labelled photos (secondary)."""
    import cv2
    from gesture_teleop.daemon.perception.classifier import GestureClassifier
    from gesture_teleop.daemon.perception.hands import HandTracker
    from gesture_teleop.daemon.perception.models import ensure_models
    from gesture_teleop.training import datasets, sources

    data_dir = args.data or sources.data_dir()
    classifier = GestureClassifier.load(args.weights, threshold=args.threshold)
    confusion: dict[Gesture, Counter] = defaultdict(Counter)
    errors = []
    model = ensure_models(variant=args.model_variant).hand
    with HandTracker(model, running_mode="image", num_hands=2) as tracker:
        for item in datasets.load_manifest(data_dir):
            if item.gesture is None and not item.boxes:
                continue
            image = cv2.imread(str(item.path))
            size = (image.shape[1], image.shape[0])
            hands = tracker.detect(image)
            for hand, (got, score) in zip(hands, classifier.classify_batch(hands, size),
                                          strict=True):  # fmt: skip
                expected = item.hand_label(hand.landmarks, *size)
                if expected is None:
                    continue
                confusion[expected][got] += 1
                if got is not expected:
                    errors.append((item.path.relative_to(data_dir), expected, got, score))
    print(f"weights: {args.weights or 'shipped default'}, {args.model_variant} hand model "
          "(IN-DISTRIBUTION: these photos are in the training data)")  # fmt: skip
    for g in GESTURE_CLASSES:
        total = sum(confusion[g].values())
        if total:
            print(f"  {g!s:11} {confusion[g][g]:4d}/{total:<4d} {confusion[g][g] / total:7.1%}")
    if args.errors:
        for path, expected, got, score in errors:
            print(f"  {path}: {expected} -> {got} ({score:.2f})")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("lopo", help="leave-one-person-out (trains one model per person)")
    p.add_argument("--model", choices=("seed000", "ensemble"), default="ensemble")
    p.add_argument("--persons", default="", help="comma-separated subset (default: everyone)")
    p.add_argument("--epochs", type=int, default=0, help="override the recipe (quick checks)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--jobs", type=int, default=1, help="folds trained at once (forked)")
    p.add_argument(
        "--thumb-over-fists",
        action="store_true",
        help="train with `gesture-daemon train --thumb-over-fists` (issue 13, wave 4)",
    )
    p.add_argument(
        "--check-middle-finger",
        action="store_true",
        help="the corpus with `--check-middle-finger` (issue 13, wave 4)",
    )
    p.add_argument(
        "--registry-data",
        action="store_true",
        help="the corpus with `gesture-daemon train --registry-data` (issue 13, wave 5)",
    )
    p.add_argument("--save", type=Path, help="write the predictions (.npz) for `report`")
    p.add_argument("--json", type=Path, help="write the tables as JSON")
    p.add_argument("--data", type=Path, default=None, help="shared data folder")
    p.add_argument("--png-dir", type=Path, help="write the confusion plots there (docs/img)")
    p.set_defaults(run=run_lopo)
    r = sub.add_parser("report", help="print the tables of saved LOPO predictions")
    r.add_argument("predictions", type=Path)
    r.add_argument("--json", type=Path)
    r.add_argument("--png-dir", type=Path, help="write the confusion plots there (docs/img)")
    r.set_defaults(run=run_report)
    ph = sub.add_parser("photos", help="in-distribution check of a weights file on the photos")
    ph.add_argument("--weights", type=Path, default=None)
    ph.add_argument("--threshold", type=float, default=None)
    ph.add_argument("--model-variant", choices=("full", "lite"), default="full")
    ph.add_argument("--errors", action="store_true")
    ph.add_argument("--data", type=Path, default=None)
    ph.set_defaults(run=run_photos)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())

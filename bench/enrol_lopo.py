"""Enrolment, measured leave-one-person-out: a person's accuracy before and after enrolling
50 of their rows per class (the rest held back), and the None check.

For each person: the model is trained without them (the shipped recipe, as in
bench/accuracy.py lopo); enrolment (training/enrol.py, the same code as
`gesture-daemon enrol`) fine-tunes it on 50 of their recorded rows per class (whole
recorded items: a CSV row with its mirror, a photo with its turned and lite copies);
both models are then tested on every other row of that person, and checked on the
shared None sets of everyone else (accept / refuse as `enrol` would).

    nice -n 10 .venv/bin/python bench/enrol_lopo.py [--model ensemble] [--persons A,B]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES

PERSONS = (
    "Kazuhito00",
    "subhih",
    "abhiramvad/hand-gesture-recognition-mediapipe",
    "0xSamantha/hand-gesture-recognition",
    "0Aditya-Singhal0/mediapipe-hand-gesture-recognition",
    "SHN2004/hand-gesture-recognition-mediapipe",
)
PER_CLASS = 50


def split(corpus, person: str, rng: np.random.Generator):
    """(enrolment rows, held-back rows) of ``person``: whole items, ~50 rows per class."""
    mine = corpus.take((corpus.person == person) & np.isin(corpus.origin, ("real", "turned")))
    chosen: set[str] = set()
    for k in np.unique(mine.labels):
        rows = mine.take((mine.labels == k) & (mine.origin == "real") & mine.right
                         & np.isin(mine.variant, ("2d", "full")))  # fmt: skip
        keys = list(dict.fromkeys(rows.key))
        rng.shuffle(keys)
        count = 0
        for key in keys:
            if count >= PER_CLASS:
                break
            chosen.add(key)
            count += int((rows.key == key).sum())
    enrolled = np.isin(mine.key, list(chosen))
    train = mine.take(enrolled & (mine.origin == "real"))
    return train, mine.take(~enrolled)


def accuracy(classifier, rows, variant: str) -> dict[str, tuple[int, int]]:
    from gesture_teleop.training import lopo

    rows_2d, rows_3d = lopo.test_rows(rows, rows.person[0], variant) if len(rows) else (rows, rows)
    d2, d3 = lopo.predict(classifier, rows_2d, rows_3d)
    labels = np.concatenate([rows_2d.labels, rows_3d.labels])
    got = np.array([GESTURE_CLASSES.index(g) for g, _ in [*d2, *d3]], int)
    return {str(GESTURE_CLASSES[k]): (int((got[labels == k] == k).sum()), int((labels == k).sum()))
            for k in np.unique(labels)}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", choices=("ensemble", "seed000"), default="ensemble")
    parser.add_argument("--persons", default=",".join(PERSONS))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    from gesture_teleop.training import enrol, lopo, sources
    from gesture_teleop.training.train import TrainingOptions, fit_classifier

    begin = time.monotonic()
    corpus = sources.corpus()
    options = TrainingOptions(model=args.model)
    pool = lopo.Pool.build(corpus, options)
    rng = np.random.default_rng(args.seed)
    print(f"model {args.model}; {PER_CLASS} enrolment rows per class; the rest held back")
    for person in args.persons.split(","):
        data, x = pool.without([person])
        base = fit_classifier(data, x, options)
        train_rows, held = split(corpus, person, rng)
        nones = enrol.none_rows(corpus, exclude=[person])
        accepted, before, attempts = enrol.enrol_model(base, train_rows, data, nones)
        ok, after, reason = accepted is not None, attempts[-1].score, attempts[-1].reason
        tuned = attempts[-1].model  # the accepted one, or the last one tried
        print(f"\n{person}: {len(train_rows)} enrolment rows, {len(held)} held back "
              f"({time.monotonic() - begin:.0f} s)")  # fmt: skip
        for variant in ("full", "lite") if "2d" not in set(held.variant) else ("full",):
            a, b = accuracy(base, held, variant), accuracy(tuned, held, variant)
            table = "2D rows" if variant == "full" and "2d" in set(held.variant) else variant
            for name in a:
                (h0, n), (h1, _) = a[name], b[name]
                print(f"  {table:8} {name:11} before {h0 / n:6.1%}  after {h1 / n:6.1%}"
                      f"  ({n} rows)")  # fmt: skip
        print(f"  shared None sets (others, {before.rows} rows): accuracy {before.accuracy:.4f} "
              f"-> {after.accuracy:.4f}, ClosedFist {before.fist:.4f} -> {after.fist:.4f}, "
              f"OpenPalm {before.palm:.4f} -> {after.palm:.4f}: "
              f"{'saved' if ok else 'REFUSED'} at operator share {attempts[-1].share} "
              f"after {len(attempts)} attempt(s) ({reason})")  # fmt: skip
    print(f"\n{time.monotonic() - begin:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

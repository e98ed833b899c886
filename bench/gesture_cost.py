"""What the gesture classifier costs per frame of two hands (target < 1 ms), per model.

    .venv/bin/python bench/gesture_cost.py [--repeats 2000]

Times ``GestureClassifier.classify_batch`` on two real hands (MediaPipe's expected
landmarks for its test photos, with world landmarks, as the tracker delivers them) for
the shipped ensemble and the seed-000 MLP: median and p99 wall time, and CPU time.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.classifier import (
    DEFAULT_WEIGHTS,
    SEED000_WEIGHTS,
    GestureClassifier,
)
from gesture_teleop.daemon.perception.types import HandObservation

ROOT = Path(__file__).resolve().parents[1]
MP_CSV = ROOT.parent / "shared/data/landmarks/mediapipe_tasks_testdata_gesture_landmarks.csv"


def two_hands() -> list[HandObservation]:
    with open(MP_CSV) as f:
        rows = list(csv.DictReader(f))
    hands: dict[str, dict] = {}
    for row in rows:
        coords = np.array([[float(row[f"{a}{i}"]) for a in "xyz"] for i in range(21)])
        entry = hands.setdefault(row["source_file"], {"handedness": row["handedness"]})
        entry[row["coord_space"]] = coords
    picked = [hands["thumb_up_landmarks.pbtxt"], hands["fist_landmarks.pbtxt"]]
    return [HandObservation(h["handedness"], h["normalized_image"], h["world_m"]) for h in picked]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args(argv)
    hands = two_hands()
    ok = True
    for name, path in (("ensemble (default)", DEFAULT_WEIGHTS), ("seed000", SEED000_WEIGHTS)):
        classifier = GestureClassifier.load(path)
        for _ in range(50):
            classifier.classify_batch(hands, (640, 480))
        wall, cpu = [], []
        for _ in range(args.repeats):
            w, c = time.perf_counter_ns(), time.process_time_ns()
            classifier.classify_batch(hands, (640, 480))
            wall.append(time.perf_counter_ns() - w)
            cpu.append(time.process_time_ns() - c)
        wall_ms, cpu_ms = np.array(wall) / 1e6, np.array(cpu) / 1e6
        median = float(np.median(wall_ms))
        ok &= median < 1.0
        print(f"{name:20} two hands: median {median:.3f} ms, p99 {np.percentile(wall_ms, 99):.3f}"
              f" ms (wall); CPU median {np.median(cpu_ms):.3f} ms"
              f"  [{len(classifier.model.members)} MLP(s), feature version "
              f"{classifier.feature_version}]")  # fmt: skip
    print("target < 1 ms: " + ("met" if ok else "MISSED"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

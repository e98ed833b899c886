"""Derive the committed real-shape fixture (real_shapes.json) from ../shared/data.

    python -m gesture_teleop.tools.tracegen.derive [--data DIR] [--out PATH]

``--data`` is the shared data folder (default: ``$GESTURE_TELEOP_DATA``; one of them is needed).

Sources (Apache-2.0, google-ai-edge/mediapipe @ 85c0cdc7):
* landmarks/mediapipe_tasks_testdata_gesture_landmarks.csv: MediaPipe's expected image and
  world landmarks of its ClosedFist, PointingUp, ThumbUp and Victory test hands;
* landmarks/mediapipe_tasks_testdata/male_full_height_hands_result_cpu.pbtxt: a real holistic
  result; its 33 pose landmarks (visibility logits -> sigmoid) give a real body for the
  stretch arm modes.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
from pathlib import Path

DATA_DIR_ENV = "GESTURE_TELEOP_DATA"
DEFAULT_OUT = Path(__file__).resolve().parent / "real_shapes.json"
CSV = "landmarks/mediapipe_tasks_testdata_gesture_landmarks.csv"
HOLISTIC = "landmarks/mediapipe_tasks_testdata/male_full_height_hands_result_cpu.pbtxt"


def read_hands(path: Path) -> dict[str, dict]:
    hands: dict[str, dict] = {}
    with path.open() as handle:
        for row in csv.DictReader(handle):
            name = row["source_file"].removesuffix("_landmarks.pbtxt")
            points = [[float(row[f"{axis}{i}"]) for axis in "xyz"] for i in range(21)]
            entry = hands.setdefault(
                name,
                {"label": row["gesture_label"], "handedness": row["handedness"]},
            )
            key = "world_landmarks" if row["coord_space"] == "world_m" else "landmarks"
            entry[key] = [[round(v, 7) for v in p] for p in points]
    return hands


def read_pose(path: Path) -> list[list[float]]:
    text = path.read_text()
    block = text[text.index("pose_landmarks {") : text.index("left_hand_landmarks {")]
    pose = []
    for match in re.finditer(r"landmark \{(.*?)\}", block, re.S):
        fields = dict(re.findall(r"(\w+): ([-\d.e+]+)", match.group(1)))
        visibility = 1.0 / (1.0 + math.exp(-float(fields["visibility"])))
        pose.append([round(float(fields[k]), 7) for k in "xyz"] + [round(visibility, 5)])
    if len(pose) != 33:
        raise ValueError(f"{path}: expected 33 pose landmarks, found {len(pose)}")
    return pose


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=os.environ.get(DATA_DIR_ENV) or None)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    if args.data is None:
        parser.error(f"no shared data folder: give --data DIR or set ${DATA_DIR_ENV}")
    fixture = {
        "source": "google-ai-edge/mediapipe@85c0cdc7d70653888903c88df45962b764296342 "
        "(Apache-2.0) via ../shared/data; derived by gesture_teleop.tools.tracegen.derive",
        "hands": read_hands(args.data / CSV),
        "pose": read_pose(args.data / HOLISTIC),
    }
    args.out.write_text(json.dumps(fixture, indent=1) + "\n")
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""`gesture-daemon classify --json ROWS.csv`: landmark rows without MediaPipe (2D mode).

Contract: one JSON line per data row, {"path", "row" (0-based), "hands": [{"handedness",
"gesture", "score"}]}, no debounce; a row that cannot be parsed gives {"path", "row",
"error"}, the other rows are still classified and the exit status is 1 at the end."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.perception.classifier import GestureClassifier
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES

NAMES = {str(g) for g in GESTURE_CLASSES}
KAZUHITO = "csv/kazuhito00/keypoint.csv"
COMMUNITY = "csv/community/keypoints_apache2.csv"


def _classify(*args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "gesture_teleop.daemon.cli", "classify", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def _lines(out: str) -> list[dict]:
    return [json.loads(line) for line in out.splitlines() if line.strip()]


def _xy(line: str) -> np.ndarray:
    return np.array([float(v) for v in line.split(",")[1:]]).reshape(21, 2)


def test_kazuhito_rows_with_a_broken_one(shared_data: Path, tmp_path: Path) -> None:
    rows = (shared_data / KAZUHITO).read_text().splitlines()[::500][:8]
    mirrored = (
        rows[0].split(",")[0]
        + ","
        + ",".join(f"{-v if i % 2 == 0 else v}" for i, v in enumerate(_xy(rows[0]).reshape(-1)))
    )
    data = [*rows[:3], "2,0.1,0.2,not-a-number", *rows[3:], mirrored]
    path = tmp_path / "keypoint.csv"
    path.write_text("\n".join(data) + "\n")
    result = _classify("--json", str(path))
    assert result.returncode == 1, result.stderr
    lines = _lines(result.stdout)
    assert [line["row"] for line in lines] == list(range(len(data)))
    broken = lines[3]
    assert set(broken) == {"path", "row", "error"} and "43 columns" in broken["error"]
    classifier = GestureClassifier.load()
    good = [line for line in lines if "hands" in line]
    assert len(good) == len(data) - 1
    expected = classifier.classify_rows(np.array([_xy(r) for r in [*rows, mirrored]]))
    for line, (gesture, score) in zip(good, expected, strict=True):
        assert set(line) == {"path", "row", "hands"} and line["path"] == str(path)
        (hand,) = line["hands"]
        assert set(hand) == {"handedness", "gesture", "score"}
        assert hand["handedness"] in ("Left", "Right") and hand["gesture"] in NAMES
        assert hand["gesture"] == str(gesture) and abs(hand["score"] - score) < 1e-4
    # a row and its mirror image: the same gesture and score, the other handedness
    first, flipped = good[0]["hands"][0], good[-1]["hands"][0]
    assert (first["gesture"], first["score"]) == (flipped["gesture"], flipped["score"])
    assert first["handedness"] != flipped["handedness"]


def test_header_form_with_other_columns(shared_data: Path, tmp_path: Path) -> None:
    with open(shared_data / COMMUNITY) as f:
        reader = csv.DictReader(f)
        rows = [r for i, r in enumerate(reader) if i % 400 == 0]
    path = tmp_path / "rows.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    result = _classify("--json", str(path))
    assert result.returncode == 0, result.stderr
    lines = _lines(result.stdout)
    assert [line["row"] for line in lines] == list(range(len(rows)))
    xy = np.array([[[float(r[f"x{i}"]), float(r[f"y{i}"])] for i in range(21)] for r in rows])
    expected = GestureClassifier.load().classify_rows(xy)
    assert [line["hands"][0]["gesture"] for line in lines] == [str(g) for g, _ in expected]


def test_unreadable_csv_is_an_error_line(tmp_path: Path) -> None:
    path = tmp_path / "empty.csv"
    path.write_text("")
    result = _classify("--json", str(path))
    assert result.returncode == 1
    (line,) = _lines(result.stdout)
    assert line["path"] == str(path) and "empty" in line["error"]

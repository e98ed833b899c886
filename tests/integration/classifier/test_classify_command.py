"""`gesture-daemon classify --json` on real images and a real video clip (real MediaPipe).

The JSON contract is used by outside checks: one object per line,
{"path", "frame"?, "t_ms"?, "hands": [{"handedness", "gesture", "score", "landmarks"}]},
an "error" line for an unreadable file, exit status 1 at the end.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from gesture_teleop.daemon.perception.debounce import DEFAULT_ENTER_FRAMES
from gesture_teleop.daemon.perception.features import aspect_from_world
from gesture_teleop.daemon.perception.types import GESTURE_CLASSES

NAMES = {str(g) for g in GESTURE_CLASSES}
IMAGES = [
    "images/sign_language_digits/digit_5/IMG_1133.JPG",
    "images/subhih_handsdataset/fist_0/2_pic00441.jpg",
    "images/sign_language_digits/digit_1/IMG_1129.JPG",
]
VIDEO = "videos/dex_retargeting/human_hand_video.mp4"


def _classify(*args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "gesture_teleop.daemon.cli", "classify", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def _check_hand(hand: dict) -> None:
    assert set(hand) == {"handedness", "gesture", "score", "landmarks"}
    assert hand["handedness"] in ("Left", "Right")
    assert hand["gesture"] in NAMES
    assert isinstance(hand["score"], float) and 0.0 <= hand["score"] <= 1.0
    assert len(hand["landmarks"]) == 21
    assert all(len(p) == 3 and all(isinstance(v, float) for v in p) for p in hand["landmarks"])


@pytest.fixture(scope="module")
def clip(tmp_path_factory, shared_data: Path) -> Path:
    """The first 8 frames of a real video, re-encoded to a temporary file."""
    cap = cv2.VideoCapture(str(shared_data / VIDEO))
    path = tmp_path_factory.mktemp("clip") / "hand.avi"
    writer = None
    for _ in range(8):
        ok, frame = cap.read()
        assert ok
        frame = cv2.resize(frame, (640, 360))
        if writer is None:
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 360))
        writer.write(frame)
    writer.release()
    cap.release()
    return path


def test_images_errors_and_exit_status(shared_data: Path, tmp_path: Path) -> None:
    corrupt = tmp_path / "corrupt.jpg"
    corrupt.write_bytes(b"\xff\xd8 this is not a jpeg")
    paths = [str(shared_data / p) for p in IMAGES]
    missing = str(tmp_path / "missing.png")
    result = _classify("--json", paths[0], missing, paths[1], str(corrupt), paths[2])
    assert result.returncode == 1, result.stderr
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert [line["path"] for line in lines] == [paths[0], missing, paths[1], str(corrupt), paths[2]]
    for line in (lines[1], lines[3]):
        assert set(line) == {"path", "error"} and line["error"]
    expected = ["OpenPalm", "ClosedFist", "PointingUp"]
    for line, gesture in zip([lines[0], lines[2], lines[4]], expected, strict=True):
        assert set(line) == {"path", "hands"}
        assert len(line["hands"]) == 1
        _check_hand(line["hands"][0])
        assert line["hands"][0]["gesture"] == gesture


def _classify_in_process(capsys, *args: str) -> tuple[int, str]:
    from gesture_teleop.daemon.cli import main

    status = main(["classify", *args])
    return status, capsys.readouterr().out


def test_all_good_files_exit_zero_and_mirror_swaps_handedness(shared_data: Path, capsys) -> None:
    path = str(shared_data / IMAGES[0])
    status, plain = _classify_in_process(capsys, "--json", path)
    assert status == 0
    status, mirrored = _classify_in_process(capsys, "--json", "--mirror", path)
    assert status == 0
    a, b = json.loads(plain)["hands"][0], json.loads(mirrored)["hands"][0]
    assert {a["handedness"], b["handedness"]} == {"Left", "Right"}
    assert a["gesture"] == b["gesture"] == "OpenPalm"  # the chirality fix-up follows --mirror


def test_text_output(shared_data: Path, capsys) -> None:
    path = str(shared_data / IMAGES[1])
    status, out = _classify_in_process(capsys, path)
    assert status == 0
    line = out.strip()
    assert line.startswith(path + ": ") and " ClosedFist " in line


def test_video_one_line_per_frame_with_debounce(clip: Path) -> None:
    result = _classify("--json", "--enter-frames", "3", str(clip))
    assert result.returncode == 0, result.stderr
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert [line["frame"] for line in lines] == list(range(8))
    assert all(set(line) == {"path", "frame", "t_ms", "hands"} for line in lines)
    assert [line["t_ms"] for line in lines] == pytest.approx(
        [i * 1000 / 30 for i in range(8)], abs=1e-3
    )
    for line in lines:
        for hand in line["hands"]:
            _check_hand(hand)
    # debounce: nothing can enter before the third frame; the open hand then does.
    assert all(h["gesture"] == "None" for line in lines[:2] for h in line["hands"])
    assert any(h["gesture"] == "OpenPalm" for line in lines[2:] for h in line["hands"])


def test_trace_lines_are_debounced_and_a_bad_line_is_an_error(
    shared_data: Path, tmp_path: Path, capsys
) -> None:
    """A recorded trace of MediaPipe's real thumb-up hand, repeated: ThumbUp enters after
    the default enter debounce; a malformed line ends that file with an error line and
    status 1."""
    import csv

    with open(shared_data / "landmarks/mediapipe_tasks_testdata_gesture_landmarks.csv") as f:
        rows = {
            r["coord_space"]: r
            for r in csv.DictReader(f)
            if r["source_file"] == "thumb_up_landmarks.pbtxt"
        }

    def coords(row: dict) -> list[list[float]]:
        return [[float(row[f"{a}{i}"]) for a in "xyz"] for i in range(21)]

    hand = {
        "handedness": rows["normalized_image"]["handedness"],
        "landmarks": coords(rows["normalized_image"]),
        "world_landmarks": coords(rows["world_m"]),
    }
    # `record` always writes image_size; this image's is unknown, so take the aspect
    # ratio the landmarks imply (normalised vs metric spread).
    aspect = aspect_from_world(np.array(hand["landmarks"]), np.array(hand["world_landmarks"]))
    size = [round(1000 * aspect), 1000]
    lines = [json.dumps({"t_ms": 33.3 * i, "image_size": size, "hands": [hand]}) for i in range(4)]
    trace = tmp_path / "thumb.jsonl"
    trace.write_text("\n".join([*lines, "{not json"]) + "\n")
    no_models = ["--no-fetch", "--models-dir", str(tmp_path / "empty")]  # traces need none
    status, out = _classify_in_process(capsys, "--json", *no_models, str(trace))
    assert status == 1
    got = [json.loads(line) for line in out.splitlines()]
    late = DEFAULT_ENTER_FRAMES - 1
    assert [g["hands"][0]["gesture"] for g in got[:4]] == ["None"] * late + ["ThumbUp"] * (4 - late)
    assert [g["frame"] for g in got[:4]] == [0, 1, 2, 3]
    assert set(got[4]) == {"path", "error"}

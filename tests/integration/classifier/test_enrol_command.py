"""`gesture-daemon enrol NAME --source VIDEO`: a reel of real hand photos as the camera,
real MediaPipe, the guided recording, fine-tuning, the None check, the saved weights
that `--operator NAME` loads; and the exits that save nothing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from gesture_teleop.daemon.perception.classifier import GestureClassifier

# OpenPalm then a V (None), on the session clock of --countdown 1 --seconds 1.5:
# OpenPalm step 1 + 0.4 + 1.5 s, then three None poses of 1 + 0.4 + 0.75 s each.
REEL = """
name = "enrol_tiny"
description = "OpenPalm, then a V"
duration = 9.6
fps = 30
size = [480, 360]
camera_mirrored = false

[background]
kind = "noise"
color = [110, 104, 98]
seed = 3

[[tracks]]
name = "palm"
source = "images/subhih_handsdataset/open_palm_5/pic00031.jpg"
source_hand = "Right"
gesture = "OpenPalm"
anchor = 9
height = 0.45
keys = [{ t = 0.3, x = 0.55, y = 0.50 }, { t = 2.8, rotate = 4.0 }]

[[tracks]]
name = "peace"
source = "images/subhih_handsdataset/two_fingers_2/2_pic00284.jpg"
source_hand = "Right"
gesture = "None"
anchor = 9
height = 0.45
keys = [{ t = 3.3, x = 0.55, y = 0.55 }, { t = 9.4, rotate = -4.0 }]
"""


def _enrol(*args: str, xdg: Path) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "gesture_teleop.daemon.cli", "enrol", *args, "--no-progress"]
    # one BLAS thread: `make test` runs this beside a real-time test (tests/conftest.py)
    env = {**os.environ, "XDG_DATA_HOME": str(xdg), "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)


@pytest.fixture(scope="module")
def reel(tmp_path_factory, shared_data: Path) -> Path:
    from gesture_teleop.tools.reels.builder import build_reel
    from gesture_teleop.tools.reels.script import load_script

    folder = tmp_path_factory.mktemp("reel")
    script = folder / "enrol_tiny.toml"
    script.write_text(REEL)
    video = folder / "enrol_tiny.avi"
    build_reel(load_script(script), video, data_dir=shared_data)
    return video


@pytest.fixture(scope="module")
def start_weights(tmp_path_factory) -> Path:
    """The shipped weights cut to their first two members (same recipe, features, classes):
    fine-tuning and the None checks cost a third less than with all three, and the
    per-member loop and the ensemble file format are still exercised."""
    from gesture_teleop.daemon.perception.mlp import Ensemble

    shipped = GestureClassifier.load()
    assert len(shipped.model.members) >= 2, "the shipped model is no ensemble any more"
    start = GestureClassifier(
        Ensemble(shipped.model.members[:2]),
        shipped.classes,
        threshold=shipped.threshold,
        mirrored_image=shipped.mirrored_image,
        metadata={**shipped.metadata, "members": 2},
        feature_version=shipped.feature_version,
    )
    path = tmp_path_factory.mktemp("weights") / "start.npz"
    start.save(path)
    return path


def test_enrol_from_a_video_saves_weights_the_operator_flag_loads(
    reel: Path, start_weights: Path, shared_data: Path, tmp_path: Path
) -> None:
    args = ["alice", "--source", str(reel), "--classes", "OpenPalm,None", "--seconds", "1.5",
            "--countdown", "1", "--data", str(shared_data), "--replay-synthetic", "30",
            "--weights", str(start_weights)]  # fmt: skip
    result = _enrol(*args, xdg=tmp_path)
    assert result.returncode in (0, 1), result.stderr
    assert "step 1/4: OpenPalm" in result.stdout and "step 2/4: None" in result.stdout
    summary = json.loads(result.stdout[result.stdout.index("\n{\n") :])
    assert summary["rows"]["OpenPalm"] >= 35 and summary["rows"]["None"] >= 50
    before, attempts = summary["none_before"], summary["attempts"]
    assert before["rows"] > 5000  # the shared None sets
    assert [a["operator_share"] for a in attempts] == [0.3, 0.15, 0.075][: len(attempts)]
    assert all(not a["accepted"] for a in attempts[:-1])  # it stops at the first that passes
    path = tmp_path / "gesture-teleop" / "operators" / "alice.npz"
    if result.returncode == 1:  # refused: None got worse every time, nothing was written
        assert "worse on the shared None sets" in result.stderr and not path.exists()
        assert len(attempts) == 3 and not any(a["accepted"] for a in attempts)
        return
    after = attempts[-1]["none_after"]
    assert attempts[-1]["accepted"] and summary["saved"] == str(path)
    assert after["accuracy"] >= before["accuracy"] and after["ClosedFist"] <= before["ClosedFist"]
    enrolled = GestureClassifier.load(operator="alice")
    start = GestureClassifier.load(start_weights)
    assert enrolled.metadata["operator"] == "alice"
    assert len(enrolled.model.members) == len(start.model.members) == 2
    differs = any(
        not np.array_equal(a.weights[0], b.weights[0])
        for a, b in zip(enrolled.model.members, start.model.members, strict=True)
    )
    assert differs, "fine-tuning changed nothing"


def test_nothing_is_saved_without_hands_or_with_a_bad_name(tmp_path: Path) -> None:
    video = tmp_path / "empty.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (320, 240))
    rng = np.random.default_rng(0)
    for _ in range(60):
        writer.write(rng.integers(0, 255, (240, 320, 3), dtype=np.uint8))
    writer.release()
    result = _enrol("bob", "--source", str(video), "--seconds", "0.3", "--countdown", "0",
                    "--classes", "OpenPalm", xdg=tmp_path)  # fmt: skip
    assert result.returncode == 1
    assert "no hand was seen" in result.stderr
    assert not (tmp_path / "gesture-teleop").exists()
    result = _enrol("../bob", "--source", str(video), xdg=tmp_path)
    assert result.returncode == 2 and "bad operator name" in result.stderr
    result = _enrol("bob", "--source", str(tmp_path / "missing.avi"), xdg=tmp_path)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1

"""`gesture-daemon train`: shared data / CSV / labelled trace + synthetic -> weights, the
same every time (the shipped weights are made by the documented command)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from gesture_teleop.daemon.cli import main
from gesture_teleop.daemon.perception.classifier import (
    DEFAULT_WEIGHTS,
    SEED000_WEIGHTS,
    GestureClassifier,
)
from gesture_teleop.daemon.perception.types import Gesture
from gesture_teleop.training import synth
from gesture_teleop.training.datasets import CLASS_INDEX
from gesture_teleop.training.rules import label_by_rules

KAZUHITO = "csv/kazuhito00/keypoint.csv"


def _small_csv(shared_data: Path, tmp_path: Path) -> Path:
    """Every 20th row of the real Kazuhito00 keypoints (all three labels)."""
    rows = (shared_data / KAZUHITO).read_text().splitlines()[::20]
    path = tmp_path / "keypoint_small.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


def _trace(tmp_path: Path) -> Path:
    """A JSONL trace of synthetic thumbs-up hands in the record format."""
    rng = np.random.default_rng(0)
    lines = []
    while len(lines) < 30:
        px, label = synth.synthesize_one(rng, "thumb")
        if str(label) != "ThumbUp":
            continue
        lm = px / np.array([640.0, 480.0, 640.0])
        hand = {"handedness": "Right", "landmarks": lm.tolist()}
        lines.append(
            json.dumps({"t_ms": 33.3 * len(lines), "image_size": [640, 480], "hands": [hand]})
        )
    path = tmp_path / "thumbs.jsonl"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_train_writes_loadable_deterministic_weights(shared_data, tmp_path, capsys) -> None:
    csv_path, trace = _small_csv(shared_data, tmp_path), _trace(tmp_path)
    args = ["train", "--model", "seed000", "--synthetic-per-class", "40", "--epochs", "8",
            "--roll-copies", "0", "--tilt-copies", "0", "--no-progress", str(csv_path),
            f"ThumbUp={trace}"]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "a.npz")]) == 0
    summary = json.loads(capsys.readouterr().out)
    # every hand once as given and once augmented; the trace's hands are ThumbUp where
    # the image-plane rule agrees (thumb within 40 deg of up), the synthetic ones all
    hands = np.array([json.loads(line)["hands"][0]["landmarks"] for line in
                      trace.read_text().splitlines()]) * [640.0, 480.0, 640.0]  # fmt: skip
    kept = int((label_by_rules(hands, np.full(30, CLASS_INDEX[Gesture.THUMB_UP])) == 4).sum())
    assert summary["samples_per_class"]["ThumbUp"] == 2 * (40 + kept)
    assert summary["augmentation"]["copies"] == 1
    assert main([*args, "--out", str(tmp_path / "b.npz")]) == 0
    a, b = GestureClassifier.load(tmp_path / "a.npz"), GestureClassifier.load(tmp_path / "b.npz")
    (ma,), (mb,) = a.model.members, b.model.members  # seed000: one 64/16/16 MLP
    assert [w.shape[1] for w in ma.weights] == [64, 16, 16, 6] and a.feature_version == 1
    for wa, wb in zip(ma.weights, mb.weights, strict=True):
        np.testing.assert_array_equal(wa, wb)
    assert a.metadata["synthetic_per_class"] == 40


def test_augmentation_and_orientation_rules_can_be_switched_off(
    shared_data, tmp_path, capsys
) -> None:
    csv_path = _small_csv(shared_data, tmp_path)
    base = ["train", "--model", "seed000", "--synthetic-per-class", "0", "--epochs", "1",
            "--roll-copies", "0", "--no-progress", str(csv_path)]  # fmt: skip
    counts = {}
    for name, extra in {
        "plain": ["--augment-copies", "0", "--no-orientation-rules"],
        "rules": ["--augment-copies", "0"],
    }.items():
        assert main([*base, *extra, "--out", str(tmp_path / f"{name}.npz")]) == 0
        counts[name] = json.loads(capsys.readouterr().out)["samples_per_class"]
    rows = (shared_data / KAZUHITO).read_text().splitlines()[::20]
    pointer = 2 * sum(r.startswith("2,") for r in rows)  # each row as recorded and mirrored
    assert counts["plain"]["PointingUp"] == pointer
    assert "None" not in counts["plain"]
    # Kazuhito00 "Pointer" rows point every way: sideways/down ones become None
    assert 0 < counts["rules"]["PointingUp"] < pointer
    assert counts["rules"]["None"] > 0
    assert main([*base, "--augment-copies", "-1", "--out", str(tmp_path / "x.npz")]) == 2
    assert "copies" in capsys.readouterr().err


def test_train_rejects_bad_inputs(tmp_path, capsys) -> None:
    out = str(tmp_path / "w.npz")
    assert main(["train", "--out", out, str(tmp_path / "missing.csv")]) == 2
    assert "not found" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("0,1,2\n")
    assert main(["train", "--out", out, str(bad)]) == 2
    assert "43 columns" in capsys.readouterr().err
    assert main(["train", "--out", out, "--synthetic-per-class", "0"]) == 2
    assert "no training data" in capsys.readouterr().err
    assert not Path(out).exists()


def test_shared_data_training_is_reproducible(shared_data, tmp_path, capsys) -> None:
    """The shipped recipe on the shared data, made small: two runs, identical weights."""
    args = ["train", "--shared-data", str(shared_data), "--model", "ensemble",
            "--synthetic-per-class", "20", "--epochs", "1", "--no-progress"]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "a.npz")]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert main([*args, "--out", str(tmp_path / "b.npz")]) == 0
    a, b = GestureClassifier.load(tmp_path / "a.npz"), GestureClassifier.load(tmp_path / "b.npz")
    assert len(a.model.members) == 3 and a.feature_version == 3
    for ma, mb in zip(a.model.members, b.model.members, strict=True):
        for wa, wb in zip(ma.weights, mb.weights, strict=True):
            np.testing.assert_array_equal(wa, wb)
    assert {"Kazuhito00", "subhih", "kinivi/hand-gesture-recognition-mediapipe"} <= set(
        summary["persons"]
    )
    assert summary["shared_data"] and summary["roll_copies"] == 1
    assert summary["tilt"]["copies"] == 2


def test_shipped_weights_record_the_documented_command() -> None:
    """daemon/perception/*.npz are made by `gesture-daemon train --shared-data
    ../shared/data --model M --out ...` with every other option at its default
    (docs/GESTURES.md); bench/reproduce_weights.py retrains both and compares bytes."""
    for path, model, epochs in (
        (DEFAULT_WEIGHTS, "ensemble", 30),
        (SEED000_WEIGHTS, "seed000", 40),
    ):
        meta = GestureClassifier.load(path).metadata
        assert meta["model"] == model and meta["epochs"] == epochs and meta["shared_data"]
        assert meta["inputs"] == [] and meta["seed"] == 0
        assert meta["synthetic_per_class"] == 2000 and meta["roll_copies"] == 1
        assert meta["augmentation"]["copies"] == 1 and meta["orientation_rules"]
        assert meta["tilt"]["copies"] == 2

"""The committed reels, built from the real photos in ../shared/data, checked with real
MediaPipe (the daemon's HandTracker, VIDEO mode) against their ground-truth sidecars.

Tolerances (fractions of the image size, sqrt(dx^2 + dy^2) with dx in widths, dy in
heights): wrist <= 0.03 and index fingertip <= 0.02 on settled hold frames (a hold's
first 0.2 s left out: VIDEO-mode tracking catching up after a move), wrist <= 0.06 while
moving; mean landmark error <= 0.015 (median per track). Every fourth frame is
tracked (the tracker sees 7.5 fps); detection and handedness >= 97 % of sampled frames,
no hand reported on empty frames. Gestures on hold frames >= 90 % correct with the
shipped classifier.
"""

from __future__ import annotations

import filecmp

import cv2
import numpy as np
import pytest
from gesture_teleop.daemon.perception.models import ensure_models
from gesture_teleop.tools.reels import build_reel, load_script, read_truth
from gesture_teleop.tools.reels.__main__ import main as reels_main
from gesture_teleop.tools.reels.check import check_reel

REELS = ("husky_drive", "stretch_menu")
STRIDE = 4


@pytest.fixture(scope="module")
def built(tmp_path_factory, shared_data):
    out = tmp_path_factory.mktemp("reels")
    results = {}
    for name in REELS:
        results[name] = build_reel(load_script(name), out / f"{name}.avi", data_dir=shared_data)
    return results


@pytest.fixture(scope="module")
def checks(built):
    model = ensure_models(allow_fetch=True).hand
    return {
        name: check_reel(
            result.video, result.truth, hand_model=model, stride=STRIDE, classify=_classifier()
        )
        for name, result in built.items()
    }


def _classifier():
    from gesture_teleop.daemon.perception.classifier import GestureClassifier, GestureModelError

    try:
        return GestureClassifier.load(mirrored_image=False).classify
    except GestureModelError:
        return None


@pytest.mark.parametrize("name", REELS)
def test_build_is_deterministic_and_reads_back(name, built, tmp_path, shared_data):
    first = built[name]
    again = build_reel(load_script(name), tmp_path / f"{name}.avi", data_dir=shared_data)
    assert filecmp.cmp(first.video, again.video, shallow=False), "video bytes differ"
    assert first.truth.read_text() == again.truth.read_text()
    truth = read_truth(first.truth)
    capture = cv2.VideoCapture(str(first.video))
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(30.0)
    count = 0
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        assert frame.shape == (480, 640, 3)
        count += 1
    capture.release()
    assert count == truth.n_frames == load_script(name).n_frames
    assert truth.size == (640, 480) and truth.daemon_mirror is False


@pytest.mark.parametrize("name", REELS)
def test_mediapipe_finds_the_scripted_hands(name, checks, built):
    check = checks[name]
    truth = read_truth(built[name].truth)
    print(check.summary())
    holds = set(truth.hold_frames(settle=0.2))
    moving = {f.index for f in truth.frames if any(h.moving for h in f.hands)}
    for track in check.tracks.values():
        assert track.expected > 0
        assert track.detection_rate >= 0.97, track
        assert track.handedness_rate >= 0.97, track
        assert np.median(track.landmark_errors) <= 0.015, track.track
    assert check.false_hands == 0 and check.empty_frames > 0
    assert check.errors("wrist", holds).max() <= 0.03
    assert check.errors("tip", holds).max() <= 0.02
    if moving:
        assert check.errors("wrist", moving).max() <= 0.06


@pytest.mark.parametrize("name", REELS)
def test_classifier_reads_the_intended_gesture_on_holds(name, checks):
    check = checks[name]
    if not check.classified:
        pytest.skip("gesture check pending: no trained gesture weights (gesture_ensemble.npz)")
    for track in check.tracks.values():
        assert track.hold_frames > 0
        assert track.gesture_rate >= 0.90, (track.track, track.hold_gesture_ok, track.hold_frames)


CUSTOM_SCRIPT = """
name = "one_palm"
duration = 1.0
[[tracks]]
name = "palm"
source = "images/subhih_handsdataset/open_palm_5/pic00031.jpg"
source_hand = "Right"
gesture = "OpenPalm"
keys = [{ t = 0.2, x = 0.5, y = 0.8, height = 0.4 }, { t = 0.8, y = 0.7 }]
"""


def test_cli_builds_a_script_file_and_reports_errors(tmp_path, shared_data, capsys):
    script = tmp_path / "one_palm.toml"
    script.write_text(CUSTOM_SCRIPT)
    out = tmp_path / "palm.mp4"
    assert reels_main(["build", str(script), "--out", str(out), "--data", str(shared_data)]) == 0
    truth = read_truth(tmp_path / "palm.truth.json")
    assert [len(f.hands) for f in truth.frames] == [0] * 6 + [1] * 18 + [0] * 6
    capture = cv2.VideoCapture(str(out))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == truth.n_frames == 30
    capture.release()
    assert reels_main(["build", "nope", "--out", str(tmp_path / "x.avi")]) == 2
    assert "unknown reel 'nope'" in capsys.readouterr().err
    assert reels_main(["build", str(script), "--out", str(tmp_path / "x.mkv")]) == 2
    assert "output must end in one of" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert reels_main(["build", str(script), "--out", str(out), "--data", str(empty)]) == 2
    assert "source photo missing" in capsys.readouterr().err


def test_ensure_reel_caches_by_content(tmp_path, shared_data):
    from gesture_teleop.tools.reels import ensure_reel

    script = tmp_path / "one_palm.toml"
    script.write_text(CUSTOM_SCRIPT)
    cache = tmp_path / "cache"
    first = ensure_reel(script, cache_dir=cache, data_dir=shared_data)
    again = ensure_reel(script, cache_dir=cache, data_dir=shared_data)
    assert first.seconds > 0 and again.seconds == 0.0
    assert (again.video, again.truth) == (first.video, first.truth)
    script.write_text(CUSTOM_SCRIPT.replace("y = 0.7", "y = 0.6"))
    changed = ensure_reel(script, cache_dir=cache, data_dir=shared_data)
    assert changed.video != first.video and changed.seconds > 0
    assert sorted(p.name for p in cache.iterdir() if p.name.startswith(".")) == []


MIRRORED_SCRIPT = """
name = "mirrored_pair"
duration = 1.2
camera_mirrored = true
[[tracks]]
name = "right_palm"
source = "images/subhih_handsdataset/open_palm_5/pic00031.jpg"
source_hand = "Right"
gesture = "OpenPalm"
keys = [{ t = 0.0, x = 0.3, y = 0.85, height = 0.4 }, { t = 1.2 }]
[[tracks]]
name = "left_palm"
source = "images/subhih_handsdataset/open_palm_5/pic00031.jpg"
source_hand = "Right"
flip = true
gesture = "OpenPalm"
keys = [{ t = 0.0, x = 0.7, y = 0.85, height = 0.4 }, { t = 1.2 }]
"""


def test_flip_and_mirrored_camera_give_the_stated_handedness(tmp_path, shared_data):
    # A right palm and its mirror image (a left palm), filmed by a mirroring camera: raw
    # MediaPipe must name each the other hand, and the tracker with --mirror the right one.
    script = tmp_path / "mirrored_pair.toml"
    script.write_text(MIRRORED_SCRIPT)
    result = build_reel(load_script(script), tmp_path / "pair.avi", data_dir=shared_data)
    truth = read_truth(result.truth)
    assert truth.camera_mirrored and truth.daemon_mirror
    labels = {h.track: (h.operator_hand, h.mediapipe_label) for h in truth.frames[0].hands}
    assert labels == {"right_palm": ("Right", "Left"), "left_palm": ("Left", "Right")}
    # Keys place hands in the un-mirrored scene (right hand on the image's left); the
    # mirrored frame shows the operator's right hand on the image's right.
    assert truth.frames[0].hand("Right").wrist[0] > 0.5 > truth.frames[0].hand("Left").wrist[0]
    check = check_reel(result.video, truth, hand_model=ensure_models().hand, stride=2)
    for track in check.tracks.values():
        assert track.detection_rate == 1.0 and track.handedness_rate == 1.0, check.summary()
        assert np.median(track.landmark_errors) <= 0.015

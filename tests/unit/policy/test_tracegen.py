"""The trace generator: known paths and angles, the JSONL format, the real-shape fixture,
and `gesture-daemon calibrate` on a generated trace."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from gesture_teleop.daemon.cli import main as daemon_main
from gesture_teleop.daemon.policy import load_profile_config
from gesture_teleop.daemon.policy.geometry import finger_flexions, palm_centre
from gesture_teleop.tools.tracegen import (
    SHAPES,
    HandSpec,
    PoseSpec,
    Trace,
    blend,
    read_jsonl,
)
from gesture_teleop.tools.tracegen.derive import main as derive_main
from gesture_teleop.tools.tracegen.gestures import SHAPES_FILE

from tests.unit.policy.policy_helpers import G


def test_palm_centre_and_anchor_follow_the_path_exactly():
    trace = Trace(fps=10)
    trace.move(1.0, right=HandSpec(G.OPEN_PALM, (0.2, 0.3), (0.6, 0.7)))
    trace.move(1.0, left=HandSpec(G.POINTING_UP, (0.5, 0.5), (0.3, 0.5), anchor=8))
    obs = trace.observations()
    assert len(obs) == 20 and obs[-1].t == pytest.approx(1.9)
    for k in range(10):
        u = k / 10
        assert palm_centre(obs[k].hands[0].landmarks) == pytest.approx(
            (0.2 + 0.4 * u, 0.3 + 0.4 * u)
        )
        tip = obs[10 + k].hands[0].landmarks[8, :2]
        assert tip == pytest.approx((0.5 - 0.2 * u, 0.5))
        assert obs[10 + k].hands[0].handedness == "Left" and not obs[10 + k].hands[1:]


@pytest.mark.parametrize("gesture", list(SHAPES))
def test_kinematic_hand_flexions_are_the_given_angles(gesture):
    shape = SHAPES[gesture]
    for side in ("Left", "Right"):
        assert finger_flexions(shape.world(side)) == pytest.approx(shape.flexions, abs=1e-9)
    mid = blend(0.5).flexions
    lo, hi = SHAPES[G.OPEN_PALM].flexions, SHAPES[G.CLOSED_FIST].flexions
    assert mid == pytest.approx(tuple((a + b) / 2 for a, b in zip(lo, hi, strict=True)))


def test_kinematic_shapes_match_the_reference():
    """World landmarks of every gesture shape, as tracegen gave them before its hand model
    was merged into training/handmodel.py."""
    reference = np.load(Path(__file__).with_name("tracegen_shapes_reference.npz"))
    assert sorted(reference.files) == sorted(str(g) for g in SHAPES)
    for gesture, shape in SHAPES.items():
        np.testing.assert_allclose(shape.world("Right"), reference[str(gesture)], atol=1e-12)


def test_pose_spec_sets_the_elbow_angle():
    trace = Trace()
    trace.hold(0.1, pose=PoseSpec(45.0, 120.0))
    pose = trace.observations()[0].pose
    assert pose.shape == (33, 4)
    aspect = 640 / 480
    s, e, w = (pose[i, :2] * (aspect, 1) for i in (12, 14, 16))
    u, v = s - e, w - e
    angle = math.degrees(math.acos(np.dot(u, v) / np.linalg.norm(u) / np.linalg.norm(v)))
    assert angle == pytest.approx(120.0, abs=1e-6)


def test_jsonl_round_trip_and_the_project_trace_source(tmp_path):
    trace = Trace()
    trace.move(0.3, right=HandSpec(G.FINGER_GUN, (0.6, 0.5), (0.7, 0.4)),
               left=HandSpec(G.CLOSED_FIST, (0.3, 0.5), with_world=False),
               pose=PoseSpec(90, 150))  # fmt: skip
    path = trace.write_jsonl(tmp_path / "trace.jsonl")
    first = json.loads(path.read_text().splitlines()[0])
    assert set(first) >= {"t_ms", "hands", "pose"}
    assert len(first["hands"][0]["landmarks"]) == 21 and "world_landmarks" not in first["hands"][0]
    back = read_jsonl(path)
    for a, b in zip(trace.observations(), back, strict=True):
        assert a.t == pytest.approx(b.t)
        for ha, hb in zip(a.hands, b.hands, strict=True):
            assert ha.handedness == hb.handedness and ha.gesture == hb.gesture
            assert np.allclose(ha.landmarks, hb.landmarks, atol=1e-6)
    from gesture_teleop.daemon.sources.trace import TraceSource

    with TraceSource(str(path)) as source:
        replayed = list(source)
    assert len(replayed) == len(back)
    assert np.allclose(replayed[-1].hands[0].landmarks, back[-1].hands[0].landmarks, atol=1e-6)


def test_committed_fixture_is_what_derive_produces(shared_data, tmp_path):
    out = tmp_path / "shapes.json"
    assert derive_main(["--data", str(shared_data), "--out", str(out)]) == 0
    assert json.loads(out.read_text()) == json.loads(SHAPES_FILE.read_text())
    assert SHAPES_FILE.stat().st_size < 100_000


def calibration_trace(tmp_path, closures):
    trace = Trace()
    for closure in closures:
        trace.hold(0.1, right=HandSpec(G.NONE, (0.6, 0.5), shape=blend(closure)))
    return trace.write_jsonl(tmp_path / "calibrate.jsonl")


def test_calibrate_command_records_open_and_fist(tmp_path, capsys):
    closures = [0.5 - 0.5 * math.cos(2 * math.pi * k / 40) for k in range(120)]  # 3 open/close
    source = calibration_trace(tmp_path, closures)
    out = tmp_path / "cal.toml"
    assert daemon_main(["calibrate", "--source", str(source), "--out", str(out)]) == 0
    config = load_profile_config("kinova_rh8d", {"calibration_file": str(out)})
    open_truth = SHAPES[G.OPEN_PALM].flexions
    fist_truth = SHAPES[G.CLOSED_FIST].flexions
    assert config.calibration.open == pytest.approx(open_truth, abs=0.05)
    assert config.calibration.fist == pytest.approx(fist_truth, abs=0.05)
    assert "wrote" in capsys.readouterr().out


def test_calibrate_refuses_a_hand_that_never_closes(tmp_path, capsys):
    source = calibration_trace(tmp_path, [0.0] * 30)
    assert daemon_main(["calibrate", "--source", str(source), "--out", str(tmp_path / "x")]) == 1
    assert "full fist" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_the_shipped_classifier_agrees_with_the_scripted_labels():
    """Traces replayed through the daemon (HIL) are classified by the real MLP, not by the
    scripted label: the kinematic shapes must look like their classes to it."""
    from gesture_teleop.daemon.perception.classifier import GestureClassifier

    classifier = GestureClassifier.load()
    rng = np.random.default_rng(7)
    for gesture in SHAPES:
        for side in ("Left", "Right"):
            for _ in range(5):
                x, y = rng.uniform(0.25, 0.75, 2)
                trace = Trace().hold(1 / 30, **{side.lower(): HandSpec(gesture, (x, y),
                                                 scale=rng.uniform(1.5, 3.0))})  # fmt: skip
                hand = trace.observations()[0].hands[0]
                assert classifier.classify(hand)[0] == gesture, (gesture, side)

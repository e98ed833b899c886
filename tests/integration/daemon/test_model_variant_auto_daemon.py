"""`gesture-daemon run --model-variant auto` picks a variant on the first frames, logs it
and reports it in STATUS=; bad values exit 2 with one line and send nothing."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

VIDEO = "videos/mediapipe_samples/hand_landmarker_android_test_video.mp4"  # 25 fps, 8 s


def test_auto_picks_logs_and_reports_a_variant(start_daemon, shared_data) -> None:
    daemon = start_daemon("--source", str(shared_data / VIDEO), "--profile", "kinova_rh8d",
                          "--model-variant", "auto")  # fmt: skip
    daemon.notify.wait_for("READY=1", timeout=60)
    _, err = daemon.proc.communicate(timeout=90)
    assert daemon.proc.returncode == 0, err
    chosen = re.search(r"model variant auto: (full|lite) \(median frame full ([\d.]+) ms", err)
    assert chosen, err
    assert "model=auto" in err  # the running line, before the probe
    statuses = daemon.notify.texts("STATUS=")
    assert any(f"model={chosen.group(1)}" in s for s in statuses), statuses


@pytest.mark.parametrize(
    ("args", "env", "message"),
    [
        (["--model-variant", "bogus"], {}, "invalid choice: 'bogus'"),
        ([], {"GESTURE_TELEOP_PERCEPTION_MODEL_VARIANT": "fast"}, "perception.model_variant"),
        (["--model-variant", "auto", "--hand-model", "HAND"], {}, "not with hand_model"),
    ],
)
def test_bad_variants_exit_2(start_daemon, shared_data, model_paths_dir, args, env, message):
    args = [str(model_paths_dir / "hand_landmarker_full.task") if a == "HAND" else a
            for a in args]  # fmt: skip
    daemon = start_daemon("--source", str(shared_data / VIDEO), *args, env=env, notify=False)
    _, err = daemon.proc.communicate(timeout=60)
    assert daemon.proc.returncode == 2, err
    assert message in err
    assert "Traceback" not in err
    assert not daemon.log_path.exists() or daemon.log_path.stat().st_size == 0


@pytest.fixture
def model_paths_dir() -> Path:
    from gesture_teleop.daemon.perception.models import ensure_models

    return ensure_models(allow_fetch=False).hand.parent

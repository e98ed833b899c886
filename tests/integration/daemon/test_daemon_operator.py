"""`--operator NAME` / `perception.operator`: the daemon loads an enrolled operator's
weights from $XDG_DATA_HOME/gesture-teleop/operators/NAME.npz; a missing, broken or
badly named one is a config error (exit 2, one line, nothing sent)."""

from __future__ import annotations

import shutil
import signal
from pathlib import Path

from gesture_teleop.daemon.perception.classifier import DEFAULT_WEIGHTS
from gesture_teleop.protocol.messages import BaseVelocity


def _operators(tmp_path: Path) -> Path:
    folder = tmp_path / "xdg" / "gesture-teleop" / "operators"
    folder.mkdir(parents=True)
    return folder


def test_bad_operator_exits_2_and_sends_nothing(start_daemon, husky_trace, tmp_path) -> None:
    folder = _operators(tmp_path)
    (folder / "broken.npz").write_bytes(b"not a weights file")
    env = {"XDG_DATA_HOME": str(tmp_path / "xdg")}
    cases = [
        (["--operator", "ghost"], {}, "not enrolled"),
        (["--operator", "../etc"], {}, "perception.operator"),
        (["--operator", "broken"], {}, "cannot read gesture weights"),
        ([], {"GESTURE_TELEOP_PERCEPTION_OPERATOR": "ghost"}, "not enrolled"),
    ]
    for args, extra, text in cases:
        daemon = start_daemon(
            "--source", str(husky_trace), *args, env={**env, **extra}, notify=False
        )
        _, err = daemon.proc.communicate(timeout=30)
        assert daemon.proc.returncode == 2, (args, err)
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and text in lines[0], (args, err)
        assert "perception.operator" in lines[0]
        assert not daemon.log_path.exists(), f"{args}: something was sent"


def test_enrolled_operator_runs(start_daemon, husky_trace, tmp_path) -> None:
    shutil.copy(DEFAULT_WEIGHTS, _operators(tmp_path) / "alice.npz")
    daemon = start_daemon(
        "--source", str(husky_trace), "--operator", "alice",
        env={"XDG_DATA_HOME": str(tmp_path / "xdg")},
    )  # fmt: skip
    daemon.notify.wait_for("READY=1", timeout=20)
    code, _, err = daemon.stop(signal.SIGTERM)
    assert code == 0, err
    assert daemon.messages(BaseVelocity)

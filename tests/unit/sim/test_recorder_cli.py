"""`gesture-sim` recording flags: bad ones exit 2 with one line naming the problem, before
anything starts."""

from __future__ import annotations

import pytest
from gesture_teleop.sim_endpoint.cli import main


def run(capsys, *argv):
    with pytest.raises(SystemExit) as info:
        main(["--transport", "inproc", "--robot", "husky_vx300", *argv])
    err = capsys.readouterr().err.strip().splitlines()
    return info.value.code, err[-1]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (("--record-dataset", "{tmp}/ds"), "needs --task"),
        (("--task", "lift it"), "--task needs --record-dataset"),
        (("--record-dataset", "{tmp}/full", "--task", "x"), "exists and is not empty"),
        (("--record-mcap", "{tmp}/s.mcap", "--record-fps", "7"), "must divide the physics rate"),
        (("--record-mcap", "{tmp}/s.mcap", "--record-image-size", "big"), "WIDTHxHEIGHT"),
        (("--record-mcap", "{tmp}/s.mcap", "--record-image-size", "161x120"), "must be even"),
        (("--record-mcap", "{tmp}/s.mcap", "--episode-timeout", "0"), "timeout_s must be > 0"),
        (("--record-mcap", "{tmp}"), "is a directory"),
    ],
)
def test_bad_recording_flags_exit_2_with_one_line(capsys, tmp_path, argv, expected):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    code, line = run(capsys, *(a.format(tmp=tmp_path) for a in argv))
    assert code == 2
    assert expected in line and line.startswith("gesture-sim: ")  # common/errors.py form

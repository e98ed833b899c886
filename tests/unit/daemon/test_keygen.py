"""`gesture-daemon keygen`: a private 32-byte key; refuses to overwrite; one-line errors."""

from __future__ import annotations

import stat

from gesture_teleop.daemon.cli import main
from gesture_teleop.protocol.authority import load_key


def test_keygen_writes_refuses_to_overwrite_and_forces(tmp_path, capsys) -> None:
    path = tmp_path / "gesture-teleop.key"
    assert main(["keygen", str(path)]) == 0
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    first = load_key(path)
    capsys.readouterr()
    assert main(["keygen", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists" in err[0] and "--force" in err[0]
    assert load_key(path) == first  # untouched
    assert main(["keygen", str(path), "--force"]) == 0
    assert load_key(path) != first


def test_keygen_usage_errors_are_one_line_exit_2(tmp_path, capsys) -> None:
    for path, words in ((tmp_path / "no" / "k", "no such folder"), (tmp_path, "is a folder")):
        assert main(["keygen", str(path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err

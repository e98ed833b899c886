"""Where a reel's photos come from: the data folder is given (``data_dir``/``--data``) or
named by ``$GESTURE_TELEOP_DATA``, never guessed from where the module is installed."""

from __future__ import annotations

from pathlib import Path

import pytest
from gesture_teleop.tools.reels.__main__ import main as reels_main
from gesture_teleop.tools.reels.sources import DATA_DIR_ENV, ReelDataError, default_data_dir


def test_without_a_data_folder_the_error_says_how_to_give_one(monkeypatch) -> None:
    monkeypatch.delenv(DATA_DIR_ENV, raising=False)
    with pytest.raises(ReelDataError, match=r"give --data DIR .* set \$GESTURE_TELEOP_DATA"):
        default_data_dir()


def test_the_environment_names_the_folder(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv(DATA_DIR_ENV, str(tmp_path))
    assert default_data_dir() == tmp_path
    monkeypatch.setenv(DATA_DIR_ENV, str(tmp_path / "nope"))
    with pytest.raises(ReelDataError, match="not a folder"):
        default_data_dir()


def test_build_without_a_data_folder_is_one_line_and_exit_2(monkeypatch, tmp_path, capsys):
    monkeypatch.delenv(DATA_DIR_ENV, raising=False)
    assert reels_main(["build", "husky_drive", "--out", str(tmp_path / "x.avi")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: no shared data folder"), err
    assert not (tmp_path / "x.avi").exists()

"""Landmark rows in the CSV forms people bring: Kazuhito00's and an x0..y20 header."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gesture_teleop.daemon.perception.keypoint_rows import (
    COORD_COLUMNS,
    KeypointFileError,
    read_keypoint_rows,
    row_handedness,
)

KAZUHITO = "csv/kazuhito00/keypoint.csv"


def test_kazuhito_rows_are_read_as_recorded(shared_data: Path, tmp_path: Path) -> None:
    lines = (shared_data / KAZUHITO).read_text().splitlines()[:5]
    path = tmp_path / "k.csv"
    path.write_text("\n".join(lines) + "\n")
    rows = list(read_keypoint_rows(path))
    assert [r.row for r in rows] == [0, 1, 2, 3, 4]
    first = [float(v) for v in lines[0].split(",")]
    np.testing.assert_array_equal(rows[0].points, np.array(first[1:]).reshape(21, 2))
    assert rows[0].label == lines[0].split(",")[0] and not rows[0].error


def test_header_form_ignores_other_columns(tmp_path: Path) -> None:
    xy = np.arange(42, dtype=float).reshape(21, 2) / 100
    header = ["id", *reversed(COORD_COLUMNS), "note"]  # any column order
    values = {c: xy[int(c[1:]), "xy".index(c[0])] for c in COORD_COLUMNS}
    line = ["7", *(f"{values[c]}" for c in reversed(COORD_COLUMNS)), "hello, world"]
    path = tmp_path / "h.csv"
    path.write_text(",".join(header) + "\n" + ",".join(line[:-1]) + ',"hello, world"\n')
    (row,) = list(read_keypoint_rows(path))
    np.testing.assert_allclose(row.points, xy)
    assert row.fields == {"id": "7", "note": "hello, world"}


def test_a_broken_row_gets_an_error_and_the_rest_is_read(tmp_path: Path) -> None:
    good = "0," + ",".join(["0.5"] * 42)
    path = tmp_path / "mixed.csv"
    path.write_text("\n".join([good, "0,1,2", "1," + ",".join(["x"] * 42), good, ""]) + "\n")
    rows = list(read_keypoint_rows(path))
    assert [r.row for r in rows] == [0, 1, 2, 3]
    assert rows[0].points is not None and rows[3].points is not None
    assert rows[1].points is None and "43 columns" in rows[1].error
    assert rows[2].points is None and "x0 is not a number" in rows[2].error
    nan = tmp_path / "nan.csv"
    nan.write_text("0," + ",".join(["nan"] + ["0"] * 41) + "\n")
    assert "not finite" in next(read_keypoint_rows(nan)).error


def test_file_level_errors(tmp_path: Path) -> None:
    with pytest.raises(KeypointFileError, match="No such file"):
        list(read_keypoint_rows(tmp_path / "missing.csv"))
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(KeypointFileError, match="empty"):
        list(read_keypoint_rows(empty))
    partial = tmp_path / "partial.csv"
    partial.write_text("x0,y0,x1\n1,2,3\n")
    with pytest.raises(KeypointFileError, match="lacks columns"):
        list(read_keypoint_rows(partial))
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81" * 10)
    with pytest.raises(KeypointFileError, match="not a text"):
        list(read_keypoint_rows(binary))


def test_handedness_of_a_palm_facing_the_camera() -> None:
    """Palm to the camera, fingers up, thumb on the image's right: MediaPipe's "Right"."""
    hand = np.zeros((21, 2))
    hand[5], hand[17] = (0.3, -0.8), (-0.3, -0.7)  # index knuckle right of the little one
    assert row_handedness(hand) == "Right"
    mirrored = hand * [-1.0, 1.0]
    assert row_handedness(mirrored) == "Left"
    turned = -hand  # upside down (a rotation, not a mirror): still the same hand
    assert row_handedness(turned) == "Right"

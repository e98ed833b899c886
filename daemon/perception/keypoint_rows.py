"""Landmark rows in the CSV forms people bring (Kazuhito00's keypoint.csv and friends).

Two forms, told apart by the first line:

- **Kazuhito00 keypoint rows**, no header: a label column (ignored here), then 42
  numbers, 21 (x, y) relative to the wrist and divided by the largest absolute value,
  from a mirrored webcam, z unknown;
- **a header** naming ``x0,y0,...,x20,y20`` (in any order, other columns kept as
  ``fields`` and otherwise ignored).

:func:`read_keypoint_rows` yields one :class:`KeypointRow` per data row (0-based, the
header is not a row); a row that cannot be parsed carries an ``error`` instead of
points, and the rows after it are still read.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

COORD_COLUMNS = tuple(f"{a}{i}" for i in range(21) for a in "xy")
KAZUHITO_COLUMNS = 1 + len(COORD_COLUMNS)


class KeypointFileError(ValueError):
    """The file as a whole cannot be read as keypoint rows (missing, empty, binary)."""


@dataclass(slots=True)
class KeypointRow:
    row: int  # 0-based data row
    points: np.ndarray | None  # (21, 2) x, y as given, or None if the row is broken
    error: str = ""
    fields: dict[str, str] = field(default_factory=dict)  # other columns (header form)
    label: str = ""  # the first column of the headerless form


def _numbers(cells: list[str]) -> np.ndarray:
    """21 (x, y) from 42 cells in COORD_COLUMNS order."""
    values = []
    for name, cell in zip(COORD_COLUMNS, cells, strict=True):
        try:
            v = float(cell)
        except ValueError:
            raise ValueError(f"{name} is not a number: {cell.strip()[:40]!r}") from None
        if not math.isfinite(v):
            raise ValueError(f"{name} is not finite: {cell.strip()!r}")
        values.append(v)
    return np.array(values).reshape(21, 2)


def _is_header(cells: list[str]) -> bool:
    names = {c.strip() for c in cells}
    return {"x0", "y0"} <= names


def read_keypoint_rows(path: Path | str) -> Iterator[KeypointRow]:
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            lines = list(csv.reader(f))
    except OSError as e:
        raise KeypointFileError(f"{path}: {e.strerror or e}") from None
    except (UnicodeDecodeError, csv.Error) as e:
        raise KeypointFileError(f"{path}: not a text CSV file ({e})") from None
    if not lines:
        raise KeypointFileError(f"{path}: empty file")
    header: list[str] | None = None
    if _is_header(lines[0]):
        header = [c.strip() for c in lines[0]]
        missing = [c for c in COORD_COLUMNS if c not in header]
        if missing:
            raise KeypointFileError(f"{path}: header lacks columns {', '.join(missing[:4])}")
        lines = lines[1:]
    for row, cells in enumerate(line for line in lines if any(c.strip() for c in line)):
        if header is None:
            if len(cells) != KAZUHITO_COLUMNS:
                yield KeypointRow(row, None, f"expected {KAZUHITO_COLUMNS} columns (a label, "
                                  f"then 21 x,y), got {len(cells)}")  # fmt: skip
                continue
            try:
                yield KeypointRow(row, _numbers(cells[1:]), label=cells[0].strip())
            except ValueError as e:
                yield KeypointRow(row, None, str(e), label=cells[0].strip())
            continue
        if len(cells) != len(header):
            yield KeypointRow(row, None, f"expected {len(header)} columns, got {len(cells)}")
            continue
        named = dict(zip(header, cells, strict=True))
        others = {k: v for k, v in named.items() if k not in COORD_COLUMNS}
        try:
            points = _numbers([named[c] for c in COORD_COLUMNS])
        except ValueError as e:
            yield KeypointRow(row, None, str(e), fields=others)
            continue
        yield KeypointRow(row, points, fields=others)


def row_handedness(points: np.ndarray) -> str:
    """The label Kazuhito00's recorder (MediaPipe on the mirrored webcam image) gives a
    hand whose palm faces the camera: ``Right`` when, going round the palm from the
    wrist, the index knuckle comes before the little finger's clockwise on screen (a
    palm shown with the thumb on the image's right). The rows do not record it; with
    the back of the hand to the camera this reads the other hand. The gesture does not
    depend on it (the 2D mode reads both chiralities)."""
    p = np.asarray(points, float)
    a, b = p[5, :2] - p[0, :2], p[17, :2] - p[0, :2]
    return "Right" if a[0] * b[1] - a[1] * b[0] < 0 else "Left"

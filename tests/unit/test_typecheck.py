"""The type checker of `make lint` (tools/typecheck.py, [tool.mypy] in pyproject.toml):
strict where it must be, and a baseline that only shrinks."""

from __future__ import annotations

import os
import tomllib
from collections import Counter
from pathlib import Path

import pytest
from gesture_teleop.tools import typecheck

ROOT = Path(__file__).resolve().parents[2]
UNTYPED = "def double(x):\n    return 2 * x\n"


def _mypy(tree: Path, module: str) -> str:
    from mypy import api

    env = os.environ.get("MYPYPATH")
    os.environ["MYPYPATH"] = str(tree)
    try:
        args = ["--config-file", str(ROOT / "pyproject.toml"), "--cache-dir", os.devnull]
        stdout, _, _ = api.run([*args, "-m", module])
    finally:
        if env is None:
            os.environ.pop("MYPYPATH", None)
        else:
            os.environ["MYPYPATH"] = env
    return stdout


def test_protocol_and_common_are_strict_and_the_rest_is_not(tmp_path: Path) -> None:
    for package in ("protocol", "common", "daemon"):
        folder = tmp_path / "gesture_teleop" / package
        folder.mkdir(parents=True)
        (folder / "__init__.py").write_text("")
        (folder / "untyped.py").write_text(UNTYPED)
    for package in ("protocol", "common"):
        out = _mypy(tmp_path, f"gesture_teleop.{package}.untyped")
        assert "[no-untyped-def]" in out, out
    assert "no-untyped-def" not in _mypy(tmp_path, "gesture_teleop.daemon.untyped")


def test_every_package_of_both_projects_is_checked() -> None:
    folders = typecheck.package_folders()
    for project in (ROOT, ROOT / "tools"):
        config = tomllib.loads((project / "pyproject.toml").read_text())
        assert set(config["tool"]["setuptools"]["package-dir"]) <= set(folders)
    assert folders["gesture_teleop.tools"] == ROOT / "tools"


def test_the_baseline_names_no_strict_module_and_keys_drop_line_numbers() -> None:
    line = 'daemon/x.py:12: error: Item "None" has no attribute "y"  [union-attr]'
    assert (
        typecheck.baseline_key(line) == 'daemon/x.py: [union-attr] Item "None" has no attribute "y"'
    )
    assert typecheck.baseline_key("daemon/x.py:3: note: See this") is None
    baseline = typecheck.read_baseline()
    assert sum(baseline.values()) > 0
    assert not [key for key in baseline if key.startswith(typecheck.STRICT)]
    assert isinstance(baseline, Counter)


def _probe(tmp_path: Path, source: str) -> dict[str, Path]:
    """A one-module package ``gesture_teleop.typecheck_probe`` holding ``source``."""
    folder = tmp_path / "probe"
    folder.mkdir(exist_ok=True)
    (folder / "__init__.py").write_text("")
    (folder / "mod.py").write_text(source)
    return {"gesture_teleop.typecheck_probe": folder}


def _check(tmp_path: Path, source: str, baseline: str, capsys: pytest.CaptureFixture[str]):
    (tmp_path / "baseline.txt").write_text(baseline)
    status = typecheck.main(
        ["--cache-dir", str(tmp_path / "cache")],
        folders=_probe(tmp_path, source),
        baseline_file=tmp_path / "baseline.txt",
        tree=tmp_path / "tree",
    )
    return status, capsys.readouterr().out


BAD = 'count: int = "three"\n'
MESSAGE = 'Incompatible types in assignment (expression has type "str", variable has type "int")'


def test_a_new_type_error_fails_with_its_file_and_line(tmp_path: Path, capsys) -> None:
    status, out = _check(tmp_path, BAD, "", capsys)
    assert status == 1
    assert "probe/mod.py:1: error: Incompatible types in assignment" in out, out
    assert "typecheck: 1 new error(s), 0 known (baseline), 0 fixed" in out


def test_a_baselined_error_passes_and_a_fixed_one_must_leave_the_baseline(
    tmp_path: Path, capsys
) -> None:
    status, out = _check(tmp_path, BAD, "", capsys)
    key = next(typecheck.baseline_key(x) for x in out.splitlines() if ": error:" in x)
    assert key is not None and key.endswith("probe/mod.py: [assignment] " + MESSAGE)
    assert _check(tmp_path, BAD, key + "\n", capsys)[0] == 0
    assert _check(tmp_path, BAD + BAD.replace("count", "total"), key + "\n", capsys)[0] == 1
    status, out = _check(tmp_path, "count: int = 3\n", key + "\n", capsys)
    assert status == 1 and "fixed, delete from" in out and key in out


def test_the_tree_has_no_type_error_beyond_the_baseline(capsys) -> None:
    status = typecheck.main([])
    out = capsys.readouterr().out
    assert status == 0, out

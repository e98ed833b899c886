"""The repo folders install under one namespace; every package folder must be listed."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("project", [ROOT, ROOT / "tools"], ids=["gesture-teleop", "tools"])
def test_every_package_folder_is_listed_in_pyproject(project: Path) -> None:
    config = tomllib.loads((project / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = set()
    for prefix, folder in config["package-dir"].items():
        for init in (project / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(project / folder).parts
            found.add(".".join((prefix, *rel)))
    assert found == listed, f"unlisted: {sorted(found - listed)}, stale: {sorted(listed - found)}"


def test_the_dev_tools_are_their_own_distribution_in_the_dev_group_only() -> None:
    """The board's wheel (the root project) never lists gesture_teleop.tools, and only the
    dev group (which deploy/install.sh leaves out with --no-dev) depends on it."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    packages = project["tool"]["setuptools"]["packages"]
    assert not [p for p in packages if p.startswith("gesture_teleop.tools")]
    assert "tools" not in project["tool"]["setuptools"]["package-dir"].values()
    runtime = [*project["project"]["dependencies"]]
    for extra in project["project"]["optional-dependencies"].values():
        runtime += extra
    assert not [r for r in runtime if "gesture-teleop-tools" in r]
    assert "gesture-teleop-tools" in project["dependency-groups"]["dev"]
    assert project["tool"]["uv"]["workspace"]["members"] == ["tools"]


def test_installed_names_are_namespaced(tmp_path: Path) -> None:
    # Run from an unrelated folder so the repo root is not on sys.path.
    code = (
        "import importlib.util as u, gesture_teleop.protocol, gesture_teleop.sim_endpoint;"
        "print(u.find_spec('protocol'), u.find_spec('sim_endpoint'))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["None", "None"]

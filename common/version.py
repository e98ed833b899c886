"""The installed version, for `--version` on both programs."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

DISTRIBUTION = "gesture-teleop"


def installed_version() -> str:
    """The version of the installed distribution (its metadata, not the source tree)."""
    try:
        return version(DISTRIBUTION)
    except PackageNotFoundError:  # run from a source tree that is not installed
        return "unknown (not installed)"


def version_line(program: str) -> str:
    return f"{program} {installed_version()} ({DISTRIBUTION})"

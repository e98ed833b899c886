"""Progress bars (tqdm) for the interactive commands; the service never draws one."""

from __future__ import annotations

import sys
from typing import Any, TextIO

from tqdm import tqdm


def wants_progress(quiet: bool = False, stream: TextIO | None = None) -> bool:
    """A bar only for a person watching: not with -q/--quiet, and only on a terminal."""
    stream = sys.stderr if stream is None else stream
    return not quiet and stream.isatty()


def progress_bar(enabled: bool, **options: Any) -> tqdm[Any]:
    """A tqdm bar on stderr that disappears when done; a no-op unless ``enabled``."""
    return tqdm(disable=not enabled, file=sys.stderr, leave=False, dynamic_ncols=True, **options)

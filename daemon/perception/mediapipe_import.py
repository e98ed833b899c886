"""Import mediapipe without loading the parts of it the daemon never uses.

``import mediapipe`` (1.x) imports every task package at once: audio (which imports
sounddevice), text, and the vision drawing helpers, which import matplotlib.pyplot. On
the 2-vCPU VM that is 1.2 s of a warm start (2.3 s without cached bytecode), about two
thirds of it matplotlib (bench/startup.py, docs/BENCHMARKS.md "Start-up").

:func:`install` puts a meta-path finder in front of the normal ones that hands out those
modules with the standard library's :class:`importlib.util.LazyLoader`: the import system
creates and registers them as usual, but their code runs only when an attribute of them is
first used, so nothing changes for code that does use them.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import sys

#: loaded by ``import mediapipe`` but not needed for hand and pose landmarks
LAZY_MODULES = frozenset(
    {
        "mediapipe.tasks.python.audio",
        "mediapipe.tasks.python.text",
        "mediapipe.tasks.python.vision.drawing_styles",
        "mediapipe.tasks.python.vision.drawing_utils",
    }
)


class _LazyFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path, target=None):
        if fullname not in LAZY_MODULES:
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is None or spec.loader is None:
            return None
        spec.loader = importlib.util.LazyLoader(spec.loader)
        return spec


def install() -> None:
    """Idempotent; effective if it runs before mediapipe is first imported."""
    if not any(isinstance(finder, _LazyFinder) for finder in sys.meta_path):
        sys.meta_path.insert(0, _LazyFinder())

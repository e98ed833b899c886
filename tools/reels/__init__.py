"""Reels: scripted test videos made of real hand photos, with per-frame ground truth.

See docs/REELS.md. Entry points::

    from gesture_teleop.tools.reels import ensure_reel, read_truth
    result = ensure_reel("husky_drive")          # cached build -> BuildResult
    truth = read_truth(result.truth)             # ReelTruth (per-frame hands, segments)
"""

from gesture_teleop.tools.reels.builder import (
    BuildResult,
    build_named,
    build_reel,
    default_cache_dir,
    ensure_reel,
    read_frames,
    render_frame,
)
from gesture_teleop.tools.reels.script import (
    ReelScript,
    ReelScriptError,
    load_script,
    parse_script,
    script_names,
)
from gesture_teleop.tools.reels.sources import ReelDataError, default_data_dir
from gesture_teleop.tools.reels.truth import (
    FrameTruth,
    HandTruth,
    ReelTruth,
    Segment,
    read_truth,
    truth_path_for,
)

__all__ = [
    "BuildResult",
    "FrameTruth",
    "HandTruth",
    "ReelDataError",
    "ReelScript",
    "ReelScriptError",
    "ReelTruth",
    "Segment",
    "build_named",
    "build_reel",
    "default_cache_dir",
    "default_data_dir",
    "ensure_reel",
    "load_script",
    "parse_script",
    "read_frames",
    "read_truth",
    "render_frame",
    "script_names",
    "truth_path_for",
]

"""Helpers for the operator's-frame tests: scripted traces in raw camera coordinates, run
through the whole daemon in process (tests/support/daemon_trace.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from gesture_teleop.tools.tracegen import Trace

from tests.support.daemon_trace import camera_x, run_trace

FACINGS = ("operator", "scene")


def at(x: float, y: float, facing: str) -> tuple[float, float]:
    """A point given in the operator's frame (x to their right), in raw camera coordinates."""
    return (camera_x(x, facing), y)


def mirror_trace(path: Path, out: Path) -> Path:
    """The trace a camera with a mirroring driver would have recorded: every landmark at
    x -> 1 - x (so each hand's chirality flips, as in a mirror), the operator's hand labels
    kept (a mirrored tracker swaps MediaPipe's labels back)."""
    with path.open() as src, out.open("w") as dst:
        for line in src:
            record = json.loads(line)
            for hand in record["hands"]:
                hand["landmarks"] = [[1.0 - x, y, z] for x, y, z in hand["landmarks"]]
                if "world_landmarks" in hand:
                    hand["world_landmarks"] = [[-x, y, z] for x, y, z in hand["world_landmarks"]]
            dst.write(json.dumps(record) + "\n")
    return out


@pytest.fixture
def drive(tmp_path):
    """``drive(trace, profile, facing=..., ...)``: the daemon's commands, one per frame."""
    count = [0]

    def run(trace: Trace | Path, profile: str, **options):
        if isinstance(trace, Trace):
            count[0] += 1
            trace = trace.write_jsonl(tmp_path / f"trace{count[0]}.jsonl")
        return run_trace(trace, profile, **options)

    return run

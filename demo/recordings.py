"""The demo's recordings: each scenario's endpoint writes a LeRobot v3 dataset of the
operator's episode into demo-out/datasets/<scenario>/ (docs/RECORDING.md), summarized here.

To record a scenario: add `sim_record_args(...)` to its `gesture-sim` argv, stop the
endpoint with `STOP_TIMEOUT_S` once its daemon has exited (the recorder ends the episode
and finishes its files on the way out), and print `summary_line(...)`.
"""

from __future__ import annotations

import json
from pathlib import Path

# One take per scenario: a pause in the operator's video (or a daemon slowed down by a busy
# machine) shorter than this stays in the episode; the demo ends it by stopping the endpoint.
END_IDLE_S = 60.0
# The endpoint's shutdown waits for the recorder's worker to catch up and write the files.
STOP_TIMEOUT_S = 90.0
# The demo runs daemon, endpoint and recorder on one 2-core machine: at 15 frames/s the
# recorder's rendering (two cameras on the Kinova) keeps up beside MediaPipe instead of
# building a backlog to render after the take (the default is 30, docs/RECORDING.md).
FPS = 15


def dataset_dir(out: Path, scenario: str) -> Path:
    return out / "datasets" / scenario


def sim_record_args(out: Path, scenario: str, task: str) -> list[str]:
    return [
        "--record-dataset", str(dataset_dir(out, scenario)), "--task", task,
        "--keep-failed", "--episode-end-idle", str(END_IDLE_S), "--record-fps", str(FPS),
    ]  # fmt: skip


def _info(root: Path) -> dict:
    try:
        return json.loads((root / "meta" / "info.json").read_text())
    except (OSError, ValueError):
        return {}


def summary(root: Path) -> dict:
    import pyarrow.parquet as pq

    info = _info(root)
    episodes = []
    path = root / "meta" / "episodes" / "chunk-000" / "file-000.parquet"
    if path.exists():
        columns = ["episode_index", "length", "success", "end_reason", "dropped_frames"]
        episodes = pq.read_table(path, columns=columns).to_pylist()
    features = info.get("features", {})
    return {
        "root": root,
        "episodes": info.get("total_episodes", 0),
        "frames": info.get("total_frames", 0),
        "fps": info.get("fps", 0),
        "cameras": [k.split(".")[-1] for k in features if k.startswith("observation.images.")],
        "per_episode": episodes,
    }


# How each episode ended (sim_endpoint/recorder/episodes.py EndReason), in words
ENDED_BY = {
    "success": "the scene's success check",
    "operator": "the operator's end gesture",
    "timeout": "the episode timeout",
    "estop": "the e-stop",
    "stopped": "the endpoint stopping mid-episode",
}


def summary_line(root: Path) -> str:
    s = summary(root)
    parts = [
        f"episode {e['episode_index']}: {e['length']} frames, "
        f"{'success' if e['success'] else 'failure'} ({e['end_reason']}: ended by "
        f"{ENDED_BY.get(e['end_reason'], e['end_reason'])}), {e['dropped_frames']} dropped"
        for e in s["per_episode"]
    ]
    return (
        f"dataset {root}: {s['episodes']} episode(s), {s['frames']} frames at {s['fps']} fps, "
        f"cameras {', '.join(s['cameras'])}" + ("; " + "; ".join(parts) if parts else "")
    )


def write_summary(out: Path, lines: list[str]) -> Path:
    path = out / "datasets" / "summary.txt"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(line + "\n" for line in lines))
    return path

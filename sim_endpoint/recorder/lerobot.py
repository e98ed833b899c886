"""A LeRobot v3.0 dataset on disk, written episode by episode (pyarrow for parquet, PyAV
for MP4: the `record` extra).

Layout (lerobot/datasets/utils.py, codebase_version v3.0)::

    meta/info.json                          features, shapes, fps, paths, totals
    meta/stats.json                         dataset statistics per feature
    meta/tasks.parquet                      task text -> task_index
    meta/episodes/chunk-000/file-000.parquet one row per episode: length, tasks, where its
                                            rows and video frames are, its statistics,
                                            and ours: success, end_reason, dropped_frames
    data/chunk-CCC/file-FFF.parquet         one row per frame
    videos/observation.images.<cam>/chunk-CCC/file-FFF.mp4

Each kept episode gets its own data file and video files (file index = episode index,
1000 files per chunk), written when the episode ends, and the meta files are rewritten
then (each written to a temporary name and renamed): a recorder killed mid-session leaves
every finished episode loadable. A dropped episode (failed, with keep_failed off) leaves
nothing behind and does not use an episode index.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from gesture_teleop.sim_endpoint.recorder import stats as S
from gesture_teleop.sim_endpoint.recorder.layout import Layout
from gesture_teleop.sim_endpoint.recorder.video import FEATURE_CODEC, VideoSettings, VideoWriter

log = logging.getLogger(__name__)

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
INDEX_FEATURES = ("frame_index", "episode_index", "index", "task_index")


def features(layout: Layout, fps: int, video: VideoSettings) -> dict[str, Any]:
    out: dict[str, Any] = {
        "observation.state": {
            "dtype": "float32",
            "shape": [len(layout.state_names)],
            "names": list(layout.state_names),
        },
        "action": {
            "dtype": "float32",
            "shape": [len(layout.action_names)],
            "names": list(layout.action_names),
        },
    }
    for cam in layout.cameras:
        out[cam.feature] = {
            "dtype": "video",
            "shape": [cam.height, cam.width, 3],
            "names": ["height", "width", "channels"],
            "info": {
                "video.height": cam.height,
                "video.width": cam.width,
                "video.codec": FEATURE_CODEC[video.codec],
                "video.pix_fmt": video.pix_fmt,
                "video.is_depth_map": False,
                "video.fps": fps,
                "video.channels": 3,
                "has_audio": False,
            },
        }
    out["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
    for name in INDEX_FEATURES:
        out[name] = {"dtype": "int64", "shape": [1], "names": None}
    return out


def _split(index: int) -> dict[str, int]:
    return {"chunk_index": index // CHUNKS_SIZE, "file_index": index % CHUNKS_SIZE}


def _atomic_write(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)


@dataclass
class _Episode:
    start_s: float
    rows_state: list[list[float]] = field(default_factory=list)
    rows_action: list[list[float]] = field(default_factory=list)
    frame_ticks: list[int] = field(default_factory=list)  # frame number since the start
    videos: dict[str, VideoWriter] = field(default_factory=dict)
    image_samples: dict[str, list[np.ndarray]] = field(default_factory=dict)
    dropped: int = 0


class LeRobotWriter:
    """``begin()``, ``add()`` per frame, ``end(success, reason)``; ``close()`` at the end."""

    def __init__(
        self,
        root: Path,
        layout: Layout,
        *,
        fps: int,
        task: str,
        keep_failed: bool = True,
        video: VideoSettings | None = None,
    ) -> None:
        self.root = Path(root)
        if self.root.exists() and any(self.root.iterdir()):
            raise FileExistsError(f"dataset directory {self.root} exists and is not empty")
        self.layout = layout
        self.fps = fps
        self.task = task
        self.keep_failed = keep_failed
        self.video = video or VideoSettings()
        self.features = features(layout, fps, self.video)
        self.episodes: list[dict[str, Any]] = []
        self.episode_stats: list[dict[str, dict[str, np.ndarray]]] = []
        self.total_frames = 0
        self.discarded = 0
        self.current: _Episode | None = None
        self._tmp = self.root / ".recording"
        self._tmp.mkdir(parents=True, exist_ok=True)
        self._write_info()

    # -- one episode --------------------------------------------------------------------------

    @property
    def recording(self) -> bool:
        return self.current is not None

    def begin(self, start_s: float) -> None:
        if self.current is not None:
            raise RuntimeError("an episode is already being recorded")
        episode = _Episode(start_s=start_s)
        for cam in self.layout.cameras:
            path = self._tmp / f"{cam.feature}.mp4"
            episode.videos[cam.feature] = VideoWriter(
                path, cam.width, cam.height, self.fps, self.video
            )
            episode.image_samples[cam.feature] = []
        self.current = episode

    def add(
        self,
        frame_tick: int,
        state: list[float],
        action: list[float],
        images: dict[str, np.ndarray],
    ) -> None:
        """One frame; ``frame_tick`` is its frame number since the episode began (a gap means
        dropped frames)."""
        ep = self.current
        if ep is None:
            raise RuntimeError("add() outside an episode")
        if ep.frame_ticks and frame_tick <= ep.frame_ticks[-1]:
            raise ValueError(f"frame {frame_tick} is not after {ep.frame_ticks[-1]}")
        if ep.frame_ticks:
            ep.dropped += frame_tick - ep.frame_ticks[-1] - 1
        n = len(ep.frame_ticks)
        ep.frame_ticks.append(frame_tick)
        ep.rows_state.append(state)
        ep.rows_action.append(action)
        for key, writer in ep.videos.items():
            writer.add(images[key], frame_tick)
            if n % S.IMAGE_SAMPLE_EVERY == 0:
                ep.image_samples[key].append(S.sample_image(images[key]))

    def end(self, success: bool, reason: str) -> dict[str, Any] | None:
        """Close the episode: kept (its files written, meta updated) or discarded. Returns
        the episode's metadata row when kept."""
        ep, self.current = self.current, None
        if ep is None:
            return None
        for writer in ep.videos.values():
            writer.close()
        keep = bool(ep.frame_ticks) and (success or self.keep_failed)
        if not keep:
            self.discarded += 1
            for writer in ep.videos.values():
                writer.path.unlink(missing_ok=True)
            log.info("episode discarded (%s, %d frames)", reason, len(ep.frame_ticks))
            return None
        row = self._save(ep, success, reason)
        log.info(
            "episode %d kept: %s, %d frames (%d dropped)",
            row["episode_index"],
            reason,
            row["length"],
            ep.dropped,
        )
        return row

    def _save(self, ep: _Episode, success: bool, reason: str) -> dict[str, Any]:
        import pyarrow as pa
        import pyarrow.parquet as pq

        index = len(self.episodes)
        length = len(ep.frame_ticks)
        where = _split(index)
        state = np.asarray(ep.rows_state, dtype=np.float32)
        action = np.asarray(ep.rows_action, dtype=np.float32)
        timestamp = np.asarray(ep.frame_ticks, dtype=np.float64) / self.fps
        frame_index = np.arange(length, dtype=np.int64)
        global_index = np.arange(self.total_frames, self.total_frames + length, dtype=np.int64)
        columns = {
            "observation.state": state,
            "action": action,
            "timestamp": timestamp.astype(np.float32),
            "frame_index": frame_index,
            "episode_index": np.full(length, index, dtype=np.int64),
            "index": global_index,
            "task_index": np.zeros(length, dtype=np.int64),
        }

        def vector(values: np.ndarray) -> pa.Array:
            flat = pa.array(values.reshape(-1), type=pa.float32())
            return pa.FixedSizeListArray.from_arrays(flat, values.shape[1])

        table = pa.table(
            {
                "observation.state": vector(state),
                "action": vector(action),
                "timestamp": pa.array(columns["timestamp"], type=pa.float32()),
                **{name: pa.array(columns[name], type=pa.int64()) for name in INDEX_FEATURES},
            }
        )
        data_path = self.root / DATA_PATH.format(**where)
        _atomic_write(data_path, lambda tmp: pq.write_table(table, tmp, compression="snappy"))

        episode_stats: dict[str, dict[str, np.ndarray]] = {
            "observation.state": S.feature_stats(state),
            "action": S.feature_stats(action),
            "timestamp": S.feature_stats(timestamp.reshape(-1, 1)),
        }
        for name in INDEX_FEATURES:
            episode_stats[name] = S.feature_stats(columns[name].reshape(-1, 1))
        row: dict[str, Any] = {
            "episode_index": index,
            "tasks": [self.task],
            "length": length,
            "data/chunk_index": where["chunk_index"],
            "data/file_index": where["file_index"],
            "dataset_from_index": self.total_frames,
            "dataset_to_index": self.total_frames + length,
        }
        duration = (ep.frame_ticks[-1] + 1) / self.fps
        for cam in self.layout.cameras:
            key = cam.feature
            target = self.root / VIDEO_PATH.format(video_key=key, **where)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(str(ep.videos[key].path), target)
            row[f"videos/{key}/chunk_index"] = where["chunk_index"]
            row[f"videos/{key}/file_index"] = where["file_index"]
            row[f"videos/{key}/from_timestamp"] = 0.0
            row[f"videos/{key}/to_timestamp"] = duration
            episode_stats[key] = S.image_stats(ep.image_samples[key])
        row["meta/episodes/chunk_index"] = 0
        row["meta/episodes/file_index"] = 0
        row["success"] = bool(success)
        row["end_reason"] = reason
        row["dropped_frames"] = ep.dropped
        row["start_time_s"] = float(ep.start_s)
        for key, values in S.to_lists(episode_stats).items():
            for stat, value in values.items():
                row[f"stats/{key}/{stat}"] = value
        self.episodes.append(row)
        self.episode_stats.append(episode_stats)
        self.total_frames += length
        self._write_meta()
        return row

    # -- meta -----------------------------------------------------------------------------------

    def _info(self) -> dict[str, Any]:
        total = len(self.episodes)
        return {
            "codebase_version": CODEBASE_VERSION,
            "robot_type": self.layout.robot,
            "total_episodes": total,
            "total_frames": self.total_frames,
            "total_tasks": 1,
            "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 200,
            "fps": self.fps,
            "splits": {"train": f"0:{total}"} if total else {},
            "data_path": DATA_PATH,
            "video_path": VIDEO_PATH if self.layout.cameras else None,
            "features": self.features,
        }

    def _write_info(self) -> None:
        text = json.dumps(self._info(), indent=4)
        _atomic_write(self.root / "meta/info.json", lambda tmp: tmp.write_text(text))

    def _write_meta(self) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        episodes = pa.Table.from_pylist(self.episodes)
        _atomic_write(self.root / EPISODES_PATH, lambda tmp: pq.write_table(episodes, tmp))
        _atomic_write(
            self.root / "meta/tasks.parquet",
            lambda tmp: pq.write_table(tasks_table(pa, [self.task]), tmp),
        )
        stats = json.dumps(S.to_lists(S.aggregate(self.episode_stats)), indent=4)
        _atomic_write(self.root / "meta/stats.json", lambda tmp: tmp.write_text(stats))
        self._write_info()

    def summary(self) -> dict[str, Any]:
        return {
            "root": str(self.root),
            "episodes": len(self.episodes),
            "frames": self.total_frames,
            "successes": sum(1 for e in self.episodes if e["success"]),
            "discarded": self.discarded,
            "dropped_frames": sum(e["dropped_frames"] for e in self.episodes),
            "fps": self.fps,
            "task": self.task,
        }

    def close(self) -> dict[str, Any]:
        if self.current is not None:
            self.end(False, "stopped")
        shutil.rmtree(self._tmp, ignore_errors=True)
        return self.summary()


def tasks_table(pa, tasks: list[str]):
    """meta/tasks.parquet as LeRobot writes it with pandas (``DataFrame({"task_index": ...},
    index=tasks).to_parquet()``): the task text is the pandas index. The pandas metadata is
    spelled out here so the recorder needs pyarrow only; `pd.read_parquet` restores the
    index from it, which is how LeRobot looks a task up."""
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": None,
                "field_name": "__index_level_0__",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    table = pa.table(
        {
            "task_index": pa.array(range(len(tasks)), type=pa.int64()),
            "__index_level_0__": pa.array(tasks, type=pa.string()),
        }
    )
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})

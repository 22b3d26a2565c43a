"""xr1 episodes -> a LeRobot v3.0 dataset that lerobot's ``LeRobotDataset`` loads.

One embodiment, frame rate, state/action layout and camera set per dataset (LeRobot has one feature set); an
episode that differs is an error naming it. Cameras become one MP4 stream each (H.264 by default: twice as
fast to encode here as lerobot's default AV1, which ``codec="av1"`` writes), many episodes per file, a new file past ``VIDEO_FILE_MB``. What LeRobot has no feature for
goes into extra columns that ``xr1 data import`` reads back: end-effector poses (``observation.ee_pose.<arm>``,
xyz + wxyz), phase labels (``xr1.phase``), and the episode's xr1 task, seed and note (``xr1/...`` columns of the
episode table). Dropped, and listed: human-video episodes (no state or action).

The dataset is built in a sibling temporary folder and renamed into place when complete: a failed export
leaves nothing at the destination.
"""

from __future__ import annotations

import json
import shutil
import uuid
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xr1cli.data.dataset import index_dataset
from xr1cli.data.lerobot import layout, require, tables
from xr1cli.data.lerobot.mp4 import Mp4Writer
from xr1cli.data.meta import EpisodeMeta
from xr1cli.data.reader import read_episode
from xr1cli.errors import DataError

DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
CHUNKS_SIZE = 1000  # files per chunk folder
DATA_FILE_MB = 100
VIDEO_FILE_MB = 200


@dataclass(frozen=True)
class ExportReport:
    root: Path
    episodes: int
    frames: int
    cameras: tuple[str, ...]
    codec: str
    dropped: tuple[str, ...]  # what an xr1 episode had and the dataset does not


def _check_same(first: EpisodeMeta, meta: EpisodeMeta, where: str, first_where: str) -> None:
    for field in ("embodiment", "fps", "state_names", "action_names", "cameras"):
        a, b = getattr(first, field), getattr(meta, field)
        if a != b:
            raise DataError(
                f"{where}: {field} {b!r} differs from {a!r} of {first_where}; a LeRobot dataset holds one layout: "
                "export one embodiment at a time"
            )


class _Files:
    """The current data parquet and camera MP4s, rolled over to new files between episodes past their size."""

    def __init__(self, root: Path, features: dict[str, dict[str, Any]], cams: list[str], fps: int, codec: str):
        self.root, self.features, self.cams, self.fps, self.codec = root, features, cams, fps, codec
        self.data_index = (0, 0)  # (chunk, file)
        self.video_index = (0, 0)
        self.data_bytes = 0
        self._parquet: Any = None
        self.videos: dict[str, Mp4Writer] = {}

    @staticmethod
    def _next(index: tuple[int, int]) -> tuple[int, int]:
        chunk, file = index
        return (chunk + 1, 0) if file + 1 >= CHUNKS_SIZE else (chunk, file + 1)

    def write_rows(self, table: Any) -> tuple[int, int]:
        import pyarrow.parquet as pq

        if self._parquet is not None and self.data_bytes > DATA_FILE_MB * 2**20:
            self._parquet.close()
            self._parquet, self.data_bytes, self.data_index = None, 0, self._next(self.data_index)
        if self._parquet is None:
            chunk, file = self.data_index
            path = self.root / DATA_PATH.format(chunk_index=chunk, file_index=file)
            path.parent.mkdir(parents=True, exist_ok=True)
            schema = table.schema.with_metadata(tables.hf_metadata(self.features))
            self._parquet = pq.ParquetWriter(path, schema)
        self._parquet.write_table(table.replace_schema_metadata(self._parquet.schema.metadata))
        self.data_bytes += table.nbytes
        return self.data_index

    def video(self, cam: str, height: int, width: int) -> tuple[Mp4Writer, tuple[int, int]]:
        if self.videos and max(w.size() for w in self.videos.values()) > VIDEO_FILE_MB * 2**20:
            self.close_videos()
            self.video_index = self._next(self.video_index)
        if cam not in self.videos:
            chunk, file = self.video_index
            key = layout.IMAGE_PREFIX + cam
            path = self.root / VIDEO_PATH.format(video_key=key, chunk_index=chunk, file_index=file)
            self.videos[cam] = Mp4Writer(path, self.fps, height, width, self.codec)
        return self.videos[cam], self.video_index

    def close_videos(self) -> None:
        for w in self.videos.values():
            w.close()
        self.videos = {}

    def close(self) -> None:
        if self._parquet is not None:
            self._parquet.close()
        self.close_videos()


def export_lerobot(src: str | Path, dst: str | Path, *, codec: str = "h264") -> ExportReport:
    """Export every robot episode under ``src`` as one LeRobot v3.0 dataset at ``dst`` (which must not exist)."""
    require()
    dst = Path(dst)
    if dst.exists() and (not dst.is_dir() or any(dst.iterdir())):
        raise DataError(f"{dst}: exists already and is not empty; choose another --out")
    index = index_dataset(src, embodiment_check=False, warn=False)
    if index.errors:
        raise DataError(f"{index.errors[0]} ({len(index.errors)} invalid file(s) in {src}: `xr1 data validate {src}`)")
    robot = [e for e in index.episodes if not e.meta.is_human_video]
    dropped = (
        [f"{len(index.episodes) - len(robot)} human-video episode(s) (no state or action)"]
        if len(robot) < len(index.episodes)
        else []
    )
    if not robot:
        raise DataError(f"{src}: no robot episodes to export (LeRobot datasets need state and action)")
    first = robot[0]
    for e in robot[1:]:
        _check_same(first.meta, e.meta, str(e.path), str(first.path))
    if abs(first.meta.fps - round(first.meta.fps)) > 1e-9:
        raise DataError(f"{first.path}: fps {first.meta.fps} is not an integer, as LeRobot's info.json needs")
    tmp = dst.with_name(f".{dst.name}.partial-{uuid.uuid4().hex[:8]}")
    try:
        phases = any(e.has_phases for e in robot)
        report = _write(tmp, [e.path for e in robot], first.meta, int(round(first.meta.fps)), codec, phases, dropped)
        if dst.exists():
            dst.rmdir()
        tmp.rename(dst)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ExportReport(dst, *report[1:])


def _features(
    meta: EpisodeMeta, arms: list[str], phases: bool, sizes: dict[str, tuple[int, int]], fps: int, codec: str
):
    # the state's and the action's own names: a data-only robot may declare them apart (positions, deltas)
    state, action = list(meta.state_names), list(meta.action_names)
    f: dict[str, dict[str, Any]] = {
        layout.STATE_KEY: {"dtype": "float32", "shape": [len(state)], "names": state},
        layout.ACTION_KEY: {"dtype": "float32", "shape": [len(action)], "names": action},
        layout.SUCCESS_KEY: {"dtype": "bool", "shape": [1], "names": None},
    }
    for arm in arms:
        f[layout.EE_PREFIX + arm] = {"dtype": "float32", "shape": [7], "names": list(layout.EE_NAMES)}
    if phases:
        f[layout.PHASE_KEY] = {"dtype": "string", "shape": [1], "names": None}
    for cam, (h, w) in sizes.items():
        f[layout.IMAGE_PREFIX + cam] = {
            "dtype": "video",
            "shape": [h, w, 3],
            "names": ["height", "width", "channels"],
            "info": {
                "video.height": h, "video.width": w, "video.codec": codec, "video.pix_fmt": "yuv420p",
                "video.is_depth_map": False, "video.fps": fps, "video.channels": 3, "has_audio": False,
            },
        }  # fmt: skip
    f["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
    for key in ("frame_index", "episode_index", "index", "task_index"):
        f[key] = {"dtype": "int64", "shape": [1], "names": None}
    return f


def _write(
    root: Path, paths: list[Path], meta: EpisodeMeta, fps: int, codec: str, has_phases: bool, dropped: list[str]
) -> tuple[Any, ...]:
    import pyarrow as pa

    from xr1cli.data.reader import decode_jpeg

    first = read_episode(paths[0])
    arms = sorted(first.ee_poses)
    sizes = {c: decode_jpeg(first.jpeg[c][0]).shape[:2] for c in meta.cameras}
    features = _features(meta, arms, has_phases, sizes, fps, codec)
    files = _Files(root, {k: v for k, v in features.items() if v["dtype"] != "video"}, list(meta.cameras), fps, codec)
    stats = tables.StatsAccumulator()
    task_ids: dict[str, int] = {}
    episodes: list[dict[str, Any]] = []
    total = 0
    pool = ThreadPoolExecutor(max_workers=len(meta.cameras))
    reader = ThreadPoolExecutor(max_workers=1)  # reads episode k+1 while the camera threads encode episode k
    try:
        ahead = reader.submit(read_episode, paths[1]) if len(paths) > 1 else None
        for ep_index, path in enumerate(paths):
            ep = first
            if ep_index > 0:
                assert ahead is not None
                ep = ahead.result()
                ahead = reader.submit(read_episode, paths[ep_index + 1]) if ep_index + 1 < len(paths) else None
            t = ep.n_frames
            if sorted(ep.ee_poses) != arms:
                raise DataError(f"{path}: end-effector arms {sorted(ep.ee_poses)} differ from {arms} of {paths[0]}")
            task = task_ids.setdefault(ep.meta.instruction, len(task_ids))
            row: dict[str, Any] = {"episode_index": ep_index, "tasks": [ep.meta.instruction], "length": t}
            streams = {cam: files.video(cam, *sizes[cam]) for cam in meta.cameras}
            for cam, (writer, (chunk, file)) in streams.items():
                key, start = f"videos/{layout.IMAGE_PREFIX}{cam}", writer.n_frames / fps
                row |= {f"{key}/chunk_index": chunk, f"{key}/file_index": file}
                row |= {f"{key}/from_timestamp": start, f"{key}/to_timestamp": start + t / fps}

            def encode(cam: str, ep: Any = ep, path: Path = path, streams: dict = streams) -> None:
                frames = ep.frames(cam)
                if frames.shape[1:3] != sizes[cam]:
                    raise DataError(f"{path}: camera '{cam}' is {frames.shape[1:3]}, {paths[0]} has {sizes[cam]}")
                for frame in frames:
                    streams[cam][0].add(frame)
                stats.add_images(layout.IMAGE_PREFIX + cam, frames)

            list(pool.map(encode, meta.cameras))  # JPEG decoding and encoding release the GIL: a core per camera
            columns, numeric = _columns(ep, arms, has_phases, ep_index, total, task, fps)
            chunk, file = files.write_rows(pa.table(columns))
            for key, values in numeric.items():
                stats.add_vector(key, values)
            row |= {"data/chunk_index": chunk, "data/file_index": file}
            row |= {"dataset_from_index": total, "dataset_to_index": total + t}
            row |= {"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0}
            row |= {"xr1/task": ep.meta.task, "xr1/seed": ep.meta.seed, "xr1/note": ep.meta.note}
            row |= {"xr1/source": ep.meta.source, "xr1/file": path.name}
            episodes.append(row)
            total += t
    finally:
        pool.shutdown()
        reader.shutdown(cancel_futures=True)
        files.close()
    tables.write_episodes(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet", episodes)
    tables.write_tasks(root / "meta" / "tasks.parquet", list(task_ids))
    info = {
        "codebase_version": layout.V3, "robot_type": meta.embodiment, "total_episodes": len(paths),
        "total_frames": total, "total_tasks": len(task_ids), "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILE_MB, "video_files_size_in_mb": VIDEO_FILE_MB, "fps": fps,
        "splits": {"train": f"0:{len(paths)}"}, "data_path": DATA_PATH, "video_path": VIDEO_PATH, "features": features,
    }  # fmt: skip
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    (root / "meta" / "stats.json").write_text(json.dumps(stats.to_json(), indent=4))
    return root, len(paths), total, tuple(meta.cameras), codec, tuple(dropped)


def _columns(
    ep: Any, arms: list[str], phases: bool, ep_index: int, start: int, task: int, fps: int
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(pyarrow columns of the episode's rows, the numeric ones as numpy for the statistics)."""
    import pyarrow as pa

    t = ep.n_frames
    numeric: dict[str, np.ndarray] = {
        layout.STATE_KEY: ep.states.astype(np.float32),
        layout.ACTION_KEY: ep.actions.astype(np.float32),
        layout.SUCCESS_KEY: np.array([bool(ep.meta.success) and i == t - 1 for i in range(t)]),
    }
    numeric |= {layout.EE_PREFIX + arm: ep.ee_poses[arm].astype(np.float32) for arm in arms}
    numeric |= {
        "timestamp": (np.arange(t) / fps).astype(np.float32),
        "frame_index": np.arange(t),
        "episode_index": np.full(t, ep_index),
        "index": np.arange(start, start + t),
        "task_index": np.full(t, task),
    }
    cols: dict[str, Any] = {}
    for key, values in numeric.items():
        if values.ndim == 2:
            flat = pa.array(values.reshape(-1), pa.float32())
            cols[key] = pa.FixedSizeListArray.from_arrays(flat, values.shape[1])
        else:
            cols[key] = pa.array(values, {"f": pa.float32(), "b": pa.bool_()}.get(values.dtype.kind, pa.int64()))
    if phases:
        cols[layout.PHASE_KEY] = pa.array(ep.phases or [""] * t, pa.string())
    # the columns in info.json's feature order (the phase after the poses)
    order = [layout.STATE_KEY, layout.ACTION_KEY, layout.SUCCESS_KEY, *(layout.EE_PREFIX + a for a in arms)]
    order += [layout.PHASE_KEY] * phases + ["timestamp", "frame_index", "episode_index", "index", "task_index"]
    return {k: cols[k] for k in order}, numeric

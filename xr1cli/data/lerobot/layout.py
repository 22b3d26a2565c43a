"""A LeRobot dataset folder, read: ``meta/info.json``, the tasks, the episode table (formats v3.0 and v2.x).

v3.0: ``meta/tasks.parquet`` (indexed by the task string), ``meta/episodes/chunk-*/file-*.parquet`` (one row per
episode: where its rows and video segments are), many episodes per data parquet and per mp4.
v2.1 / v2.0: ``meta/tasks.jsonl``, ``meta/episodes.jsonl``, one parquet and one mp4 per camera per episode.
Both are described in DESIGN.md ("LeRobot dataset format v3.0") and ``docs/datasets.md``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from xr1cli.errors import DataError

V3 = "v3.0"
SUPPORTED = (V3, "v2.1", "v2.0")
STATE_KEY = "observation.state"
ACTION_KEY = "action"
SUCCESS_KEY = "next.success"
IMAGE_PREFIX = "observation.images."
# xr1's additions: what LeRobot has no feature for, as extra columns (export) read back by import
EE_PREFIX = "observation.ee_pose."
PHASE_KEY = "xr1.phase"
EE_NAMES = ("x", "y", "z", "qw", "qx", "qy", "qz")
BOOKKEEPING = ("timestamp", "frame_index", "episode_index", "index", "task_index")


@dataclass(frozen=True)
class Feature:
    key: str
    dtype: str  # float32, int64, bool, string, video, image, ...
    shape: tuple[int, ...]
    names: tuple[str, ...] | None  # one per value of a 1-D feature, where the dataset names them

    @property
    def is_camera(self) -> bool:
        return self.dtype in ("video", "image")


@dataclass(frozen=True)
class Episode:
    """One LeRobot episode: where its rows and camera frames are."""

    index: int
    length: int
    tasks: tuple[str, ...]
    data_file: Path
    rows: tuple[int, int] | None  # global [from, to) frame index in data_file (v3); None: the whole file (v2)
    videos: dict[str, tuple[Path, float]] = field(default_factory=dict)  # key -> (mp4, episode start [s])
    extra: dict[str, Any] = field(default_factory=dict)  # xr1/... columns of the episode table


@dataclass(frozen=True)
class Dataset:
    root: Path
    version: str
    fps: int
    robot_type: str
    features: dict[str, Feature]
    episodes: tuple[Episode, ...]
    totals: dict[str, int] = field(default_factory=dict)  # info.json's total_episodes, total_frames, total_tasks

    @property
    def camera_keys(self) -> tuple[str, ...]:
        return tuple(k for k, f in self.features.items() if f.is_camera)

    @property
    def info_path(self) -> Path:
        return self.root / "meta" / "info.json"


def camera_name(key: str) -> str:
    """``observation.images.front`` -> ``front``; other keys keep their last parts, dots as underscores."""
    name = key.removeprefix(IMAGE_PREFIX) if key.startswith(IMAGE_PREFIX) else key.removeprefix("observation.")
    return name.replace(".", "_").replace("/", "_")


def _names(raw: Any, shape: tuple[int, ...]) -> tuple[str, ...] | None:
    """Per-value names: a list, or LeRobot v2's ``{"motors": [...]}``; None where absent or not 1-D."""
    if isinstance(raw, dict) and len(raw) == 1:
        raw = next(iter(raw.values()))
    if isinstance(raw, list) and len(shape) == 1 and len(raw) == shape[0] and all(isinstance(n, str) for n in raw):
        return tuple(raw)
    return None


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise DataError(f"{path}: not readable JSON ({type(e).__name__}: {e})") from None


def _read_jsonl(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        raise DataError(f"{path}: missing (a LeRobot v2 dataset lists its episodes and tasks there)")
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if line.strip():
            try:
                rows.append(json.loads(line))
            except ValueError:
                raise DataError(f"{path}:{n}: not a JSON line") from None
    return rows


def open_dataset(root: str | Path) -> Dataset:
    """Read a dataset's metadata (no frame is read). Raises DataError naming the file and the problem."""
    root = Path(root)
    info_path = root / "meta" / "info.json"
    if not root.is_dir():
        raise DataError(f"{root}: no such folder")
    if not info_path.is_file():
        raise DataError(f"{root}: not a LeRobot dataset (no meta/info.json)")
    info = _read_json(info_path)
    if not isinstance(info, dict):
        raise DataError(f"{info_path}: not a JSON object")
    version = info.get("codebase_version")
    if version not in SUPPORTED:
        raise DataError(f"{info_path}: codebase_version {version!r} is not supported. Valid: {', '.join(SUPPORTED)}")
    try:
        fps = info["fps"]
        if not isinstance(fps, int | float) or fps <= 0:
            raise ValueError(f"fps {fps!r} is not a positive number")
        features = {
            key: Feature(key, str(f["dtype"]), tuple(int(v) for v in f["shape"]), None)
            for key, f in info["features"].items()
        }
        features = {
            key: Feature(key, f.dtype, f.shape, _names(info["features"][key].get("names"), f.shape))
            for key, f in features.items()
        }
        data_path, video_path = str(info["data_path"]), info.get("video_path")
        chunks_size = int(info.get("chunks_size", 1000))
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise DataError(f"{info_path}: malformed ({type(e).__name__}: {e})") from None
    for key in (ACTION_KEY,):
        if key not in features:
            raise DataError(f"{info_path}: no '{key}' feature (xr1 imports robot data: state and action)")
    cams = [k for k, f in features.items() if f.is_camera]
    if not cams:
        raise DataError(f"{info_path}: no camera feature (dtype video or image); an xr1 episode needs one")
    if version == V3:
        episodes = _episodes_v3(root, data_path, video_path, [k for k in cams if features[k].dtype == "video"])
    else:
        episodes = _episodes_v2(root, data_path, video_path, cams, features, chunks_size)
    totals = {}
    for key in ("total_episodes", "total_frames", "total_tasks"):
        if key in info:
            if not isinstance(info[key], int) or isinstance(info[key], bool) or info[key] < 0:
                raise DataError(f"{info_path}: {key} {info[key]!r} is not a count")
            totals[key] = info[key]
    robot_type = str(info.get("robot_type") or "")
    return Dataset(root, str(version), fps, robot_type, features, tuple(episodes), totals)


def _episodes_v3(root: Path, data_path: str, video_path: str | None, video_keys: list[str]) -> list[Episode]:
    import pyarrow.parquet as pq

    files = sorted((root / "meta" / "episodes").glob("*/*.parquet"))
    if not files:
        raise DataError(f"{root / 'meta' / 'episodes'}: no episode table (chunk-*/file-*.parquet)")
    episodes = []
    for file in files:
        try:
            # the per-episode stats columns are large and not needed here
            columns = [c for c in pq.read_schema(file).names if not c.startswith("stats/")]
            rows = pq.read_table(file, columns=columns).to_pylist()
        except Exception as e:  # noqa: BLE001 - pyarrow raises many types for a damaged file
            raise DataError(f"{file}: not a readable parquet file ({type(e).__name__})") from None
        for r in rows:
            try:
                videos = {}
                for key in video_keys:
                    assert video_path is not None
                    ci, fi = r[f"videos/{key}/chunk_index"], r[f"videos/{key}/file_index"]
                    mp4 = root / video_path.format(video_key=key, chunk_index=ci, file_index=fi)
                    videos[key] = (mp4, float(r[f"videos/{key}/from_timestamp"]))
                data = root / data_path.format(chunk_index=r["data/chunk_index"], file_index=r["data/file_index"])
                episodes.append(
                    Episode(
                        index=int(r["episode_index"]),
                        length=int(r["length"]),
                        tasks=tuple(r.get("tasks") or ()),
                        data_file=data,
                        rows=(int(r["dataset_from_index"]), int(r["dataset_to_index"])),
                        videos=videos,
                        extra={k: v for k, v in r.items() if k.startswith("xr1/")},
                    )
                )
            except (KeyError, TypeError, ValueError, AssertionError) as e:
                raise DataError(f"{file}: episode row lacks a field ({type(e).__name__}: {e})") from None
    return sorted(episodes, key=lambda e: e.index)


def _episodes_v2(
    root: Path, data_path: str, video_path: str | None, cams: list[str], features: dict[str, Feature], chunks: int
) -> list[Episode]:
    episodes = []
    for r in _read_jsonl(root / "meta" / "episodes.jsonl"):
        try:
            index, length = int(r["episode_index"]), int(r["length"])
            chunk = index // chunks
            data = root / data_path.format(episode_chunk=chunk, episode_index=index)
            videos = {
                key: (root / str(video_path).format(episode_chunk=chunk, video_key=key, episode_index=index), 0.0)
                for key in cams
                if features[key].dtype == "video"
            }
        except (KeyError, TypeError, ValueError) as e:
            raise DataError(f"{root / 'meta' / 'episodes.jsonl'}: bad episode line ({type(e).__name__}: {e})") from None
        episodes.append(Episode(index, length, tuple(r.get("tasks") or ()), data, None, videos))
    return sorted(episodes, key=lambda e: e.index)


def read_tasks(ds: Dataset) -> dict[int, str]:
    """task_index -> task string."""
    if ds.version == V3:
        import pyarrow.parquet as pq

        path = ds.root / "meta" / "tasks.parquet"
        if not path.is_file():
            raise DataError(f"{path}: missing (the task strings)")
        table = pq.read_table(path)
        # pandas writes the task string as the index column; older writers may name it "task"
        text = next((c for c in ("task", "__index_level_0__") if c in table.column_names), None)
        if text is None or "task_index" not in table.column_names:
            raise DataError(f"{path}: needs a task_index column and the task strings as its index")
        return dict(zip(table.column("task_index").to_pylist(), table.column(text).to_pylist(), strict=True))
    rows = _read_jsonl(ds.root / "meta" / "tasks.jsonl")
    try:
        return {int(r["task_index"]): str(r["task"]) for r in rows}
    except (KeyError, TypeError, ValueError):
        raise DataError(f"{ds.root / 'meta' / 'tasks.jsonl'}: lines need task_index and task") from None

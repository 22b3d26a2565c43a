"""One LeRobot episode's rows, read and checked: vectors, timestamps, task, outcome, phases, camera frames.

Everything here is a pure read of the source dataset; :mod:`.importer` turns the result into an xr1 episode.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from xr1cli.data.lerobot import layout
from xr1cli.data.lerobot.layout import Dataset, Episode, Feature
from xr1cli.data.lerobot.mp4 import TOLERANCE_S, FrameCursor
from xr1cli.data.rules import jpeg_layout
from xr1cli.errors import DataError


def _is_list(t: Any) -> bool:
    import pyarrow as pa

    return bool(pa.types.is_list(t) or pa.types.is_fixed_size_list(t) or pa.types.is_large_list(t))


class DataFile:
    """The columns of one data parquet file that the import needs, as numpy arrays (read once per file)."""

    def __init__(self, path: Path, ds: Dataset, keys: list[str]) -> None:
        import pyarrow.parquet as pq

        if not path.is_file():
            raise DataError(f"{path}: missing data file")
        try:
            table = pq.read_table(path, columns=keys)
        except Exception as e:  # noqa: BLE001 - pyarrow raises many types for a damaged or foreign file
            raise DataError(f"{path}: cannot read the columns {keys} ({type(e).__name__}: {e})") from None
        self.path = path
        self.columns: dict[str, Any] = {}
        for key in keys:
            f = ds.features[key]
            col = table.column(key).combine_chunks()
            if f.dtype in ("image", "string"):
                self.columns[key] = col.to_pylist()
            elif _is_list(col.type):
                self.columns[key] = self._matrix(key, col, f)
            else:  # scalars: bool, int, float
                self.columns[key] = np.asarray(col.to_numpy(zero_copy_only=False))

    def _matrix(self, key: str, col: Any, f: Feature) -> np.ndarray:
        """A list column -> (N, D), every row of the length info.json states."""
        if len(f.shape) != 1:
            raise DataError(f"{self.path}: '{key}' has shape {list(f.shape)}; xr1 imports 1-D vectors")
        lengths = np.asarray(col.value_lengths().to_numpy(zero_copy_only=False))
        bad = np.flatnonzero(lengths != f.shape[0])
        if bad.size:
            raise DataError(
                f"{self.path}: '{key}' row {bad[0]} has {lengths[bad[0]]} values, info.json says {f.shape[0]}"
            )
        return np.asarray(col.flatten().to_numpy(zero_copy_only=False)).reshape(len(col), f.shape[0])


@dataclass
class EpisodeRows:
    """One episode's data, checked, in frame order (cameras are read separately, see :func:`camera_frames`)."""

    where: str  # "<data file>: episode k", for messages
    pos: np.ndarray  # (T,) row positions in the data file
    timestamps: np.ndarray  # (T,) [s], = frame_index / fps within TOLERANCE_S
    vectors: dict[str, np.ndarray]  # state, action, ee poses: (T, D) float64, finite
    instruction: str
    success: bool
    note: str
    phases: list[str] | None
    extra: dict[str, str] = field(default_factory=dict)  # metadata keys to add

    @property
    def n_frames(self) -> int:
        return len(self.pos)


def _positions(ep: Episode, rows: DataFile) -> np.ndarray:
    """Row positions of the episode in its data file, in frame order, checked against the episode table."""
    if "episode_index" in rows.columns:
        pos = np.flatnonzero(np.asarray(rows.columns["episode_index"]) == ep.index)
    else:
        pos = np.arange(len(rows.columns[layout.ACTION_KEY]))
    if len(pos) != ep.length:
        raise DataError(f"{rows.path}: episode {ep.index} has {len(pos)} rows, the episode table says {ep.length}")
    if len(pos) == 0:
        raise DataError(f"{rows.path}: episode {ep.index} has no frames")
    if "frame_index" in rows.columns:
        pos = pos[np.argsort(np.asarray(rows.columns["frame_index"])[pos], kind="stable")]
        if not np.array_equal(np.asarray(rows.columns["frame_index"])[pos], np.arange(ep.length)):
            raise DataError(f"{rows.path}: episode {ep.index} frame_index is not 0..{ep.length - 1}")
    return pos


def episode_rows(ds: Dataset, ep: Episode, rows: DataFile, tasks: dict[int, str], ee_keys: list[str]) -> EpisodeRows:
    """Read and check one episode's rows. Raises DataError naming the data file, the episode and the frame."""
    pos = _positions(ep, rows)
    where = f"{rows.path}: episode {ep.index}"
    n = len(pos)
    vectors = {}
    for key in (layout.STATE_KEY, layout.ACTION_KEY, *ee_keys):
        mat = np.asarray(rows.columns[key])[pos].astype(np.float64)
        bad = np.argwhere(~np.isfinite(mat))
        if bad.size:
            raise DataError(f"{where}: '{key}' is NaN or inf at frame {bad[0, 0]}")
        vectors[key] = mat
    grid = np.arange(n) / ds.fps
    ts = np.asarray(rows.columns["timestamp"], dtype=np.float64)[pos] if "timestamp" in rows.columns else grid
    off = np.flatnonzero(np.abs(ts - grid) > TOLERANCE_S)
    if off.size:
        i = off[0]
        raise DataError(f"{where}: frame {i} timestamp {ts[i]:.6f} s is not frame_index / fps = {grid[i]:.6f} s")
    instruction = ""
    if "task_index" in rows.columns:
        instruction = tasks.get(int(np.asarray(rows.columns["task_index"])[pos[0]]), "")
    instruction = instruction or (ep.tasks[0] if ep.tasks else "")
    extra = {"lerobot_tasks": json.dumps(list(ep.tasks))} if len(ep.tasks) > 1 else {}
    note = str(ep.extra.get("xr1/note") or "")
    if layout.SUCCESS_KEY in rows.columns:
        success = bool(np.any(np.asarray(rows.columns[layout.SUCCESS_KEY])[pos]))
    else:
        success, note = False, note or "the LeRobot dataset records no success; stored as false"
    phases = None
    if layout.PHASE_KEY in rows.columns:
        cells = np.asarray(rows.columns[layout.PHASE_KEY], dtype=object)[pos]
        phases = [str(p[0] if isinstance(p, list) else p) for p in cells]
        phases = phases if any(phases) else None  # an export writes "" for an episode without phase labels
    return EpisodeRows(where, pos, ts, vectors, instruction, success, note, phases, extra)


def camera_frames(
    ds: Dataset, ep: Episode, key: str, rows: DataFile, er: EpisodeRows, cursor: FrameCursor | None
) -> list[np.ndarray | bytes]:
    """One camera's frames of the episode: decoded video frames, or the image column (RGB JPEG bytes kept)."""
    if ds.features[key].dtype == "video":
        mp4 = ep.videos[key][0]
        if cursor is None or not mp4.is_file():
            raise DataError(f"{mp4}: missing video file ({key}, episode {ep.index})")
        return list(cursor.take(ep.videos[key][1] + er.timestamps))
    out: list[np.ndarray | bytes] = []
    for i, cell in enumerate(np.asarray(rows.columns[key], dtype=object)[er.pos]):
        data = cell.get("bytes") if isinstance(cell, dict) else None
        if not data:
            raise DataError(f"{er.where}: '{key}' frame {i} has no image bytes (only a path: images must be embedded)")
        if data[:3] == b"\xff\xd8\xff" and _components(data) == 3:
            out.append(bytes(data))  # already an RGB JPEG: kept byte for byte
            continue
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            raise DataError(f"{er.where}: '{key}' frame {i} is not a readable image")
        out.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
    return out


def _components(data: bytes) -> int:
    try:
        return jpeg_layout(data)[2]
    except ValueError:
        return 0

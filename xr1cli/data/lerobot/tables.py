"""The parquet and JSON files of a LeRobot v3.0 dataset, written the way lerobot 0.4.4 writes them.

``datasets`` (Hugging Face) reads a parquet's features from its ``huggingface`` schema metadata, pandas its
index from the ``pandas`` metadata (``tasks.parquet`` is indexed by the task string); both are written here by
hand so that neither pandas nor ``datasets`` is needed to write a dataset LeRobot loads.
"""

from __future__ import annotations

import json
import uuid
from pathlib import Path
from typing import Any

import numpy as np

QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}


def hf_feature(feature: dict[str, Any]) -> dict[str, Any]:
    """A LeRobot feature -> its ``datasets.Features`` JSON (what lerobot's ``get_hf_features_from_features`` gives)."""
    dtype, shape = feature["dtype"], feature["shape"]
    if dtype == "image":
        return {"_type": "Image"}
    if list(shape) == [1]:
        return {"dtype": dtype, "_type": "Value"}
    return {"feature": {"dtype": dtype, "_type": "Value"}, "length": int(shape[0]), "_type": "List"}


def hf_metadata(features: dict[str, dict[str, Any]]) -> dict[bytes, bytes]:
    info = {"info": {"features": {k: hf_feature(f) for k, f in features.items()}}, "fingerprint": uuid.uuid4().hex[:16]}
    return {b"huggingface": json.dumps(info).encode()}


def write_tasks(path: Path, tasks: list[str]) -> None:
    """``meta/tasks.parquet``: task_index, indexed (pandas) by the task string, in task_index order."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    index = "__index_level_0__"
    pandas = {
        "index_columns": [index],
        "column_indexes": [
            {"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}
        ],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": None},
            {"name": None, "field_name": index, "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }  # fmt: skip
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), index: pa.array(tasks, pa.string())})
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table.replace_schema_metadata({b"pandas": json.dumps(pandas).encode()}), path)


def write_episodes(path: Path, rows: list[dict[str, Any]]) -> None:
    """``meta/episodes/chunk-000/file-000.parquet``: one row per episode (types inferred from the values)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = {key: [r[key] for r in rows] for key in rows[0]}
    arrays = {}
    for key, values in columns.items():
        if key == "tasks":
            arrays[key] = pa.array(values, pa.list_(pa.string()))
        elif isinstance(values[0], float):
            arrays[key] = pa.array(values, pa.float64())
        elif isinstance(values[0], int):
            arrays[key] = pa.array(values, pa.int64())
        else:
            arrays[key] = pa.array(values, pa.string())
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table(arrays), path)


class StatsAccumulator:
    """Per-feature statistics over every frame, as ``meta/stats.json`` wants them.

    Vectors: over all values. Images: per channel in [0, 1], shaped (3, 1, 1) as lerobot stores them, from a
    256-bin histogram of every pixel per channel (exact for uint8; OpenCV's calcHist, 3x numpy's bincount).
    """

    def __init__(self) -> None:
        self._vectors: dict[str, list[np.ndarray]] = {}
        self._hist: dict[str, np.ndarray] = {}
        self._frames: dict[str, int] = {}

    def add_vector(self, key: str, values: np.ndarray) -> None:
        """(T, D) or (T,) values of one episode."""
        self._vectors.setdefault(key, []).append(np.asarray(values, dtype=np.float64).reshape(len(values), -1))

    def add_images(self, key: str, frames: np.ndarray) -> None:
        """(T, H, W, 3) uint8 frames of one episode."""
        import cv2

        rows = np.ascontiguousarray(frames).reshape(-1, frames.shape[2], 3)
        hist = np.stack([cv2.calcHist([rows], [c], None, [256], [0, 256]).reshape(-1) for c in range(3)]).astype(
            np.int64
        )
        self._hist[key] = self._hist.get(key, 0) + hist
        self._frames[key] = self._frames.get(key, 0) + len(frames)

    def to_json(self) -> dict[str, dict[str, list[Any]]]:
        out: dict[str, dict[str, list[Any]]] = {}
        for key, parts in self._vectors.items():
            values = np.concatenate(parts)
            stats = {
                "min": values.min(axis=0), "max": values.max(axis=0), "mean": values.mean(axis=0),
                "std": values.std(axis=0),
            }  # fmt: skip
            stats |= {name: np.quantile(values, q, axis=0) for name, q in QUANTILES.items()}
            out[key] = {k: v.tolist() for k, v in stats.items()} | {"count": [len(values)]}
        for key, hist in self._hist.items():
            out[key] = _histogram_stats(hist) | {"count": [self._frames[key]]}
        return out


def _histogram_stats(hist: np.ndarray) -> dict[str, list[Any]]:
    """(3, 256) pixel counts per channel -> min/max/mean/std/quantiles per channel in [0, 1], shaped (3, 1, 1)."""
    levels = np.arange(256) / 255.0
    per: dict[str, list[float]] = {k: [] for k in ("min", "max", "mean", "std", *QUANTILES)}
    for h in hist:
        n = h.sum()
        present = np.flatnonzero(h)
        mean = float((h * levels).sum() / n)
        per["min"].append(float(levels[present[0]]))
        per["max"].append(float(levels[present[-1]]))
        per["mean"].append(mean)
        per["std"].append(float(np.sqrt((h * (levels - mean) ** 2).sum() / n)))
        cdf = np.cumsum(h) / n
        for name, q in QUANTILES.items():
            per[name].append(float(levels[min(int(np.searchsorted(cdf, q)), 255)]))
    return {k: [[[v]] for v in values] for k, values in per.items()}

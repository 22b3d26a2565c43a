"""Normalization statistics per embodiment: mean, std and range of state and action, std floored (:class:`StdFloor`).

Cached outside the dataset (no command writes into its input folder): ``CACHE/stats/<hash of the folder's
absolute path>.json``, CACHE being ``$XR1_CACHE_DIR``, else ``$XDG_CACHE_HOME/xr1``, else ``~/.cache/xr1``,
together with a fingerprint of the episode files (relative path, size, mtime); they are recomputed when the
episodes change. A ``DIR/xr1_stats.json`` that an older version wrote is still read when it matches. Checkpoints
copy the same JSON (``RUN/stats.json``).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from xr1cli.data.dataset import DatasetIndex
from xr1cli.data.reader import read_episode
from xr1cli.errors import DataError

STATS_FILE = "xr1_stats.json"  # beside the episodes: only read (written by versions before the cache)
CACHE_ENV = "XR1_CACHE_DIR"


# Units whose scale is known: a std below these is noise, not motion (a joint that barely moves in every
# demonstration). The floor keeps such a dimension from being blown up to unit scale; units not listed here
# (deltas per step, "unknown") keep their real std down to ``relative`` x their range.
UNIT_FLOORS: tuple[tuple[str, float], ...] = (("rad", 1e-2), ("1", 1e-2), ("m", 1e-3))


@dataclass(frozen=True)
class StdFloor:
    """The smallest std a dimension is normalized with.

    Per dimension, ``floor = max(unit floor, relative * (max - min))`` over the data, the unit floor being
    ``per_unit[unit]`` where the dimension's unit is listed (:data:`UNIT_FLOORS`: 1e-2 for [rad] and the
    normalized gripper, 1e-3 for [m]) and ``absolute`` otherwise; the std used is ``max(std, floor)``. A std is at
    least range / sqrt(2 n), so for units without a listed floor (the deltas of an end-effector arm, a few mm per
    step) the real std is kept, whatever its scale. A dimension that does not vary (range <= ``absolute``) is only
    centred (std 1): dividing by its zero std would blow up any other value met later.

    ``relative = 0`` is the rule of statistics written before ranges were kept: a std of at least ``absolute``
    for every dimension (1e-2, read as [rad] or [normalized gripper]); their checkpoints keep normalizing as they
    were trained.
    """

    absolute: float = 1e-6  # [the dimension's unit]
    relative: float = 1e-3  # x the dimension's range in the data
    per_unit: tuple[tuple[str, float], ...] = UNIT_FLOORS

    def apply(self, moments: Moments) -> np.ndarray:
        """(D,) the std to normalize ``moments``' dimensions with."""
        std = np.sqrt(moments.var)
        if self.relative == 0 or moments.low is None or moments.high is None:
            return np.maximum(std, self.absolute)
        units = dict(self.per_unit)
        by_unit = np.array([units.get(u, self.absolute) for u in moments.units or ()] or [self.absolute])
        spread = moments.high - moments.low
        floored = np.maximum(std, np.maximum(by_unit, self.relative * spread))
        return np.where(spread <= self.absolute, 1.0, floored)

    def to_json(self) -> dict[str, Any]:
        return {"absolute": self.absolute, "relative": self.relative, "per_unit": dict(self.per_unit)}

    @staticmethod
    def from_json(d: Any) -> StdFloor:
        if isinstance(d, int | float):
            return StdFloor(float(d), 0.0)  # the legacy absolute floor
        per_unit = tuple((str(k), float(v)) for k, v in d.get("per_unit", {}).items())
        return StdFloor(float(d["absolute"]), float(d["relative"]), per_unit)


STD_FLOOR = StdFloor()
LEGACY_STD_FLOOR = StdFloor(1e-2, 0.0)  # statistics files with a number for "std_floor"


@dataclass(frozen=True)
class Moments:
    """Per-dimension moments and range of one stream (state or action) of one embodiment."""

    count: int
    mean: np.ndarray  # (D,)
    var: np.ndarray  # (D,), population variance (unfloored)
    low: np.ndarray | None = None  # (D,) smallest value in the data; None in statistics written without ranges
    high: np.ndarray | None = None  # (D,) largest
    units: tuple[str, ...] | None = None  # (D,) each dimension's unit, where the robot declares them

    def std(self, floor: StdFloor = STD_FLOOR) -> np.ndarray:
        return floor.apply(self)

    @staticmethod
    def of(x: np.ndarray) -> Moments:
        if x.shape[0] == 0:  # no frames: a range that any other part's replaces when pooled
            inf = np.full(x.shape[1:], np.inf)
            return Moments(0, np.zeros(x.shape[1:]), np.zeros(x.shape[1:]), inf, -inf)
        return Moments(int(x.shape[0]), x.mean(axis=0), x.var(axis=0), x.min(axis=0), x.max(axis=0))

    @staticmethod
    def pooled(parts: list[Moments]) -> Moments:
        n = sum(p.count for p in parts)
        mean = sum(p.count * p.mean for p in parts) / n
        var = sum(p.count * (p.var + (p.mean - mean) ** 2) for p in parts) / n
        units = parts[0].units if all(p.units == parts[0].units for p in parts) else None
        if any(p.low is None or p.high is None for p in parts):
            return Moments(n, mean, var, units=units)
        low = np.minimum.reduce([p.low for p in parts])  # type: ignore[misc]
        high = np.maximum.reduce([p.high for p in parts])  # type: ignore[misc]
        return Moments(n, mean, var, low, high, units)

    def to_json(self, floor: StdFloor) -> dict[str, Any]:
        out = {
            "count": self.count,
            "mean": self.mean.tolist(),
            "std": self.std(floor).tolist(),
            "var": self.var.tolist(),
        }
        if self.low is not None and self.high is not None:
            out.update(min=self.low.tolist(), max=self.high.tolist())
        if self.units is not None:
            out["units"] = list(self.units)
        return out

    @staticmethod
    def from_json(d: dict[str, Any]) -> Moments:
        def array(key: str) -> np.ndarray | None:
            return np.asarray(d[key], dtype=np.float64) if key in d else None

        units = tuple(d["units"]) if "units" in d else None
        return Moments(int(d["count"]), array("mean"), array("var"), array("min"), array("max"), units)  # type: ignore[arg-type]


@dataclass
class DatasetStats:
    """embodiment -> {"state": Moments, "action": Moments}."""

    per_embodiment: dict[str, dict[str, Moments]]
    std_floor: StdFloor = STD_FLOOR
    fingerprint: list[list[Any]] = field(default_factory=list)

    def std(self, embodiment: str, stream: str) -> np.ndarray:
        """(D,) the std ``stream`` ("state" or "action") of ``embodiment`` is normalized with."""
        return self._get(embodiment, stream).std(self.std_floor)

    def _get(self, embodiment: str, stream: str) -> Moments:
        if embodiment not in self.per_embodiment:
            valid = ", ".join(sorted(self.per_embodiment)) or "(none)"
            raise DataError(f"no normalization statistics for embodiment '{embodiment}'. Have: {valid}")
        return self.per_embodiment[embodiment][stream]

    def normalize(self, embodiment: str, stream: str, x: np.ndarray) -> np.ndarray:
        """(…, D) raw -> normalized; ``stream`` is "state" or "action"."""
        m = self._get(embodiment, stream)
        return (x - m.mean) / m.std(self.std_floor)

    def unnormalize(self, embodiment: str, stream: str, x: np.ndarray) -> np.ndarray:
        m = self._get(embodiment, stream)
        return x * m.std(self.std_floor) + m.mean

    @staticmethod
    def merge(parts: list[DatasetStats]) -> DatasetStats:
        """Pool the statistics of several datasets (per embodiment, weighted by frame count)."""
        out: dict[str, dict[str, list[Moments]]] = {}
        for p in parts:
            for emb, streams in p.per_embodiment.items():
                for name, m in streams.items():
                    out.setdefault(emb, {}).setdefault(name, []).append(m)
        floor = parts[0].std_floor if parts else STD_FLOOR
        return DatasetStats({e: {n: Moments.pooled(ms) for n, ms in s.items()} for e, s in out.items()}, floor)

    def to_json(self) -> dict[str, Any]:
        return {
            "std_floor": self.std_floor.to_json(),
            "embodiments": {
                e: {n: m.to_json(self.std_floor) for n, m in s.items()} for e, s in self.per_embodiment.items()
            },
            "fingerprint": self.fingerprint,
        }

    @staticmethod
    def from_json(d: dict[str, Any]) -> DatasetStats:
        per = {e: {n: Moments.from_json(m) for n, m in s.items()} for e, s in d["embodiments"].items()}
        floor = StdFloor.from_json(d["std_floor"]) if "std_floor" in d else LEGACY_STD_FLOOR
        return DatasetStats(per, floor, d.get("fingerprint", []))

    def save(self, path: str | Path) -> None:
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_json(), indent=1))
        os.replace(tmp, path)

    @staticmethod
    def load(path: str | Path) -> DatasetStats:
        try:
            return DatasetStats.from_json(json.loads(Path(path).read_text()))
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise DataError(f"{path}: not a valid statistics file ({type(e).__name__})") from None


def fingerprint(index: DatasetIndex) -> list[list[Any]]:
    root = index.root if index.root.is_dir() else index.root.parent
    out = []
    for e in index.episodes:
        st = e.path.stat()
        out.append([str(e.path.relative_to(root)), st.st_size, st.st_mtime_ns])
    return out


def compute_stats(index: DatasetIndex, std_floor: StdFloor = STD_FLOOR) -> DatasetStats:
    """Read the joint streams (no images) of every robot episode and pool them per embodiment."""
    per: dict[str, dict[str, list[Moments]]] = {}
    for e in index.episodes:
        if e.meta.is_human_video:
            continue
        try:
            ep = read_episode(e.path, images=False)
        except DataError:
            continue  # an invalid stream (NaN, ...): the window dataset skips and reports it
        streams = per.setdefault(e.meta.embodiment, {"state": [], "action": []})
        for name, x in (("state", ep.states), ("action", ep.actions)):
            if streams[name] and streams[name][0].mean.shape != x.shape[1:]:
                raise DataError(
                    f"{e.path}: {name} dimension {x.shape[1]} differs from other '{e.meta.embodiment}' episodes"
                )
            streams[name].append(Moments.of(x))
    pooled = {emb: {n: _with_units(Moments.pooled(ms), emb, n) for n, ms in s.items()} for emb, s in per.items()}
    return DatasetStats(pooled, std_floor, fingerprint(index))


def _with_units(m: Moments, embodiment: str, stream: str) -> Moments:
    """``m`` with the units the robot declares for ``stream`` (none where the robot is unknown or they misfit)."""
    from dataclasses import replace

    from xr1cli.errors import XR1Error
    from xr1cli.robots.description import load_robot

    try:
        robot = load_robot(embodiment)
    except XR1Error:
        return m
    units = tuple(robot.state_units if stream == "state" else robot.action_units)
    return replace(m, units=units) if len(units) == len(m.mean) else m


def cache_dir() -> Path:
    """Where xr1 caches what it derives from its inputs (``$XR1_CACHE_DIR``, ``$XDG_CACHE_HOME/xr1``, ``~/.cache/xr1``)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "xr1"


def stats_cache_path(folder: Path) -> Path:
    """The cached statistics of the dataset folder ``folder``."""
    key = hashlib.sha256(str(folder.resolve()).encode()).hexdigest()[:24]
    return cache_dir() / "stats" / f"{key}.json"


def _matching(path: Path, fp: list[list[Any]], std_floor: StdFloor) -> DatasetStats | None:
    if not path.is_file():
        return None
    try:
        stored = DatasetStats.load(path)
    except DataError:
        return None  # unreadable: recompute
    return stored if stored.fingerprint == fp and stored.std_floor == std_floor else None


def dataset_stats(index: DatasetIndex, std_floor: StdFloor = STD_FLOOR) -> DatasetStats:
    """The cached statistics of the episodes if they match them; else compute and cache them.

    Never writes into the dataset folder: the cache is :func:`stats_cache_path`.
    """
    folder = index.root if index.root.is_dir() else index.root.parent
    fp = fingerprint(index)
    cached = stats_cache_path(folder)
    for path in (cached, folder / STATS_FILE):
        stored = _matching(path, fp, std_floor)
        if stored is not None:
            return stored
    stats = compute_stats(index, std_floor)
    with contextlib.suppress(OSError):  # an unwritable cache still trains; the statistics are just not cached
        cached.parent.mkdir(parents=True, exist_ok=True)
        stats.save(cached)
    return stats

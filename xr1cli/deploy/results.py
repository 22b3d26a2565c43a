"""``results.json``: what ``xr1 deploy`` measured, in a documented schema (docs/deploy.md)."""

from __future__ import annotations

import contextlib
import json
import math
import statistics
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from xr1cli.errors import StorageError, writing

SCHEMA = "xr1.deploy.results/1"


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate (well-behaved at 0 and n, unlike the normal approximation)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass
class EpisodeResult:
    seed: int
    success: bool | None  # None: not measured (real hardware without a judge)
    steps: int
    stopped_by: str | None
    timing: dict[str, float]
    episode: str | None = None  # rollout episode file, relative to the results folder
    video: str | None = None
    # [mm] closest any end-effector came to the task's first keypoint as placed at reset (the object to reach
    # first: button, cube, drawer handle); None where the backend knows no keypoints (hardware)
    reach_mm: float | None = None
    # the robot tripped (entered its latched safe state) during this episode: reason, motor (None: bus, e-stop,
    # host), safe_state, cycle; None when it did not. The evaluation stops after such an episode.
    trip: dict[str, Any] | None = None


def append_log(folder: Path, line: str) -> Path:
    """Append one line to ``folder/deploy.log`` (a robot trip, ...); StorageError if it cannot be written."""
    path = folder / "deploy.log"
    with writing("appending to", path), open(path, "a") as f:
        f.write(line.rstrip("\n") + "\n")
    return path


def median_reach(episodes: list[EpisodeResult]) -> float | None:
    """The median of the episodes' ``reach_mm`` (None when no episode measured it)."""
    values = [e.reach_mm for e in episodes if e.reach_mm is not None]
    return statistics.median(values) if values else None


@dataclass
class DeployResults:
    robot: str
    task: str
    backend: str
    source: str  # checkpoint path or "scripted-expert"
    chunking: str
    perturb: list[str]
    instruction_mode: str
    sampling: dict[str, Any] | None = None  # how a flow policy's chunks were sampled (None: an expert)
    engine: str | None = None  # what computed a policy's chunks: eager | onnx (None: an expert)
    episodes: list[EpisodeResult] = field(default_factory=list)

    @property
    def success_measured(self) -> bool:
        """False where an episode's success is unknown (real hardware without a judge)."""
        return all(e.success is not None for e in self.episodes)

    def aggregate(self) -> dict[str, Any]:
        n = len(self.episodes)
        k = sum(bool(e.success) for e in self.episodes)
        lo, hi = wilson_interval(k, n)
        measured = self.success_measured
        cycles = [e.timing.get("p50_ms", 0.0) for e in self.episodes if e.timing.get("steps")]
        p99 = [e.timing.get("p99_ms", 0.0) for e in self.episodes if e.timing.get("steps")]
        return {
            "episodes": n,
            "successes": k if measured else None,
            "success_rate": (k / n if n else 0.0) if measured else None,
            "ci95": [lo, hi] if measured else None,
            "ci_method": "wilson",
            "mean_steps": sum(e.steps for e in self.episodes) / n if n else 0.0,
            "cycle_p50_ms": float(sorted(cycles)[len(cycles) // 2]) if cycles else 0.0,
            "cycle_p99_ms": max(p99) if p99 else 0.0,
            "missed_deadlines": int(sum(e.timing.get("missed_deadlines", 0) for e in self.episodes)),
            "median_reach_mm": median_reach(self.episodes),
            "trips": sum(e.trip is not None for e in self.episodes),
        }

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        unmeasured = {} if self.success_measured else {"success_measured": False}
        return {"schema": SCHEMA, **d, "aggregate": self.aggregate(), **unmeasured}

    def write(self, folder: Path) -> Path:
        """Write ``folder/results.json`` atomically (tmp + rename).

        Raises:
            StorageError: it cannot be written; the previous results.json (one episode fewer) is kept.
        """
        path = folder / "results.json"
        tmp = path.with_suffix(".json.tmp")
        n = len(self.episodes)
        kept = f"the previous {path.name} (the first {n - 1} episodes) is kept" if path.exists() else ""
        try:
            with writing(f"writing the results of episode {n} to", path, kept):
                tmp.write_text(json.dumps(self.to_json(), indent=2))
                tmp.replace(path)
        except StorageError:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
            raise
        return path

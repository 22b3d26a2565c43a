"""A dataset is a folder of episodes, searched recursively. Its index comes from MCAP summaries alone.

Bad files never hide the good ones: indexing collects one line per bad file in :attr:`DatasetIndex.errors`
and logs a warning listing them; ``validate_dataset`` reads everything and reports every problem.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from xr1cli.data import schemas
from xr1cli.data.meta import EpisodeMeta
from xr1cli.data.reader import decode_jpeg, inspect_episode, read_episode
from xr1cli.data.writer import PART_SUFFIX
from xr1cli.errors import DataError, XR1Error

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class EpisodeInfo:
    path: Path
    meta: EpisodeMeta
    counts: dict[str, int]  # topic -> message count, from the summary statistics

    @property
    def n_frames(self) -> int:
        return self.meta.n_frames

    @property
    def action_dim(self) -> int:
        return len(self.meta.action_names)

    @property
    def has_phases(self) -> bool:
        """Every frame has a ``/phase`` label (scripted recordings); older episodes have none."""
        return self.n_frames > 0 and self.counts.get(schemas.PHASE_TOPIC, 0) == self.n_frames


@dataclass
class DatasetIndex:
    root: Path
    episodes: list[EpisodeInfo] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)  # one line per file that is not a valid episode
    partial: list[Path] = field(default_factory=list)  # *.mcap.part files: unfinished, recoverable

    @property
    def n_frames(self) -> int:
        return sum(e.n_frames for e in self.episodes)

    def summary(self) -> dict[str, Any]:
        """Counts for `xr1 data info`."""
        eps = self.episodes
        return {
            "root": str(self.root),
            "episodes": len(eps),
            "frames": self.n_frames,
            "duration_s": round(sum(e.meta.duration for e in eps), 3),
            "successes": sum(1 for e in eps if e.meta.success),
            "phase_labelled": sum(1 for e in eps if e.has_phases),
            "embodiments": dict(Counter(e.meta.embodiment for e in eps)),
            "tasks": dict(Counter(e.meta.task for e in eps)),
            "sources": dict(Counter(e.meta.source for e in eps)),
            "cameras": dict(Counter(c for e in eps for c in e.meta.cameras)),
            "invalid": list(self.errors),
            "partial": [str(p) for p in self.partial],
        }


def find_episodes(root: str | Path) -> tuple[list[Path], list[Path]]:
    """(finished ``*.mcap`` files, unfinished ``*.mcap.part`` files) under ``root``, sorted."""
    root = Path(root)
    if root.is_file():
        return ([root], []) if not root.name.endswith(PART_SUFFIX) else ([], [root])
    if not root.is_dir():
        raise DataError(f"{root}: no such dataset folder")
    files = sorted(p for p in root.rglob("*.mcap") if p.is_file())
    return files, sorted(p for p in root.rglob(f"*{PART_SUFFIX}") if p.is_file())


def known_robots() -> dict[str, int | None]:
    """Robot name -> action dimension (None where the description does not load) for every robot on the path."""
    from xr1cli.robots.description import load_robot, robot_names

    out: dict[str, int | None] = {}
    for name in robot_names():
        try:
            out[name] = load_robot(name).action_dim
        except XR1Error:
            out[name] = None
    return out


def check_embodiment(meta: EpisodeMeta, where: str, robots: dict[str, int | None] | None = None) -> None:
    """A robot episode must name a robot that exists, with the robot's action dimension."""
    if meta.is_human_video:
        return
    robots = known_robots() if robots is None else robots
    if meta.embodiment not in robots:
        valid = ", ".join(sorted(robots)) or "(none)"
        raise DataError(f"{where}: unknown embodiment '{meta.embodiment}'. Valid: {valid} (or source human-video)")
    dim = robots[meta.embodiment]
    for kind, n in (("state", len(meta.state_names)), ("action", len(meta.action_names))):
        if dim is not None and n != dim:
            raise DataError(f"{where}: {kind} has {n} values, robot '{meta.embodiment}' has {dim}")


def index_dataset(root: str | Path, *, embodiment_check: bool = True, warn: bool = True) -> DatasetIndex:
    """Index every episode under ``root`` from its MCAP summary (no message is read)."""
    paths, partial = find_episodes(root)
    index = DatasetIndex(Path(root), partial=partial)
    robots = known_robots() if embodiment_check else {}
    for path in paths:
        try:
            meta, counts = inspect_episode(path)
            if embodiment_check:
                check_embodiment(meta, str(path), robots)
        except DataError as e:
            index.errors.append(str(e))
            continue
        index.episodes.append(EpisodeInfo(path, meta, counts))
    if warn and index.errors:
        log.warning("skipped %d invalid episode file(s):\n  %s", len(index.errors), "\n  ".join(index.errors))
    if warn and partial:
        log.warning("ignored %d unfinished *.part file(s) (see `xr1 data recover`)", len(partial))
    return index


def validate_episode(
    path: str | Path,
    *,
    embodiment_check: bool = True,
    decode_images: bool = True,
    robots: dict[str, int | None] | None = None,
) -> EpisodeMeta:
    """Read everything in one episode (every stream, every JPEG); raise DataError on the first problem."""
    ep = read_episode(path)
    if embodiment_check:
        check_embodiment(ep.meta, str(ep.path), robots)
    if decode_images:
        for cam, frames in ep.jpeg.items():
            shapes = {decode_jpeg(b, f"{ep.path} {schemas.camera_topic(cam)}").shape for b in frames}
            if len(shapes) > 1:
                raise DataError(f"{ep.path}: camera '{cam}' images have mismatched sizes {sorted(shapes)}")
    return ep.meta


def validate_dataset(root: str | Path, *, embodiment_check: bool = True) -> list[tuple[Path, str | None]]:
    """(path, problem or None) for every episode file and every unfinished ``*.part`` under ``root``."""
    paths, partial = find_episodes(root)
    robots = known_robots() if embodiment_check else None
    report: list[tuple[Path, str | None]] = []
    for path in paths:
        try:
            validate_episode(path, embodiment_check=embodiment_check, robots=robots)
            report.append((path, None))
        except DataError as e:
            report.append((path, str(e)))
    for path in partial:
        report.append((path, f"{path}: unfinished episode; salvage it with `xr1 data recover {path}`"))
    return report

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

from xr1cli.data import rules, schemas
from xr1cli.data.meta import EpisodeMeta
from xr1cli.data.reader import decode_jpeg, inspect_episode, read_episode
from xr1cli.data.writer import PART_SUFFIX
from xr1cli.errors import DataError, XR1Error
from xr1cli.robots.description import ROBOT_PATH_HINT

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


@dataclass(frozen=True)
class RobotLayout:
    """What an episode of a robot must match: its state and action names and the cameras it has."""

    action_names: tuple[str, ...]
    cameras: tuple[str, ...]
    state_names: tuple[str, ...] = ()  # () = the action's

    @property
    def action_dim(self) -> int:
        return len(self.action_names)

    def names(self, stream: str) -> tuple[str, ...]:
        """The names of ``stream`` ("state" or "action")."""
        return (self.state_names or self.action_names) if stream == "state" else self.action_names


def known_robots() -> dict[str, RobotLayout | None]:
    """Robot name -> its layout (None where the description does not load) for every robot on the path."""
    from xr1cli.robots.description import load_robot, robot_names

    out: dict[str, RobotLayout | None] = {}
    for name in robot_names():
        try:
            desc = load_robot(name)
            out[name] = RobotLayout(desc.action_names, desc.camera_names, desc.state_names)
        except XR1Error:
            out[name] = None
    return out


def check_embodiment(
    meta: EpisodeMeta, where: str, robots: dict[str, RobotLayout | None] | None = None, *, names: bool = True
) -> None:
    """A robot episode names a robot that exists, with the robot's action dimension.

    With ``names`` (``xr1 data validate``), also: its state and action names are the robot's and its cameras are
    cameras of the robot (a subset: a camera an episode lacks is a masked slot in training). Indexing for
    training checks the dimension only, so data recorded before this rule still trains.
    """
    if meta.is_human_video:
        return
    robots = known_robots() if robots is None else robots
    if meta.embodiment not in robots:
        valid = ", ".join(sorted(robots)) or "(none)"
        raise DataError(
            f"{where}: unknown embodiment '{meta.embodiment}'. Valid: {valid} (or source human-video); "
            f"{ROBOT_PATH_HINT}"
        )
    layout = robots[meta.embodiment]
    if layout is None:
        raise DataError(f"{where}: robot '{meta.embodiment}' has a description that does not load (`xr1 robots list`)")
    for kind, values in (("state", meta.state_names), ("action", meta.action_names)):
        wanted = layout.names(kind)
        if len(values) != len(wanted):
            raise DataError(f"{where}: {kind} has {len(values)} values, robot '{meta.embodiment}' has {len(wanted)}")
        if names and tuple(values) != wanted:
            raise DataError(f"{where}: {kind}_names {list(values)} are not robot '{meta.embodiment}'s {list(wanted)}")
    unknown = [c for c in meta.cameras if c not in layout.cameras]
    if names and unknown:
        raise DataError(
            f"{where}: camera(s) {', '.join(unknown)} are not cameras of robot '{meta.embodiment}': "
            f"{', '.join(layout.cameras)}"
        )


def index_dataset(root: str | Path, *, embodiment_check: bool = True, warn: bool = True) -> DatasetIndex:
    """Index every episode under ``root`` from its MCAP summary (no message is read)."""
    paths, partial = find_episodes(root)
    index = DatasetIndex(Path(root), partial=partial)
    robots = known_robots() if embodiment_check else {}
    for path in paths:
        try:
            meta, counts = inspect_episode(path)
            if embodiment_check:
                check_embodiment(meta, str(path), robots, names=False)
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
    robots: dict[str, RobotLayout | None] | None = None,
) -> EpisodeMeta:
    """Read everything in one episode (every stream, every JPEG); raise DataError on the first problem."""
    ep = read_episode(path)
    if embodiment_check:
        check_embodiment(ep.meta, str(ep.path), robots)
    if decode_images:
        for cam, frames in ep.jpeg.items():
            _check_images(ep.path, cam, frames)
    return ep.meta


def _check_images(path: Path, camera: str, frames: list[bytes]) -> None:
    """Every image of a camera: a colour (3-component) JPEG of one size that decodes."""
    where = f"{path}: {schemas.camera_topic(camera)}"
    first: tuple[int, int] | None = None
    for i, data in enumerate(frames):
        try:
            height, width, components = rules.jpeg_layout(data)
        except ValueError as e:
            raise DataError(f"{where} frame {i}: {e}") from None
        if components != 3:
            kind = "grayscale" if components == 1 else f"{components}-component"
            raise DataError(f"{where} frame {i}: a {kind} JPEG; images are RGB (3 components)")
        first = first or (height, width)
        if (height, width) != first:
            raise DataError(
                f"{where}: images have mismatched sizes {first} (frame 0) and {(height, width)} (frame {i})"
            )
        decoded = decode_jpeg(data, f"{where} frame {i}")
        if decoded.shape[:2] != (height, width):
            raise DataError(
                f"{where} frame {i}: the JPEG header says {height}x{width}, it decodes to {decoded.shape[:2]}"
            )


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

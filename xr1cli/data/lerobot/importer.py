"""A LeRobot dataset folder (v3.0, v2.1, v2.0) -> one xr1 episode per LeRobot episode.

What maps to what (``docs/datasets.md`` has the table): ``observation.state`` / ``action`` with their names,
each camera (an MP4 stream or an image column) as ``/camera/<name>``, the episode's task string as the
instruction, ``fps``, ``next.success`` (any frame true) as the outcome, ``source = imported`` with an ``origin``
naming the folder and episode. xr1's own extra columns (``observation.ee_pose.<arm>``, ``xr1.phase``, the
``xr1/...`` episode fields an export writes) come back as they were. Every other feature is listed as dropped.

Each episode is written through :class:`EpisodeWriter` (``.part``, renamed when complete); a problem in episode
k discards its ``.part`` and stops, so the episodes before k stay complete and nothing half-written is left.
"""

from __future__ import annotations

import re
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

from xr1cli.data.lerobot import layout, require
from xr1cli.data.lerobot.layout import Dataset, Episode, Feature
from xr1cli.data.lerobot.mp4 import FrameCursor
from xr1cli.data.lerobot.rows import DataFile, EpisodeRows, camera_frames, episode_rows
from xr1cli.data.meta import EpisodeMeta
from xr1cli.data.writer import EpisodeWriter, encode_jpeg
from xr1cli.errors import DataError

IMPORTED = "imported"


@dataclass(frozen=True)
class ImportReport:
    episodes: tuple[Path, ...]  # the xr1 episodes written, in LeRobot episode order
    frames: int
    embodiment: str
    cameras: tuple[str, ...]
    dropped: tuple[str, ...]  # LeRobot features that have no place in an xr1 episode
    robot_folder: Path | None = None  # the data-only robot folder written for an unknown embodiment
    robot_problem: str = ""  # why none was written where the embodiment is unknown


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "lerobot"


def _vector_feature(ds: Dataset, key: str) -> Feature:
    f = ds.features.get(key)
    if f is None:
        raise DataError(f"{ds.info_path}: no '{key}' feature (xr1 imports robot data: state and action)")
    if len(f.shape) != 1 or not f.dtype.startswith("float"):
        raise DataError(f"{ds.info_path}: '{key}' is {f.dtype} {list(f.shape)}; xr1 needs a 1-D float vector")
    return f


def import_lerobot(
    src: str | Path,
    out: str | Path,
    *,
    embodiment: str | None = None,
    task: str | None = None,
    action_space: str = "unknown",
) -> ImportReport:
    """Import every episode of the dataset at ``src`` into the folder ``out``.

    Args:
        src: A LeRobot dataset folder (a local copy, e.g. a downloaded hub snapshot).
        out: Folder for the xr1 episodes (created).
        embodiment: The xr1 robot name [default: the dataset's robot_type, else the folder name].
        task: The xr1 task name [default: the folder name].
        action_space: Declared in the data-only robot folder written for an unknown embodiment
            (``out/robots/<embodiment>``); LeRobot datasets do not say what their actions mean.
    """
    require()
    src = Path(src)
    ds = layout.open_dataset(src)
    tasks = layout.read_tasks(ds)
    state, action = _vector_feature(ds, layout.STATE_KEY), _vector_feature(ds, layout.ACTION_KEY)
    if state.shape != action.shape:
        raise DataError(
            f"{ds.info_path}: state has {state.shape[0]} values, action {action.shape[0]}: an xr1 state has the "
            "action's layout (docs/episodes.md)"
        )
    names = action.names or tuple(f"a{i}" for i in range(action.shape[0]))
    cams = {key: layout.camera_name(key) for key in ds.camera_keys}
    if len(set(cams.values())) != len(cams):
        raise DataError(f"{ds.info_path}: camera keys {list(cams)} give duplicate xr1 camera names")
    ee_keys = [k for k, f in ds.features.items() if k.startswith(layout.EE_PREFIX) and f.shape == (7,)]
    used = {layout.STATE_KEY, layout.ACTION_KEY, layout.SUCCESS_KEY, layout.PHASE_KEY, *cams, *ee_keys}
    dropped = tuple(k for k in ds.features if k not in used and k not in layout.BOOKKEEPING)
    columns = [k for k in ds.features if k in used and ds.features[k].dtype != "video"]
    columns += [k for k in ("timestamp", "frame_index", "episode_index", "task_index") if k in ds.features]
    embodiment = embodiment or _slug(ds.robot_type or src.resolve().name)
    out = Path(out)
    meta = EpisodeMeta(
        embodiment=embodiment,
        task=task or _slug(src.resolve().name),
        instruction="",
        seed=0,
        fps=float(ds.fps),
        source=IMPORTED,
        cameras=tuple(cams.values()),
        state_names=names,
        action_names=names,
    )
    rows: DataFile | None = None
    cursors: dict[Path, FrameCursor] = {}
    written: list[Path] = []
    # One thread per camera, in order (a camera's video is decoded forward only): episode k+1's frames decode
    # while episode k is written. A problem in k+1 surfaces only after k is complete.
    threads = {key: ThreadPoolExecutor(max_workers=1) for key in cams}
    pending: _Pending | None = None
    try:
        for ep in ds.episodes:
            try:
                if rows is None or rows.path != ep.data_file:
                    rows = DataFile(ep.data_file, ds, columns)
                er = episode_rows(ds, ep, rows, tasks, ee_keys)
                ep_meta = replace(
                    meta,
                    task=str(ep.extra.get("xr1/task") or meta.task),
                    instruction=er.instruction,
                    seed=int(ep.extra.get("xr1/seed") or 0),
                    extra={"origin": f"lerobot {ds.version} dataset {src.resolve()} episode {ep.index}", **er.extra},
                )
                futures = {
                    name: threads[key].submit(_jpeg_frames, ds, ep, key, rows, er, _cursor(ep, key, cursors))
                    for key, name in cams.items()
                }
                current = _Pending(ep_meta, er, futures, f"{_slug(ds.root.resolve().name)}-ep{ep.index:06d}")
            except BaseException:
                if pending is not None:
                    written.append(_write(pending, ee_keys, out))
                raise
            if pending is not None:
                written.append(_write(pending, ee_keys, out))
            pending = current
        if pending is not None:
            written.append(_write(pending, ee_keys, out))
    finally:
        for pool in threads.values():
            pool.shutdown(cancel_futures=True)
    frames = sum(ep.length for ep in ds.episodes[: len(written)])
    report = ImportReport(tuple(written), frames, embodiment, tuple(cams.values()), dropped)
    return _robot_folder(report, out, names, ds, action_space) if written else report


def _robot_folder(report: ImportReport, out: Path, names: tuple[str, ...], ds: Dataset, space: str) -> ImportReport:
    """An embodiment xr1 does not know gets a data-only robot folder beside the episodes (out/robots/<name>)."""
    from xr1cli.data.meta import default_camera_roles
    from xr1cli.errors import RobotDescriptionError
    from xr1cli.robots.description import Camera, robot_names, write_data_only

    if report.embodiment in robot_names():
        return report
    grippers = tuple(n for n in names if "gripper" in n.lower())
    roles = default_camera_roles(report.embodiment, report.cameras)
    try:
        folder = write_data_only(
            out / "robots",
            report.embodiment,
            names=names,
            grippers=grippers,
            cameras=tuple(Camera(c, r) for c, r in zip(report.cameras, roles, strict=True)),
            control_hz=float(ds.fps),
            action_space=space,
            title=f"{report.embodiment}, imported from the LeRobot dataset {ds.root.resolve().name}",
        )
    except RobotDescriptionError as e:
        return replace(report, robot_problem=str(e))
    return replace(report, robot_folder=folder)


@dataclass
class _Pending:
    """An episode read and checked, its camera frames decoding on the camera threads."""

    meta: EpisodeMeta
    rows: EpisodeRows
    images: dict[str, Future[list[bytes]]]  # camera -> T JPEG images
    name: str


def _cursor(ep: Episode, key: str, cursors: dict[Path, FrameCursor]) -> FrameCursor | None:
    """The decoder of the video file holding this episode's frames of camera ``key`` (kept across episodes)."""
    if key not in ep.videos or not ep.videos[key][0].is_file():
        return None
    return cursors.setdefault(ep.videos[key][0], FrameCursor(ep.videos[key][0]))


def _jpeg_frames(
    ds: Dataset, ep: Episode, key: str, rows: DataFile, er: EpisodeRows, cursor: FrameCursor | None
) -> list[bytes]:
    """One camera's frames as JPEG (runs on that camera's thread: decoding and encoding release the GIL)."""
    return [f if isinstance(f, bytes) else encode_jpeg(f) for f in camera_frames(ds, ep, key, rows, er, cursor)]


def _write(p: _Pending, ee_keys: list[str], out: Path) -> Path:
    """Write one episode (``.part``, renamed when complete; discarded on a problem)."""
    images = {cam: f.result() for cam, f in p.images.items()}
    v = p.rows.vectors
    # 10 s chunks: a tenth of the fsyncs of a recording's 1 s; the source stays, so a crash costs a re-run only
    with EpisodeWriter(out, p.meta, name=p.name, chunk_seconds=10.0, require_robot=False) as w:
        try:
            for i in range(p.rows.n_frames):
                ee = {k.removeprefix(layout.EE_PREFIX): v[k][i] for k in ee_keys} or None
                phase = p.rows.phases[i] if p.rows.phases is not None else None
                w.add_step(
                    {c: images[c][i] for c in images}, v[layout.STATE_KEY][i], v[layout.ACTION_KEY][i], ee, phase
                )
        except DataError as e:
            w.discard()
            raise DataError(f"{p.rows.where}: {e}") from None
        return w.finish(success=p.rows.success, note=p.rows.note)

"""A LeRobot dataset folder (v3.0, v2.1, v2.0) -> one xr1 episode per LeRobot episode.

What maps to what (``docs/datasets.md`` has the table): ``observation.state`` / ``action`` with their names,
each camera (an MP4 stream or an image column) as ``/camera/<name>``, the episode's task string as the
instruction, ``fps``, ``next.success`` (any frame true) as the outcome, ``source = imported`` with an ``origin``
naming the folder and episode. xr1's own extra columns (``observation.ee_pose.<arm>``, ``xr1.phase``, the
``xr1/...`` episode fields an export writes) come back as they were. Every other feature is listed as dropped.

An import completes or leaves ``out`` as it was: everything (the episodes, and the data-only robot folder of an
embodiment xr1 does not know, checked before the first episode) is written into a temporary folder beside
``out`` (``.<out>.importing-<id>``), which becomes ``out`` at the end; a problem, Ctrl-C or a full disk removes
it. ``out`` must not exist or be empty.

The robot folder's ``[action]`` holds the action's names; a state that holds other values (other names, or
another number of them, e.g. an end-effector pose and the displacements commanded) gets a ``[state]`` table of its
own, and an identical one none (the single-list form of every robot xr1 knows). The gripper values of both are
``grippers`` (``--gripper``: each a state or an action value), none (``--no-gripper``: ``grippers=()``), or else
the values whose name contains "gripper".
"""

from __future__ import annotations

import os
import re
import shutil
import uuid
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

from xr1cli.data.lerobot import layout, require
from xr1cli.data.lerobot.layout import Dataset, Episode, Feature
from xr1cli.data.lerobot.mp4 import FrameCursor
from xr1cli.data.lerobot.rows import DataFile, EpisodeRows, camera_frames, episode_rows
from xr1cli.data.meta import EpisodeMeta
from xr1cli.data.writer import EpisodeWriter, encode_jpeg
from xr1cli.errors import DataError, UsageError, unknown_choice, writing

IMPORTED = "imported"


@dataclass(frozen=True)
class ImportReport:
    episodes: tuple[Path, ...]  # the xr1 episodes written, in LeRobot episode order
    frames: int
    embodiment: str
    cameras: tuple[str, ...]
    dropped: tuple[str, ...]  # LeRobot features that have no place in an xr1 episode
    robot_folder: Path | None = None  # the data-only robot folder written for an unknown embodiment
    grippers: tuple[str, ...] = ()  # that folder's gripper values of the action
    state_grippers: tuple[str, ...] = ()  # ... and of the state
    state_names: tuple[str, ...] = ()  # the state's values, where they are not the action's; () where they are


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
    grippers: tuple[str, ...] | None = None,
) -> ImportReport:
    """Import every episode of the dataset at ``src`` into the folder ``out``.

    Args:
        src: A LeRobot dataset folder (a local copy, e.g. a downloaded hub snapshot).
        out: Folder for the xr1 episodes (created).
        embodiment: The xr1 robot name [default: the dataset's robot_type, else the folder name].
        task: The xr1 task name [default: the folder name].
        action_space: Declared in the data-only robot folder written for an unknown embodiment
            (``out/robots/<embodiment>``); LeRobot datasets do not say what their actions mean.
        grippers: That folder's gripper values, of the state or the action (``()``: a robot without a gripper)
            [default: the values whose name contains "gripper"; none found is an error naming the options].

    Raises:
        UsageError: ``out`` holds files, or a gripper value is neither a state nor an action value.
        DataError: the dataset is not readable or not consistent (info.json's counts included); ``out`` unchanged.
    """
    require()
    src = Path(src)
    ds = layout.open_dataset(src)
    tasks = layout.read_tasks(ds)
    state, action = _vector_feature(ds, layout.STATE_KEY), _vector_feature(ds, layout.ACTION_KEY)
    names = action.names or tuple(f"a{i}" for i in range(action.shape[0]))
    state_names = _state_names(state, names)
    cams = {key: layout.camera_name(key) for key in ds.camera_keys}
    if len(set(cams.values())) != len(cams):
        raise DataError(f"{ds.info_path}: camera keys {list(cams)} give duplicate xr1 camera names")
    ee_keys = [k for k, f in ds.features.items() if k.startswith(layout.EE_PREFIX) and f.shape == (7,)]
    used = {layout.STATE_KEY, layout.ACTION_KEY, layout.SUCCESS_KEY, layout.PHASE_KEY, *cams, *ee_keys}
    dropped = tuple(k for k in ds.features if k not in used and k not in layout.BOOKKEEPING)
    columns = [k for k in ds.features if k in used and ds.features[k].dtype != "video"]
    columns += [k for k in ("timestamp", "frame_index", "episode_index", "task_index") if k in ds.features]
    _check_totals(ds, tasks)
    embodiment = embodiment or _slug(ds.robot_type or src.resolve().name)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        raise UsageError(f"--out {out} is not empty: an import writes a new folder (choose another --out)")
    state_grippers, grippers = _grippers(state_names, names, grippers, embodiment)
    meta = EpisodeMeta(
        embodiment=embodiment,
        task=task or _slug(src.resolve().name),
        instruction="",
        seed=0,
        fps=float(ds.fps),
        source=IMPORTED,
        cameras=tuple(cams.values()),
        state_names=state_names,
        action_names=names,
    )
    vectors = _Vectors(state_names, state_grippers, names, grippers)
    tmp = out.parent / f".{out.name}.importing-{uuid.uuid4().hex[:8]}"
    with writing("creating", tmp):
        tmp.mkdir(parents=True)
    try:
        robot_folder = _robot_folder(embodiment, tmp, vectors, tuple(cams.values()), ds, action_space)
        written = _import_episodes(ds, src, tmp, meta, cams, columns, tasks, ee_keys)
        with writing("moving the imported episodes to", out):
            if out.is_dir():
                out.rmdir()  # empty (checked above)
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    frames = sum(ep.length for ep in ds.episodes)
    return ImportReport(
        tuple(out / p.name for p in written),
        frames,
        embodiment,
        tuple(cams.values()),
        dropped,
        robot_folder=None if robot_folder is None else out / "robots" / robot_folder.name,
        grippers=grippers,
        state_grippers=state_grippers,
        state_names=() if vectors.single_list else state_names,
    )


def _import_episodes(
    ds: Dataset,
    src: Path,
    out: Path,
    meta: EpisodeMeta,
    cams: dict[str, str],
    columns: list[str],
    tasks: dict[int, str],
    ee_keys: list[str],
) -> list[Path]:
    """Write every episode into ``out``; the first problem stops (the caller removes ``out``)."""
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
    return written


def _check_totals(ds: Dataset, tasks: dict[int, str]) -> None:
    """info.json's counts against the episode table and the task list (a count it does not give is not checked)."""
    counts = {
        "total_episodes": len(ds.episodes),
        "total_frames": sum(ep.length for ep in ds.episodes),
        "total_tasks": len(tasks),
    }
    for key, found in counts.items():
        stated = ds.totals.get(key)
        if stated is not None and stated != found:
            where = "the task list" if key == "total_tasks" else "the episode table"
            raise DataError(f"{ds.info_path}: {key} is {stated}, {where} has {found}")


def _state_names(state: Feature, action_names: tuple[str, ...]) -> tuple[str, ...]:
    """The state's own names; an unnamed state of the action's size takes the action's (the single-list form)."""
    if state.names:
        return state.names
    if state.shape == (len(action_names),):
        return action_names
    return tuple(f"s{i}" for i in range(state.shape[0]))


@dataclass(frozen=True)
class _Vectors:
    """The values of the state and of the action, with their grippers (each in its vector's order)."""

    state_names: tuple[str, ...]
    state_grippers: tuple[str, ...]
    action_names: tuple[str, ...]
    action_grippers: tuple[str, ...]

    @property
    def single_list(self) -> bool:
        """The state holds the action's values: one list describes both (no ``[state]`` table)."""
        return self.state_names == self.action_names


def _grippers(
    state_names: tuple[str, ...], action_names: tuple[str, ...], grippers: tuple[str, ...] | None, embodiment: str
) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(the state's, the action's) gripper values: those asked for (checked, each a value of either vector), or
    those named like a gripper; none in either vector, for a robot xr1 does not know, is a UsageError (its robot
    folder must say whether it has a gripper)."""
    from xr1cli.robots.description import robot_names

    if grippers is None:
        named_so = tuple(tuple(n for n in names if "gripper" in n.lower()) for names in (state_names, action_names))
        if not any(named_so) and embodiment not in robot_names():
            if state_names == action_names:
                values = f"no action value of '{embodiment}' is named like a gripper ({', '.join(action_names)})"
            else:
                values = (
                    f"no state or action value of '{embodiment}' is named like a gripper (state: "
                    f"{', '.join(state_names)}; action: {', '.join(action_names)})"
                )
            raise UsageError(
                f"{values}: name its gripper values with --gripper NAME (repeat per arm), or pass --no-gripper for "
                "a robot without one"
            )
        return named_so[0], named_so[1]
    known = dict.fromkeys((*action_names, *state_names))
    for g in grippers:
        if g not in known:
            raise unknown_choice("gripper value (--gripper)", g, known)
    # in each vector's order
    return tuple(n for n in state_names if n in grippers), tuple(n for n in action_names if n in grippers)


def _robot_folder(
    embodiment: str, out: Path, vectors: _Vectors, cameras: tuple[str, ...], ds: Dataset, space: str
) -> Path | None:
    """An embodiment xr1 does not know gets a data-only robot folder beside the episodes (out/robots/<name>).

    Raises:
        RobotDescriptionError: it cannot be described (e.g. values after the last gripper), naming the options.
    """
    from xr1cli.data.meta import default_camera_roles
    from xr1cli.errors import RobotDescriptionError
    from xr1cli.robots.description import Camera, robot_names
    from xr1cli.robots.robot_toml import write_data_only

    if embodiment in robot_names():
        return None
    roles = default_camera_roles(embodiment, cameras)
    try:
        return write_data_only(
            out / "robots",
            embodiment,
            names=vectors.action_names,
            grippers=vectors.action_grippers,
            cameras=tuple(Camera(c, r) for c, r in zip(cameras, roles, strict=True)),
            control_hz=float(ds.fps),
            action_space=space,
            title=f"{embodiment}, imported from the LeRobot dataset {ds.root.resolve().name}",
            state_names=vectors.state_names,
            state_grippers=vectors.state_grippers,
        )
    except RobotDescriptionError as e:
        toml = str(out / "robots" / embodiment / "robot.toml")
        problem = "; ".join(_problem(line.removeprefix(toml), vectors.single_list) for line in str(e).splitlines())
        raise RobotDescriptionError(
            f"no robot folder can describe '{embodiment}': {problem}; name its gripper values with --gripper NAME, "
            "or --no-gripper for a robot without one (nothing was imported)"
        ) from None


def _problem(line: str, single_list: bool) -> str:
    """A problem of the temporary robot.toml without its path (it is gone), naming the vector where there are
    two tables."""
    for table in ("state", "action"):
        prefix = f" [{table}]: "
        if line.startswith(prefix):
            return line.removeprefix(prefix) if single_list else f"the {table}'s {line.removeprefix(prefix)}"
    return line.strip().removeprefix(": ")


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

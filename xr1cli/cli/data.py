"""`xr1 data info|validate|recover|video|import-video|import|export`: episode and dataset tools.

Formats: docs/episodes.md (xr1 episodes), docs/datasets.md (LeRobot import and export).
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from xr1cli.cli.common import console, err_console, group
from xr1cli.cli.helptext import examples
from xr1cli.errors import DataError, UsageError, unknown_choice

FORMATS = ("lerobot",)


def _size(text: str | None) -> tuple[int, int] | None:
    """'96x128' (height x width) -> (96, 128)."""
    if text is None:
        return None
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UsageError(f"--size takes HEIGHTxWIDTH in pixels, e.g. 96x96; got '{text}'") from None
    return h, w


def register(app: typer.Typer) -> None:
    data = group("Episode and dataset tools: one MCAP file per episode (see docs/episodes.md).")

    @data.command(
        help="Summarise a folder of episodes (searched recursively) from the MCAP summaries.",
        epilog=examples(("Episodes, frames and cameras per robot and task", "xr1 data info demos")),
    )
    def info(
        folder: Path = typer.Argument(..., help="Dataset folder (or one episode file)."),
        as_json: bool = typer.Option(False, "--json", help="Print machine-readable JSON."),
    ) -> None:
        from xr1cli.data.dataset import index_dataset, known_robots
        from xr1cli.robots.description import ROBOT_PATH_HINT

        # Counted whatever the embodiment; an unknown one is named once below (validate checks it per file).
        index = index_dataset(folder, embodiment_check=False, warn=False)
        robots = known_robots()
        unknown = Counter(e.meta.embodiment for e in index.episodes if not e.meta.is_human_video)
        unknown = Counter({k: v for k, v in unknown.items() if k not in robots})
        s = index.summary()
        if as_json:
            print(json.dumps(s, indent=2))
            return
        console.print(
            f"[bold]{folder}[/bold]: {s['episodes']} episodes, {s['frames']} frames, "
            f"{s['duration_s']:.1f} s, {s['successes']} successful, {s['phase_labelled']} phase-labelled"
        )
        table = Table()
        for col in ("embodiment", "task", "source"):
            table.add_column(col, no_wrap=True)
        for col in ("eps", "frames", "time [s]"):
            table.add_column(escape(col), justify="right", no_wrap=True)
        table.add_column("cameras")
        groups: dict[tuple[str, str, str], list] = {}
        for e in index.episodes:
            groups.setdefault((e.meta.embodiment, e.meta.task, e.meta.source), []).append(e)
        for (emb, task, source), eps in sorted(groups.items()):
            cams = sorted({c for e in eps for c in e.meta.cameras})
            table.add_row(
                emb,
                task,
                source,
                str(len(eps)),
                str(sum(e.n_frames for e in eps)),
                f"{sum(e.meta.duration for e in eps):.1f}",
                ", ".join(cams),
            )
        console.print(table)
        for line in s["invalid"]:
            err_console.print(f"invalid: {line}", highlight=False, markup=False, soft_wrap=True)
        for p in s["partial"]:
            err_console.print(f"unfinished: {p} (see `xr1 data recover`)", highlight=False, markup=False)
        for emb, n in sorted(unknown.items()):
            err_console.print(
                f"unknown embodiment: '{emb}' ({n} episodes) is not a robot xr1 knows; {ROBOT_PATH_HINT}",
                highlight=False,
                markup=False,
                soft_wrap=True,
            )
        if not index.episodes and s["invalid"]:
            raise DataError(f"{folder}: no valid episodes, {len(s['invalid'])} invalid file(s) (listed above)")

    @data.command(
        help="Read every episode fully; exit 1 naming each invalid one and why.",
        epilog=examples(
            ("Check a dataset before training on it", "xr1 data validate demos"),
            ("Episodes of a robot xr1 has no folder for", "xr1 data validate imported --no-robot-check"),
        ),
    )
    def validate(
        folder: Path = typer.Argument(..., help="Dataset folder (or one episode file)."),
        no_robot_check: bool = typer.Option(
            False, "--no-robot-check", help="Do not require the embodiment to be a known robot."
        ),
    ) -> None:
        from xr1cli.data.dataset import validate_dataset

        report = validate_dataset(folder, embodiment_check=not no_robot_check)
        if not report:
            raise DataError(f"{folder}: no episode files (*.mcap) found")
        bad = [err for _, err in report if err is not None]
        for line in bad:
            err_console.print(f"invalid: {line}", highlight=False, markup=False, soft_wrap=True)
        console.print(f"{len(report) - len(bad)} valid, {len(bad)} invalid episode files in {folder}")
        if bad:
            raise DataError(f"{len(bad)} of {len(report)} episode files in {folder} are invalid")

    @data.command(
        help="Salvage a partial (.mcap.part) or truncated episode into a valid one.",
        epilog=examples(
            (
                "The episode a crash left unfinished: a valid .mcap beside it",
                "xr1 data recover demos/press_button-ur5e-s7-20261225-101500-3f2a9c.mcap.part",
            )
        ),
    )
    def recover(
        file: Path = typer.Argument(..., help="The damaged or unfinished episode file."),
        out: Path | None = typer.Option(
            None, "--out", show_default="FILE without .part", help="Output episode file (.mcap)."
        ),
    ) -> None:
        from xr1cli.data.recover import recover_episode

        rec = recover_episode(file, out)
        console.print(
            f"recovered {rec.n_frames} frames into {rec.path} ({rec.reason}); success recorded as false. "
            f"The original is kept as {rec.original}: delete it once satisfied."
        )

    @data.command(
        help="Export one camera of an episode as an MP4 video.",
        epilog=examples(
            (
                "The front camera of one episode",
                (
                    "xr1 data video demos/press_button-ur5e-s0-20261225-101200-8e41d0.mcap",
                    "--camera front --out s0.mp4",
                ),
            )
        ),
    )
    def video(
        episode: Path = typer.Argument(..., help="Episode file (.mcap)."),
        camera: str = typer.Option(..., "--camera", help="Camera name (see `xr1 data info`)."),
        out: Path = typer.Option(..., "--out", help="Output video file (.mp4)."),
        fps: float | None = typer.Option(None, "--fps", show_default="the episode's", help="Frame rate [Hz]."),
    ) -> None:
        from xr1cli.data.video import export_video

        path = export_video(episode, camera, out, fps)
        console.print(f"wrote {path}")

    @data.command(
        "import-video",
        help="Turn a plain video into an actionless human-video episode.",
        epilog=examples(
            (
                "A phone video at 10 Hz and 96x96 pixels",
                "xr1 data import-video pour.mp4 --instruction 'pour water' --out human --fps 10 --size 96x96",
            )
        ),
    )
    def import_video(
        video_file: Path = typer.Argument(..., metavar="VIDEO", help="Video file (any format OpenCV reads)."),
        instruction: str = typer.Option(..., "--instruction", help="What the person does, in words."),
        out: Path = typer.Option(..., "--out", help="Output folder for the episode."),
        fps: float | None = typer.Option(None, "--fps", show_default="the video's", help="Resample to this rate [Hz]."),
        size: str | None = typer.Option(
            None, "--size", metavar="HxW", show_default="the video's", help="Resize to HEIGHTxWIDTH [px], e.g. 96x96."
        ),
        task: str = typer.Option("human-video", "--task", help="Task name stored in the metadata."),
    ) -> None:
        from xr1cli.data.reader import inspect_episode
        from xr1cli.data.video import import_video as do_import

        path = do_import(video_file, instruction, out, fps=fps, size=_size(size), task=task)
        meta, _ = inspect_episode(path)
        console.print(f"wrote {path}: {meta.n_frames} frames at {meta.fps:g} Hz")

    @data.command(
        "import",
        help="Import a dataset of another format (a local folder) as xr1 episodes.",
        epilog=examples(
            (
                "A LeRobot dataset from the hub (a robot xr1 does not know gets a data-only robot folder)",
                "xr1 data import ~/datasets/koch_pick_place --format lerobot --out imported",
            ),
            (
                "Named as an xr1 robot and task, its actions declared",
                (
                    "xr1 data import ~/datasets/so100_stack --format lerobot --out so100",
                    "--embodiment so100 --task stack --action-space joint_positions",
                ),
            ),
        ),
    )
    def import_(
        src: Path = typer.Argument(..., metavar="SRC", help="The dataset folder, e.g. a downloaded hub snapshot."),
        fmt: str = typer.Option(..., "--format", help="Dataset format: lerobot (v3.0, v2.1, v2.0)."),
        out: Path = typer.Option(..., "--out", help="Output folder for the episodes."),
        embodiment: str | None = typer.Option(
            None, "--embodiment", show_default="the dataset's robot_type", help="xr1 robot name."
        ),
        task: str | None = typer.Option(None, "--task", show_default="the folder name", help="xr1 task name."),
        action_space: str = typer.Option(
            "unknown",
            "--action-space",
            help="What the actions are, for a new robot folder: joint_positions | joint_deltas | ee_deltas | "
            "ee_poses | unknown.",
        ),
        gripper: list[str] = typer.Option(
            None,
            "--gripper",
            show_default="the values named like a gripper",
            help="A gripper value of a new robot folder, of its state or its action (repeat per arm; each closes an "
            "arm's values).",
        ),
        no_gripper: bool = typer.Option(False, "--no-gripper", help="A new robot folder has no gripper."),
    ) -> None:
        _check_format(fmt)
        from xr1cli.data.lerobot.importer import import_lerobot
        from xr1cli.robots.description import ACTION_SPACES

        if action_space not in ACTION_SPACES:
            raise unknown_choice("action space", action_space, ACTION_SPACES)
        if gripper and no_gripper:
            raise UsageError("--gripper and --no-gripper: choose one")
        grippers = () if no_gripper else tuple(gripper) if gripper else None
        rep = import_lerobot(src, out, embodiment=embodiment, task=task, action_space=action_space, grippers=grippers)
        console.print(
            f"imported {len(rep.episodes)} episodes, {rep.frames} frames into {out} "
            f"(embodiment '{rep.embodiment}', cameras {', '.join(rep.cameras)})"
        )
        if rep.dropped:
            console.print(f"not imported (no place in an xr1 episode): {', '.join(rep.dropped)}")
        if rep.robot_folder is not None:
            grips = f"gripper values {', '.join(rep.grippers)}" if rep.grippers else "no gripper"
            if rep.state_names:  # a [state] table of its own: say what it holds, it is not the action
                state_grips = f"gripper values {', '.join(rep.state_grippers)}" if rep.state_grippers else "no gripper"
                grips += f"; state {', '.join(rep.state_names)} apart from the action, {state_grips}"
            console.print(
                f"'{rep.embodiment}' is not a robot xr1 knows: wrote the data-only robot folder {rep.robot_folder} "
                f"(action space '{action_space}', {grips}; check it). Use it with: "
                f"export XR1_ROBOT_PATH={rep.robot_folder.parent.resolve()}"
            )

    @data.command(
        help="Export a folder of xr1 episodes as a dataset of another format.",
        epilog=examples(
            ("A LeRobot v3.0 dataset, H.264 videos", "xr1 data export demos --format lerobot --out demos-lerobot"),
            ("AV1 videos, as LeRobot's own", "xr1 data export demos --format lerobot --out demos-av1 --codec av1"),
        ),
    )
    def export(
        folder: Path = typer.Argument(..., help="Folder of xr1 episodes (one embodiment)."),
        fmt: str = typer.Option(..., "--format", help="Dataset format: lerobot (v3.0)."),
        out: Path = typer.Option(..., "--out", help="Output dataset folder (must not exist)."),
        codec: str = typer.Option(
            "h264", "--codec", help="Video codec: h264 (fast) | av1 (LeRobot's default: 1/3 the size, 1/2 the speed)."
        ),
    ) -> None:
        _check_format(fmt)
        from xr1cli.data.lerobot.exporter import export_lerobot
        from xr1cli.data.lerobot.mp4 import CODECS

        if codec not in CODECS:
            raise unknown_choice("video codec", codec, CODECS)
        rep = export_lerobot(folder, out, codec=codec)
        console.print(
            f"exported {rep.episodes} episodes, {rep.frames} frames to {rep.root} (LeRobot v3.0, "
            f"{rep.codec} video: {', '.join(rep.cameras)})"
        )
        if rep.dropped:
            console.print(f"dropped: {', '.join(rep.dropped)}")

    app.add_typer(data, name="data")


def _check_format(fmt: str) -> None:
    if fmt not in FORMATS:
        raise unknown_choice("dataset format", fmt, FORMATS)

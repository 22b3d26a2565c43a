"""`xr1 record`: demonstrations by keyboard or leader-arm teleoperation or scripted experts, one MCAP episode per
trial; with ``--policy``, the expert's corrections of a trained policy (DAgger, docs/recording.md)."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from xr1cli.cli import can_options, checks
from xr1cli.cli.common import console, err_console
from xr1cli.cli.helptext import examples
from xr1cli.errors import HardwareError, Interrupted
from xr1cli.progress import TaskProgress


def _ask_keep() -> bool:
    """Ctrl-C during a trial: ask on a TTY whether to keep the episode in progress; keep it otherwise."""
    if not sys.stdin.isatty():
        return True
    try:
        answer = err_console.input("\ninterrupted: keep the episode in progress? [Y/n] ")
    except (EOFError, KeyboardInterrupt):
        return True
    return not answer.strip().lower().startswith("n")


def _teleop(value: str) -> str:
    from xr1cli.teleop.recorder import TELEOPS

    return checks.choice("teleop", TELEOPS)(value)  # type: ignore[return-value]


def _takeover(value: str | None) -> str | None:
    """``--takeover-after A:B`` [s]: checked here, so a malformed range answers before anything loads."""
    if value is not None:
        from xr1cli.teleop.corrections import Takeover

        checks._answer(lambda: Takeover.parse(value))
    return value


def _chunking(value: str | None) -> str | None:
    return None if value is None else checks.chunking(value)


def _engine(value: str | None) -> str | None:
    from xr1cli.models.policy.engine import ENGINES

    return checks.choice("inference engine", ENGINES)(value)


EXAMPLES = examples(
    (
        "100 demonstrations of the task's scripted expert (successful trials are kept)",
        "xr1 record --robot ur5e --task press_button --episodes 100 --out demos",
    ),
    (
        "Teleoperate with the keyboard (works over SSH; the camera view: OUT/preview.png)",
        "xr1 record --robot ur5e --task pick_place --teleop keyboard --episodes 5 --out demos-keyboard",
    ),
    (
        "Corrections (DAgger): a policy drives 1.5-6 s, then the expert takes over and is recorded",
        (
            "xr1 record --robot ur5e --task pick_place --policy checkpoints/finetune --episodes 50",
            "--takeover-after 1.5:6 --out corrections",
        ),
    ),
    (
        "Leader arms replaying the expert on emulated buses: leader teleoperation without hardware",
        ("xr1 record --robot agilex_dual --task handover --teleop leader --emulate", "--episodes 2 --out /tmp/try"),
    ),
)


def register(app: typer.Typer) -> None:
    @app.command(
        help="Record demonstrations: keyboard or leader-arm teleoperation, or scripted experts.\n\n"
        "With --policy: corrections (DAgger). A trained policy drives each trial until the takeover, then the "
        "scripted expert takes over from the state it left; only the expert's steps are written (source "
        "'correction').",
        epilog=EXAMPLES,
    )
    def record(
        robot: str = typer.Option(
            ..., "--robot", callback=checks.robot, help="Robot name (see `xr1 robots list`) or folder."
        ),
        task: str = typer.Option(..., "--task", callback=checks.task, help="Task name (see `xr1 tasks list`)."),
        teleop: str = typer.Option("scripted", "--teleop", callback=_teleop, help="keyboard | scripted | leader."),
        # The bounds of --episodes, --seed and --camera-size are checked by teleop.recorder.validate.
        episodes: int = typer.Option(
            1, "--episodes", metavar="INTEGER [x>=1]", help="Trials to run (scripted: successful ones are kept)."
        ),
        out: Path = typer.Option(Path("episodes"), "--out", help="Folder the episodes (.mcap) are written to."),
        seed: int = typer.Option(
            0, "--seed", metavar="INTEGER [x>=0]", help="Seed of the first trial; trial i uses seed + i."
        ),
        keep_failed: bool = typer.Option(False, "--keep-failed", help="Scripted: keep unsuccessful episodes too."),
        camera_size: int = typer.Option(
            96, "--camera-size", metavar="INTEGER [16<=x<=1024]", help="Square image size of every camera [px]."
        ),
        perturb: str = typer.Option(
            "",
            "--perturb",
            callback=checks.perturbations,
            metavar="NAME,...",
            help="Comma-separated perturbations, e.g. lighting,distractors.",
        ),
        preview: Path | None = typer.Option(
            None,
            "--preview",
            show_default="OUT/preview.png",
            help="Keyboard: PNG of the external camera, refreshed live.",
        ),
        emulate: bool = typer.Option(
            False,
            "--emulate",
            help="Leader: emulated leader arms (virtual buses) replay the task's scripted expert (--backend can: "
            "and emulated followers in-process, unless --emulator-control).",
        ),
        hardware: Path | None = typer.Option(
            None,
            "--hardware",
            exists=True,
            dir_okay=False,
            help="Leader: a hardware.toml with [[leaders]] (--backend can: and the follower arms).",
        ),
        backend: str = typer.Option(
            "sim",
            "--backend",
            callback=checks.backend,
            help="The followers: sim (MuJoCo) | can (leader teleop: the CAN arms, real or emulated).",
        ),
        interface: str | None = can_options.INTERFACE,
        channel: str | None = can_options.CHANNEL,
        emulator_control: str | None = can_options.EMULATOR_CONTROL,
        policy: Path | None = typer.Option(
            None,
            "--policy",
            callback=checks.checkpoint,
            help="Scripted: a stage-2 or stage-3 checkpoint drives each trial first; the expert's takeover from the "
            "state it leaves is recorded (corrections).",
        ),
        takeover_after: str | None = typer.Option(
            None,
            "--takeover-after",
            callback=_takeover,
            metavar="A:B",
            show_default="the task's, e.g. pick_place 1.5:6",
            help="--policy: the expert takes over after k control steps, k uniform within A..B seconds (drawn from "
            "the trial's seed); one value A: always after A seconds.",
        ),
        chunking: str | None = typer.Option(
            None,
            "--chunking",
            callback=_chunking,
            metavar="MODE[:K]",
            show_default="guided:10",
            help="--policy: how its chunks are executed, as `xr1 deploy --chunking`.",
        ),
        engine: str | None = typer.Option(
            None,
            "--engine",
            callback=_engine,
            show_default="eager",
            help="--policy: what runs it, eager (PyTorch) | onnx (ONNX Runtime, extra [onnx]).",
        ),
    ) -> None:
        from xr1cli.teleop.recorder import RecordConfig, record, validate

        config = RecordConfig(
            robot=robot,
            task=task,
            teleop=teleop,
            episodes=episodes,
            out=out,
            seed=seed,
            keep_failed=keep_failed,
            camera_size=camera_size,
            perturb=checks.split_names(perturb),
            preview=preview,
            emulate=emulate,
            hardware=hardware,
            backend=backend,
            interface=interface,
            channel=channel,
            emulator_control=emulator_control,
            policy=policy,
            takeover_after=takeover_after,
            chunking=chunking,
            engine=engine,
        )
        validate(config)
        if teleop in ("keyboard", "leader"):  # real time: a bar would only repeat what the operator sees
            summary = record(config, on_interrupt=_ask_keep)
        else:
            label = f"{'corrections' if policy is not None else teleop} {robot}/{task}"
            with TaskProgress(label, episodes, unit="trial", stream=err_console.file, fields={"kept": 0}) as bar:

                def progress(done: int, kept: int, total: int) -> None:
                    bar.update(done, kept=kept)

                def ask_keep() -> bool:
                    if bar.bar is not None:
                        bar.bar.stop()  # a live bar keeps redrawing over the question: stop it first
                    return _ask_keep()

                summary = record(config, progress=progress, on_interrupt=ask_keep)
        line = f"kept {len(summary.kept)} episode(s) ({summary.succeeded} successful) of {summary.trials} trial(s)"
        if policy is not None:
            failed = "kept" if keep_failed else "discarded"
            line = (
                f"kept {len(summary.kept)} correction episode(s) ({summary.succeeded} successful) of "
                f"{summary.trials} trial(s): {summary.solved_by_policy} solved by the policy before the takeover,"
                f" {summary.expert_failures} expert failure(s) ({failed})"
            )
        console.print(f"{line} in {out}" + (" — interrupted" if summary.interrupted else ""), highlight=False)
        if summary.fault:
            raise HardwareError(summary.fault)
        if summary.interrupted:
            raise Interrupted(
                f"interrupted: the episodes kept are complete in {out}; `--seed {seed + summary.trials}` records the"
                " trials not run"
            )

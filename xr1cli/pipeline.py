"""Whole-system runs made of the CLI's own commands: `xr1 demo` and `xr1 bench`.

A pipeline is a list of `xr1 …` command lines run in-process through the same entry point a user types, so what
the demo shows is exactly what a user would run by hand (each command is printed before it runs). A step whose
output is already complete is skipped or resumed, so an interrupted demo continues where it stopped.
"""

from __future__ import annotations

import json
import os
import shlex
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from xr1cli.errors import Interrupted, XR1Error


@dataclass(frozen=True)
class Step:
    name: str
    argv: tuple[str, ...]
    done: Callable[[], bool] = lambda: False  # skip when true
    resumable: Path | None = None  # a training run folder: add --resume when it was started before
    after: Callable[[], None] | None = None  # run after the command succeeded (e.g. mark a folder complete)


def cli(*words: str, **options: object) -> tuple[str, ...]:
    """An argv: ``cli("record", "--keep-failed", robot="ur5e", data=[a, b])`` ->
    ``record --keep-failed --robot ur5e --data a --data b`` (underscores become dashes; lists repeat)."""
    argv = list(words)
    for key, value in options.items():
        for v in value if isinstance(value, list | tuple) else [value]:
            argv += [f"--{key.replace('_', '-')}", str(v)]
    return tuple(argv)


def count_episodes(folder: Path) -> int:
    return len(list(folder.rglob("*.mcap"))) if folder.is_dir() else 0


COMPLETE = ".complete"  # marks a recording folder whose `xr1 record` finished


def record_step(name: str, argv: tuple[str, ...], folder: Path) -> Step:
    """A recording step: done when its folder was completed; an interrupted recording is redone from scratch."""
    import shutil

    def done() -> bool:
        if (folder / COMPLETE).is_file() and count_episodes(folder) > 0:
            return True
        if folder.exists():
            shutil.rmtree(folder)  # interrupted: redo it rather than mix a partial run's seeds
        return False

    return Step(name, argv, done=done, after=lambda: (folder / COMPLETE).write_text(""))


def run_steps(steps: list[Step], log: Callable[[str], None]) -> dict[str, float]:
    """Run the steps in order; raise XR1Error naming the first that fails. Returns seconds per step."""
    from xr1cli.cli.main import main

    seconds: dict[str, float] = {}
    for step in steps:
        argv = list(step.argv)
        if step.done():
            log(f"[dim]✓ {step.name}: already done (delete its folder to redo it)[/dim]")
            seconds[step.name] = 0.0
            continue
        if step.resumable is not None and _resumable(step.resumable):
            argv = _resume_argv(argv, step.resumable)
        log(f"[bold]▶ {step.name}[/bold]: xr1 {shlex.join(argv)}")
        start = time.perf_counter()
        code = main(argv)
        seconds[step.name] = time.perf_counter() - start
        if code == 130:  # Ctrl-C: the step said what it kept; the pipeline continues from there when rerun
            raise Interrupted(f"interrupted in step '{step.name}': rerun the same command to continue")
        if code != 0:
            raise XR1Error(f"step '{step.name}' failed (exit {code}); its output folder is kept — rerun to continue")
        if step.after is not None:
            step.after()
    return seconds


def _resumable(run: Path) -> bool:
    """A run folder with a snapshot; one stopped before its first (no snapshot) is started over by the same command."""
    from xr1cli.train.checkpoint import has_snapshot

    return (run / "config.json").is_file() and has_snapshot(run)


def _resume_argv(argv: list[str], out: Path) -> list[str]:
    """A training command restarted on its own folder: ``xr1 STAGE --out OUT --resume`` (config from the run)."""
    return [argv[0], "--out", str(out), "--resume", "--no-progress"]


def training_done(run: Path) -> bool:
    """A run folder whose last saved training state reached the configured number of steps."""
    config, state = run / "config.json", run / "training_state" / "state.json"
    if not (config.is_file() and state.is_file()):
        return False
    return json.loads(state.read_text())["step"] >= json.loads(config.read_text())["train"]["steps"]


def share_cores() -> None:
    """Give torch's intra-op threads every core (``OMP_NUM_THREADS`` set by the user wins).

    Why all: on an idle 2-core machine two threads make a stage-3 step 1.45x faster than one. Why this was one
    thread before 0.2.0: OpenMP threads spin while they wait for each other, so beside another busy process
    two threads were 2-3x *slower* than one; the CLI now caps that spin (``xr1cli.cli.OMP_SPIN``), which
    keeps the idle speed and bounds the loss under load (docs/policy.md, "Training speed"). On a machine shared
    with other heavy jobs, ``OMP_NUM_THREADS=1`` is still the faster choice.
    """
    if "OMP_NUM_THREADS" in os.environ:
        return
    import torch

    torch.set_num_threads(max(1, os.cpu_count() or 1))

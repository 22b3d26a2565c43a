"""Parse-time checks of option values: a bad value is a one-line usage error (exit 2) before anything loads.

Each function here is a typer ``callback=`` for one kind of option: it receives the parsed value, returns it
unchanged, and raises :class:`typer.BadParameter` (which the CLI prints as ``error: Invalid value for '--x': …``)
when it is wrong. Click runs the callbacks while it parses the command line, so a typo in the last option is
reported before a checkpoint is opened, a model built or a robot connected. They import only what names the valid
choices (robot folders, task and perturbation registries), never torch.

The library checks the same things again where it is called directly (its own :class:`~xr1cli.errors.UsageError`),
so these callbacks are the early answer for a command line, not the only guard.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable
from pathlib import Path

import typer

from xr1cli.errors import XR1Error, unknown_choice


def _answer(check: Callable[[], object]) -> None:
    """Run ``check``; turn the project's one-line error into click's, so it is reported with the option's name."""
    try:
        check()
    except XR1Error as e:
        raise typer.BadParameter(str(e)) from None


def split_names(text: str) -> tuple[str, ...]:
    """``"a, b,,c"`` -> ``("a", "b", "c")``: the comma-separated lists of the command line."""
    return tuple(p.strip() for p in text.split(",") if p.strip())


def choice(kind: str, choices: Iterable[str]) -> Callable[[str | None], str | None]:
    """A callback accepting one of ``choices`` (None passes: an option left out)."""
    valid = tuple(choices)

    def callback(value: str | None) -> str | None:
        if value is not None and value not in valid:
            raise typer.BadParameter(str(unknown_choice(kind, value, valid)))
        return value

    return callback


def chunking(value: str) -> str:
    """``--chunking``: replan[:K] | guided[:K] | ensemble[:DECAY] | async[:K], with K >= 1 and DECAY >= 0."""
    from xr1cli.deploy.chunking import ChunkSpec

    _answer(lambda: ChunkSpec.check(value))
    return value


def robot(value: str | None) -> str | None:
    """``--robot``: a robot name of ``xr1 robots list`` or a robot folder, with a valid description."""
    if value is not None:
        from xr1cli.robots.description import load_robot

        _answer(lambda: load_robot(value))
    return value


def task(value: str | None) -> str | None:
    """``--task``: a task of ``xr1 tasks list``."""
    if value is not None:
        from xr1cli.sim.tasks import get_task

        _answer(lambda: get_task(value))
    return value


def perturbations(value: str) -> str:
    """``--perturb``: comma-separated names of the perturbation registry (an empty string is none)."""
    from xr1cli.sim.perturb import get_perturbations

    _answer(lambda: get_perturbations(split_names(value)))
    return value


def backend(value: str) -> str:
    """``--backend``: a registered robot backend (sim, can)."""
    from xr1cli.robots.backends import backend_names

    return choice("backend", backend_names())(value)  # type: ignore[return-value]


def checkpoint(value: Path | None) -> Path | None:
    """``--checkpoint`` / ``--from`` / ``--codes``: an existing checkpoint folder (one with a config.json).

    Only its presence is checked here; whether it is the right kind of checkpoint needs its config, which the
    command reads.
    """
    if value is None:
        return value
    if not value.is_dir():
        raise typer.BadParameter(f"checkpoint folder not found: {value}")
    if not (value / "config.json").is_file():
        raise typer.BadParameter(f"{value} is not an xr1 checkpoint folder (no config.json)")
    return value


def existing_folders(value: list[Path] | Path | None) -> list[Path] | Path | None:
    """``--data``: every folder given exists."""
    for folder in [value] if isinstance(value, Path) else value or []:
        if not folder.is_dir():
            raise typer.BadParameter(f"data folder not found: {folder}")
    return value


def weights(value: list[float] | None) -> list[float] | None:
    """``--weight``: finite and non-negative (a mixture weight of 0 leaves a dataset out)."""
    for w in value or []:
        if not math.isfinite(w) or w < 0:
            raise typer.BadParameter(f"a mixture weight must be a finite number >= 0, got {w}")
    return value


def positive(value: float | None) -> float | None:
    """A finite number > 0, e.g. ``--lr`` (None passes: the default of a preset)."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise typer.BadParameter(f"must be a finite number > 0, got {value}")
    return value


# The bound a check enforces, shown beside the option's type in its help (xr1cli.cli.helptext), as typer shows min.
positive.shown_range = "x>0"  # type: ignore[attr-defined]
weights.shown_range = "x>=0"  # type: ignore[attr-defined]


_DEVICE = re.compile(r"auto|cpu|mps|cuda(:\d+)?")


def device(value: str) -> str:
    """``--device``: auto | cpu | mps | cuda | cuda:N (whether that device exists is known only to torch)."""
    if not _DEVICE.fullmatch(value):
        raise typer.BadParameter(f"unknown device '{value}'. Valid: auto, cpu, mps, cuda, cuda:N")
    return value


def host_port(value: str | None) -> str | None:
    """``--emulator-control``: HOST:PORT with a port in 1..65535."""
    if value is None:
        return value
    host, colon, port = value.rpartition(":")
    if not colon or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise typer.BadParameter(f"'{value}' is not HOST:PORT (e.g. 127.0.0.1:7000)")
    return value


def _lazy_choice(kind: str, module: str, name: str) -> Callable[[str | None], str | None]:
    """Like :func:`choice`, with the valid names read from ``module.name`` when a value is checked."""

    def callback(value: str | None) -> str | None:
        import importlib

        return choice(kind, getattr(importlib.import_module(module), name))(value)

    return callback


def _preset_names(module: str, name: str) -> Callable[[], tuple[str, ...]]:
    def names() -> tuple[str, ...]:
        import importlib

        return tuple(p.name for p in getattr(importlib.import_module(module), name))

    return names


def _preset(kind: str, names: Callable[[], tuple[str, ...]]) -> Callable[[str | None], str | None]:
    def callback(value: str | None) -> str | None:
        return choice(kind, names())(value)

    return callback


# The training commands' closed sets (learn-codes; pretrain and finetune). models.presets is torch-free;
# models.policy.config imports torch, so the policy callbacks cost its import (the command needs it next anyway).
stage1_preset = _preset("preset", _preset_names("xr1cli.models.presets", "PRESETS"))
uvmc = _lazy_choice("--uvmc mode", "xr1cli.models.presets", "UVMC_MODES")
codebook = _lazy_choice("--codebook mode", "xr1cli.models.presets", "CODEBOOK_MODES")
align_posterior = _lazy_choice("--align-posterior", "xr1cli.models.presets", "ALIGN_POSTERIORS")
policy_preset = _preset("policy preset", _preset_names("xr1cli.models.policy.config", "PRESETS"))
policy_uvmc = _lazy_choice("--uvmc mode", "xr1cli.models.policy.config", "POLICY_UVMC_MODES")
action_head = _lazy_choice("--action-head", "xr1cli.models.policy.config", "ACTION_HEADS")


__all__ = [
    "action_head",
    "align_posterior",
    "backend",
    "checkpoint",
    "choice",
    "chunking",
    "codebook",
    "device",
    "existing_folders",
    "host_port",
    "perturbations",
    "policy_preset",
    "policy_uvmc",
    "positive",
    "robot",
    "split_names",
    "stage1_preset",
    "task",
    "uvmc",
    "weights",
]

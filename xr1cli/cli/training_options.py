"""Glue shared by the training commands: data folders, and the run options of learn-codes, pretrain and finetune."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from xr1cli.cli.common import dataclass_options, shared_options
from xr1cli.errors import DataError, UsageError
from xr1cli.optionfields import option
from xr1cli.train.config import TrainConfig


def data_spec(data: list[Path] | None, weight: list[float] | None, command: str | None = None):
    """The `DataSpec` of the --data folders and their --weight (default 1 each).

    Args:
        data: The --data folders.
        weight: The --weight values, one per folder, or None.
        command: The command named in the "needs --data" message, or None.
    """
    from xr1cli.train.stage1 import DataSpec

    if not data:
        raise UsageError(f"{command + ' ' if command else ''}needs at least one --data DIR (or --resume)")
    for d in data:
        if not d.exists():
            raise DataError(f"data folder not found: {d}")
    weights = list(weight) if weight else [1.0] * len(data)
    if len(weights) != len(data):
        raise UsageError(f"--weight given {len(weights)} times for {len(data)} --data folders")
    return DataSpec(tuple(str(d.resolve()) for d in data), tuple(weights))


@dataclass(frozen=True)
class RunOptions:
    """A training command's run options: the `TrainConfig` options (``train``) and how the run goes (the rest)."""

    resume: bool = option(False, help="Continue the run in --out exactly (its config.json).")
    stop_at: int | None = option(
        None, help="Stop after this step with a snapshot; --resume continues on the same schedule.", min=1
    )
    no_progress: bool = option(False, help="No progress bar.")
    train: Mapping[str, Any] = field(default_factory=dict)  # TrainConfig field -> the value given (None: left out)

    @property
    def steps(self) -> int | None:
        """--steps, if given (a resume may extend a run's steps)."""
        return self.train.get("steps")

    def train_config(self, preset: Any) -> TrainConfig:
        """The `TrainConfig` of a new run; steps, batch size and learning rate default to ``preset``'s."""
        return TrainConfig.for_run(preset, **self.train)


_TRAIN_OPTIONS = dataclass_options(TrainConfig)
_CONTROL_OPTIONS = dataclass_options(RunOptions)


def _run_options(**values: Any) -> RunOptions:
    return RunOptions(
        train={name: values[name] for name in _TRAIN_OPTIONS}, **{name: values[name] for name in _CONTROL_OPTIONS}
    )


with_run_options = shared_options("run", _run_options, {**_TRAIN_OPTIONS, **_CONTROL_OPTIONS})
"""Append the `TrainConfig` and `RunOptions` options to a command's own; the command gets them as its `run`."""

"""Glue shared by the training commands: data folders, the loop config and the common run options."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import typer

from xr1cli.cli import checks
from xr1cli.cli.common import shared_options
from xr1cli.errors import DataError, UsageError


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


def train_config(steps: int, batch_size: int, lr: float, warmup: int, **rest: Any):
    """The loop's `TrainConfig`; warmup is capped at a tenth of the steps."""
    from xr1cli.train.loop import TrainConfig

    return TrainConfig(steps=steps, batch_size=batch_size, lr=lr, warmup_steps=min(warmup, steps // 10), **rest)


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """The options that `pretrain` and `finetune` share, in their order on the command line."""

    language_model: Path | None = None
    steps: int | None = None
    batch_size: int | None = None
    lr: float | None = None
    warmup: int = 100
    ema: float = 0.0
    seed: int = 0
    save_every: int = 500
    log_every: int = 10
    workers: int = 0
    resume: bool = False
    stop_at: int | None = None
    tensorboard: bool = False
    device: str = "auto"
    no_progress: bool = False

    def train_config(self, cfg: Any):
        """The `TrainConfig`, taking steps, batch size and learning rate from `cfg` where not given."""
        return train_config(
            self.steps or cfg.steps,
            self.batch_size or cfg.batch_size,
            self.lr or cfg.lr,
            self.warmup,
            ema_decay=self.ema,
            seed=self.seed,
            log_every=self.log_every,
            save_every=self.save_every,
            num_workers=self.workers,
            tensorboard=self.tensorboard,
            device=self.device,
        )


_RUN_OPTIONS: dict[str, tuple[Any, typer.models.OptionInfo]] = {
    "language_model": (Path, typer.Option(None, "--language-model", help="Local transformers model (extra: hf).")),
    "steps": (int, typer.Option(None, "--steps", min=1, help="Training steps (default: the preset's).")),
    "batch_size": (int, typer.Option(None, "--batch-size", min=1, help="Global batch (default: the preset's).")),
    "lr": (
        float,
        typer.Option(None, "--lr", help="AdamW peak learning rate (default: the preset's).", callback=checks.positive),
    ),
    "warmup": (int, typer.Option(100, "--warmup", min=0, help="Linear warmup steps before the cosine decay.")),
    "ema": (
        float,
        typer.Option(
            0.0,
            "--ema",
            callback=checks.decay,
            help="Publish a moving average of the weights with this decay (e.g. 0.995) instead of the last ones.",
        ),
    ),
    "seed": (int, typer.Option(0, "--seed", help="Training seed: weights, batches and noise are a function of it.")),
    "save_every": (int, typer.Option(500, "--save-every", min=1, help="Checkpoint period [steps].")),
    "log_every": (int, typer.Option(10, "--log-every", min=1, help="metrics.jsonl period [steps].")),
    "workers": (int, typer.Option(0, "--workers", min=0, help="DataLoader worker processes.")),
    "resume": (bool, typer.Option(False, "--resume", help="Continue the run in --out exactly (its config.json).")),
    "stop_at": (
        int,
        typer.Option(
            None,
            "--stop-at",
            min=1,
            help="Stop after this step with a snapshot; --resume continues on the same schedule.",
        ),
    ),
    "tensorboard": (bool, typer.Option(False, "--tensorboard", help="Also log to OUT/tensorboard (extra).")),
    "device": (str, typer.Option("auto", "--device", help="auto | cpu | cuda | cuda:N.", callback=checks.device)),
    "no_progress": (bool, typer.Option(False, "--no-progress", help="No progress bar.")),
}


with_run_options = shared_options("run", RunOptions, _RUN_OPTIONS)
"""Append the `RunOptions` to a command's own options; the command gets them as its `run` argument."""

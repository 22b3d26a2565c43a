"""`TrainConfig`: how the loop trains (optimizer, schedule, logging, device), and the training options of
``xr1 learn-codes``, ``pretrain`` and ``finetune``, which are generated from its fields (``xr1cli.optionfields``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from typing import Any

from xr1cli.errors import CheckpointError
from xr1cli.optionfields import option, option_fields

MAX_WARMUP_FRACTION = 0.1  # of a run's steps: the learning rate is at its peak (or decaying) for 90 % of them


@dataclass(frozen=True)
class TrainConfig:
    """Saved whole in a checkpoint's config.json (``train``)."""

    steps: int = option(help="Training steps.", min=1, from_preset=True)
    batch_size: int = option(help="Global batch, over all processes.", min=1, from_preset=True)
    lr: float = option(1e-4, help="AdamW peak learning rate.", check="positive", from_preset=True)
    weight_decay: float = 0.01
    betas: tuple[float, float] = (0.9, 0.999)
    warmup_steps: int = option(
        100, help="Linear learning-rate warmup before the cosine decay [steps] (at most a tenth of --steps).", min=0
    )
    min_lr_ratio: float = 0.1  # cosine decays to lr * this
    grad_clip: float = 1.0
    seed: int = option(0, help="Training seed: weights, batches and noise are a function of it.")
    log_every: int = option(10, help="metrics.jsonl period [steps].", min=1)
    save_every: int = option(500, help="Checkpoint period [steps].", min=1)
    keep_every: int = option(
        0, help="Also keep every N-th step's weights as a deployable checkpoint, OUT/steps/STEP (0: never).", min=0
    )
    num_workers: int = option(0, help="DataLoader worker processes.", min=0)
    tensorboard: bool = option(False, help="Also log to OUT/tensorboard (extra).")
    device: str = option("auto", help="auto | cpu | cuda | cuda:N.", check="device")

    @staticmethod
    def for_run(preset: Any, **given: Any) -> TrainConfig:
        """The config of a new run: the values ``given`` (None: left out), else the model preset's field of the
        same name for the ``from_preset`` fields (steps, batch_size, lr), else the defaults here; the warmup is
        capped at MAX_WARMUP_FRACTION of the steps."""
        values = {k: v for k, v in given.items() if v is not None}
        for f in option_fields(TrainConfig):
            if f.spec.from_preset and f.name not in values:
                values[f.name] = getattr(preset, f.name)
        cfg = TrainConfig(**values)
        return dataclasses.replace(cfg, warmup_steps=min(cfg.warmup_steps, int(MAX_WARMUP_FRACTION * cfg.steps)))

    @staticmethod
    def from_dict(d: dict[str, Any]) -> TrainConfig:
        """From a checkpoint's ``train`` section; every field must be there (no reliance on today's defaults)."""
        names = {f.name for f in fields(TrainConfig)}
        if set(d) != names:
            gap = sorted(names ^ set(d))[0]
            raise CheckpointError(f"checkpoint config: train.{gap} is missing or unknown (another xr1 version?)")
        d = dict(d)
        d["betas"] = tuple(d["betas"])
        return TrainConfig(**d)

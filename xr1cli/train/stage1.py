"""Stage 1 as a training stage: the UVMC model, its loss, its data, its checkpoint config (``xr1 learn-codes``)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from xr1cli.checkpoints import STAGE1
from xr1cli.errors import CheckpointError, UsageError
from xr1cli.models.presets import Stage1Config
from xr1cli.models.quantizer import collapse_note
from xr1cli.models.uvmc import UVMCModel
from xr1cli.train.config import TrainConfig
from xr1cli.train.flow_stage import flow_draws, metrics_lines, weighted_total
from xr1cli.train.loop import Batch, Stage, StepContext, TrainResult, seeded, train


def _unwrap(model: nn.Module) -> UVMCModel:
    return model.module if isinstance(model, nn.parallel.DistributedDataParallel) else model  # type: ignore[return-value]


class Stage1Loss:
    """L_vis + L_mo + L_align from the model's (sum, count) terms; keeps the last encoder outputs for re-seeding."""

    def __init__(self) -> None:
        self.last: tuple[Any, Batch] | None = None

    def __call__(self, model: nn.Module, batch: Batch, ctx: StepContext) -> tuple[torch.Tensor, dict[str, float]]:
        cfg = _unwrap(model).cfg
        noise, time = flow_draws(cfg, ctx)
        out = model(batch, noise, time)
        total, terms = weighted_total(out.terms, ctx)
        terms.update(out.metrics)
        self.last = (out, batch) if cfg.quantizer.reseed_dead else None
        return total, terms

    def after_step(self, model: nn.Module, ctx: StepContext) -> dict[str, float]:
        cfg = _unwrap(model).cfg
        if self.last is None or (ctx.step + 1) % cfg.quantizer.reseed_every:
            return {}
        out, batch = self.last
        return {"reseeded_codes": float(_unwrap(model).reseed_dead_codes(out, batch, ctx.generator))}


def summary_lines(model: nn.Module, metrics: dict[str, float], config: dict[str, Any]) -> list[str]:
    m = _unwrap(model)
    cfg = m.cfg
    n_params = sum(p.numel() for p in m.parameters())
    q = cfg.quantizer
    lines = [
        "# Stage 1: Unified Vision-Motion Codes",
        "",
        f"- preset: `{cfg.name}`, {n_params / 1e6:.2f}M parameters, uvmc `{cfg.uvmc}`",
        f"- codebook: {q.entries} x {q.dim}, {q.codebook}; {cfg.n_codes} codes per branch (per camera for vision)",
        f"- alignment: {_align_line(cfg)}",
        f"- data: {', '.join(config.get('data', {}).get('dirs', [])) or '(in-memory)'}",
        f"- codebook {_codebook_line(m, metrics)}",
    ]
    return lines + metrics_lines(metrics)


def _align_line(cfg: Any) -> str:
    if not cfg.align.enabled:
        return "off"
    into = "the vision branch (motion codes a fixed target)" if cfg.align.detach_motion else "both branches"
    return f"{cfg.align.posterior} posterior, weight {cfg.align.weight:g}, gradient into {into}"


def _codebook_line(model: UVMCModel, metrics: dict[str, float]) -> str:
    """When the codebook became active, and its usage and perplexity at the last logged step."""
    status = model.codebook_status()
    q = model.cfg.quantizer
    stats = [
        f"{branch} usage {metrics[f'{branch}_usage']:.0%}, perplexity {metrics[f'{branch}_perplexity']:.1f}"
        + (f" {note}" if (note := collapse_note(metrics[f"{branch}_usage"], q.entries, model.cfg.n_codes)) else "")
        for branch in ("motion", "vision")
        if f"{branch}_usage" in metrics
    ]
    return status.describe() + (f"; last logged batch: {'; '.join(stats)}" if stats else "")


def build_stage(
    cfg: Stage1Config,
    dataset: torch.utils.data.Dataset,
    collate: Any,
    data_config: dict[str, Any],
    stats: dict[str, Any] | None = None,
    robots: dict[str, Any] | None = None,
    sample_weights: Sequence[float] | None = None,
    model: UVMCModel | None = None,
    seed: int = 0,
) -> Stage:
    """The stage-1 training stage; a fresh model's weights are drawn from ``seed`` (the run's training seed)."""
    config = {"model": cfg.to_dict(), "data": data_config, "robots": robots or {}}
    loss = Stage1Loss()
    return Stage(
        name=STAGE1,
        model=model if model is not None else seeded(seed, lambda: UVMCModel(cfg)),
        loss=loss,
        dataset=dataset,
        collate=collate,
        config=config,
        stats=stats or {},
        sample_weights=sample_weights,
        summary=lambda m, metrics: summary_lines(m, metrics, config),
        after_step=loss.after_step if cfg.quantizer.reseed_dead else None,
    )


@dataclass(frozen=True)
class DataSpec:
    dirs: tuple[str, ...]
    weights: tuple[float, ...]


def window_config(cfg: Stage1Config) -> Any:
    """The windows a new stage-1 run trains on: the model's chunk, padding and image size, the default gaps."""
    from xr1cli.data.windows import WindowConfig

    s = cfg.vision.image_size
    return WindowConfig(chunk=cfg.chunk, image_size=(s, s), max_dim=cfg.max_dim)


def load_windows(spec: DataSpec, window: Any) -> tuple[Any, list[float], dict[str, Any], dict[str, Any]]:
    """(mixed dataset, per-item weights, stats json, robots) for data folders."""
    from xr1cli.data.windows import mix_datasets

    mixed = mix_datasets(list(spec.dirs), list(spec.weights), window)
    item_weights: list[float] = []
    for d, w in zip(mixed.datasets, mixed.weights, strict=True):
        item_weights += [float(w) / len(d)] * len(d)
    robots: dict[str, Any] = {}
    for d in mixed.datasets:
        for name, robot in d.robots().items():
            robots.setdefault(name, robot)
    return mixed, item_weights, mixed.datasets[0].stats.to_json(), robots


def learn_codes(
    cfg: Stage1Config | None,
    train_cfg: TrainConfig | None,
    data: DataSpec | None,
    out: Path,
    *,
    resume: bool = False,
    steps: int | None = None,
    progress: bool = True,
    stop_at: int | None = None,
) -> TrainResult:
    """Train stage 1 on episode folders (or resume the run in ``out`` from its own config.json).

    Args:
        steps: with ``resume``, the run's new number of steps (its schedule changes with it).
        stop_at: see ``loop.train``.
    """
    from xr1cli.data.windows import collate_windows
    from xr1cli.train.windows import read_window

    if resume:
        config = read_run_config(out)
        cfg = Stage1Config.from_dict(config["model"])
        train_cfg = TrainConfig.from_dict(config["train"])
        if steps is not None:
            train_cfg = TrainConfig.from_dict({**asdict(train_cfg), "steps": steps})
        data = DataSpec(tuple(config["data"]["dirs"]), tuple(config["data"]["weights"]))
        window = read_window(config)
    else:
        assert cfg is not None and train_cfg is not None and data is not None
        if len(data.weights) != len(data.dirs):
            raise UsageError(f"--weight given {len(data.weights)} times for {len(data.dirs)} --data folders")
        window = window_config(cfg)
    dataset, weights, stats, robots = load_windows(data, window)
    data_config = {"dirs": list(data.dirs), "weights": list(data.weights), "window": asdict(window)}
    stage = build_stage(cfg, dataset, collate_windows, data_config, stats, robots, weights, seed=train_cfg.seed)
    return train(stage, train_cfg, out, resume=resume, progress=progress, stop_at=stop_at)


def read_run_config(out: Path, stage: str = STAGE1) -> dict[str, Any]:
    """The config.json of the ``stage`` run in folder ``out`` (for --resume); CheckpointError if it is not one."""
    path = Path(out) / "config.json"
    if not path.is_file():
        raise CheckpointError(f"nothing to resume: {out} has no config.json")
    config = json.loads(path.read_text())
    if config.get("stage") != stage:
        raise CheckpointError(f"{out} is a {config.get('stage')} run, not a {stage} one")
    return config

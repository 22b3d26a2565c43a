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
from xr1cli.models.vision import context_keep
from xr1cli.train.config import TrainConfig
from xr1cli.train.distributed import init_distributed
from xr1cli.train.flow_stage import flow_draws, metrics_lines, weighted_total
from xr1cli.train.loop import Batch, Stage, StepContext, TrainResult, seeded, train


def _unwrap(model: nn.Module) -> UVMCModel:
    return model.module if isinstance(model, nn.parallel.DistributedDataParallel) else model  # type: ignore[return-value]


GRADIENT_EVERY = 100  # steps between the per-term gradient norms in metrics.jsonl (rounded to --log-every)
CHECK_WINDOWS = 512  # windows of the end-of-run code check


class Stage1Loss:
    """L_vis + L_mo + L_align from the model's (sum, count) terms; keeps the last encoder outputs for re-seeding.

    Every ``gradient_every`` steps it also logs each weighted term's gradient norm into each encoder
    (``grad/TERM/ENCODER``): one term that swamps the others (the reference's alignment weight did, 10 x 13 x C
    summed values against a mean reconstruction) shows there before it shows in the codes."""

    def __init__(self, gradient_every: int = GRADIENT_EVERY) -> None:
        self.last: tuple[Any, Batch] | None = None
        self.gradient_every = gradient_every

    def __call__(self, model: nn.Module, batch: Batch, ctx: StepContext) -> tuple[torch.Tensor, dict[str, float]]:
        cfg = _unwrap(model).cfg
        noise, time = flow_draws(cfg, ctx)
        out = model(batch, noise, time, context_draws(cfg, batch, ctx))
        total, terms = weighted_total(out.terms, ctx)
        terms.update(out.metrics)
        if self.gradient_every and (ctx.step + 1) % self.gradient_every == 0 and torch.is_grad_enabled():
            terms.update(term_gradient_norms(_unwrap(model), out.terms, ctx))
        self.last = (out, batch) if cfg.quantizer.reseed_dead else None
        return total, terms

    def after_step(self, model: nn.Module, ctx: StepContext) -> dict[str, float]:
        cfg = _unwrap(model).cfg
        if self.last is None or (ctx.step + 1) % cfg.quantizer.reseed_every:
            return {}
        out, batch = self.last
        return {"reseeded_codes": float(_unwrap(model).reseed_dead_codes(out, batch, ctx.generator))}


CONTEXT_STREAM = 0x5EED


def context_draws(cfg: Stage1Config, batch: Batch, ctx: StepContext) -> torch.Tensor | None:
    """(B, K, P) the patches of o_t the vision decoder sees this step (``vision.context_drop``), drawn for the
    global batch like the flow noise; None when it sees them all."""
    if not cfg.has_vision or cfg.vision.context_drop <= 0:
        return None
    k = batch["image_t"].shape[1]
    g = torch.Generator().manual_seed(ctx.step_seed + CONTEXT_STREAM)  # apart from the flow draws' stream
    keep = context_keep(ctx.global_batch * k, cfg.vision.patches, cfg.vision.context_drop, g)
    return keep.unflatten(0, (ctx.global_batch, k))[ctx.rows].to(ctx.device)


def term_gradient_norms(model: UVMCModel, terms: dict[str, Any], ctx: StepContext) -> dict[str, float]:
    """{"grad/TERM/ENCODER": norm} of each weighted mean term's gradient into each encoder's parameters."""
    encoders = {"vision_encoder": model.vision_encoder, "motion_encoder": model.motion_encoder}
    params = {name: [p for p in m.parameters() if p.requires_grad] for name, m in encoders.items() if m is not None}
    norms: dict[str, float] = {}
    for term, (s, count, weight) in terms.items():
        value = weight * s / ctx.denominator(count)
        if not value.requires_grad:
            continue
        for name, ps in params.items():
            grads = torch.autograd.grad(value, ps, retain_graph=True, allow_unused=True)
            sq = sum(float(g.pow(2).sum()) for g in grads if g is not None)
            norms[f"grad/{term}/{name}"] = sq**0.5
    return norms


@torch.no_grad()
def check_codes(model: UVMCModel, dataset: Any, collate: Any, windows: int = CHECK_WINDOWS) -> Any:
    """The per-position code check (``models.code_usage``) over up to ``windows`` evenly spaced windows of
    ``dataset``, in eval mode; robot windows only (human video has no motion code)."""
    from xr1cli.models.code_usage import code_check

    n = len(dataset)
    picks = sorted({int(i * n / min(n, windows)) for i in range(min(n, windows))})
    was_training = model.training
    model.eval()
    parts: dict[str, list[torch.Tensor]] = {}
    device = next(model.parameters()).device
    for s in range(0, len(picks), 32):
        batch = collate([dataset[i] for i in picks[s : s + 32]])
        batch = {k: v.to(device) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}
        codes = model.encode(batch)
        keep = batch["has_actions"]
        for k, v in {**codes, "camera_mask": batch["camera_mask"]}.items():
            parts.setdefault(k, []).append(v[keep].cpu())
    model.train(was_training)
    t = {k: torch.cat(v) for k, v in parts.items()}
    return code_check(
        t.get("motion_index"), t.get("vision_index"), t.get("motion"), t.get("vision"), t.get("camera_mask")
    )


def summary_lines(model: nn.Module, metrics: dict[str, float], config: dict[str, Any], check: Any = None) -> list[str]:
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
    if check is not None:
        lines += [
            "",
            f"## Code check ({check.windows} training windows, eval mode; `code_check.json`)",
            "",
            *(f"- {line}" for line in check.lines()),
        ]
    return lines + metrics_lines(metrics)


def _align_line(cfg: Any) -> str:
    if not cfg.align.enabled:
        return "off"
    a = cfg.align
    fixed = a.detach_motion or a.posterior == "contrastive"  # the contrastive term never moves the motion side
    into = "the vision branch (motion codes a fixed target)" if fixed else "both branches"
    if a.posterior == "contrastive":
        what = f"contrastive (InfoNCE over the batch, tau {a.temperature:g}), over whole code sequences"
    else:
        tau = f" (tau {a.temperature:g})" if a.posterior == "distance" else ""
        what = f"{a.posterior} posterior{tau}, {a.reduce} over code positions"
    return f"{what}, weight {a.weight:g}, gradient into {into}"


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
    gradient_every: int = GRADIENT_EVERY,
) -> Stage:
    """The stage-1 training stage; a fresh model's weights are drawn from ``seed`` (the run's training seed)."""
    config = {"model": cfg.to_dict(), "data": data_config, "robots": robots or {}}
    loss = Stage1Loss(gradient_every)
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
    every = train_cfg.log_every * max(1, round(GRADIENT_EVERY / train_cfg.log_every))  # on a logged step
    stage = build_stage(
        cfg, dataset, collate_windows, data_config, stats, robots, weights, seed=train_cfg.seed, gradient_every=every
    )
    result = train(stage, train_cfg, out, resume=resume, progress=progress, stop_at=stop_at)
    if result.step >= train_cfg.steps and init_distributed().is_main:  # a finished run: its codes checked once
        write_code_check(stage, result)
    return result


def write_code_check(stage: Stage, result: TrainResult) -> Any:
    """Run :func:`check_codes` on a finished run's model and data: ``code_check.json`` and summary.md's section."""
    from xr1cli.train.checkpoint import write_atomic, write_json

    check = check_codes(_unwrap(stage.model), stage.dataset, stage.collate)
    write_json(result.out / "code_check.json", check.to_dict())
    summary = summary_lines(stage.model, result.last_metrics, stage.config, check)
    write_atomic(result.out / "summary.md", "\n".join(summary) + "\n")
    return check


def read_run_config(out: Path, stage: str = STAGE1) -> dict[str, Any]:
    """The config.json of the ``stage`` run in folder ``out`` (for --resume); CheckpointError if it is not one."""
    path = Path(out) / "config.json"
    if not path.is_file():
        raise CheckpointError(f"nothing to resume: {out} has no config.json")
    config = json.loads(path.read_text())
    if config.get("stage") != stage:
        raise CheckpointError(f"{out} is a {config.get('stage')} run, not a {stage} one")
    return config

"""The training loop shared by the three stages.

A stage supplies a :class:`Stage` (model, loss function, dataset, complete config); the loop does AdamW with
warmup + cosine, gradient clipping, a live progress bar, ``metrics.jsonl``, optional TensorBoard, atomic periodic
checkpoints and an exact ``--resume`` (optimizer, scheduler, RNG states, sampler position, step), and runs
unchanged under ``torchrun``.

Randomness inside a step comes from :meth:`StepContext.random`, a generator state derived from (seed, step) and
drawn for the *global* batch, so a resumed run and any data-parallel split see the same noise.
"""

from __future__ import annotations

import contextlib
import json
import math
import random
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import torch
from torch import nn

from xr1cli.checkpoints import FORMAT, VERSION
from xr1cli.errors import CheckpointError, Interrupted, NotAvailableError, StorageError, UsageError
from xr1cli.progress import TrainProgress as _Progress
from xr1cli.train import checkpoint as ckpt
from xr1cli.train.config import TrainConfig
from xr1cli.train.distributed import DistInfo, all_reduce_sum, barrier, init_distributed, pick_device
from xr1cli.train.sampler import StepSampler
from xr1cli.train.worker_tempdir import use_short_worker_tempdir

Batch = dict[str, Any]
T = TypeVar("T")

COMMANDS = {"stage1": "learn-codes", "stage2": "pretrain", "stage3": "finetune"}  # stage -> the xr1 command


@dataclass
class StepContext:
    """What a loss function may know about the step."""

    step: int
    seed: int
    global_batch: int
    dist: DistInfo
    device: torch.device
    generator: torch.Generator = field(init=False)

    def __post_init__(self) -> None:
        self.generator = torch.Generator().manual_seed(self.step_seed)

    @property
    def step_seed(self) -> int:
        return (self.seed * 1_000_003 + self.step * 7919 + 17) % (2**62)

    @property
    def rows(self) -> slice:
        """This rank's rows of the global batch."""
        per = self.global_batch // self.dist.world
        return slice(self.dist.rank * per, (self.dist.rank + 1) * per)

    @contextlib.contextmanager
    def random(self) -> Iterator[None]:
        """Use torch's global RNG seeded from (seed, step), restoring it afterwards. Draw for the global batch."""
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.step_seed)
            yield

    def denominator(self, count: torch.Tensor) -> torch.Tensor:
        """Count -> the per-rank share of its global total (>= 1), so DDP's gradient mean is the global mean."""
        total = all_reduce_sum(count.detach().to(torch.float64))
        return (total / self.dist.world).clamp_min(1.0 / self.dist.world).to(torch.float32).to(self.device)


LossFn = Callable[[nn.Module, Batch, StepContext], tuple[torch.Tensor, dict[str, float]]]


@dataclass
class Stage:
    """What a training stage hands the loop."""

    name: str  # "stage1", "stage2", "stage3"
    model: nn.Module
    loss: LossFn
    dataset: torch.utils.data.Dataset
    collate: Callable[[list[Any]], Batch]
    config: dict[str, Any]  # complete: model, data, robots; the loop adds "train", "stage", "format"
    stats: dict[str, Any] = field(default_factory=dict)
    sample_weights: Sequence[float] | None = None
    summary: Callable[[nn.Module, dict[str, float]], list[str]] | None = None
    after_step: Callable[[nn.Module, StepContext], dict[str, float]] | None = None  # after the optimizer step


@dataclass
class TrainResult:
    out: Path
    step: int
    last_metrics: dict[str, float]


class _LossModule(nn.Module):
    """Model + loss as one module, so DDP sees the loss tensor and can tell which parameters it used."""

    def __init__(self, model: nn.Module, loss: LossFn) -> None:
        super().__init__()
        self.model, self.loss = model, loss

    def forward(self, batch: Batch, ctx: StepContext) -> tuple[torch.Tensor, dict[str, float]]:
        return self.loss(self.model, batch, ctx)


def loss_step(model: nn.Module, loss: LossFn, info: DistInfo) -> Callable[[Batch, StepContext], Any]:
    """``(batch, ctx) -> (loss, terms)``; under DDP the gradients of ``backward()`` are averaged over ranks.

    ``find_unused_parameters``: some parameters legitimately get no gradient in a step (the codebook during
    the quantizer warm-up); without it DDP would silently skip the reduction of their bucket.
    """
    if not info.enabled:
        return lambda batch, ctx: loss(model, batch, ctx)
    return nn.parallel.DistributedDataParallel(
        _LossModule(model, loss), find_unused_parameters=True, forward_sync_buffers=False
    )


def lr_factor(step: int, cfg: TrainConfig) -> float:
    """Linear warmup to 1, then cosine down to ``min_lr_ratio`` at ``cfg.steps``."""
    if step < cfg.warmup_steps:
        return (step + 1) / cfg.warmup_steps
    span = max(1, cfg.steps - cfg.warmup_steps)
    progress = min(1.0, (step - cfg.warmup_steps) / span)
    return cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * progress))


def seeded(seed: int, build: Callable[[], T]) -> T:
    """``build()`` with torch's global RNG seeded from ``seed`` (restored afterwards): initial weights are a
    function of the training seed alone, so two runs of one command give the same model."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return build()


def seed_everything(seed: int) -> None:
    """Seed the global RNGs (torch, numpy, random) at the start of a fresh run; a resume restores them instead."""
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    random.seed(seed)


def rng_state() -> dict[str, Any]:
    np_state = np.random.get_state()
    return {
        "torch": torch.get_rng_state(),
        "numpy": (np_state[0], torch.from_numpy(np_state[1].astype(np.int64)), *np_state[2:]),
        "python": random.getstate(),
    }


def set_rng_state(s: dict[str, Any]) -> None:
    torch.set_rng_state(s["torch"])
    kind, keys, *rest = s["numpy"]
    np.random.set_state((kind, keys.numpy().astype(np.uint32), *rest))
    v, internal, gauss = s["python"]
    random.setstate((v, tuple(internal), gauss))


def _to_device(batch: Batch, device: torch.device) -> Batch:
    return {k: v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}


def _tensorboard_writer_class() -> Any:
    """SummaryWriter, or a one-line error naming the optional extra."""
    try:
        import tensorboard  # noqa: F401  (torch.utils.tensorboard needs it)
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise NotAvailableError("--tensorboard needs the optional extra: pip install 'xr1cli[tensorboard]'") from None
    return SummaryWriter


def full_config(stage: Stage, cfg: TrainConfig) -> dict[str, Any]:
    from xr1cli import __version__

    return {
        "format": FORMAT,
        "version": VERSION,
        "stage": stage.name,
        "xr1_version": __version__,
        "train": asdict(cfg),
        **stage.config,
    }


def train(
    stage: Stage,
    cfg: TrainConfig,
    out: Path,
    resume: bool = False,
    progress: bool = True,
    stop_at: int | None = None,
) -> TrainResult:
    """Train ``stage`` into the folder ``out`` (created), or continue it with ``resume``.

    Args:
        stop_at: stop (with a snapshot) after this step instead of ``cfg.steps``; the schedule still spans
            ``cfg.steps``, so a later ``resume`` continues exactly as if the run had not stopped.
    """
    info = init_distributed()
    device = pick_device(info, cfg.device)
    out = Path(out)
    if not resume and (out / "config.json").exists():
        if ckpt.has_snapshot(out):
            raise UsageError(
                f"{out} already holds a training run; pass --resume to continue it or choose another --out"
            )
        if info.is_main:  # stopped (kill -9) before its first snapshot: nothing to continue, so start over
            ckpt.remove_unsaved_run(out)
    barrier()  # every rank checks before rank 0 writes config.json, or a slow rank sees it and refuses
    writer_cls = _tensorboard_writer_class() if cfg.tensorboard and info.is_main else None  # before any write
    model = stage.model.to(device)
    decay = [p for n, p in model.named_parameters() if p.requires_grad and p.ndim >= 2]
    no_decay = [p for n, p in model.named_parameters() if p.requires_grad and p.ndim < 2]
    opt = torch.optim.AdamW(
        [{"params": decay, "weight_decay": cfg.weight_decay}, {"params": no_decay, "weight_decay": 0.0}],
        lr=cfg.lr,
        betas=cfg.betas,
    )
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: lr_factor(s, cfg))
    start = 0
    if resume:
        weights, state, meta = ckpt.load_training_state(out)
        model.load_state_dict(weights)
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        set_rng_state(state["rng"])
        start = int(meta["step"])
        if state["sampler"]["seed"] != cfg.seed:
            raise CheckpointError(f"{out}: resume with seed {cfg.seed}, but the run used {state['sampler']['seed']}")
    else:
        seed_everything(cfg.seed)
    step = start
    try:
        if not resume and info.is_main:
            out.mkdir(parents=True, exist_ok=True)
            ckpt.write_json(out / "config.json", full_config(stage, cfg))
            ckpt.write_json(out / "stats.json", stage.stats)
            (out / "metrics.jsonl").write_text("")
        if info.is_main:
            _truncate_metrics(out / "metrics.jsonl", start)
            ckpt.drop_kept_after(out, start)
        barrier()
        step_fn = loss_step(model, stage.loss, info)
        stop = cfg.steps if stop_at is None else min(stop_at, cfg.steps)
        sampler = StepSampler(
            len(stage.dataset), cfg.batch_size, cfg.seed, start, stop, stage.sample_weights, info.rank, info.world
        )
        if cfg.num_workers > 0:
            use_short_worker_tempdir()
        loader = torch.utils.data.DataLoader(
            stage.dataset,
            batch_sampler=sampler,
            collate_fn=stage.collate,
            num_workers=cfg.num_workers,
            generator=torch.Generator().manual_seed(cfg.seed),  # never touches the global RNG
            persistent_workers=False,
        )
        writer = writer_cls(str(out / "tensorboard")) if writer_cls is not None else None
        metrics: dict[str, float] = {}
        t_last, n_last = time.perf_counter(), 0

        def save() -> None:
            if info.is_main:
                state = {
                    "optimizer": opt.state_dict(),
                    "scheduler": sched.state_dict(),
                    "rng": rng_state(),
                    "sampler": {"seed": cfg.seed, "step": step, "batch_size": cfg.batch_size},
                }
                when = {"step": step, "time": time.time()}
                ckpt.save_training_state(out, model.state_dict(), state, when)
                if stage.summary is not None:
                    ckpt.write_atomic(out / "summary.md", "\n".join(stage.summary(model, metrics)) + "\n")
            barrier()

        bar = _Progress(
            enabled=progress and info.is_main, total=cfg.steps, start=start, name=stage.name, batch_size=cfg.batch_size
        )
        with bar:
            model.train()
            for batch in loader:
                ctx = StepContext(step, cfg.seed, cfg.batch_size, info, device)
                loss, terms = step_fn(_to_device(batch, device), ctx)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                opt.step()
                sched.step()
                if stage.after_step is not None:
                    terms.update(stage.after_step(model, ctx))
                step += 1
                n_last += cfg.batch_size
                if step % cfg.log_every == 0 or step == stop:
                    now = time.perf_counter()
                    metrics = {
                        "step": step,
                        "loss": float(loss.detach()),
                        **terms,
                        "lr": sched.get_last_lr()[0],
                        "grad_norm": float(grad_norm),
                        "samples_per_s": n_last / max(now - t_last, 1e-9),
                    }
                    t_last, n_last = now, 0
                    if info.is_main:
                        ckpt.append_jsonl(out / "metrics.jsonl", metrics)
                        if writer is not None:
                            for k, v in metrics.items():
                                writer.add_scalar(k, v, step)
                bar.update(step, float(loss.detach()), terms)
                keep = cfg.keep_every > 0 and step % cfg.keep_every == 0
                if step % cfg.save_every == 0 or step == stop or keep:
                    save()
                if keep and info.is_main:
                    ckpt.keep_step(out, step)
    except KeyboardInterrupt:
        raise _interrupted(stage.name, cfg, out, step, fresh=not resume, main=info.is_main) from None
    except StorageError as e:
        if resume or not info.is_main or ckpt.has_snapshot(out):
            raise
        ckpt.remove_unsaved_run(out)
        raise StorageError(f"{e}; the unsaved run was removed from {out}: run the command again") from None
    if writer is not None:
        writer.close()
    return TrainResult(out, step, metrics)


def _interrupted(name: str, cfg: TrainConfig, out: Path, step: int, *, fresh: bool, main: bool) -> Interrupted:
    """The one line of a Ctrl-C: where it stopped and how to continue; a run with no snapshot yet is removed."""
    command = f"xr1 {COMMANDS.get(name, name)}"
    snapshot = ckpt.snapshot_step(out)
    if snapshot is not None:
        return Interrupted(
            f"interrupted at step {step}; last snapshot at step {snapshot}: `{command} --resume --out {out}`"
        )
    if fresh and main:
        ckpt.remove_unsaved_run(out)
    return Interrupted(
        f"interrupted at step {step}, before the first snapshot (every {cfg.save_every} steps); nothing was kept"
        f" in {out}: run the same `{command}` again to start over"
    )


def _truncate_metrics(path: Path, step: int) -> None:
    """Drop metric rows after ``step`` (written after the snapshot a resume starts from)."""
    if not path.is_file():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln.strip() and json.loads(ln).get("step", 0) <= step]
    ckpt.write_atomic(path, "".join(ln + "\n" for ln in keep))

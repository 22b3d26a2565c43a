"""Stages 2 and 3 as training stages: ``xr1 pretrain`` (L_uvmc + L_act) and ``xr1 finetune`` (L_act by default).

Both train :class:`XR1Policy` through the shared loop; they differ by the checkpoint they start from and whether
the UVMC regression loss is on. Stage-1 targets come from the FROZEN stage-1 model (``models/policy/targets.py``:
an ``xr1 codes encode`` cache where one matches, else computed per batch).
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from xr1cli.checkpoints import FINETUNE, POLICY_STAGES, PRETRAIN, STAGE1, open_checkpoint
from xr1cli.errors import CheckpointError, UsageError, unknown_choice
from xr1cli.models.policy.config import PolicyConfig
from xr1cli.models.policy.expert import init_from_motion_decoder
from xr1cli.models.policy.language import build_vocabulary
from xr1cli.models.policy.model import XR1Policy
from xr1cli.models.policy.targets import IndexedWindows, Stage1Targets, collate_indexed
from xr1cli.train.augment import random_shift, shift_offsets
from xr1cli.train.codes import require_active_codebook
from xr1cli.train.config import TrainConfig
from xr1cli.train.flow_stage import flow_draws, metrics_lines, weighted_total
from xr1cli.train.image_features import ImageFeatures
from xr1cli.train.loop import Batch, Stage, StepContext, TrainResult, seeded, train
from xr1cli.train.stage1 import DataSpec, load_windows, read_run_config


def _unwrap(model: nn.Module) -> XR1Policy:
    return model.module if isinstance(model, nn.parallel.DistributedDataParallel) else model  # type: ignore[return-value]


class PolicyLoss:
    """Weighted sum of the policy's (sum, count) terms; UVMC terms only where ``targets`` is set."""

    def __init__(self, targets: Stage1Targets | None, features: ImageFeatures | None = None) -> None:
        self.targets, self.features = targets, features

    def __call__(self, model: nn.Module, batch: Batch, ctx: StepContext) -> tuple[torch.Tensor, dict[str, float]]:
        cfg = _unwrap(model).cfg
        noise, time = flow_draws(cfg, ctx)
        targets = self.targets(batch, ctx.device) if self.targets is not None else None  # from the clean batch
        if self.features is not None:
            batch = {**batch, "image_features": self.features(batch["window"]).to(ctx.device)}
        if cfg.state_noise > 0:  # proprio noise: the state alone must not tell where the arm is heading
            gen = torch.Generator().manual_seed(ctx.step_seed + 1)  # drawn for the global batch, like the flow noise
            jitter = (torch.randn(ctx.global_batch, cfg.max_dim, generator=gen)[ctx.rows] * cfg.state_noise).to(
                ctx.device
            )
            # on the state's own values (a data-only robot's may be longer or shorter than its action), not padding
            batch = {**batch, "state": batch["state"] + jitter * batch["state_mask"]}
        if cfg.image_shift > 0 and "image_t" in batch:  # the cached stem features of --freeze-stem cannot move
            images = batch["image_t"]  # (B, K, C, H, W)
            b, k = images.shape[:2]
            gen = torch.Generator().manual_seed(ctx.step_seed + 2)  # for the global batch, like the flow noise
            offsets = shift_offsets(ctx.global_batch * k, cfg.image_shift, gen).view(ctx.global_batch, k, 2)[ctx.rows]
            moved = random_shift(images.flatten(0, 1), cfg.image_shift, offsets.reshape(b * k, 2))
            batch = {**batch, "image_t": moved.view(images.shape)}
        return weighted_total(model(batch, noise, time, targets).terms, ctx)


def summary_lines(model: nn.Module, metrics: dict[str, float], config: dict[str, Any]) -> list[str]:
    cfg = _unwrap(model).cfg
    n = sum(p.numel() for p in _unwrap(model).parameters())
    init = config.get("init", {})
    lines = [
        f"# {'Stage 2: UVMC-guided pretraining' if config['_stage'] == PRETRAIN else 'Stage 3: post-training'}",
        "",
        f"- preset: `{cfg.name}` ({cfg.layout}), {n / 1e6:.2f}M parameters, uvmc `{cfg.uvmc}`",
        f"- objective: {'L_uvmc + L_act' if config['objective']['uvmc_loss'] else 'L_act'}",
        f"- initialised from: {init.get('from') or 'scratch'} ({', '.join(init.get('parts', [])) or 'nothing'})",
        f"- embodiments: {', '.join(sorted(config.get('robots', {})))}",
        f"- data: {', '.join(config.get('data', {}).get('dirs', []))}",
    ]
    return lines + metrics_lines(metrics)


def adopt_stage1(cfg: PolicyConfig, s1_model: dict[str, Any]) -> PolicyConfig:
    """The policy config with the stage-1 expert, chunk, padding and code sizes (so its weights fit)."""
    from xr1cli.models.presets import Stage1Config

    s1 = Stage1Config.from_dict(s1_model)
    if cfg.has_motion and not s1.has_motion:
        raise UsageError(f"--uvmc {cfg.uvmc} needs motion codes, but the stage-1 checkpoint is {s1.uvmc}")
    if cfg.has_vision and not s1.has_vision:
        raise UsageError(f"--uvmc {cfg.uvmc} needs vision codes, but the stage-1 checkpoint is {s1.uvmc}")
    expert = s1.expert if s1.has_motion else cfg.expert
    return dataclasses.replace(
        cfg, expert=expert, code_dim=s1.quantizer.dim, n_codes=s1.n_codes, chunk=s1.chunk, max_dim=s1.max_dim
    ).validate()


def init_from_stage1(model: XR1Policy, weights: dict[str, torch.Tensor], s1_model: dict[str, Any]) -> list[str]:
    """Expert <- motion decoder; image encoder <- stage-1 image encoder where the shapes agree. Returns parts."""
    parts = []
    if any(k.startswith("motion_decoder.") for k in weights):
        init_from_motion_decoder(model.expert, weights, s1_model["n_codes"])
        parts.append("expert <- motion decoder")
    img = {k[len("vision_encoder.image.") :]: v for k, v in weights.items() if k.startswith("vision_encoder.image.")}
    own = model.backbone.image.state_dict()
    if img and img.keys() == own.keys() and all(img[k].shape == own[k].shape for k in own):
        model.backbone.image.load_state_dict(img)
        parts.append("image encoder <- stage-1 image encoder")
    return parts


@dataclass(frozen=True)
class RunSpec:
    """What a pretrain/finetune run is, as stored in its config.json (enough to rebuild it for --resume)."""

    stage: str
    model: PolicyConfig
    vocabulary: tuple[str, ...]
    data: DataSpec
    uvmc_loss: bool
    stage1: str | None  # stage-1 checkpoint for targets / initialisation
    init_from: str | None  # checkpoint the weights start from (stage 1, 2 or 3)
    # stage 3 from a policy checkpoint: the action expert starts from fresh (seeded) weights, the rest from init_from
    fresh_expert: bool = False
    # the image encoder's stem keeps init_from's weights; its output for every frame is computed once
    freeze_stem: bool = False


def window_config(cfg: PolicyConfig, stage1: str | None) -> Any:
    """The policy's windows; the frame gaps are the stage-1 checkpoint's (its codes are the targets), if any."""
    from xr1cli.data.windows import WindowConfig
    from xr1cli.train.windows import read_window

    s = cfg.image.image_size
    window = WindowConfig(chunk=cfg.chunk, image_size=(s, s), max_dim=cfg.max_dim, max_cameras=cfg.max_cameras)
    if stage1 is None:
        return window
    codes = read_window(open_checkpoint(stage1, STAGE1).config)
    return dataclasses.replace(window, frame_gap_s=codes.frame_gap_s, human_frame_gap_s=codes.human_frame_gap_s)


def _robots(mixed: Any) -> dict[str, Any]:
    """The embodiments the policy can drive (human video has no actions) and their input layouts."""
    robots: dict[str, Any] = {}
    for d in mixed.datasets:
        for name, robot in d.robots().items():
            if not robot["human_video"]:
                robots.setdefault(name, robot)
    return robots


def initial_model(spec: RunSpec, seed: int, load: bool = True) -> tuple[XR1Policy, list[str]]:
    """The policy a run starts from: seeded fresh weights, then what ``spec.init_from`` provides."""
    model = seeded(seed, lambda: XR1Policy(spec.model, spec.vocabulary))
    parts: list[str] = []
    if load and spec.init_from is not None:
        ck = open_checkpoint(spec.init_from)
        if ck.stage == STAGE1:
            parts = init_from_stage1(model, ck.weights(), ck.config["model"])
        else:
            fresh = {k: v.clone() for k, v in model.expert.state_dict().items()} if spec.fresh_expert else None
            model.load_state_dict(ck.weights())
            parts = ["all weights"]
            if fresh is not None:
                model.expert.load_state_dict(fresh)
                parts = ["all weights but the action expert (fresh: --fresh-expert)"]
    return model, parts


def run(
    spec: RunSpec,
    train_cfg: TrainConfig,
    out: Path,
    *,
    resume: bool = False,
    progress: bool = True,
    stop_at: int | None = None,
) -> TrainResult:
    """Build the stage from ``spec`` and train it (or resume the run in ``out``); ``stop_at``: see ``loop.train``."""
    if not spec.uvmc_loss or spec.model.uvmc == "none":
        spec = dataclasses.replace(spec, uvmc_loss=False)
    if spec.uvmc_loss and spec.stage1 is None:
        raise UsageError("the UVMC loss needs a stage-1 checkpoint (--codes)")
    window = window_config(spec.model, spec.stage1 if spec.uvmc_loss else None)  # image_h matters for targets only
    mixed, weights, stats, _ = load_windows(spec.data, window)
    robots = _robots(mixed)
    model, parts = initial_model(spec, train_cfg.seed, load=not resume)
    targets = Stage1Targets(spec.stage1, stats, mixed) if spec.uvmc_loss else None
    features = None
    if spec.freeze_stem:
        model.backbone.image.patch_embedding().requires_grad_(False)
        features = ImageFeatures(model.backbone.image, mixed)
        if not resume:  # before the progress bar starts; a resume builds it at its first step, with loaded weights
            features.build()
    # decode only the frames a step uses: frame t for the backbone (unless its stem output is cached) and for
    # stage-1 targets computed per batch, the future frame for those targets alone
    computed_targets = targets is not None and not targets.cached
    images = ("image_t", "image_h") if computed_targets else ("image_t",) if features is None else ()
    for d in mixed.datasets:
        d.images = images
    if not spec.uvmc_loss:  # heads without a loss: frozen, so DDP does not wait for their gradients
        for head in (model.motion_head, model.vision_head):
            if head is not None:
                head.requires_grad_(False)
    config = {
        "model": spec.model.to_dict(),
        "vocabulary": list(spec.vocabulary),
        "data": {"dirs": list(spec.data.dirs), "weights": list(spec.data.weights), "window": asdict(window)},
        "robots": robots,
        "objective": {"uvmc_loss": spec.uvmc_loss},
        "stage1": spec.stage1,
        "init": {
            "from": spec.init_from,
            "parts": parts,
            "fresh_expert": spec.fresh_expert,
            "freeze_stem": spec.freeze_stem,
        },
    }
    summary_cfg = {**config, "_stage": spec.stage}
    stage = Stage(
        name=spec.stage,
        model=model,
        loss=PolicyLoss(targets, features),
        dataset=IndexedWindows(mixed),
        collate=collate_indexed,
        config=config,
        stats=stats,
        sample_weights=weights,
        summary=lambda m, metrics: summary_lines(m, metrics, summary_cfg),
    )
    return train(stage, train_cfg, out, resume=resume, progress=progress, stop_at=stop_at)


def spec_from_run(out: Path, stage: str) -> tuple[RunSpec, TrainConfig]:
    """The spec and train config of an existing run folder (for --resume)."""
    c = read_run_config(out, stage)
    data = DataSpec(tuple(c["data"]["dirs"]), tuple(c["data"]["weights"]))
    spec = RunSpec(
        stage,
        PolicyConfig.from_dict(c["model"], out),
        tuple(c["vocabulary"]),
        data,
        bool(c["objective"]["uvmc_loss"]),
        c["stage1"],
        c["init"]["from"],
        bool(c["init"].get("fresh_expert", False)),  # runs before the option had none
        bool(c["init"].get("freeze_stem", False)),
    )
    return spec, TrainConfig.from_dict(c["train"])


def data_instructions(spec: DataSpec) -> list[str]:
    """Every instruction of the episodes in the data folders (for the tokenizer vocabulary)."""
    from xr1cli.data.dataset import index_dataset

    return [e.meta.instruction for d in spec.dirs for e in index_dataset(d, warn=False).episodes]


EXPERT_INITS = ("stage1", "random")


def pretrain_spec(
    cfg: PolicyConfig,
    data: DataSpec,
    codes: str | None,
    allow_inactive: bool = False,
    expert_init: str | None = None,
) -> RunSpec:
    """Stage 2: a fresh policy; its action expert from the stage-1 motion decoder or random.

    ``expert_init``: ``stage1`` (the paper; the default when ``codes`` is given) or ``random`` (the default
    without). With ``--uvmc none``, ``codes`` then only sizes the expert and initialises it: the two factors of a
    base model, UVMC targets and the expert's start, can be set apart. ``allow_inactive``: accept a stage-1
    checkpoint whose codebook never quantized (refused by default)."""
    expert_init = expert_init or ("stage1" if codes is not None else "random")
    if expert_init not in EXPERT_INITS:
        raise unknown_choice("--expert-init", expert_init, EXPERT_INITS)
    if codes is None and cfg.uvmc != "none":
        raise UsageError(f"pretrain --uvmc {cfg.uvmc} needs the stage-1 checkpoint: --codes CKPT")
    if codes is None and expert_init == "stage1":
        raise UsageError("pretrain --expert-init stage1 needs the stage-1 checkpoint: --codes CKPT")
    if codes is not None:
        require_active_codebook(codes, allow_inactive)
        cfg = adopt_stage1(cfg, open_checkpoint(codes, STAGE1).config["model"])
    vocab = tuple(build_vocabulary(data_instructions(data)))
    init_from = codes if expert_init == "stage1" else None
    return RunSpec(PRETRAIN, cfg, vocab, data, cfg.uvmc != "none", codes, init_from)


def finetune_spec(
    source: str,
    data: DataSpec,
    keep_uvmc: bool,
    cfg: PolicyConfig | None,
    overrides: dict[str, Any] | None = None,
    allow_inactive: bool = False,
    fresh_expert: bool = False,
    freeze_stem: bool = False,
) -> RunSpec:
    """Stage 3 from a stage-2/3 checkpoint (all weights, L_act; ``keep_uvmc``: + L_uvmc), or from a stage-1 one.

    ``fresh_expert`` (policy checkpoints only): every weight but the action expert's from ``source``; the expert
    starts fresh. ``freeze_stem`` (policy checkpoints only): the image encoder's patch stem keeps ``source``'s
    weights and its output for every frame is computed once (docs/policy.md, "Training speed"). A deviation from the paper (which fine-tunes all of them), kept because a base model's expert,
    pretrained on the mix, fine-tuned to 60 % where a fresh one reached 100 % (docs/base-model.md).

    From stage 1 it is the paper's "DT" (Table 5): a fresh ``cfg`` backbone, the expert from the motion decoder,
    trained on the task data with L_uvmc + L_act (the stage-1 codes are what DT is about; ``--uvmc none`` turns
    L_uvmc off). ``overrides`` (PolicyConfig fields the user gave) replace a policy checkpoint's training-only
    options that no weight depends on (state_noise, image_shift, action_head)."""
    ck = open_checkpoint(source)
    if ck.stage == STAGE1 and fresh_expert:
        raise UsageError(f"--fresh-expert: {source} is a stage-1 checkpoint; its motion decoder is the expert's start")
    if ck.stage == STAGE1 and freeze_stem:
        raise UsageError(f"--freeze-stem: {source} is a stage-1 checkpoint; a policy's image stem is trained there")
    if ck.stage == STAGE1:
        assert cfg is not None
        require_active_codebook(source, allow_inactive)
        cfg = adopt_stage1(cfg, ck.config["model"])
        vocab = tuple(build_vocabulary(data_instructions(data)))
        return RunSpec(FINETUNE, cfg, vocab, data, cfg.uvmc != "none", str(source), str(source))
    if ck.stage not in POLICY_STAGES:
        raise CheckpointError(f"{source} is a {ck.stage} checkpoint; finetune starts from stage1, stage2 or stage3")
    model = PolicyConfig.from_dict(ck.config["model"], source)
    model = dataclasses.replace(model, **(overrides or {})).validate()
    if freeze_stem and model.image_shift > 0:
        raise UsageError(
            "--freeze-stem caches the image stem's output of the unshifted frames, so --image-shift cannot move them:"
            " use one of the two (--image-shift 0 turns the shift off)"
        )
    stage1 = ck.config.get("stage1")
    if stage1 is not None and not Path(stage1).is_absolute():  # a shipped model names its codes beside it
        stage1 = str((Path(source) / stage1).resolve())
    if keep_uvmc and stage1 is None:
        raise UsageError(f"--keep-uvmc: {source} names no stage-1 checkpoint to compute UVMC targets")
    vocab = tuple(ck.config["vocabulary"])
    return RunSpec(FINETUNE, model, vocab, data, keep_uvmc, stage1, str(source), fresh_expert, freeze_stem)

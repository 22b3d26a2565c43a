"""Stage-1 model configurations: frozen dataclasses and the named presets.

One model code path; a preset only chooses sizes. ``tiny`` is for tests (seconds), ``cpu`` (the default) learns
useful codes on the simulation tasks on a small CPU machine, ``paper`` has the sizes of the paper's Table 6
(SigLIP-So400m-shaped vision encoder, 4-layer dynamics ViT, 12-layer decoder, 8-layer motion encoder, ~300M
action expert) and is meant to be instantiated on the meta device or on a large GPU, not trained here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from xr1cli.errors import CheckpointError, UsageError, unknown_choice
from xr1cli.sample_layout import CHUNK, MAX_DIM

UVMC_MODES = ("both", "motion-only", "vision-only")
CODEBOOK_MODES = ("shared", "separate")
CODEBOOK_INITS = ("uniform", "data")
ALIGN_POSTERIORS = ("channel", "distance", "contrastive")
ALIGN_REDUCTIONS = ("sum", "mean")


@dataclass(frozen=True)
class ViTConfig:
    """A plain pre-norm transformer stack."""

    width: int
    depth: int
    heads: int
    mlp_dim: int


@dataclass(frozen=True)
class VisionConfig:
    image_size: int  # square input [px]
    patch: int  # patch side [px]
    encoder: ViTConfig  # per-frame image encoder (paper: SigLIP-So400m shape)
    dynamics: ViTConfig  # transformer over [queries, o_t, sep, o_{t+h}] (paper: 4 layers)
    decoder: ViTConfig  # predicts o_{t+h} from o_t + codes (paper: 12 layers)
    residual: bool = False  # decoder predicts o_{t+h} - o_t instead of o_{t+h}
    mask_quantile: float = 0.8  # motion mask: blurred |o_{t+h} - o_t| above this per-sample quantile
    mask_blur: int = 5  # box blur kernel of the motion mask [px]
    masked_weight: float = 0.9  # external cameras: weight of the in-mask MSE (the rest is global MSE)
    # training only: the fraction of o_t's patches the decoder sees as a learned mask token instead. The paper's
    # decoder sees all of o_t; in scripted demonstrations o_{t+h} is then nearly a function of o_t and the codes
    # need not carry anything (posterior collapse, docs/stage1.md). Hidden patches must come from the codes.
    context_drop: float = 0.0
    pretrained: str | None = None  # local safetensors file for the image encoder; never downloaded

    @property
    def patches(self) -> int:
        return (self.image_size // self.patch) ** 2


@dataclass(frozen=True)
class MotionConfig:
    width: int
    transformer: ViTConfig  # causal pre-norm transformer after the conv stack (paper: 8 layers)
    kernels: tuple[int, ...] = (5, 3, 3)
    strides: tuple[int, ...] = (2, 2, 1)
    groups: int = 8  # GroupNorm groups


@dataclass(frozen=True)
class ExpertConfig:
    """The pi0-style action expert (stage-1 motion decoder; stage 2 initialises its action expert from it)."""

    transformer: ViTConfig
    time_min_period: float = 4e-3
    time_max_period: float = 4.0
    flow_steps: int = 10  # Euler steps at inference
    beta_alpha: float = 1.5  # t ~ Beta(alpha, beta) * 0.999 + 0.001
    beta_beta: float = 1.0


@dataclass(frozen=True)
class QuantizerConfig:
    entries: int = 256
    dim: int = 256
    beta: float = 0.25  # weight of both VQ terms, codebook and commitment, as in the paper's Eq. (1)
    codebook: str = "shared"  # shared | separate (one codebook per branch)
    init: str = "uniform"  # uniform (reference) | data: entries = random encoder outputs of the first batch
    normalize: bool = False  # l2-normalized lookup (cosine VQ) scaled to radius sqrt(dim); reference: False
    # train as a plain autoencoder this long, then (init = data) seed the codebook; `with_overrides` caps it at
    # MAX_WARMUP_FRACTION of the run, so the codebook is active for most of every run whatever --steps is
    warmup_steps: int = 0
    reseed_dead: bool = False  # re-seed entries unused for `reseed_every` steps with encoder outputs
    reseed_every: int = 200
    # weight of the per-position usage term on the vision codes (VectorQuantizer.usage_deficit); 0: off (the paper)
    vision_usage_weight: float = 0.0
    # beta of the vision branch's VQ terms; None: `beta`. Its commitment pull dwarfed the reconstruction's gradient
    # into the vision encoder (0.4-0.8 against 0.02-0.07 at the cpu preset), so the codes stayed where seeded
    vision_beta: float | None = None

    @property
    def beta_vision(self) -> float:
        return self.beta if self.vision_beta is None else self.vision_beta


@dataclass(frozen=True)
class AlignConfig:
    # channel (reference code: softmax over the channels of the quantized codes) | distance (softmax of
    # -||z - e_j||^2 / (C tau) over the entries, on the continuous encoder outputs) | contrastive (InfoNCE of the
    # motion code against the batch's vision codes, cosine / tau; not in the paper); models/align.py
    posterior: str = "channel"
    # the paper's total loss L_vis + L_mo + L_align has unit weights; the reference weighs the sum over the 13 code
    # positions 10 (130 x this), which sent ~2,600 x the reconstruction's gradient into the vision encoder
    weight: float = 1.0
    enabled: bool = True
    # tau: distance, in units of the squared distance per channel; contrastive, of the cosine (0.1 is usual there)
    temperature: float = 1.0
    reduce: str = "mean"  # over the code positions of a (sample, camera): mean | sum (the reference)
    # True: the motion codes are a fixed target (no alignment gradient into the motion branch). The reference and the
    # paper let it reach both; the small presets detach, because with both branches the KL has a trivial minimum
    # (both encoders emit one input-independent code per position) that short runs fall into (docs/stage1.md)
    detach_motion: bool = False


@dataclass(frozen=True)
class Stage1Config:
    """Everything that defines a stage-1 model. Saved whole in a checkpoint's config.json."""

    name: str
    vision: VisionConfig
    motion: MotionConfig
    expert: ExpertConfig
    quantizer: QuantizerConfig = field(default_factory=QuantizerConfig)
    align: AlignConfig = field(default_factory=AlignConfig)
    uvmc: str = "both"  # both | motion-only | vision-only
    n_codes: int = 13  # codes per branch (per camera for vision)
    chunk: int = CHUNK  # action chunk length T
    max_dim: int = MAX_DIM  # padded state/action dim D
    # the training defaults of the preset (TrainConfig fields of the same name; --steps etc. replace them)
    batch_size: int = 8
    steps: int = 1000
    lr: float = 1e-4

    @property
    def has_vision(self) -> bool:
        return self.uvmc in ("both", "vision-only")

    @property
    def has_motion(self) -> bool:
        return self.uvmc in ("both", "motion-only")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> Stage1Config:
        """Rebuild from :meth:`to_dict` output; every field must be present (no reliance on today's defaults).

        Raises:
            CheckpointError: a field is missing or unknown.
        """
        d = checked_fields(Stage1Config, {"lr": 1e-4, **d}, "model")  # lr came later; 1e-4 was the default
        # context_drop came later; the decoders before it saw all of o_t
        v = checked_fields(VisionConfig, {"context_drop": 0.0, **d["vision"]}, "model.vision")
        for k in ("encoder", "dynamics", "decoder"):
            v[k] = ViTConfig(**checked_fields(ViTConfig, v[k], f"model.vision.{k}"))
        m = checked_fields(MotionConfig, d["motion"], "model.motion")
        m["transformer"] = ViTConfig(**checked_fields(ViTConfig, m["transformer"], "model.motion.transformer"))
        m["kernels"], m["strides"] = tuple(m["kernels"]), tuple(m["strides"])
        e = checked_fields(ExpertConfig, d["expert"], "model.expert")
        e["transformer"] = ViTConfig(**checked_fields(ViTConfig, e["transformer"], "model.expert.transformer"))
        d.update(
            vision=VisionConfig(**v),
            motion=MotionConfig(**m),
            expert=ExpertConfig(**e),
            # vision_usage_weight and vision_beta came later; 0 and None are the runs without them
            quantizer=QuantizerConfig(
                **checked_fields(
                    QuantizerConfig,
                    {"vision_usage_weight": 0.0, "vision_beta": None, **d["quantizer"]},
                    "model.quantizer",
                )
            ),
            # reduce came later; the runs before it summed over the code positions
            align=AlignConfig(**checked_fields(AlignConfig, {"reduce": "sum", **d["align"]}, "model.align")),
        )
        return Stage1Config(**d)

    def validate(self) -> Stage1Config:
        if self.uvmc not in UVMC_MODES:
            raise unknown_choice("--uvmc mode", self.uvmc, UVMC_MODES)
        if self.quantizer.codebook not in CODEBOOK_MODES:
            raise unknown_choice("--codebook mode", self.quantizer.codebook, CODEBOOK_MODES)
        if self.quantizer.init not in CODEBOOK_INITS:
            raise unknown_choice("codebook init", self.quantizer.init, CODEBOOK_INITS)
        if self.align.posterior not in ALIGN_POSTERIORS:
            raise unknown_choice("--align-posterior", self.align.posterior, ALIGN_POSTERIORS)
        if self.align.reduce not in ALIGN_REDUCTIONS:
            raise unknown_choice("--align-reduce", self.align.reduce, ALIGN_REDUCTIONS)
        if not (self.align.weight >= 0 and self.align.temperature > 0):
            raise UsageError(
                f"alignment weight {self.align.weight} must be >= 0 and temperature {self.align.temperature} > 0"
            )
        if not 0.0 <= self.vision.context_drop <= 1.0:
            raise UsageError(f"--context-drop must be within 0..1, got {self.vision.context_drop}")
        q = self.quantizer
        if q.vision_usage_weight < 0 or q.beta < 0 or (q.vision_beta is not None and q.vision_beta < 0):
            raise UsageError(
                f"--vision-usage-weight {q.vision_usage_weight}, --vq-beta {q.beta} and --vision-beta "
                f"{q.vision_beta} must be >= 0"
            )
        if self.vision.image_size % self.vision.patch:
            raise UsageError(f"image size {self.vision.image_size} is not a multiple of the patch {self.vision.patch}")
        if self.quantizer.entries < 2 or self.quantizer.dim < 1:
            raise UsageError(f"codebook {self.quantizer.entries} x {self.quantizer.dim} is too small")
        if self.motion.width % self.motion.groups:
            raise UsageError(f"motion width {self.motion.width} is not divisible by {self.motion.groups} groups")
        return self


def checked_fields(cls: type, d: dict[str, Any], where: str) -> dict[str, Any]:
    """A copy of ``d`` that has exactly the fields of dataclass ``cls``, or a CheckpointError naming the gap."""
    names = {f.name for f in dataclasses.fields(cls)}
    missing, unknown = names - set(d), set(d) - names
    if missing or unknown:
        what = f"lacks {where}.{sorted(missing)[0]}" if missing else f"has unknown field {where}.{sorted(unknown)[0]}"
        raise CheckpointError(f"checkpoint config {what} (written by another xr1 version?)")
    return dict(d)


MAX_WARMUP_FRACTION = 0.1  # of a run's steps: the codebook is active for at least 90 % of them


def vit(width: int, depth: int, heads: int, mlp_ratio: float = 4.0) -> ViTConfig:
    return ViTConfig(width, depth, heads, int(width * mlp_ratio))


PRESETS: tuple[Stage1Config, ...] = (
    Stage1Config(
        name="tiny",
        vision=VisionConfig(32, 8, vit(32, 1, 2), vit(32, 1, 2), vit(32, 1, 2), residual=True, mask_blur=3),
        motion=MotionConfig(32, vit(32, 1, 2), groups=4),
        expert=ExpertConfig(vit(32, 2, 2)),
        quantizer=QuantizerConfig(entries=32, dim=16, init="data", normalize=True, warmup_steps=10),
        align=AlignConfig(detach_motion=True),
        batch_size=4,
        steps=20,
    ),
    Stage1Config(
        name="cpu",
        # against vision codes that do not depend on the image (docs/stage1.md, "The vision branch's own
        # levers"): the decoder sees a quarter of o_t in training, beta 0.05 (the paper's 0.25 held the codes where
        # the codebook was seeded), the per-camera usage term
        vision=VisionConfig(96, 12, vit(96, 2, 4), vit(96, 2, 4), vit(96, 2, 4), residual=True, context_drop=0.75),
        motion=MotionConfig(96, vit(96, 2, 4)),
        expert=ExpertConfig(vit(128, 3, 4)),
        quantizer=QuantizerConfig(
            entries=128, dim=64, beta=0.05, init="data", normalize=True, warmup_steps=300, vision_usage_weight=1.0
        ),
        align=AlignConfig(detach_motion=True),
        batch_size=16,
        steps=3000,
    ),
    Stage1Config(
        name="paper",
        # SigLIP-So400m/14 at 224 px: width 1152, 27 layers, 16 heads, MLP 4304 (~400M).
        vision=VisionConfig(224, 14, ViTConfig(1152, 27, 16, 4304), vit(768, 4, 12), vit(768, 12, 12)),
        motion=MotionConfig(576, vit(576, 8, 8)),  # ~33M
        expert=ExpertConfig(ViTConfig(1024, 18, 8, 6144)),  # ~300M, Gemma-300M-sized
        quantizer=QuantizerConfig(entries=256, dim=256),
        batch_size=960,
        steps=275_000,
    ),
    Stage1Config(
        name="xr1-light",
        # XR-1-Light (Table 8): the same vision and motion branches at ViT-B/16 size, and the 6 x 768 action
        # decoder the Light policy uses, so stage 2 initialises its decoder from this motion decoder.
        vision=VisionConfig(224, 16, vit(768, 12, 12), vit(768, 4, 12), vit(768, 12, 12)),
        motion=MotionConfig(576, vit(576, 8, 8)),
        expert=ExpertConfig(vit(768, 6, 12)),
        quantizer=QuantizerConfig(entries=256, dim=256),
        batch_size=160,
        steps=50_000,
    ),
)

_names = [p.name for p in PRESETS]
assert len(set(_names)) == len(_names), f"duplicate preset names: {_names}"
PRESET_NAMES: tuple[str, ...] = tuple(_names)
DEFAULT_PRESET = "cpu"


def get_preset(name: str) -> Stage1Config:
    """The named preset, or a one-line "did you mean" error."""
    for p in PRESETS:
        if p.name == name:
            return p
    raise unknown_choice("preset", name, PRESET_NAMES)


def with_overrides(
    cfg: Stage1Config,
    *,
    uvmc: str | None = None,
    codebook: str | None = None,
    codebook_size: int | None = None,
    code_dim: int | None = None,
    align: bool | None = None,
    align_posterior: str | None = None,
    align_detach_motion: bool | None = None,
    align_weight: float | None = None,
    align_reduce: str | None = None,
    align_temperature: float | None = None,
    codebook_warmup: int | None = None,
    reseed_dead: bool | None = None,
    batch_size: int | None = None,
    steps: int | None = None,
    pretrained_vision: str | None = None,
    context_drop: float | None = None,
    beta: float | None = None,
    vision_beta: float | None = None,
    vision_usage_weight: float | None = None,
) -> Stage1Config:
    """Apply the ablation / size flags of ``xr1 learn-codes`` and validate the result."""
    q = cfg.quantizer
    q = dataclasses.replace(
        q,
        codebook=codebook or q.codebook,
        entries=codebook_size or q.entries,
        dim=code_dim or q.dim,
        reseed_dead=q.reseed_dead if reseed_dead is None else reseed_dead,
        beta=q.beta if beta is None else beta,
        vision_beta=q.vision_beta if vision_beta is None else vision_beta,
        vision_usage_weight=q.vision_usage_weight if vision_usage_weight is None else vision_usage_weight,
    )
    a = cfg.align
    a = dataclasses.replace(
        a,
        enabled=a.enabled if align is None else align,
        posterior=align_posterior or a.posterior,
        detach_motion=a.detach_motion if align_detach_motion is None else align_detach_motion,
        weight=a.weight if align_weight is None else align_weight,
        reduce=align_reduce or a.reduce,
        temperature=a.temperature if align_temperature is None else align_temperature,
    )
    v = cfg.vision if pretrained_vision is None else dataclasses.replace(cfg.vision, pretrained=pretrained_vision)
    v = v if context_drop is None else dataclasses.replace(v, context_drop=context_drop)
    steps = steps or cfg.steps
    # the preset's warm-up is capped at a fraction of the run; one the user gives is taken as it is
    warmup = min(q.warmup_steps, int(MAX_WARMUP_FRACTION * steps)) if codebook_warmup is None else codebook_warmup
    q = dataclasses.replace(q, warmup_steps=warmup)
    out = dataclasses.replace(
        cfg,
        quantizer=q,
        align=a,
        vision=v,
        uvmc=uvmc or cfg.uvmc,
        batch_size=batch_size or cfg.batch_size,
        steps=steps,
    )
    return out.validate()

"""Stage-2/3 policy configurations: frozen dataclasses and the named presets.

One model code path; a preset chooses sizes and the backbone layout:

- ``decoder-only`` (XR-1, pi0-style): one transformer over [image tokens, language tokens, state token, [ZMO],
  [ZVIS]]; expert layer j attends to the hidden states of backbone layer j (the pi0 "shared attention" reading).
- ``encoder-decoder`` (XR-1-Light): the same token sequence through an encoder; the latent tokens are its last
  tokens and the action expert (the decoder) cross-attends to the encoder's *final* output in every layer.

``tiny`` is for tests, ``cpu`` (default) trains on a small CPU machine and meets the 15 ms chunk-latency goal,
``paper`` has Table 7's sizes (18 layers, width 2048, 8 heads; expert 18 x 1024), ``xr1-light`` Table 8's
(6 x 768, 12 heads; expert 6 x 768, 12 heads). When a policy starts from a stage-1 checkpoint, its expert, chunk,
padded dim and code sizes are taken from that checkpoint so the motion decoder's weights fit.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from xr1cli.errors import CheckpointError, UsageError, unknown_choice
from xr1cli.models.presets import ExpertConfig, ViTConfig, checked_fields, get_preset, vit
from xr1cli.models.vision import IMAGE_STEMS, RESNET_STRIDE
from xr1cli.sample_layout import CHUNK, MAX_CAMERAS, MAX_DIM

POLICY_UVMC_MODES = ("both", "none", "motion-only", "vision-only")
LAYOUTS = ("decoder-only", "encoder-decoder")
LANGUAGE_KINDS = ("scratch", "hf")
IMAGE_POOLS = ("attention", "grid")
# flow: pi0-style flow matching (the paper); regression: one deterministic pass of the same expert, L1 (ACT-style)
ACTION_HEADS = ("flow", "regression")


@dataclass(frozen=True)
class ImageConfig:
    image_size: int  # square input [px]; observations are resized to it
    patch: int  # [px]
    encoder: ViTConfig  # the stage-1 ImageEncoder class
    tokens: int = 9  # resampled tokens per camera
    pool: str = "attention"  # image tokens: attention (learned queries, Resampler) | grid (region averages, GridPool)
    stem: str = "linear"  # patch embedding: linear (ViT) | conv (three strided convolutions) | resnet (ResNetStem)


@dataclass(frozen=True)
class LanguageConfig:
    kind: str = "scratch"  # scratch (own tokenizer + embeddings + layers) | hf (local pretrained model)
    layers: int = 2  # transformer layers after the embeddings (scratch); 0 = embeddings only
    max_tokens: int = 24
    ngram_buckets: int = 512  # hashed char-trigram fallback tokens for out-of-vocabulary words
    hf_path: str | None = None  # local folder of a transformers model (kind hf); never downloaded


@dataclass(frozen=True)
class LossWeights:
    motion: float = 1.0  # uvmc-motion
    vision: float = 1.0  # uvmc-vision
    action: float = 1.0


# Options that were tried, did not help and were removed in December 2026 (CHANGELOG.md, 0.1.0, "Tried and removed"; docs/policy.md):
# (table, field, the value that meant "off", how it was turned on). Older checkpoints hold these fields: with the
# "off" value they load as before; with any other they need code that no longer exists.
REMOVED_OPTIONS: tuple[tuple[str | None, str, object, str], ...] = (
    (None, "actions", "absolute", "--actions {}"),
    ("image", "keypoints", 0, "keypoint tokens (model.image.keypoints = {})"),
)


def _without_removed(d: dict[str, Any], source: str | Path | None) -> dict[str, Any]:
    """A copy of a ``model`` config without the fields of :data:`REMOVED_OPTIONS`; a CheckpointError where one
    is on (``source`` names the checkpoint)."""
    d = {k: dict(v) if isinstance(v, dict) else v for k, v in d.items()}
    for table, key, off, option in REMOVED_OPTIONS:
        fields = d if table is None else d.get(table)
        if not isinstance(fields, dict) or key not in fields:
            continue
        value = fields.pop(key)
        if value != off:
            raise CheckpointError(
                f"{'checkpoint ' + str(source) if source is not None else 'this checkpoint'} was trained with "
                f"{option.format(value)}, an option removed from xr1 (it did not help: docs/demo.md); retrain it"
            )
    return d


@dataclass(frozen=True)
class PolicyConfig:
    """Everything that defines a policy. Saved whole in a checkpoint's config.json."""

    name: str
    layout: str
    image: ImageConfig
    backbone: ViTConfig
    expert: ExpertConfig
    language: LanguageConfig = field(default_factory=LanguageConfig)
    weights: LossWeights = field(default_factory=LossWeights)
    uvmc: str = "both"  # both | none | motion-only | vision-only
    n_codes: int = 13  # [ZMO] tokens, and [ZVIS] tokens per camera
    code_dim: int = 64  # stage-1 codebook entry dimension (the regression target size)
    chunk: int = CHUNK  # H
    max_dim: int = MAX_DIM
    max_cameras: int = MAX_CAMERAS
    # the training defaults of the preset (TrainConfig fields of the same name; --steps etc. replace them)
    batch_size: int = 8
    steps: int = 1000
    lr: float = 1e-4
    state_noise: float = 0.0  # training only: std of Gaussian noise on the normalized proprio state
    image_shift: int = 0  # training only: random shift of every camera image by up to this many pixels
    # flow (the paper) or regression: the expert's flow velocity at t = 1 from a zero start, read as -actions
    # (what a flow model predicts there), trained with L1 and sampled in one pass (docs/policy.md)
    action_head: str = "flow"

    @property
    def has_motion(self) -> bool:
        return self.uvmc in ("both", "motion-only")

    @property
    def has_vision(self) -> bool:
        return self.uvmc in ("both", "vision-only")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: dict[str, Any], source: str | Path | None = None) -> PolicyConfig:
        """Rebuild from :meth:`to_dict`; every field must be present (no reliance on today's defaults).

        Fields that came later get their old behaviour; fields of removed options (:data:`REMOVED_OPTIONS`) are
        dropped where they hold the value that meant "off", and refused in one line otherwise (``source``: the
        checkpoint the config is from, for that line)."""
        d = _without_removed(d, source)
        d = checked_fields(
            PolicyConfig, {"state_noise": 0.0, "image_shift": 0, "action_head": "flow", **d}, "model"
        )  # came later
        im = checked_fields(
            ImageConfig, {"stem": "linear", "pool": "attention", **d["image"]}, "model.image"
        )  # came later
        im["encoder"] = ViTConfig(**checked_fields(ViTConfig, im["encoder"], "model.image.encoder"))
        e = checked_fields(ExpertConfig, d["expert"], "model.expert")
        e["transformer"] = ViTConfig(**checked_fields(ViTConfig, e["transformer"], "model.expert.transformer"))
        d.update(
            image=ImageConfig(**im),
            backbone=ViTConfig(**checked_fields(ViTConfig, d["backbone"], "model.backbone")),
            expert=ExpertConfig(**e),
            language=LanguageConfig(**checked_fields(LanguageConfig, d["language"], "model.language")),
            weights=LossWeights(**checked_fields(LossWeights, d["weights"], "model.weights")),
        )
        return PolicyConfig(**d)

    def validate(self) -> PolicyConfig:
        if self.uvmc not in POLICY_UVMC_MODES:
            raise unknown_choice("--uvmc mode", self.uvmc, POLICY_UVMC_MODES)
        if self.action_head not in ACTION_HEADS:
            raise unknown_choice("--action-head", self.action_head, ACTION_HEADS)
        if self.layout not in LAYOUTS:
            raise unknown_choice("backbone layout", self.layout, LAYOUTS)
        if self.language.kind not in LANGUAGE_KINDS:
            raise unknown_choice("language encoder", self.language.kind, LANGUAGE_KINDS)
        if self.language.kind == "hf" and not self.language.hf_path:
            raise UsageError("a pretrained language model needs a local path (--language-model DIR)")
        if self.image.stem not in IMAGE_STEMS:
            raise unknown_choice("image stem", self.image.stem, IMAGE_STEMS)
        if self.image.pool not in IMAGE_POOLS:
            raise unknown_choice("image token pooling", self.image.pool, IMAGE_POOLS)
        if self.image.pool == "grid" and round(self.image.tokens**0.5) ** 2 != self.image.tokens:
            raise UsageError(f"grid pooling needs a square number of image tokens, got {self.image.tokens}")
        if self.image.stem == "resnet" and self.image.patch != RESNET_STRIDE:
            raise UsageError(f"a resnet image stem needs patch {RESNET_STRIDE}, got {self.image.patch}")
        if self.image.stem == "conv" and self.image.patch % 4:
            raise UsageError(f"a conv image stem needs a patch divisible by 4, got {self.image.patch}")
        if not 0 <= self.image_shift < self.image.image_size // 2:
            raise UsageError(f"--image-shift must be 0..{self.image.image_size // 2 - 1} px, got {self.image_shift}")
        if self.image.image_size % self.image.patch:
            raise UsageError(f"image size {self.image.image_size} is not a multiple of the patch {self.image.patch}")
        for what, v in (("backbone", self.backbone), ("expert", self.expert.transformer)):
            if v.width % v.heads:
                raise UsageError(f"{what} width {v.width} is not divisible by its {v.heads} heads")
        return self


def _stage1(name: str) -> dict[str, Any]:
    """The sizes a policy preset shares with the stage-1 preset of the same name: one source of truth.

    The action expert IS the stage-1 motion decoder (stage 2 starts from its weights), and the [ZMO]/[ZVIS] heads
    regress that preset's codes, so XR-1 and ``--uvmc none`` get the same expert at every preset."""
    s1 = get_preset(name)
    return {
        "expert": s1.expert,
        "code_dim": s1.quantizer.dim,
        "n_codes": s1.n_codes,
        "chunk": s1.chunk,
        "max_dim": s1.max_dim,
    }


PRESETS: tuple[PolicyConfig, ...] = (
    PolicyConfig(
        name="tiny",
        **_stage1("tiny"),
        layout="decoder-only",
        image=ImageConfig(32, 8, vit(32, 1, 2)),
        backbone=vit(32, 2, 2),
        language=LanguageConfig(layers=1, max_tokens=16, ngram_buckets=64),
        batch_size=4,
        steps=20,
        lr=1e-3,
    ),
    PolicyConfig(
        name="cpu",
        **_stage1("cpu"),
        layout="decoder-only",
        # ACT's image pathway at a quarter of ResNet-18's widths: 3 x 3 cells per 96-px camera (docs/demo.md)
        image=ImageConfig(96, 32, vit(96, 2, 4), tokens=9, pool="grid", stem="resnet"),
        backbone=vit(128, 3, 4),
        language=LanguageConfig(layers=2),
        batch_size=16,
        steps=3000,
        lr=3e-4,
        state_noise=0.3,
    ),
    PolicyConfig(
        name="paper",
        **_stage1("paper"),
        layout="decoder-only",
        # SigLIP-So400m/14 at 224 px; Gemma-2B-shaped backbone (its embeddings are the language encoder).
        image=ImageConfig(224, 14, ViTConfig(1152, 27, 16, 4304), tokens=9),
        backbone=ViTConfig(2048, 18, 8, 16384),
        language=LanguageConfig(layers=0, max_tokens=48),
        batch_size=640,
        steps=300_000,
        lr=1e-4,
    ),
    PolicyConfig(
        name="xr1-light",
        **_stage1("xr1-light"),
        layout="encoder-decoder",
        # Florence-2-base-like: a ViT-B/16 image encoder, 6-layer 768-wide encoder and decoder, 12 heads.
        image=ImageConfig(224, 16, vit(768, 12, 12), tokens=9),
        backbone=vit(768, 6, 12),
        language=LanguageConfig(layers=0, max_tokens=48),
        batch_size=160,
        steps=50_000,
        lr=5e-5,
    ),
)

_names = [p.name for p in PRESETS]
assert len(set(_names)) == len(_names), f"duplicate policy preset names: {_names}"
PRESET_NAMES: tuple[str, ...] = tuple(_names)
DEFAULT_PRESET = "cpu"


def get_policy_preset(name: str) -> PolicyConfig:
    """The named preset, or a one-line "did you mean" error."""
    for p in PRESETS:
        if p.name == name:
            return p
    raise unknown_choice("policy preset", name, PRESET_NAMES)

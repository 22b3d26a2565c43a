"""Vision branch of the dual-branch VQ-VAE: visual-dynamics codes from (o_t, o_{t+h}) and future-frame decoding.

Encoder: a per-frame ViT (paper: SigLIP-So400m shape) -> a dynamics transformer over
``[13 queries, proj(o_t), sep, proj(o_{t+h})]`` -> query outputs -> Linear-Tanh-Linear -> code dim.
Decoder: the quantized codes, flattened and projected, are *added* to every patch embedding of o_t; a ViT
predicts o_{t+h}. Cameras share all weights; they are folded into the batch.
"""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from xr1cli.errors import CheckpointError
from xr1cli.models.layers import Transformer, patchify, unpatchify
from xr1cli.models.presets import VisionConfig, ViTConfig

IMAGE_STEMS = ("linear", "conv", "resnet")
RESNET_WIDTHS = (16, 32, 64, 128)  # a quarter-width ResNet-18: cheaper per image than the conv stem + ViT here
RESNET_STRIDE = 32  # [px] per output cell (the patch of a resnet stem)


class ConvStem(nn.Module):
    """Three small convolutions with a total stride of ``patch`` (2, 2, patch / 4): one token per patch cell.

    Local filters find small objects in far fewer steps than a linear patch embedding learned from scratch.
    """

    def __init__(self, patch: int, width: int) -> None:
        super().__init__()
        if patch % 4:
            raise ValueError(f"a conv stem needs a patch divisible by 4, got {patch}")
        m = patch // 4
        self.net = nn.Sequential(
            nn.Conv2d(3, 16, 3, stride=2, padding=1),
            nn.GELU(approximate="tanh"),
            nn.Conv2d(16, 32, 3, stride=2, padding=1),
            nn.GELU(approximate="tanh"),
            nn.Conv2d(32, width, max(m, 1), stride=m),
        )

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) -> (N, P, W), patches in row-major order like :func:`patchify`."""
        return self.net(images).flatten(2).transpose(1, 2)


class _Residual(nn.Module):
    """A ResNet basic block with GroupNorm (batch statistics are meaningless at batch 16 on one core)."""

    def __init__(self, cin: int, cout: int, stride: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(cin, cout, 3, stride, 1),
            nn.GroupNorm(8, cout),
            nn.ReLU(),
            nn.Conv2d(cout, cout, 3, 1, 1),
            nn.GroupNorm(8, cout),
        )
        self.skip = nn.Identity() if stride == 1 and cin == cout else nn.Conv2d(cin, cout, 1, stride)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.body(x) + self.skip(x))


class ResNetStem(nn.Module):
    """ResNet-18's layout at a quarter of its widths, total stride 32, then a 1x1 projection to ``width``.

    ACT's image pathway (a ResNet-18 feature map, one token per cell) learned press_button in a few hundred steps
    where the conv stem + ViT + region pooling did not (docs/demo.md); deep local features carry where a small
    object is within a cell."""

    def __init__(self, width: int) -> None:
        super().__init__()
        w = RESNET_WIDTHS
        layers: list[nn.Module] = [nn.Conv2d(3, w[0], 7, 2, 3), nn.GroupNorm(8, w[0]), nn.ReLU(), nn.MaxPool2d(3, 2, 1)]
        cin = w[0]
        for i, c in enumerate(w):
            layers += [_Residual(cin, c, 1 if i == 0 else 2), _Residual(c, c, 1)]
            cin = c
        layers.append(nn.Conv2d(cin, width, 1))
        self.net = nn.Sequential(*layers)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) -> (N, P, W), cells in row-major order like :func:`patchify`."""
        return self.net(images).flatten(2).transpose(1, 2)


class ImageEncoder(nn.Module):
    """A plain ViT: patch embedding (linear, or a small conv stem) + learned positions + pre-norm transformer."""

    def __init__(self, image_size: int, patch: int, cfg: ViTConfig, stem: str = "linear") -> None:
        super().__init__()
        self.patch = patch
        n = (image_size // patch) ** 2
        if stem == "resnet" and patch != RESNET_STRIDE:
            raise ValueError(f"a resnet stem has a stride of {RESNET_STRIDE} px, got patch {patch}")
        self.stem = {"conv": lambda: ConvStem(patch, cfg.width), "resnet": lambda: ResNetStem(cfg.width)}.get(
            stem, lambda: None
        )()
        self.embed = nn.Linear(3 * patch * patch, cfg.width) if self.stem is None else None
        self.pos = nn.Parameter(torch.randn(1, n, cfg.width) * 0.02)
        self.transformer = Transformer(cfg)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) in [-1, 1] -> (N, P, W) patch features."""
        return self.from_patches(self.patches(images))

    def patches(self, images: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) -> (N, P, W): the patch embedding (the stem), before positions and the transformer."""
        return self.stem(images) if self.stem is not None else self.embed(patchify(images, self.patch))

    def patch_embedding(self) -> nn.Module:
        """The module :meth:`patches` runs (what ``finetune --freeze-stem`` freezes)."""
        return self.stem if self.stem is not None else self.embed

    def from_patches(self, x: torch.Tensor) -> torch.Tensor:
        """(N, P, W) patch embeddings -> (N, P, W) patch features."""
        return self.transformer(x + self.pos)


class VisionEncoder(nn.Module):
    """(o_t, o_{t+h}) per camera -> (n_codes, code_dim) continuous codes."""

    def __init__(self, cfg: VisionConfig, n_codes: int, code_dim: int) -> None:
        super().__init__()
        self.n_codes = n_codes
        self.image = ImageEncoder(cfg.image_size, cfg.patch, cfg.encoder)  # pretrained weights: UVMCModel loads them
        w = cfg.dynamics.width
        self.proj = nn.Linear(cfg.encoder.width, w)
        self.queries = nn.Parameter(torch.randn(1, n_codes, w) * 0.02)
        self.sep = nn.Parameter(torch.randn(1, 1, w) * 0.02)
        self.pos = nn.Parameter(torch.randn(1, n_codes + 2 * cfg.patches + 1, w) * 0.02)
        self.dynamics = Transformer(cfg.dynamics)
        self.head = nn.Sequential(nn.Linear(w, w), nn.Tanh(), nn.Linear(w, code_dim))

    def forward(self, image_t: torch.Tensor, image_h: torch.Tensor) -> torch.Tensor:
        """(N, 3, H, W) x 2 -> (N, n_codes, code_dim)."""
        n = image_t.shape[0]
        feats = self.proj(self.image(torch.cat([image_t, image_h], dim=0)))  # (2N, P, w)
        f_t, f_h = feats[:n], feats[n:]
        tokens = torch.cat([self.queries.expand(n, -1, -1), f_t, self.sep.expand(n, -1, -1), f_h], dim=1)
        out = self.dynamics(tokens + self.pos)
        return self.head(out[:, : self.n_codes])


class VisionDecoder(nn.Module):
    """(o_t, quantized codes) -> predicted o_{t+h}."""

    def __init__(self, cfg: VisionConfig, n_codes: int, code_dim: int) -> None:
        super().__init__()
        self.cfg = cfg
        w = cfg.decoder.width
        self.embed = nn.Linear(3 * cfg.patch * cfg.patch, w)
        self.pos = nn.Parameter(torch.randn(1, cfg.patches, w) * 0.02)
        self.codes = nn.Linear(n_codes * code_dim, w)
        # stands in for the patches of o_t hidden by `context_drop` (training only)
        self.hidden = nn.Parameter(torch.zeros(1, 1, w)) if cfg.context_drop > 0 else None
        self.transformer = Transformer(cfg.decoder)
        self.head = nn.Linear(w, 3 * cfg.patch * cfg.patch)

    def forward(self, image_t: torch.Tensor, codes: torch.Tensor, keep: torch.Tensor | None = None) -> torch.Tensor:
        """(N, 3, H, W), (N, n_codes, code_dim) -> (N, 3, H, W).

        ``keep`` (N, P) bool: the patches of o_t the decoder may see; the others are the learned ``hidden``
        token (a residual decoder still adds all of o_t to its output: what moves must come from the codes)."""
        x = self.embed(patchify(image_t, self.cfg.patch))
        if keep is not None and self.hidden is not None:
            x = torch.where(keep[..., None], x, self.hidden.to(x.dtype))
        x = x + self.pos
        x = x + self.codes(codes.flatten(1))[:, None]  # the same code vector added to every patch
        pred = unpatchify(self.head(self.transformer(x)), self.cfg.patch, self.cfg.image_size)
        return image_t + pred if self.cfg.residual else pred


def context_keep(n: int, patches: int, drop: float, generator: torch.Generator | None = None) -> torch.Tensor:
    """(n, patches) bool: each row keeps a uniformly random ``round((1 - drop) * patches)`` of its patches."""
    hidden = int(round(drop * patches))
    order = torch.rand(n, patches, generator=generator).argsort(dim=1)
    return order >= hidden


def motion_mask(image_t: torch.Tensor, image_h: torch.Tensor, quantile: float, blur: int) -> torch.Tensor:
    """Where the scene moves: blurred |o_{t+h} - o_t| strictly above its per-image quantile.

    Args:
        image_t, image_h: (N, 3, H, W).
    Returns:
        (N, 1, H, W) float in {0, 1}; all zero for a static pair.
    """
    diff = (image_h - image_t).abs().mean(dim=1, keepdim=True)
    if blur > 1:
        diff = F.avg_pool2d(diff, blur, stride=1, padding=blur // 2, count_include_pad=False)
    flat = diff.flatten(1)
    k = max(1, min(flat.shape[1], int(round(quantile * flat.shape[1]))))
    thresh = flat.sort(dim=1).values[:, k - 1]  # the per-image `quantile`-th value
    return (diff > thresh[:, None, None, None]).to(image_t.dtype)


def reconstruction_loss(
    pred: torch.Tensor, image_t: torch.Tensor, image_h: torch.Tensor, is_wrist: torch.Tensor, cfg: VisionConfig
) -> torch.Tensor:
    """Per-image loss (N,): external cameras 0.9 x in-mask MSE + 0.1 x global MSE; wrist cameras global MSE."""
    err = (pred - image_h).pow(2)  # (N, 3, H, W)
    global_mse = err.flatten(1).mean(1)
    mask = motion_mask(image_t, image_h, cfg.mask_quantile, cfg.mask_blur)
    masked_mse = (err * mask).flatten(1).sum(1) / (3 * mask.flatten(1).sum(1)).clamp_min(1.0)
    external = cfg.masked_weight * masked_mse + (1 - cfg.masked_weight) * global_mse
    return torch.where(is_wrist, global_mse, external)


def load_image_encoder(encoder: ImageEncoder, path: Path) -> None:
    """Load image-encoder weights from a local safetensors file (keys as in :class:`ImageEncoder`)."""
    from safetensors.torch import load_file

    if not path.is_file():
        raise CheckpointError(f"pretrained vision weights not found: {path}")
    state = load_file(str(path))
    missing, unexpected = encoder.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise CheckpointError(
            f"pretrained vision weights {path} do not fit the image encoder "
            f"(missing {len(missing)}, unexpected {len(unexpected)} keys, e.g. {(missing + unexpected)[0]})"
        )

"""The observation backbone: per-camera image tokens, language tokens, a state token and the latent tokens.

Sequence (B, N, W): ``[9 tokens x K cameras, L language tokens, 1 state token, 13 [ZMO], 13 x K [ZVIS]]``.
Observation tokens attend to each other (valid ones only); latent tokens attend to the observation tokens and to
each other but are never attended *by* them, so the observation part is the same with or without them. [ZVIS]
tokens of a missing camera are masked.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from xr1cli.models.layers import Transformer
from xr1cli.models.policy.config import PolicyConfig
from xr1cli.models.policy.language import build_language_encoder
from xr1cli.models.vision import ImageEncoder


class Resampler(nn.Module):
    """Learnable queries cross-attend to one camera's patch features: (N, P, C) -> (N, tokens, W)."""

    def __init__(self, in_dim: int, width: int, tokens: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.proj = nn.Linear(in_dim, width)
        self.queries = nn.Parameter(torch.randn(1, tokens, width) * 0.02)
        self.ln_q, self.ln_kv, self.ln_mlp = nn.LayerNorm(width), nn.LayerNorm(width), nn.LayerNorm(width)
        self.q, self.kv, self.out = nn.Linear(width, width), nn.Linear(width, 2 * width), nn.Linear(width, width)
        self.mlp = nn.Sequential(nn.Linear(width, 4 * width), nn.GELU(approximate="tanh"), nn.Linear(4 * width, width))

    def forward(self, feats: torch.Tensor) -> torch.Tensor:
        n, w = feats.shape[0], self.queries.shape[-1]
        x = self.ln_kv(self.proj(feats))
        k, v = self.kv(x).chunk(2, dim=-1)
        q = self.q(self.ln_q(self.queries)).expand(n, -1, -1)

        def split(t: torch.Tensor) -> torch.Tensor:
            return t.reshape(n, t.shape[1], self.heads, w // self.heads).transpose(1, 2)

        y = F.scaled_dot_product_attention(split(q), split(k), split(v)).transpose(1, 2).reshape(n, -1, w)
        y = self.queries + self.out(y)
        return y + self.mlp(self.ln_mlp(y))


class GridPool(nn.Module):
    """Average the patch grid over a g x g grid of regions, then project: (N, P, C) -> (N, g * g, W).

    Each token stands for one image region, so where an object is survives even before anything is learned (a
    freshly initialised :class:`Resampler` attends uniformly: a global average that washes small objects out).
    """

    def __init__(self, in_dim: int, width: int, tokens: int) -> None:
        super().__init__()
        self.side = round(tokens**0.5)
        if self.side * self.side != tokens:
            raise ValueError(f"grid pooling needs a square number of tokens, got {tokens}")
        self.proj = nn.Linear(in_dim, width)
        self.pos = nn.Parameter(torch.randn(1, tokens, width) * 0.02)
        self.ln = nn.LayerNorm(width)

    def forward(self, feats: torch.Tensor) -> torch.Tensor:
        n, p, c = feats.shape
        g = round(p**0.5)
        grid = feats.transpose(1, 2).reshape(n, c, g, g)
        pooled = F.adaptive_avg_pool2d(grid, self.side).flatten(2).transpose(1, 2)  # (N, tokens, C)
        return self.ln(self.proj(pooled)) + self.pos


@dataclass
class BackboneOutput:
    hiddens: list[torch.Tensor]  # per layer (B, N, W): block outputs
    final: torch.Tensor  # (B, N, W) after the final LayerNorm
    valid: torch.Tensor  # (B, N) bool
    motion: slice  # [ZMO] positions
    vision: slice  # [ZVIS] positions, len(slots) x n_codes
    slots: torch.Tensor  # (k,) the camera slots in the sequence: those some sample of the batch fills


class ObservationBackbone(nn.Module):
    def __init__(self, cfg: PolicyConfig, vocabulary: Sequence[str], pretrained: bool = True) -> None:
        super().__init__()
        self.cfg = cfg
        w, k = cfg.backbone.width, cfg.max_cameras
        im = cfg.image
        self.image = ImageEncoder(im.image_size, im.patch, im.encoder, im.stem)
        if im.pool == "grid":
            self.resampler: nn.Module = GridPool(im.encoder.width, w, im.tokens)
        else:
            self.resampler = Resampler(im.encoder.width, w, im.tokens, cfg.backbone.heads)
        self.camera = nn.Parameter(torch.randn(1, k, 1, w) * 0.02)  # slot embedding
        self.language = build_language_encoder(cfg.language, vocabulary, w, cfg.backbone.heads, pretrained)
        self.state_in = nn.Linear(cfg.max_dim, w)
        self.zmo = nn.Parameter(torch.randn(1, cfg.n_codes, w) * 0.02) if cfg.has_motion else None
        self.zvis = nn.Parameter(torch.randn(1, k, cfg.n_codes, w) * 0.02) if cfg.has_vision else None
        self.transformer = Transformer(cfg.backbone)

    def _image_tokens(self, flat: torch.Tensor, present: torch.Tensor, encoded: bool) -> torch.Tensor:
        """(N, 3, H, W) images, or (N, P, C) patch embeddings of the image encoder's stem where ``encoded`` ->
        (N, tokens, W); only present cameras are encoded.

        A masked slot's tokens are never attended to, so computing them was wasted work (a third of the image
        encoder for a two-camera robot in three slots); they stay zero."""

        def tokens(x: torch.Tensor) -> torch.Tensor:
            return self.resampler(self.image.from_patches(x) if encoded else self.image(x))

        if bool(present.all()):
            return tokens(flat)
        out = tokens(flat[present])
        full = out.new_zeros(flat.shape[0], *out.shape[1:])
        full[present] = out
        return full

    def forward(
        self,
        images: torch.Tensor,
        camera_mask: torch.Tensor,
        instructions: Sequence[str],
        state: torch.Tensor,
        encoded: bool = False,
    ) -> BackboneOutput:
        """Args: images (B, K, 3, H, W) in [-1, 1], K <= max_cameras slots, or with ``encoded`` (B, K, P, C) patch
        embeddings of the image encoder's stem (a frozen stem's, computed once: ``xr1cli/train/image_features.py``);
        camera_mask (B, K); state (B, D).

        Slots that no sample of the batch fills (the third slot of a two-camera robot) hold only masked tokens:
        they are left out of the sequence, which changes no valid token's output and saves their compute."""
        filled = camera_mask.any(0)
        slots = torch.arange(camera_mask.shape[1], device=camera_mask.device)
        if not bool(filled.all()):
            slots = slots[filled]
            images, camera_mask = images[:, slots], camera_mask[:, slots]
        b, k = camera_mask.shape
        dev = images.device
        img = self._image_tokens(images.flatten(0, 1), camera_mask.flatten(), encoded)  # (B k, tokens, W)
        img = img.unflatten(0, (b, k)) + self.camera[:, slots]  # (B, k, tokens, W)
        n_img = img.shape[2]
        lang, lang_mask = self.language(instructions, dev)
        parts = [img.flatten(1, 2), lang, self.state_in(state)[:, None]]
        valid = [camera_mask[:, :, None].expand(-1, -1, n_img).flatten(1), lang_mask, camera_mask.new_ones(b, 1)]
        n_obs = sum(p.shape[1] for p in parts)
        start = n_obs
        motion = vision = slice(start, start)
        if self.zmo is not None:
            parts.append(self.zmo.expand(b, -1, -1))
            valid.append(camera_mask.new_ones(b, self.cfg.n_codes))
            motion = slice(start, start + self.cfg.n_codes)
            start = motion.stop
        if self.zvis is not None:
            parts.append(self.zvis[:, slots].expand(b, -1, -1, -1).flatten(1, 2))
            valid.append(camera_mask[:, :, None].expand(-1, -1, self.cfg.n_codes).flatten(1))
            vision = slice(start, start + k * self.cfg.n_codes)
        x = torch.cat(parts, dim=1)
        ok = torch.cat(valid, dim=1)
        n = x.shape[1]
        is_latent = torch.arange(n, device=dev) >= n_obs
        # row i sees column j: j valid, and j is an observation token unless i is a latent token
        mask = ok[:, None, :] & (is_latent[None, :, None] | ~is_latent[None, None, :])
        hiddens = []
        for blk in self.transformer.blocks:
            x = blk(x, mask)
            hiddens.append(x)
        return BackboneOutput(hiddens, self.transformer.ln(x), ok, motion, vision, slots)

"""Nearest-neighbour vector quantization with a straight-through gradient (van den Oord et al., 2017).

Plain VQ as in the reference implementation: no EMA. Optionally (``normalize``, the small presets) inputs and
entries are l2-normalized and scaled to radius sqrt(C) before the lookup (cosine-similarity VQ, as in
ViT-VQGAN), which keeps small, short runs from collapsing onto a few entries. Dead-code re-seeding is optional (off by default): entries
no valid input picked during the last ``reseed_every`` steps are replaced by random current encoder outputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.distributed as dist
import torch.nn.functional as F
from torch import nn

USAGE_TEMPERATURE = 0.1  # of the usage term's soft assignment, per channel of squared distance (as align's)


@dataclass
class Quantized:
    """Output of :class:`VectorQuantizer` for inputs of shape (..., C)."""

    z_q: torch.Tensor  # (..., C) quantized, straight-through: forward = codebook entry, backward = identity
    indices: torch.Tensor  # (...,) int64 entry index
    codebook_loss: torch.Tensor  # (...,) ||sg(z) - e||^2 / C: moves entries towards encoder outputs
    commit_loss: torch.Tensor  # (...,) ||z - sg(e)||^2 / C: keeps encoder outputs near their entries (x beta later)
    z_e: torch.Tensor  # (..., C) the entries themselves (no straight-through), for posteriors


class VectorQuantizer(nn.Module):
    def __init__(self, entries: int, dim: int, normalize: bool = False) -> None:
        super().__init__()
        self.entries, self.dim, self.normalize = entries, dim, normalize
        self.codebook = nn.Embedding(entries, dim)
        nn.init.uniform_(self.codebook.weight, -1.0 / entries, 1.0 / entries)
        # Hits per entry since the last re-seed; a buffer so that --resume restores it.
        self.register_buffer("hits", torch.zeros(entries))
        self.register_buffer("initialized", torch.tensor(False))

    @torch.no_grad()
    def init_from_data(self, z: torch.Tensor) -> None:
        """Set every entry to a random row of ``z`` (N, C) (rows reused if N < entries); once per training run.

        Data-dependent initialisation avoids the early collapse onto a few entries that a uniform init shows on
        short runs. Deterministic (fixed generator) and, under DDP, rank 0's choice is broadcast.
        """
        if len(z) == 0:
            return
        g = torch.Generator().manual_seed(len(z))
        pick = torch.randperm(len(z), generator=g)[: self.entries] if len(z) >= self.entries else None
        if pick is None:
            pick = torch.randint(len(z), (self.entries,), generator=g)
        rows = z.detach().float()[pick.to(z.device)]
        noise = torch.randn(rows.shape, generator=g).to(rows.device) * 1e-3 * rows.std().clamp_min(1e-6)
        self.codebook.weight.copy_((rows + noise).to(self.codebook.weight.dtype))
        if dist.is_available() and dist.is_initialized():
            dist.broadcast(self.codebook.weight.data, 0)
        self.initialized.fill_(True)

    def _norm(self, x: torch.Tensor) -> torch.Tensor:
        """With ``normalize``: project onto the sphere of radius sqrt(C), so channels are O(1)."""
        return F.normalize(x, dim=-1) * self.dim**0.5 if self.normalize else x

    def lookup_space(self, z: torch.Tensor) -> torch.Tensor:
        """Encoder outputs (..., C) as the lookup compares them with the entries (normalized with ``normalize``)."""
        return self._norm(z)

    @property
    def entries_vectors(self) -> torch.Tensor:
        """(entries, C) the codebook as the quantizer uses it."""
        return self._norm(self.codebook.weight)

    def distances(self, z: torch.Tensor) -> torch.Tensor:
        """Squared distances (..., entries) between each input vector and every entry."""
        e = self.entries_vectors
        z = self.lookup_space(z)
        return z.pow(2).sum(-1, keepdim=True) - 2 * z @ e.t() + e.pow(2).sum(-1)

    def forward(self, z: torch.Tensor, valid: torch.Tensor | None = None, passthrough: bool = False) -> Quantized:
        """Quantize (..., C); ``valid`` (...,) bool marks inputs that count for usage statistics.

        ``passthrough`` (quantizer warm-up): the output is the (normalized) input itself and both losses are
        zero; indices are still reported.
        """
        idx = self.distances(z.detach()).argmin(-1)
        e = self.entries_vectors[idx]
        z = self._norm(z)
        if passthrough:
            zero = z.new_zeros(z.shape[:-1])
            return Quantized(z_q=z, indices=idx, codebook_loss=zero, commit_loss=zero, z_e=e)
        if self.training:
            w = torch.ones_like(idx, dtype=self.hits.dtype) if valid is None else valid.to(self.hits.dtype)
            self.hits.index_add_(0, idx.flatten(), w.flatten())
        return Quantized(
            z_q=z + (e - z).detach(),
            indices=idx,
            codebook_loss=(e - z.detach()).pow(2).mean(-1),
            commit_loss=(z - e.detach()).pow(2).mean(-1),
            z_e=e,
        )

    def usage_deficit(
        self, z: torch.Tensor, valid: torch.Tensor, temperature: float = USAGE_TEMPERATURE
    ) -> torch.Tensor:
        """How little each code position says about its input over a batch: (N,) in [0, 1].

        ``z`` (R, N, C) encoder outputs of R rows at N code positions, ``valid`` (R,) the rows that count. With
        p_i = softmax(-||z_i - e_j||^2 / (C tau)) the soft assignment of row i, the deficit is
        1 - (H(mean_i p_i) - mean_i H(p_i)) / log(entries): one minus the mutual information between the row and
        its entry, normalised. It is 1 when every row sits on one entry and also when every row hovers between
        many (the batch entropy alone, wav2vec 2.0's diversity term, is satisfied by the latter); it falls only
        when different rows pick different entries decisively. It moves the encoder, never the codebook."""
        e = self.entries_vectors.detach()
        x = self.lookup_space(z[valid])  # (R', N, C)
        if len(x) == 0:
            return z.new_zeros(z.shape[1])
        d = x.pow(2).sum(-1, keepdim=True) - 2 * x @ e.t() + e.pow(2).sum(-1)
        log_p = F.log_softmax(-d / (self.dim * temperature), dim=-1)  # (R', N, entries)
        p = log_p.exp()
        mean = p.mean(0)  # (N, entries)
        batch_entropy = -(mean * mean.clamp_min(1e-12).log()).sum(-1)
        row_entropy = -(p * log_p).sum(-1).mean(0)
        return 1 - (batch_entropy - row_entropy) / math.log(self.entries)

    @torch.no_grad()
    def reseed_dead(self, z: torch.Tensor, valid: torch.Tensor, generator: torch.Generator) -> int:
        """Replace entries with no hits since the last call by random valid rows of ``z`` (N, C); reset hits.

        Under DDP, hits are summed over ranks and rank 0's choice is broadcast, so codebooks stay identical.
        Returns the number of re-seeded entries.
        """
        hits = self.hits.clone()
        if dist.is_available() and dist.is_initialized():
            dist.all_reduce(hits)
        dead = (hits == 0).nonzero().flatten()
        pool = z.detach().reshape(-1, self.dim)[valid.reshape(-1)]
        n = 0
        if len(dead) and len(pool):
            pick = torch.randint(len(pool), (len(dead),), generator=generator)
            self.codebook.weight[dead] = pool[pick].to(self.codebook.weight.dtype)
            n = len(dead)
        if dist.is_available() and dist.is_initialized():
            dist.broadcast(self.codebook.weight.data, 0)
        self.hits.zero_()
        return n


@dataclass(frozen=True)
class CodebookStatus:
    """Whether a run's quantizer ever quantized: during its warm-up it passes its input through."""

    active_from: int  # first training step with quantized codes
    steps: int  # training steps the weights have seen

    @property
    def active(self) -> bool:
        return self.steps > self.active_from

    @property
    def active_fraction(self) -> float:
        return max(0, self.steps - self.active_from) / max(1, self.steps)

    def describe(self) -> str:
        if not self.active:
            return f"never active: quantizes from step {self.active_from}, trained {self.steps} steps"
        return f"active from step {self.active_from} of {self.steps} ({100 * self.active_fraction:.0f} % of the run)"


def collapse_note(usage: float, entries: int, n_codes: int) -> str:
    """A warning when a batch used no more codebook entries than one sample has code positions: then the codes
    hardly depend on the input (each position keeps to its own entry), however active the codebook is."""
    if 0 < round(usage * entries) <= n_codes:
        return f"COLLAPSED ({round(usage * entries)} entries for {n_codes} code positions: the codes hardly depend on the input)"
    return ""


def code_statistics(indices: torch.Tensor, valid: torch.Tensor, entries: int) -> tuple[float, float]:
    """(usage, perplexity) of the valid indices: fraction of entries used, exp(entropy of their histogram)."""
    idx = indices[valid]
    if idx.numel() == 0:
        return 0.0, 0.0
    counts = torch.bincount(idx.flatten(), minlength=entries).float()
    p = counts / counts.sum()
    entropy = -(p[p > 0] * p[p > 0].log()).sum()
    return float((counts > 0).float().mean()), float(entropy.exp())

"""Cross-modality alignment: KL(q(z_mo) || q(z_vis)) between the codes of the two branches.

The paper's text calls q "the posterior in codebook space"; two readings are offered:

- ``channel`` (the reference implementation): q(z) = softmax over the C channels of each *quantized* code.
- ``distance``: q(z_vis) = softmax(-||z - e_j||^2 / (C tau)) over the codebook entries e_j (the motion codebook
  when the branches have separate codebooks), evaluated on the vision branch's *continuous* encoder output (as the
  quantizer looks it up); the target is the motion branch's assignment, the entry its code was quantized to
  (a one-hot q(z_mo)), so the KL is the cross-entropy -log q(z_vis)[motion entry]. On the quantized vector the
  soft assignment would sit at the chosen entry and change only when an index flips; on the continuous output it
  says how close the code is to every entry, so its gradient pulls the vision code towards the entry the motion
  branch chose *for this sample*. A soft motion target would instead reward matching the shape of a posterior
  that is much the same for every sample (a prior), which a constant vision code does well. Distances are per
  channel (divided by C), so ``tau`` does not depend on the code size. No gradient reaches the motion branch.

A third option is not in the paper: ``contrastive`` scores each robot sample's motion code (its quantized entries,
the retrieval's query) against the vision codes (continuous, in lookup space) of every sample of the batch that
has the same camera slot valid, with cosine similarity over the whole code sequence over ``tau``; the loss is the
cross-entropy of the sample's own vision code (InfoNCE). The KL readings ask the vision code of a window to look
like its motion code *position by position*; a per-position prior satisfies that for every window alike, and
motion -> vision retrieval stays at chance. The contrastive term is low only when a window's vision code is nearer
to its own motion code than the other windows' are, which is what the retrieval measures.

Per (sample, camera) the KL over the N code positions is summed (``reduce = "sum"``, the reference) or averaged
(``"mean"``: the term is O(1) whatever N and C, as the paper's unit-weight total L_vis + L_mo + L_align needs).
Only robot samples (with actions) and valid cameras contribute.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

REDUCTIONS = ("sum", "mean")


def log_posterior(
    z: torch.Tensor, kind: str, codebook: torch.Tensor | None = None, temperature: float = 1.0
) -> torch.Tensor:
    """log q(z) for codes (..., C): over channels (..., C) or over codebook entries (..., entries).

    ``channel`` expects quantized codes, ``distance`` continuous encoder outputs (see the module docstring)."""
    if kind == "channel":
        return F.log_softmax(z, dim=-1)
    if kind == "distance":
        assert codebook is not None
        d = z.pow(2).sum(-1, keepdim=True) - 2 * z @ codebook.t() + codebook.pow(2).sum(-1)
        return F.log_softmax(-d / (z.shape[-1] * temperature), dim=-1)
    raise ValueError(f"unknown posterior {kind!r}")


def contrastive_alignment(
    motion: torch.Tensor, vision: torch.Tensor, valid: torch.Tensor, temperature: float = 0.1
) -> torch.Tensor:
    """InfoNCE per (sample, camera), motion -> vision over the batch.

    Args:
        motion: (B, N, C) motion codes (the query); vision: (B, K, N, C) vision codes per camera (the keys).
        valid: (B, K) bool, the pairs that count; a camera slot's keys are its valid samples.
        temperature: of the softmax over cosine similarities in [-1, 1].
    Returns:
        (B, K) -log softmax_b'(cos(m_b, v_b'k) / tau)[b] (zero where not valid).
    """
    m = F.normalize(motion.flatten(1), dim=-1)  # (B, N C)
    v = F.normalize(vision.flatten(2), dim=-1)  # (B, K, N C)
    logits = torch.einsum("bd,ckd->kbc", m, v) / temperature  # (K, B query, B key)
    keys = valid.t()[:, None, :]  # (K, 1, B)
    logits = logits.masked_fill(~keys, float("-inf"))
    own = torch.arange(len(m), device=m.device)
    loss = -logits.log_softmax(-1)[:, own, own].t()  # (B, K)
    return torch.where(valid, loss, torch.zeros_like(loss))


def alignment_kl(
    motion: torch.Tensor,
    vision: torch.Tensor,
    valid: torch.Tensor,
    kind: str = "channel",
    codebook: torch.Tensor | None = None,
    temperature: float = 1.0,
    reduce: str = "sum",
) -> torch.Tensor:
    """KL per (sample, camera).

    Args:
        motion: (B, N, C) motion codes (quantized for ``channel``, continuous for ``distance``).
        vision: (B, K, N, C) vision codes per camera, in the same form.
        valid: (B, K) bool, the pairs that count (robot sample and valid camera).
        reduce: ``sum`` or ``mean`` over the N code positions.
    Returns:
        (B, K) KL(q(z_mo) || q(z_vis)) over the N codes (zero where not valid).
    """
    log_q = log_posterior(vision, kind, codebook, temperature)  # (B, K, N, E)
    if kind == "distance":  # one-hot target: the motion entry; KL = cross-entropy
        assert codebook is not None
        d = motion.pow(2).sum(-1, keepdim=True) - 2 * motion @ codebook.t() + codebook.pow(2).sum(-1)
        entry = d.argmin(-1)[:, None].expand(log_q.shape[:-1])  # (B, K, N)
        kl = -log_q.gather(-1, entry[..., None])[..., 0]
    else:
        log_p = log_posterior(motion, kind, codebook, temperature)[:, None]  # (B, 1, N, E)
        kl = (log_p.exp() * (log_p - log_q)).sum(-1)  # (B, K, N)
    if reduce not in REDUCTIONS:
        raise ValueError(f"unknown reduction {reduce!r}")
    kl = kl.sum(-1) if reduce == "sum" else kl.mean(-1)
    return kl * valid.to(kl.dtype)

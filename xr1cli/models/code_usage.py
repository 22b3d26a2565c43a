"""Do the codes depend on the input? Per-position usage of each branch and motion -> vision retrieval.

A per-batch count of distinct entries cannot tell a learned codebook from a collapsed one: 13 code positions that
each keep to one or two entries whatever the input use 13-26 entries per batch. The check here looks at each code
position on its own over many windows:

- distinct entries and entropy [nats] per position, and the number of *constant* positions (one entry for every
  window);
- distinct whole code sequences;
- motion -> vision top-1 retrieval per window: is the vision code nearest (cosine) to window i's motion code
  window i's own? Over at most 512 evenly spaced windows (neighbouring windows of an episode are near-identical);
  chance is 1/N. It does not saturate as the max over ~150 frames of Table 12 does. `xr1 codes analyse` also
  reports the label-based retrieval (the nearest vision code in another episode has the same task and phase).

A branch is ``COLLAPSED`` when at least half of its positions are constant or its mean per-position perplexity
(exp of the entropy) is below 2: its codes carry (almost) nothing about the input.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch

from xr1cli.models.analysis import nearest_neighbours

COLLAPSE_PERPLEXITY = 2.0  # mean per-position exp(entropy) below this: one entry per position, give or take
RETRIEVAL_WINDOWS = 512  # the retrieval's windows, evenly spaced over the ones given


@dataclass(frozen=True)
class BranchUsage:
    """Per-position statistics of one branch's code indices over ``n`` rows."""

    branch: str  # "motion", or "vision[SLOT]"
    n: int
    distinct: tuple[int, ...]  # entries used, per position
    entropy: tuple[float, ...]  # [nats], per position
    sequences: int  # distinct whole code sequences

    @property
    def constant(self) -> int:
        return sum(d <= 1 for d in self.distinct)

    @property
    def perplexity(self) -> float:
        """Mean over positions of exp(entropy)."""
        return sum(torch.tensor(self.entropy).exp().tolist()) / max(1, len(self.entropy))

    @property
    def collapsed(self) -> bool:
        return 2 * self.constant >= len(self.distinct) or self.perplexity < COLLAPSE_PERPLEXITY

    def line(self) -> str:
        d = self.distinct
        flag = " COLLAPSED (its codes hardly depend on the input)" if self.collapsed else ""
        return (
            f"{self.branch}: {self.constant} of {len(d)} positions constant; entries per position "
            f"{min(d)}-{max(d)} (median {sorted(d)[len(d) // 2]}), perplexity per position {self.perplexity:.1f}; "
            f"{self.sequences} distinct sequences over {self.n} windows{flag}"
        )

    def to_dict(self) -> dict[str, object]:
        return {**asdict(self), "constant": self.constant, "perplexity": self.perplexity, "collapsed": self.collapsed}


def branch_usage(indices: torch.Tensor, branch: str) -> BranchUsage:
    """Statistics of (N, P) code indices (N rows, P positions)."""
    distinct, entropy = [], []
    for col in indices.t():
        counts = torch.unique(col, return_counts=True)[1].double()
        p = counts / counts.sum()
        distinct.append(len(counts))
        entropy.append(float(-(p * p.log()).sum()))
    return BranchUsage(branch, len(indices), tuple(distinct), tuple(entropy), len(torch.unique(indices, dim=0)))


@dataclass(frozen=True)
class CodeCheck:
    """Per-position usage of each branch (vision per camera slot) and motion -> vision retrieval."""

    branches: tuple[BranchUsage, ...]
    retrieval: float | None  # MC -> VC top-1 (window's own vision code), first camera slot; None without both
    chance: float | None  # 1 / windows
    windows: int

    @property
    def collapsed(self) -> list[str]:
        return [b.branch for b in self.branches if b.collapsed]

    def lines(self) -> list[str]:
        out = [b.line() for b in self.branches]
        if self.retrieval is not None and self.chance is not None:
            out.append(
                f"motion -> vision top-1 retrieval (the window's own vision code): {self.retrieval:.3f} "
                f"(chance {self.chance:.4f}, {self.retrieval / self.chance:.1f}x)"
            )
        return out

    @staticmethod
    def from_dict(d: dict) -> CodeCheck:
        fields = ("branch", "n", "distinct", "entropy", "sequences")
        branches = tuple(
            BranchUsage(**{k: tuple(b[k]) if isinstance(b[k], list) else b[k] for k in fields}) for b in d["branches"]
        )
        return CodeCheck(branches, d["retrieval"], d["chance"], d["windows"])

    def to_dict(self) -> dict[str, object]:
        return {
            "windows": self.windows,
            "branches": [b.to_dict() for b in self.branches],
            "retrieval": self.retrieval,
            "chance": self.chance,
            "collapsed": self.collapsed,
        }


def code_check(
    motion_index: torch.Tensor | None,
    vision_index: torch.Tensor | None,
    motion: torch.Tensor | None = None,
    vision: torch.Tensor | None = None,
    camera_mask: torch.Tensor | None = None,
    seed: int = 0,
) -> CodeCheck:
    """The check over N windows of robot data.

    Args:
        motion_index: (N, P) motion code indices; vision_index: (N, K, P) per camera slot.
        motion: (N, P, C) quantized motion codes; vision: (N, K, P, C); for the retrieval (optional).
        camera_mask: (N, K) bool, the valid camera slots (default all).
    """
    branches = [branch_usage(motion_index, "motion")] if motion_index is not None else []
    n = len(motion_index) if motion_index is not None else len(vision_index) if vision_index is not None else 0
    retrieval = chance = None
    if vision_index is not None:
        mask = camera_mask if camera_mask is not None else torch.ones(vision_index.shape[:2], dtype=torch.bool)
        slots = [k for k in range(vision_index.shape[1]) if int(mask[:, k].sum()) >= 2]
        branches += [branch_usage(vision_index[mask[:, k], k], f"vision[{k}]") for k in slots]
        if motion is not None and vision is not None and slots:
            rows = torch.nonzero(mask[:, slots[0]])[:, 0]
            # evenly spaced windows: neighbouring windows of one episode are near-identical, and among them the
            # window's own code is found only by luck
            rows = rows[torch.linspace(0, len(rows) - 1, min(len(rows), RETRIEVAL_WINDOWS)).long().unique()]
            m, v = motion[rows], vision[rows, slots[0]]
            hit = nearest_neighbours(m, v, seed=seed) == torch.arange(len(m))
            retrieval, chance = float(hit.float().mean()), 1.0 / len(m)
    return CodeCheck(tuple(branches), retrieval, chance, n)

"""Mixing several window datasets with weights (paper Table 4): dataset i is drawn with probability w_i.

This module knows datasets only as torch ``Dataset``s with a ``dataset_id``; building the window datasets of several
folders is :func:`xr1cli.data.windows.mix_datasets` (windows imports mixing, never the other way round).
"""

from __future__ import annotations

import bisect
from typing import Any

import numpy as np
from torch.utils.data import Dataset, Sampler

from xr1cli.errors import UsageError


class MixedWindows(Dataset):
    """Several window datasets, drawn with probabilities ``weights`` through :meth:`sampler` (paper Table 4)."""

    def __init__(self, datasets: list[Dataset], weights: list[float]) -> None:
        if len(datasets) != len(weights) or not datasets:
            raise UsageError(f"need one weight per dataset: {len(datasets)} datasets, {len(weights)} weights")
        w = np.asarray(weights, dtype=np.float64)
        if np.any(w < 0) or not np.isfinite(w).all() or w.sum() <= 0:
            raise UsageError(f"dataset weights must be non-negative with a positive sum, got {list(weights)}")
        self.datasets, self.weights = datasets, w / w.sum()
        for i, d in enumerate(datasets):
            d.dataset_id = i
        self.offsets = np.cumsum([0] + [len(d) for d in datasets])

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def __getitem__(self, i: int) -> dict[str, Any]:
        d = bisect.bisect_right(self.offsets, i) - 1
        return self.datasets[d][i - int(self.offsets[d])]

    def sampler(self, num_samples: int, seed: int = 0) -> MixtureSampler:
        return MixtureSampler(self, num_samples, seed)


class MixtureSampler(Sampler[int]):
    """Draws dataset i with probability w_i, then a window of it uniformly; reproducible per (seed, epoch)."""

    def __init__(self, mixed: MixedWindows, num_samples: int, seed: int = 0) -> None:
        self.mixed, self.num_samples, self.seed, self.epoch = mixed, num_samples, seed, 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return self.num_samples

    def __iter__(self):  # noqa: ANN204
        rng = np.random.default_rng([self.seed, self.epoch])
        which = rng.choice(len(self.mixed.datasets), size=self.num_samples, p=self.mixed.weights)
        sizes = np.diff(self.mixed.offsets)
        local = (rng.random(self.num_samples) * sizes[which]).astype(np.int64)
        return iter((self.mixed.offsets[which] + local).tolist())

"""UVMC regression targets for stage 2: the frozen stage-1 model's quantized codes of each training window.

Targets are read from ``xr1 codes encode`` caches where one matches a data folder (default location
``STAGE1/codes/<folder>-<hash>.safetensors``, same episode files and window gaps), and otherwise computed per batch
with the frozen model from (image_t, image_h, actions). Stage-1 codes were learned on actions normalized with
the *stage-1* statistics, so actions are re-normalized to them for every embodiment stage 1 knows.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

log = logging.getLogger(__name__)
Batch = dict[str, Any]


class IndexedWindows(torch.utils.data.Dataset):
    """A window dataset whose samples also carry their index (``window``), to look cached targets up."""

    def __init__(self, dataset: Any) -> None:
        self.dataset = dataset

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, i: int) -> dict[str, Any]:
        return {**self.dataset[i], "window": i}


def collate_indexed(samples: list[dict[str, Any]]) -> Batch:
    from xr1cli.data.windows import collate_windows

    out = collate_windows(samples)
    out["window"] = torch.tensor([s["window"] for s in samples], dtype=torch.int64)
    return out


class Stage1Targets:
    """The frozen stage-1 model, the statistics bridge and the code caches."""

    def __init__(self, checkpoint: str | Path, stats: dict[str, Any], mixed: Any = None) -> None:
        from xr1cli.data.run_window import read_window
        from xr1cli.data.stats import DatasetStats
        from xr1cli.models.stage1_io import load_stage1_model

        self.model, ck = load_stage1_model(checkpoint)
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.path = Path(checkpoint)
        self.size = self.model.cfg.vision.image_size
        self.window = read_window(ck.config)
        s1 = DatasetStats.from_json(ck.stats) if ck.stats else None
        s2 = DatasetStats.from_json(stats) if stats else None
        self.bridge: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # embodiment -> (scale, shift) on actions
        if s1 is not None and s2 is not None:
            for emb in s2.per_embodiment:
                if emb in s1.per_embodiment:
                    m1, m2 = s1.per_embodiment[emb]["action"], s2.per_embodiment[emb]["action"]
                    sd1, sd2 = m1.std(s1.std_floor), m2.std(s2.std_floor)
                    self.bridge[emb] = (sd2 / sd1, (m2.mean - m1.mean) / sd1)
        self.cache: dict[str, torch.Tensor] = {}
        self.rows: torch.Tensor | None = None  # (N windows,) row of the cache, -1 where none
        if mixed is not None:
            self._load_caches(mixed)

    def _load_caches(self, mixed: Any) -> None:
        from xr1cli.models.stage1_io import default_codes_path, load_codes

        rows = torch.full((len(mixed),), -1, dtype=torch.int64)
        parts: dict[str, list[torch.Tensor]] = {}
        base = 0
        for d, offset in zip(mixed.datasets, mixed.offsets, strict=False):
            path = default_codes_path(self.path, d.index.root)
            if not path.is_file():
                continue
            tensors, meta = load_codes(path)
            episodes = [str(e.info.path) for e in d.episodes]
            w = meta.get("window", {})
            # a cache of another window (or of one with the gaps in frames, before they were seconds) is stale
            same = all(
                w.get(k) == getattr(self.window, k) for k in ("chunk", "frame_gap_s", "human_frame_gap_s", "max_dim")
            )
            if meta.get("episodes") != episodes or not same or w.get("max_cameras") != d.config.max_cameras:
                log.warning("ignoring stale codes cache %s (episodes or window differ); computing targets", path)
                continue
            key = {(int(e), int(t)): r for r, (e, t) in enumerate(zip(tensors["episode"], tensors["t"], strict=True))}
            local = [key.get((int(e), int(t)), -1) for e, t in d.samples]
            idx = torch.tensor(local, dtype=torch.int64)
            rows[int(offset) : int(offset) + len(d)] = torch.where(idx >= 0, idx + base, idx)
            for k in ("motion", "vision"):
                if k in tensors:
                    parts.setdefault(k, []).append(tensors[k])
            base += len(tensors["episode"])
        if parts and all(len(v) == len(parts["motion" if "motion" in parts else "vision"]) for v in parts.values()):
            self.cache = {k: torch.cat(v) for k, v in parts.items()}
            self.rows = rows

    @property
    def cached(self) -> bool:
        """Every window's targets come from a cache (no batch needs its images for them)."""
        return self.rows is not None and bool((self.rows >= 0).all())

    @torch.no_grad()
    def __call__(self, batch: Batch, device: torch.device) -> dict[str, torch.Tensor]:
        if self.rows is not None and "window" in batch:
            r = self.rows[batch["window"].cpu()]
            if bool((r >= 0).all()):
                return {k: v[r].to(device) for k, v in self.cache.items()}
        return self.compute(batch, device)

    @torch.no_grad()
    def compute(self, batch: Batch, device: torch.device) -> dict[str, torch.Tensor]:
        """The targets of a batch from the frozen model."""
        self.model.to(device)
        acts = batch["actions"]
        b, _, d = acts.shape
        scale, shift = torch.ones(b, d), torch.zeros(b, d)
        for i, emb in enumerate(batch["embodiment"]):
            if emb in self.bridge:
                sc, sh = self.bridge[emb]
                scale[i, : len(sc)], shift[i, : len(sh)] = torch.from_numpy(sc), torch.from_numpy(sh)
        valid = batch["action_time_mask"][:, :, None] & batch["dim_mask"][:, None, :]
        acts = torch.where(valid, acts * scale[:, None].to(device) + shift[:, None].to(device), 0.0)
        img_t, img_h = batch["image_t"], batch["image_h"]
        if img_t.shape[-1] != self.size:
            k = img_t.shape[1]
            img_t, img_h = (
                F.interpolate(x.flatten(0, 1), size=(self.size, self.size), mode="area").unflatten(0, (b, k))
                for x in (img_t, img_h)
            )
        codes = self.model.encode({**batch, "actions": acts, "image_t": img_t, "image_h": img_h})
        return {k: codes[k] for k in ("motion", "vision") if k in codes}

"""A frozen image stem's output for every training frame, computed once (``finetune --freeze-stem``).

With the image encoder's patch stem (the ResNet convolutions) frozen, its output for a frame never changes
between steps, so each frame is decoded and run through the stem once, before the first step, instead of in
every step that draws it: the JPEG decoding and the stem were about half of a stage-3 step on a CPU (docs/policy.md,
"Training speed"). The image encoder's transformer and everything after it still train, on these patch
embeddings (the batch's ``image_features``); at inference the same frozen stem runs live on the camera images.
"""

from __future__ import annotations

from typing import Any

import torch

from xr1cli.data.preprocess import image_tensor
from xr1cli.models.vision import ImageEncoder

ENCODE_BATCH = 64  # images per encoder call while the features are built


class ImageFeatures:
    """``features(window_indices)`` -> (B, K, P, C): ``encoder.patches`` of frame t of each window's K slots
    (zeros where a slot has no camera). Built by :meth:`build`, or on the first call (a resumed run: with its
    loaded weights)."""

    def __init__(self, encoder: ImageEncoder, mixed: Any) -> None:
        self.encoder, self.mixed = encoder, mixed
        self.table: torch.Tensor | None = None  # (frames, K, P, C)
        self.rows: torch.Tensor | None = None  # (windows,) row of each window's frame t

    @torch.no_grad()
    def build(self) -> None:
        parts, rows, base = [], [], 0
        shape = self.encoder.pos.shape[1:]  # (P, C) per image
        dev = self.encoder.pos.device  # CPU, or a resumed run's GPU
        for d in self.mixed.datasets:
            starts = []
            for e, ep in enumerate(d.episodes):
                frames = d.frames(e)  # (T, P, H, W, 3): the present cameras, in slot order
                t, p = frames.shape[:2]
                images = image_tensor(frames, torch.ones(t, p, dtype=torch.bool)).flatten(0, 1)
                full = torch.zeros(t, len(ep.present), *shape)
                if p:
                    feats = torch.cat([self.encoder.patches(x.to(dev)).cpu() for x in images.split(ENCODE_BATCH)])
                    full[:, torch.from_numpy(ep.present)] = feats.unflatten(0, (t, p))
                parts.append(full)
                starts.append(base)
                base += t
            start = torch.tensor(starts, dtype=torch.int64)
            samples = torch.from_numpy(d.samples).to(torch.int64)
            rows.append(start[samples[:, 0]] + samples[:, 1])
        self.table, self.rows = torch.cat(parts), torch.cat(rows)

    def __call__(self, windows: torch.Tensor) -> torch.Tensor:
        if self.table is None:
            self.build()
        assert self.table is not None and self.rows is not None
        return self.table[self.rows[windows.cpu()]]

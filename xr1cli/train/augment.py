"""Training-time image augmentation: random shifts (``--image-shift PX``).

Each camera image of a training batch moves by a whole number of pixels, up to ``pad`` in x and in y, drawn
independently per sample and camera: the image is padded by repeating its border and cropped back to its size,
as DrQ and Diffusion Policy train their image encoders, so that a grasp is learned from where the cube lies
relative to the gripper rather than from a fixed pixel (on pick_place it made no measurable difference:
docs/policy.md). Only training batches move;
inference sees the camera images as they are (one preprocessing, xr1cli/data/preprocess.py).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def shift_offsets(n: int, pad: int, generator: torch.Generator) -> torch.Tensor:
    """(n, 2) integer crop offsets in 0..2 pad (pad: the image stays in place), x then y."""
    return torch.randint(0, 2 * pad + 1, (n, 2), generator=generator)


def random_shift(images: torch.Tensor, pad: int, offsets: torch.Tensor) -> torch.Tensor:
    """``images`` (N, C, H, W) shifted by ``pad - offsets`` pixels each (border pixels repeated)."""
    if pad <= 0:
        return images
    n, _, h, w = images.shape
    padded = F.pad(images, (pad, pad, pad, pad), mode="replicate")
    rows = torch.arange(h, device=images.device)[None, :] + offsets[:, 1:2].to(images.device)  # (N, H)
    cols = torch.arange(w, device=images.device)[None, :] + offsets[:, 0:1].to(images.device)  # (N, W)
    idx = torch.arange(n, device=images.device)[:, None, None]
    return padded.permute(0, 2, 3, 1)[idx, rows[:, :, None], cols[:, None, :]].permute(0, 3, 1, 2)

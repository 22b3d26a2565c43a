"""Spatial-softmax keypoints: image coordinates of what a small conv net responds to, as one token per camera.

A patch token says *which* 12-px cell holds an object; where in the image it is must then be learned through
attention and position embeddings, which a small policy does slowly (docs/demo.md). A spatial softmax (Levine et
al. 2016, "End-to-End Training of Deep Visuomotor Policies") turns each of K feature maps into the expected (x, y)
of its activation, a sub-pixel coordinate that is linear in the object's position as soon as one channel responds
to the object (for a coloured button, after a few hundred steps).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class KeypointToken(nn.Module):
    """(N, 3, H, W) images in [-1, 1] -> (N, 1, width): an MLP over K expected (x, y) in [-1, 1] and their
    sharpness (log peak probability over log cells: 0 uniform .. 1 one cell), so an absent object reads
    differently from a centred one."""

    def __init__(self, keypoints: int, width: int, channels: int = 32) -> None:
        super().__init__()
        self.trunk = nn.Sequential(  # stride 4: a 96-px image gives a 24 x 24 map
            nn.Conv2d(3, channels, 5, stride=2, padding=2),
            nn.GELU(approximate="tanh"),
            nn.Conv2d(channels, channels, 3, stride=1, padding=1),
            nn.GELU(approximate="tanh"),
            nn.Conv2d(channels, channels, 3, stride=2, padding=1),
            nn.GELU(approximate="tanh"),
            nn.Conv2d(channels, keypoints, 1),
        )
        # fresh logits are small (std ~0.05): a temperature of 0.05 lets the maps start away from uniform
        self.log_temperature = nn.Parameter(torch.tensor(-3.0))
        self.mlp = nn.Sequential(nn.Linear(3 * keypoints, width), nn.GELU(approximate="tanh"), nn.Linear(width, width))
        self.ln = nn.LayerNorm(width)

    def coordinates(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """((N, K, 2) expected (x, y) in [-1, 1], (N, K) sharpness in [0, 1]) of each keypoint map."""
        logits = self.trunk(images)  # (N, K, h, w)
        n, k, h, w = logits.shape
        prob = F.softmax(logits.flatten(2) / self.log_temperature.exp(), dim=-1)  # (N, K, h w)
        ys = torch.linspace(-1.0, 1.0, h, device=images.device, dtype=prob.dtype)
        xs = torch.linspace(-1.0, 1.0, w, device=images.device, dtype=prob.dtype)
        grid_y, grid_x = torch.meshgrid(ys, xs, indexing="ij")
        xy = torch.stack([prob @ grid_x.flatten(), prob @ grid_y.flatten()], dim=-1)
        cells = h * w
        return xy, torch.log(prob.amax(-1) * cells) / torch.log(torch.tensor(float(cells)))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        xy, sharpness = self.coordinates(images)
        feats = torch.cat([xy.flatten(1), sharpness], dim=-1)
        return self.ln(self.mlp(feats))[:, None]

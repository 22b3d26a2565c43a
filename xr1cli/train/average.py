"""An exponential moving average of a model's weights: what a run publishes when ``TrainConfig.ema_decay > 0``.

Why: a policy's closed-loop success swings between neighbouring checkpoints of one run (LeRobot's ACT on the
demo's data: 29/50 at step 600, 23/50 at 620, 46/50 at 640), because the last optimizer steps move the weights
along the noise of the last few batches. The average over the last ~1 / (1 - decay) steps is a smoother point of
the same run (Diffusion Policy, pi0 and LeRobot's diffusion policy publish such an average).

The decay ramps up as ``min(decay, (1 + n) / (10 + n))`` after n updates, so the first steps' random weights do not
linger in a short run. Integer buffers (counters, codebook usage) are copied, not averaged.
"""

from __future__ import annotations

import torch
from torch import nn


class WeightAverage:
    """The running average of ``model.state_dict()``; ``update`` after every optimizer step."""

    def __init__(self, model: nn.Module, decay: float) -> None:
        if not 0.0 < decay < 1.0:
            raise ValueError(f"EMA decay must be in (0, 1), got {decay}")
        self.decay = decay
        self.updates = 0
        self.shadow = {k: v.detach().clone() for k, v in model.state_dict().items()}

    def rate(self) -> float:
        """The decay the next update uses."""
        n = self.updates
        return min(self.decay, (1 + n) / (10 + n))

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        d = self.rate()
        for k, v in model.state_dict().items():
            s = self.shadow[k]
            if s.is_floating_point():
                s.lerp_(v.detach(), 1.0 - d)
            else:
                s.copy_(v)
        self.updates += 1

    def state_dict(self) -> dict[str, torch.Tensor]:
        return self.shadow

    def load(self, weights: dict[str, torch.Tensor], updates: int) -> None:
        """Restore a snapshot's average (``--resume``)."""
        if weights.keys() != self.shadow.keys():
            raise ValueError("the snapshot's averaged weights do not match the model")
        self.shadow = {k: v.clone() for k, v in weights.items()}
        self.updates = updates

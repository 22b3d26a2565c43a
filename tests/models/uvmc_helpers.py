"""A tiny stage-1 model with its codebook active from the first step, and one seeded forward pass."""

from __future__ import annotations

import dataclasses

import torch

from xr1cli.models.flow import sample_time
from xr1cli.models.presets import get_preset, with_overrides
from xr1cli.models.uvmc import Stage1Output, UVMCModel


def tiny_model(**overrides) -> UVMCModel:
    """The ``tiny`` preset with ``with_overrides(**overrides)``, no quantizer warm-up, weights from seed 0."""
    torch.manual_seed(0)
    cfg = with_overrides(get_preset("tiny"), steps=100, **overrides)
    cfg = dataclasses.replace(cfg, quantizer=dataclasses.replace(cfg.quantizer, warmup_steps=0))
    return UVMCModel(cfg)


def seeded_forward(model: UVMCModel, batch: dict) -> Stage1Output:
    """``model(batch, noise, time)`` with noise and flow times from fixed seeds."""
    g = torch.Generator().manual_seed(1)
    noise = torch.randn(batch["actions"].shape, generator=g)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(2)
        time = sample_time(len(batch["has_actions"]))
    return model(batch, noise, time)

"""The contrastive alignment (``--align-posterior contrastive``): low only when each window's vision code is nearer
its own motion code than the other windows' vision codes are, so a per-position prior cannot satisfy it."""

from __future__ import annotations

import math

import torch

from tests.models.uvmc_helpers import seeded_forward, tiny_model
from xr1cli.models.align import contrastive_alignment
from xr1cli.train.synthetic import synthetic_batch


def _codes(b: int = 6, n: int = 4, c: int = 8) -> torch.Tensor:
    return torch.randn(b, n, c, generator=torch.Generator().manual_seed(0))


def test_a_constant_vision_code_scores_chance_and_its_own_code_scores_better():
    motion = _codes()
    valid = torch.ones(6, 1, dtype=torch.bool)
    constant = motion[:1, None].expand(6, 1, 4, 8)
    at_chance = contrastive_alignment(motion, constant, valid)
    torch.testing.assert_close(at_chance, torch.full((6, 1), math.log(6)))
    own = contrastive_alignment(motion, motion[:, None], valid)
    shuffled = contrastive_alignment(motion, motion[torch.tensor([1, 2, 3, 4, 5, 0]), None], valid)
    assert float(own.mean()) < 0.1 * math.log(6) < float(shuffled.mean())


def test_invalid_pairs_neither_score_nor_act_as_negatives():
    motion, vision = _codes(), _codes()[:, None] + 0.1 * _codes()[:, None].flip(0)
    valid = torch.ones(6, 1, dtype=torch.bool)
    valid[2] = False
    loss = contrastive_alignment(motion, vision, valid)
    assert float(loss[2, 0]) == 0.0
    keep = torch.tensor([0, 1, 3, 4, 5])
    without = contrastive_alignment(motion[keep], vision[keep], valid[keep])
    torch.testing.assert_close(loss[keep], without)


def test_the_model_s_contrastive_term_moves_the_vision_encoder_only():
    model = tiny_model(align_posterior="contrastive", align_detach_motion=False)
    out = seeded_forward(model, synthetic_batch(4, human_fraction=0.0))
    s, count, weight = out.terms["align"]
    assert weight == model.cfg.align.weight and int(count) == 4
    (s / count).backward()
    motion = sum(p.grad.abs().sum() for p in model.motion_encoder.parameters() if p.grad is not None)
    vision = sum(p.grad.abs().sum() for p in model.vision_encoder.parameters() if p.grad is not None)
    assert vision > 0 and motion == 0

"""The vision branch's options against posterior collapse: hiding o_t from the decoder, the per-position usage term.

Each test fails when its mechanism is removed or bypassed."""

from __future__ import annotations

import dataclasses

import torch

from tests.models.uvmc_helpers import seeded_forward, tiny_model
from xr1cli.models.presets import Stage1Config, get_preset
from xr1cli.models.quantizer import VectorQuantizer
from xr1cli.models.uvmc import UVMCModel
from xr1cli.models.vision import VisionDecoder, context_keep
from xr1cli.train.synthetic import synthetic_batch


def _decoder(drop: float) -> VisionDecoder:
    torch.manual_seed(0)
    cfg = get_preset("tiny")
    vision = dataclasses.replace(cfg.vision, context_drop=drop)
    return VisionDecoder(vision, cfg.n_codes, cfg.quantizer.dim)


def test_hidden_patches_of_o_t_do_not_reach_the_decoder():
    """What the decoder predicts does not change when the pixels of the patches it may not see change."""
    dec = _decoder(0.5)
    p = dec.cfg.patch
    image = torch.rand(2, 3, dec.cfg.image_size, dec.cfg.image_size) * 2 - 1
    codes = torch.randn(2, 13, dec.codes.in_features // 13)
    keep = context_keep(2, dec.cfg.patches, 0.5, torch.Generator().manual_seed(0))
    assert int((~keep).sum()) == 2 * round(0.5 * dec.cfg.patches)
    side = dec.cfg.image_size // p
    changed = image.clone()
    for row in range(2):
        for i in (~keep[row]).nonzero().flatten().tolist():
            r, c = divmod(i, side)
            changed[row, :, r * p : (r + 1) * p, c * p : (c + 1) * p] = torch.rand(3, p, p)
    residual = dec.cfg.residual
    a = dec(image, codes, keep) - (image if residual else 0)
    b = dec(changed, codes, keep) - (changed if residual else 0)
    torch.testing.assert_close(a, b)
    # without the mask the same change does reach it
    assert not torch.allclose(
        dec(image, codes) - (image if residual else 0), dec(changed, codes) - (changed if residual else 0)
    )


def test_the_model_hides_patches_in_training_only():
    model = tiny_model()
    model.cfg = dataclasses.replace(model.cfg, vision=dataclasses.replace(model.cfg.vision, context_drop=1.0))
    model.vision_decoder = VisionDecoder(model.cfg.vision, model.cfg.n_codes, model.cfg.quantizer.dim)
    batch = synthetic_batch(4)
    k = batch["image_t"].shape[1]
    hide_all = torch.zeros(4, k, model.cfg.vision.patches, dtype=torch.bool)
    model.train()
    trained = seeded_forward_keep(model, batch, hide_all)
    model.eval()
    with torch.no_grad():
        evaluated = seeded_forward_keep(model, batch, hide_all)
        seen = seeded_forward_keep(model, batch, None)
    assert not torch.allclose(trained.terms["vision_recon"][0], evaluated.terms["vision_recon"][0])
    torch.testing.assert_close(evaluated.terms["vision_recon"][0], seen.terms["vision_recon"][0])


def seeded_forward_keep(model: UVMCModel, batch: dict, keep: torch.Tensor | None):
    g = torch.Generator().manual_seed(1)
    noise = torch.randn(batch["actions"].shape, generator=g)
    time = torch.full((len(batch["has_actions"]),), 0.5)
    return model(batch, noise, time, keep)


def test_context_keep_hides_the_asked_fraction_per_row():
    keep = context_keep(8, 64, 0.75, torch.Generator().manual_seed(3))
    assert keep.shape == (8, 64)
    assert (keep.sum(1) == 16).all()
    assert not torch.equal(keep[0], keep[1])  # a different draw per row


def test_usage_deficit_is_one_for_a_constant_or_undecided_code_and_falls_as_codes_spread():
    torch.manual_seed(0)
    vq = VectorQuantizer(16, 8, normalize=True)
    vq.init_from_data(torch.randn(64, 8))
    valid = torch.ones(32, dtype=torch.bool)
    same = vq.codebook.weight[3].expand(32, 2, 8).clone()
    spread = vq.codebook.weight[torch.arange(32) % 16][:, None].expand(32, 2, 8).clone()
    d_same, d_spread = vq.usage_deficit(same, valid), vq.usage_deficit(spread, valid)
    assert d_same.shape == (2,)
    assert (d_same > 0.9).all()
    assert (d_spread < 0.1).all()
    # undecided rows (a soft assignment near uniform for each) spread the batch's mean assignment as evenly, but
    # say nothing about their input: the deficit stays high (a batch-entropy term alone would reward them)
    assert (vq.usage_deficit(spread, valid, temperature=1e3) > 0.9).all()
    # rows that do not count do not count
    assert torch.allclose(vq.usage_deficit(torch.cat([spread, same]), torch.cat([valid, ~valid])), d_spread)


def test_the_usage_term_moves_the_vision_encoder_only():
    model = tiny_model()
    model.cfg = dataclasses.replace(
        model.cfg, quantizer=dataclasses.replace(model.cfg.quantizer, vision_usage_weight=0.5)
    )
    batch = synthetic_batch(4)
    out = seeded_forward(model, batch)
    s, count, weight = out.terms["vision_usage_deficit"]
    slots = int(batch["camera_mask"].any(0).sum())
    assert weight == 0.5 and int(count) == slots * model.cfg.n_codes  # per camera slot and code position
    (s / count).backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.vision_encoder.parameters())
    assert model.quantizer.codebook.weight.grad is None
    assert all(p.grad is None for p in model.motion_encoder.parameters())
    assert "vision_usage_deficit" not in seeded_forward(tiny_model(), synthetic_batch(4)).terms  # off by default


def test_checkpoints_written_before_the_options_load_without_them():
    d = get_preset("tiny").to_dict()
    del d["vision"]["context_drop"], d["quantizer"]["vision_usage_weight"]
    cfg = Stage1Config.from_dict(d)
    assert cfg.vision.context_drop == 0.0 and cfg.quantizer.vision_usage_weight == 0.0


def test_the_usage_term_is_per_camera_slot():
    """A constant front camera pays in full even when the wrist camera's codes vary: pooled over the slots, the
    wrist's variety would hide it."""
    model = tiny_model()
    vq = model.vq_vision
    with torch.no_grad():
        vq.init_from_data(torch.randn(64, vq.dim))
    e = vq.codebook.weight.detach()
    rows = len(e)
    z = torch.stack([e[3].expand(rows, 13, -1), e[:, None].expand(rows, 13, -1)], dim=1)  # (R, K=2, N, C)
    cam = torch.ones(rows, 2, dtype=torch.bool)
    s, count = model._usage_deficit(z, cam)
    front = vq.usage_deficit(z[:, 0], cam[:, 0]).mean()
    pooled = vq.usage_deficit(z.flatten(0, 1), cam.flatten()).mean()
    assert front > 0.9
    assert float(s / count) > float(pooled) + 0.1  # 0.50 against 0.32


def test_learn_codes_options_reach_the_config_and_bad_values_are_refused():
    import pytest

    from xr1cli.errors import UsageError
    from xr1cli.models.presets import with_overrides

    cfg = with_overrides(get_preset("cpu"), context_drop=0.75, beta=0.05, vision_beta=0.01, vision_usage_weight=1.0)
    assert cfg.vision.context_drop == 0.75
    assert (cfg.quantizer.beta, cfg.quantizer.beta_vision, cfg.quantizer.vision_usage_weight) == (0.05, 0.01, 1.0)
    assert with_overrides(get_preset("cpu"), beta=0.05).quantizer.beta_vision == 0.05  # follows beta unless set
    for bad in ({"context_drop": 1.5}, {"vision_usage_weight": -1.0}, {"beta": -0.1}):
        with pytest.raises(UsageError):
            with_overrides(get_preset("cpu"), **bad)


def test_the_cpu_preset_trains_its_vision_codes_against_collapse_and_the_paper_preset_as_the_paper():
    """The cpu preset's defaults are the measured recipe (docs/stage1.md: with them no code position of the front
    camera is constant on fresh windows, two training seeds; without them 4 of 13 were); paper keeps Eq. (1)."""
    cpu, paper = get_preset("cpu"), get_preset("paper")
    assert cpu.vision.context_drop == 0.75
    assert (cpu.quantizer.beta, cpu.quantizer.beta_vision, cpu.quantizer.vision_usage_weight) == (0.05, 0.05, 1.0)
    assert (paper.vision.context_drop, paper.quantizer.beta, paper.quantizer.vision_usage_weight) == (0.0, 0.25, 0.0)

"""The dual-branch model: ablations, human video, codebooks, and that tiny actually learns."""

import json

import pytest
import torch

from xr1cli.models.flow import sample_time
from xr1cli.models.presets import get_preset, with_overrides
from xr1cli.models.uvmc import UVMCModel
from xr1cli.train.config import TrainConfig
from xr1cli.train.loop import train
from xr1cli.train.stage1 import build_stage
from xr1cli.train.synthetic import SyntheticWindows, collate, synthetic_batch


def _loss(model, batch):
    torch.manual_seed(1)
    out = model(batch, torch.randn(batch["actions"].shape), sample_time(len(batch["has_actions"])))
    total = sum(w * s / c.clamp_min(1) for s, c, w in out.terms.values())
    return total, out


def _trained_delta(uvmc, tmp_path):
    torch.manual_seed(0)
    cfg = with_overrides(get_preset("tiny"), uvmc=uvmc)
    stage = build_stage(cfg, SyntheticWindows(16, 32), collate, {})
    before = {k: v.clone() for k, v in stage.model.state_dict().items()}
    train(stage, TrainConfig(steps=2, batch_size=4, warmup_steps=0, lr=1e-3), tmp_path / uvmc, progress=False)
    after = stage.model.state_dict()
    return {k: not torch.equal(before[k], after[k]) for k in before}


def test_vision_only_has_and_updates_no_motion_parameter(tmp_path):
    changed = _trained_delta("vision-only", tmp_path)
    assert not [k for k in changed if k.startswith("motion_")]
    assert any(v for k, v in changed.items() if k.startswith("vision_encoder."))
    assert any(v for k, v in changed.items() if k.startswith("vision_decoder."))


def test_motion_only_has_and_updates_no_vision_parameter(tmp_path):
    changed = _trained_delta("motion-only", tmp_path)
    assert not [k for k in changed if k.startswith("vision_")]
    assert any(v for k, v in changed.items() if k.startswith("motion_encoder."))
    assert any(v for k, v in changed.items() if k.startswith("motion_decoder."))


def test_both_updates_both_branches_and_writes_both_losses(tmp_path):
    changed = _trained_delta("both", tmp_path)
    for prefix in ("vision_encoder.", "vision_decoder.", "motion_encoder.", "motion_decoder."):
        assert any(v for k, v in changed.items() if k.startswith(prefix)), prefix
    row = json.loads((tmp_path / "both" / "metrics.jsonl").read_text().splitlines()[-1])
    assert {"vision_recon", "vision_vq", "motion_flow", "motion_vq", "align"} <= set(row)


def test_no_align_has_no_alignment_loss():
    batch = synthetic_batch(4, 32)
    on = UVMCModel(get_preset("tiny"))
    off = UVMCModel(with_overrides(get_preset("tiny"), align=False))
    assert "align" in _loss(on, batch)[1].terms
    assert "align" not in _loss(off, batch)[1].terms


def test_human_video_samples_add_no_action_loss():
    torch.manual_seed(0)
    model = UVMCModel(get_preset("tiny"))
    batch = synthetic_batch(4, 32, human_fraction=1.0)
    assert not batch["has_actions"].any()
    total, out = _loss(model, batch)
    assert out.terms["motion_flow"][1] == 0 and out.terms["motion_vq"][0] == 0 and out.terms["align"][0] == 0
    total.backward()
    for name, p in model.named_parameters():
        if name.startswith(("motion_encoder.", "motion_decoder.")):
            assert p.grad is None or p.grad.abs().sum() == 0, name
    assert model.vision_encoder.head[0].weight.grad.abs().sum() > 0


def test_human_samples_do_not_change_the_action_loss_of_robot_samples():
    torch.manual_seed(0)
    model = UVMCModel(get_preset("tiny"))
    batch = synthetic_batch(6, 32, human_fraction=0.5, seed=3)
    assert batch["has_actions"].any() and not batch["has_actions"].all()
    _, out1 = _loss(model, batch)
    batch["actions"][~batch["has_actions"]] = 5.0  # garbage where there are no actions
    _, out2 = _loss(model, batch)
    assert torch.allclose(out1.terms["motion_flow"][0], out2.terms["motion_flow"][0])


@pytest.mark.parametrize("codebook", ["shared", "separate"])
def test_codebooks(codebook):
    model = UVMCModel(with_overrides(get_preset("tiny"), codebook=codebook, codebook_size=12, code_dim=6))
    assert model.quantizer.codebook.weight.shape == (12, 6)
    assert (model.vision_quantizer is not None) == (codebook == "separate")
    codes = model.encode(synthetic_batch(2, 32))
    assert codes["motion"].shape == (2, 13, 6) and codes["vision"].shape == (2, 2, 13, 6)
    vision_book = model.vq_vision.entries_vectors
    assert torch.allclose(codes["vision"], vision_book[codes["vision_index"]])


def test_codebook_trains_after_the_quantizer_warmup(tmp_path):
    torch.manual_seed(0)
    cfg = get_preset("tiny")
    stage = build_stage(cfg, SyntheticWindows(16, 32), collate, {})
    steps = cfg.quantizer.warmup_steps + 3
    train(
        stage,
        TrainConfig(steps=steps, batch_size=2, warmup_steps=0),
        tmp_path / "run",
        progress=False,
        stop_at=steps - 3,
    )
    before = stage.model.quantizer.codebook.weight.detach().clone()
    assert bool(stage.model.quantizer.initialized) is False  # warm-up: plain autoencoder
    stage = build_stage(cfg, SyntheticWindows(16, 32), collate, {})
    train(stage, TrainConfig(steps=steps, batch_size=2, warmup_steps=0), tmp_path / "run", resume=True, progress=False)
    assert bool(stage.model.quantizer.initialized)
    assert not torch.equal(before, stage.model.quantizer.codebook.weight)


def test_distance_posterior_trains():
    model = UVMCModel(with_overrides(get_preset("tiny"), align_posterior="distance"))
    total, out = _loss(model, synthetic_batch(4, 32))
    assert out.terms["align"][0] >= 0
    total.backward()


@pytest.mark.slow
def test_tiny_learns_on_synthetic_squares(tmp_path):
    torch.manual_seed(0)
    stage = build_stage(get_preset("tiny"), SyntheticWindows(256, 32), collate, {})
    cfg = TrainConfig(steps=80, batch_size=8, lr=2e-3, warmup_steps=5, log_every=1, save_every=1000)
    train(stage, cfg, tmp_path / "run", progress=False)
    rows = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    for key in ("vision_recon", "motion_flow"):
        first = sum(r[key] for r in rows[:10]) / 10
        last = sum(r[key] for r in rows[-10:]) / 10
        assert last < 0.85 * first, (key, first, last)

"""Codes that depend on the input: the distance posterior on the continuous outputs, the per-position check, the
per-term gradient norms. Each test fails when its fix is reverted."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from tests.models.uvmc_helpers import seeded_forward, tiny_model
from xr1cli.models.align import alignment_kl, log_posterior
from xr1cli.models.code_usage import branch_usage, code_check
from xr1cli.models.presets import get_preset, with_overrides
from xr1cli.models.uvmc import UVMCModel
from xr1cli.train.synthetic import synthetic_batch


def test_distance_posterior_is_computed_on_the_continuous_encoder_output():
    """Moving a vision code by less than it takes to change its entry changes the distance alignment: it is
    evaluated on the encoder output, not on the quantized vector (which would not move)."""
    model = tiny_model(align_posterior="distance", align_reduce="mean")
    batch = synthetic_batch(4)
    out = seeded_forward(model, batch)
    s, count, weight = out.terms["align"]
    vq = model.quantizer
    pair = batch["has_actions"][:, None] & batch["camera_mask"]
    expected = alignment_kl(
        vq.lookup_space(out.motion_z), vq.lookup_space(out.vision_z), pair, "distance", vq.entries_vectors, 1.0, "mean"
    )
    per_row = expected.sum(1) / pair.sum(1).clamp_min(1)
    torch.testing.assert_close(s, per_row.sum())
    # the same indices, a slightly different continuous code: the term moves
    nudged = dataclasses.replace(out)
    z = out.vision_z.detach()
    entry = vq.codebook.weight[out.vision.indices]
    toward = entry / entry.norm(dim=-1, keepdim=True) * z.norm(dim=-1, keepdim=True)
    nudged.vision_z = z + 0.1 * (toward - z)  # closer to its own entry: the index cannot change
    assert torch.equal(vq(nudged.vision_z).indices, out.vision.indices)
    s2, _, _ = model._alignment(nudged, batch)
    assert not torch.allclose(s, s2)
    # and its gradient reaches the vision encoder although the straight-through z_q is not what it was computed on
    (s / count).backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.vision_encoder.parameters())


def test_the_alignment_does_not_move_the_codebook():
    model = tiny_model(align_posterior="distance")
    out = seeded_forward(model, synthetic_batch(4))
    s, count, _ = out.terms["align"]
    (s / count).backward()
    g = model.quantizer.codebook.weight.grad
    assert g is None or float(g.abs().sum()) == 0.0


def test_distance_alignment_waits_for_the_codebook():
    """During the quantizer warm-up the entries are not seeded yet: the distance alignment has weight 0."""
    torch.manual_seed(0)
    cfg = with_overrides(get_preset("tiny"), steps=100, align_posterior="distance", codebook_warmup=5)
    model = UVMCModel(cfg).train()
    assert seeded_forward(model, synthetic_batch(4)).terms["align"][2] == 0.0


def test_mean_reduction_divides_the_sum_by_the_code_positions():
    m, v = torch.randn(3, 13, 8), torch.randn(3, 2, 13, 8)
    valid = torch.ones(3, 2, dtype=torch.bool)
    torch.testing.assert_close(alignment_kl(m, v, valid, reduce="mean") * 13, alignment_kl(m, v, valid, reduce="sum"))


def test_distance_temperature_is_per_channel():
    """Doubling C with the same per-channel distances leaves the posterior unchanged."""
    z, e = torch.randn(5, 4), torch.randn(7, 4)
    a = log_posterior(z, "distance", e, 0.5)
    b = log_posterior(torch.cat([z, z], -1), "distance", torch.cat([e, e], -1), 0.5)
    torch.testing.assert_close(a, b)


def test_the_reference_alignment_weight_is_an_option_not_the_default():
    """The reference's 10 x the sum over 13 positions is 130 x the paper's unit weight on their mean: an option."""
    ref = with_overrides(get_preset("cpu"), align_weight=10.0, align_reduce="sum").align
    assert (ref.weight, ref.reduce) == (10.0, "sum")
    m, v = torch.randn(2, 13, 8), torch.randn(2, 1, 13, 8)
    valid = torch.ones(2, 1, dtype=torch.bool)
    ratio = (
        10.0
        * alignment_kl(m, v, valid, reduce="sum")
        / (get_preset("cpu").align.weight * alignment_kl(m, v, valid, reduce="mean"))
    )
    torch.testing.assert_close(ratio, torch.full_like(ratio, 130.0))


def _constant_indices(n: int, p: int) -> torch.Tensor:
    return torch.arange(p).repeat(n, 1)


def test_a_branch_whose_positions_keep_one_entry_is_collapsed_whatever_the_batch_usage():
    """13 positions x 1 entry each: 13 entries per batch looked 'used' to a per-batch count."""
    u = branch_usage(_constant_indices(200, 13), "vision[0]")
    assert u.constant == 13 and u.collapsed and "COLLAPSED" in u.line()
    # 7 of 13 constant, the rest alternating two entries: still collapsed (the shipped codes looked like this)
    idx = _constant_indices(200, 13)
    idx[:, 7:] += 20 * (torch.arange(200)[:, None] % 2)
    assert branch_usage(idx, "vision[0]").collapsed
    g = torch.Generator().manual_seed(0)
    healthy = torch.randint(0, 64, (200, 13), generator=g)
    u = branch_usage(healthy, "motion")
    assert u.constant == 0 and not u.collapsed and min(u.distinct) >= 4


def test_code_check_with_a_constant_vision_encoder_fails_and_a_faithful_one_passes():
    g = torch.Generator().manual_seed(0)
    n, p, c = 120, 13, 8
    motion = torch.randn(n, p, c, generator=g)
    m_idx = torch.randint(0, 32, (n, p), generator=g)
    const = code_check(m_idx, _constant_indices(n, p)[:, None], motion, torch.ones(n, 1, p, c))
    assert const.collapsed == ["vision[0]"] and const.retrieval < 5 * const.chance
    faithful = code_check(m_idx, m_idx[:, None], motion, motion[:, None] + 0.01 * torch.randn(n, 1, p, c))
    assert faithful.collapsed == [] and faithful.retrieval > 0.9


def test_a_stage1_run_logs_gradient_norms_per_term_and_checks_its_codes(tmp_path):
    from xr1cli.train.config import TrainConfig
    from xr1cli.train.loop import train
    from xr1cli.train.stage1 import build_stage, write_code_check
    from xr1cli.train.synthetic import SyntheticWindows, collate

    cfg = with_overrides(get_preset("tiny"), steps=6)
    stage = build_stage(cfg, SyntheticWindows(24, 32), collate, {"dirs": []}, gradient_every=3)
    result = train(stage, TrainConfig.for_run(cfg, steps=6, log_every=3), tmp_path / "run", progress=False)
    rows = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    grads = {k for row in rows for k in row if k.startswith("grad/")}
    assert {"grad/align/vision_encoder", "grad/vision_recon/vision_encoder", "grad/motion_flow/motion_encoder"} <= grads
    assert all(row["grad/vision_recon/vision_encoder"] > 0 for row in rows if "grad/vision_recon/vision_encoder" in row)
    check = write_code_check(stage, result)
    saved = json.loads((tmp_path / "run" / "code_check.json").read_text())
    assert saved["windows"] == check.windows > 0 and [b["branch"] for b in saved["branches"]][0] == "motion"
    assert "## Code check" in (tmp_path / "run" / "summary.md").read_text()


@pytest.mark.parametrize("reduce", ["sum", "mean"])
def test_old_checkpoint_configs_without_reduce_load_as_summed(reduce):
    from xr1cli.models.presets import Stage1Config

    d = get_preset("cpu").to_dict()
    d["align"] = {k: v for k, v in d["align"].items() if k != "reduce"}
    assert Stage1Config.from_dict(d).align.reduce == "sum"
    d["align"]["reduce"] = reduce
    assert Stage1Config.from_dict(d).align.reduce == reduce

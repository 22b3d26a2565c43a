"""Stage 2 as the paper states it, and codes that were really learned before stage 2 uses them."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from tests.cli.helpers import run_cli
from xr1cli.models.policy.config import PRESET_NAMES, get_policy_preset
from xr1cli.models.policy.language import build_vocabulary
from xr1cli.models.policy.model import XR1Policy
from xr1cli.models.presets import MAX_WARMUP_FRACTION, get_preset, with_overrides
from xr1cli.train.stage2 import adopt_stage1
from xr1cli.train.synthetic import synthetic_batch

VOCAB = build_vocabulary(["move the square right", "move the square left"])


def _tiny(uvmc: str = "both") -> XR1Policy:
    torch.manual_seed(0)
    return XR1Policy(dataclasses.replace(get_policy_preset("tiny"), uvmc=uvmc), VOCAB)


def _targets(b: int, k: int = 2) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(3)
    return {"motion": torch.randn(b, 13, 16, generator=g), "vision": torch.randn(b, k, 13, 16, generator=g)}


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_loss_weights_are_one_one_one(name):
    w = get_policy_preset(name).weights
    assert (w.motion, w.vision, w.action) == (1.0, 1.0, 1.0)


def test_human_video_trains_only_the_vision_codes_in_stage_two():
    model = _tiny()
    batch = synthetic_batch(4, human_fraction=1.0)
    assert not batch["has_actions"].any()
    out = model(batch, torch.randn(4, 50, 32), torch.rand(4), _targets(4))
    counts = {k: int(c) for k, (_, c, _) in out.terms.items()}
    assert counts["action"] == 0 and counts["uvmc_motion"] == 0
    assert counts["uvmc_vision"] > 0


def test_sampled_actions_do_not_depend_on_padded_noise():
    model = _tiny().eval()
    batch = synthetic_batch(3)
    noise = torch.randn(3, 50, 32)
    junk = torch.where(batch["dim_mask"][:, None, :], noise, torch.full_like(noise, 50.0))
    a, b = model.sample(batch, noise), model.sample(batch, junk)
    torch.testing.assert_close(a, b)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_xr1_and_the_no_uvmc_baseline_get_the_same_expert(name):
    """The expert sizes live in the stage-1 preset: XR-1 adopts its checkpoint's, `--uvmc none` the preset's."""
    policy = get_policy_preset(name)
    xr1 = adopt_stage1(dataclasses.replace(policy, uvmc="both"), get_preset(name).to_dict())
    none = dataclasses.replace(policy, uvmc="none")
    with torch.device("meta"):
        counts = [
            sum(p.numel() for p in XR1Policy(c, VOCAB, pretrained=False).expert.parameters()) for c in (xr1, none)
        ]
    assert counts[0] == counts[1]
    assert xr1.expert == none.expert


def test_the_codebook_warm_up_is_a_bounded_fraction_of_the_run():
    for steps in (20, 60, 3000, 100_000):
        q = with_overrides(get_preset("cpu"), steps=steps).quantizer
        assert q.warmup_steps <= MAX_WARMUP_FRACTION * steps
    assert with_overrides(get_preset("cpu"), steps=60).quantizer.warmup_steps == 6


def test_a_stage1_run_reports_when_its_codebook_became_active(tmp_path, single):
    out = tmp_path / "codes"
    r = run_cli(*("learn-codes", "--data", str(single), "--out", str(out), "--preset", "tiny"), "--steps", "20",
                "--log-every", "2", "--no-progress")  # fmt: skip
    assert r.code == 0, r.err
    import json

    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    active = [row["codebook_active"] for row in rows]
    assert sum(active) / len(active) >= 0.8 and active[-1] == 1.0
    summary = (out / "summary.md").read_text()
    assert "codebook active from step 2 of 20 (90 % of the run)" in summary
    assert "motion usage" in summary and "perplexity" in summary


def test_stage2_refuses_a_codebook_that_never_quantized(tmp_path, single):
    """An interrupted stage-1 run that stopped inside its warm-up: its latents were never quantized."""
    from xr1cli.train.config import TrainConfig
    from xr1cli.train.stage1 import DataSpec, learn_codes

    cfg = with_overrides(get_preset("tiny"), steps=200)  # warm-up 10 (the tiny preset's cap)
    codes = tmp_path / "codes"
    tc = TrainConfig(steps=3, batch_size=4, warmup_steps=0, lr=1e-3, save_every=3)
    learn_codes(cfg, tc, DataSpec((str(single),), (1.0,)), codes, progress=False)
    base = (
        "pretrain",
        "--codes",
        str(codes),
        "--data",
        str(single),
        "--preset",
        "tiny",
        "--steps",
        "2",
        "--no-progress",
    )
    r = run_cli(*base, "--out", str(tmp_path / "p1"))
    assert r.code == 1
    assert "never active: quantizes from step 10, trained 3 steps" in r.err and "--allow-inactive-codes" in r.err
    assert len(r.err.strip().splitlines()) == 1
    r = run_cli(*base, "--out", str(tmp_path / "p2"), "--allow-inactive-codes")
    assert r.code == 0, r.err
    r = run_cli("finetune", "--from", str(codes), "--data", str(single), "--out", str(tmp_path / "dt"), "--preset",
                "tiny", "--steps", "2", "--no-progress")  # fmt: skip
    assert r.code == 1 and "never active" in r.err


def test_the_stage2_expert_starts_from_stage1_unless_told_random(stage1, single):
    """`pretrain --expert-init`: stage1 (the paper's default with --codes) or random; either with or without L_uvmc,
    so the two factors of a base model can be set apart (docs/bench.md, the 2 x 2)."""
    from xr1cli.errors import UsageError
    from xr1cli.train.stage1 import DataSpec
    from xr1cli.train.stage2 import initial_model, pretrain_spec

    data = DataSpec((str(single),), (1.0,))
    tiny = get_policy_preset("tiny")
    experts = {}
    for uvmc, init in (("both", None), ("both", "random"), ("none", "stage1"), ("none", "random")):
        spec = pretrain_spec(dataclasses.replace(tiny, uvmc=uvmc), data, str(stage1), expert_init=init)
        assert spec.stage1 == str(stage1) and spec.uvmc_loss is (uvmc == "both")
        model, parts = initial_model(spec, seed=0)
        assert (spec.init_from is not None) is (init != "random") and bool(parts) is (init != "random")
        experts[(uvmc, init)] = torch.cat([p.flatten() for p in model.expert.parameters()])
    assert all(len(e) == len(experts[("both", None)]) for e in experts.values())  # one architecture in every cell
    for uvmc, stage1_init in (("both", None), ("none", "stage1")):
        assert not torch.equal(experts[(uvmc, stage1_init)], experts[(uvmc, "random")])
    with pytest.raises(UsageError, match="--expert-init stage1 needs"):
        pretrain_spec(dataclasses.replace(tiny, uvmc="none"), data, None, expert_init="stage1")
    assert pretrain_spec(dataclasses.replace(tiny, uvmc="none"), data, None).init_from is None

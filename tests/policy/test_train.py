"""xr1 pretrain / finetune on tiny real MCAP datasets: losses fall, variants drop what they should, errors are
one line."""

import json
from pathlib import Path

import pytest
import torch

from tests.cli.helpers import run_cli
from xr1cli.checkpoints import open_checkpoint


def _metrics(run: Path) -> list[dict]:
    return [json.loads(ln) for ln in (run / "metrics.jsonl").read_text().splitlines() if ln.strip()]


def _mean(rows: list[dict], key: str) -> float:
    return sum(r[key] for r in rows) / len(rows)


def fixed_batch_losses(run: Path, stage: str) -> tuple[dict[str, float], dict[str, float]]:
    """Loss terms of the run's initial and final weights on one fixed batch, noise and time grid."""
    from xr1cli.data.windows import collate_windows
    from xr1cli.models.policy.model import XR1Policy
    from xr1cli.models.policy.targets import Stage1Targets
    from xr1cli.train.stage1 import load_windows
    from xr1cli.train.stage2 import initial_model, spec_from_run, window_config

    spec, tc = spec_from_run(run, stage)
    before, _ = initial_model(spec, tc.seed)
    after = XR1Policy(spec.model, spec.vocabulary)
    after.load_state_dict(open_checkpoint(run).weights())
    mixed, _, stats, _ = load_windows(spec.data, window_config(spec.model, spec.stage1))
    batch = collate_windows([mixed[i] for i in range(0, len(mixed), len(mixed) // 16)][:16])
    targets = Stage1Targets(spec.stage1, stats)(batch, torch.device("cpu")) if spec.uvmc_loss else None
    noise = torch.randn(16, 50, 32, generator=torch.Generator().manual_seed(0))
    time = torch.linspace(0.1, 0.95, 16)
    out = []
    for model in (before, after):
        with torch.no_grad():
            terms = model.eval()(batch, noise, time, targets).terms
        out.append({k: float(s / c) for k, (s, c, _) in terms.items()})
    return out[0], out[1]


@pytest.fixture(scope="module")
def pretrained(tmp_path_factory, stage1, single, dual) -> Path:
    out = tmp_path_factory.mktemp("pre") / "s2"
    r = run_cli(
        *("pretrain", "--codes", str(stage1), "--data", str(single), "--data", str(dual)),
        *("--weight", "1", "--weight", "0.5", "--out", str(out), "--preset", "tiny", "--steps", "60"),
        *("--batch-size", "8", "--lr", "3e-3", "--log-every", "1", "--save-every", "60", "--warmup-steps", "0"),
        "--no-progress",
    )
    assert r.code == 0, r.err
    return out


def test_pretrain_trains_both_losses_down_across_embodiments(pretrained):
    assert len(_metrics(pretrained)) == 60
    before, after = fixed_batch_losses(pretrained, "stage2")
    assert set(before) == {"action", "uvmc_motion", "uvmc_vision"}
    # the code regression falls fast; flow matching slowly (60 tiny steps), but it must fall
    assert after["uvmc_motion"] < 0.5 * before["uvmc_motion"], (before, after)
    assert after["uvmc_vision"] < 0.5 * before["uvmc_vision"], (before, after)
    assert after["action"] < 0.97 * before["action"], (before, after)
    ck = open_checkpoint(pretrained, "stage2")
    assert set(ck.config["robots"]) == {"ur5e", "ur5e_dual"}
    assert ck.config["objective"] == {"uvmc_loss": True}
    assert "expert <- motion decoder" in ck.config["init"]["parts"]
    assert {"ur5e", "ur5e_dual"} <= set(ck.stats["embodiments"])
    assert "Stage 2" in (pretrained / "summary.md").read_text()


def test_uvmc_none_is_a_pi0_baseline_without_latent_tokens(tmp_path, single):
    out = tmp_path / "none"
    r = run_cli(
        *("pretrain", "--uvmc", "none", "--data", str(single), "--out", str(out), "--preset", "tiny"),
        *("--steps", "3", "--log-every", "1", "--no-progress"),
    )
    assert r.code == 0, r.err
    assert all(set(row) & {"uvmc_motion", "uvmc_vision"} == set() for row in _metrics(out))
    keys = open_checkpoint(out, "stage2").weights().keys()
    assert not [k for k in keys if "zmo" in k or "zvis" in k]


@pytest.mark.parametrize("keep", [False, True])
def test_finetune_from_pretrain_drops_or_keeps_uvmc(tmp_path, pretrained, single, keep):
    out = tmp_path / "ft"
    args = ["finetune", "--from", str(pretrained), "--data", str(single), "--out", str(out), "--steps", "3"]
    r = run_cli(*args, "--log-every", "1", "--no-progress", *(["--keep-uvmc"] if keep else []))
    assert r.code == 0, r.err
    rows = _metrics(out)
    assert ("uvmc_motion" in rows[0]) is keep and "action" in rows[0]
    ck = open_checkpoint(out, "stage3")
    init = {"from": str(pretrained.resolve()), "parts": ["all weights"], "fresh_expert": False, "freeze_stem": False}
    assert ck.config["init"] == init
    # the very first step of fine-tuning already sees the pretrained weights: its action loss is pretrain-level
    assert rows[0]["action"] < 1.5 * _mean(_metrics(pretrained)[-5:], "action")


def test_finetune_fresh_expert_keeps_the_backbone_and_starts_the_expert_fresh(tmp_path, pretrained, stage1, single):
    out = tmp_path / "ft"
    args = ["finetune", "--from", str(pretrained), "--data", str(single), "--out", str(out), "--steps", "1"]
    r = run_cli(*args, "--fresh-expert", "--lr", "1e-9", "--no-progress")
    assert r.code == 0, r.err
    ck = open_checkpoint(out, "stage3")
    assert ck.config["init"]["fresh_expert"] is True and "but the action expert" in ck.config["init"]["parts"][0]
    before, after = open_checkpoint(pretrained, "stage2").weights(), ck.weights()
    gap = {k: (after[k] - before[k]).abs().max().item() for k in after}
    assert max(v for k, v in gap.items() if not k.startswith("expert.")) < 1e-6  # the backbone is the pretrained one
    assert min(v for k, v in gap.items() if k.startswith("expert.") and k.endswith("weight")) > 1e-3  # fresh
    refused = run_cli("finetune", "--from", str(stage1), "--data", str(single), "--out",
                      str(tmp_path / "x"), "--fresh-expert", "--steps", "1", "--no-progress")  # fmt: skip
    assert refused.code == 2 and "is a stage-1 checkpoint" in refused.err


def test_finetune_freeze_stem_keeps_the_stem_and_feeds_the_embeddings_it_computes(tmp_path, pretrained, stage1, single):
    args = ["finetune", "--from", str(pretrained), "--data", str(single), "--steps", "3", "--log-every", "1"]
    live, frozen = tmp_path / "live", tmp_path / "frozen"
    assert run_cli(*args, "--out", str(live), "--no-progress").code == 0
    r = run_cli(*args, "--out", str(frozen), "--freeze-stem", "--stop-at", "1", "--no-progress")
    assert r.code == 0, r.err
    r = run_cli("finetune", "--resume", "--out", str(frozen), "--no-progress")  # rebuilds the features, frozen
    assert r.code == 0, r.err
    # step 1 computes the same forward pass: the patch embeddings computed once are the live stem's
    assert _metrics(frozen)[0]["loss"] == pytest.approx(_metrics(live)[0]["loss"], rel=1e-4)
    ck = open_checkpoint(frozen, "stage3")
    assert ck.config["init"]["freeze_stem"] is True and _metrics(frozen)[-1]["step"] == 3
    before, after = open_checkpoint(pretrained, "stage2").weights(), ck.weights()
    stem = [k for k in after if k.startswith("backbone.image.embed.")]  # the tiny preset's linear patch stem
    assert stem and all(torch.equal(after[k], before[k]) for k in stem)
    for trained in ("backbone.image.transformer.", "backbone.transformer."):  # the encoder's layers still train
        assert not all(torch.equal(after[k], before[k]) for k in after if k.startswith(trained))
    refused = run_cli("finetune", "--from", str(stage1), "--data", str(single), "--out",
                      str(tmp_path / "x"), "--freeze-stem", "--steps", "1", "--no-progress")  # fmt: skip
    assert refused.code == 2 and "is a stage-1 checkpoint" in refused.err


def test_finetune_image_shift_is_kept_in_the_checkpoint_and_refused_with_a_frozen_stem(tmp_path, pretrained, single):
    args = ["finetune", "--from", str(pretrained), "--data", str(single), "--steps", "1", "--no-progress"]
    r = run_cli(*args, "--out", str(tmp_path / "shift"), "--image-shift", "3")
    assert r.code == 0, r.err
    assert open_checkpoint(tmp_path / "shift", "stage3").config["model"]["image_shift"] == 3
    refused = run_cli(*args, "--out", str(tmp_path / "x"), "--image-shift", "3", "--freeze-stem")
    assert refused.code == 2 and "--image-shift" in refused.err and "Traceback" not in refused.err
    assert not (tmp_path / "x").exists()


def test_finetune_directly_from_stage1_is_the_dt_variant(tmp_path, stage1, single):
    out = tmp_path / "dt"
    r = run_cli(
        *("finetune", "--from", str(stage1), "--data", str(single), "--out", str(out), "--preset", "tiny"),
        *("--steps", "2", "--no-progress"),
    )
    assert r.code == 0, r.err
    ck = open_checkpoint(out, "stage3")
    # Table 5's DT rows: straight from stage 1, trained on the task data with L_uvmc + L_act
    assert ck.config["objective"]["uvmc_loss"] is True
    assert {"uvmc_motion", "uvmc_vision", "action"} <= set(_metrics(out)[0])
    assert "expert <- motion decoder" in ck.config["init"]["parts"]
    none = tmp_path / "dt-none"
    r = run_cli(
        *("finetune", "--from", str(stage1), "--data", str(single), "--out", str(none), "--preset", "tiny"),
        *("--uvmc", "none", "--steps", "2", "--no-progress"),
    )
    assert r.code == 0, r.err
    assert open_checkpoint(none, "stage3").config["objective"]["uvmc_loss"] is False


def test_resume_continues_the_run(tmp_path, stage1, single):
    out = tmp_path / "r"
    base = ("pretrain", "--codes", str(stage1), "--data", str(single), "--out", str(out), "--preset", "tiny")
    assert run_cli(*base, "--steps", "4", "--save-every", "2", "--log-every", "1", "--no-progress").code == 0
    r = run_cli("pretrain", "--resume", "--out", str(out), "--steps", "6", "--no-progress")
    assert r.code == 0, r.err
    assert [row["step"] for row in _metrics(out)] == [1, 2, 3, 4, 5, 6]


def test_one_line_errors(tmp_path, stage1, pretrained, single):
    cases = [
        (("pretrain", "--codes", str(pretrained), "--data", str(single)), "is a stage2 checkpoint, not a stage1"),
        (("pretrain", "--codes", str(stage1), "--data", str(tmp_path / "nope")), "data folder not found"),
        (("pretrain", "--codes", str(stage1), "--data", str(single), "--preset", "tinny"), "Did you mean 'tiny'"),
        (("pretrain", "--data", str(single)), "needs the stage-1 checkpoint: --codes"),
        (("finetune", "--from", str(tmp_path), "--data", str(single)), "is not an xr1 checkpoint"),
        (("pretrain", "--codes", str(stage1), "--data", str(single), "--uvmc", "al"), "unknown --uvmc mode"),
    ]
    for args, msg in cases:
        r = run_cli(*args, "--out", str(tmp_path / "x"))
        assert r.code != 0 and msg in r.err, (args, r.err)
        assert r.err.strip().count("\n") == 0, r.err

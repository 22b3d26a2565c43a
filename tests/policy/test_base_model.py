"""The shipped base models (checkpoints/xr1-sim-base, -nouvmc): weights only, small, loadable, fine-tunable.

They are what `make demo` fine-tunes, so a fresh clone must be able to load them for every embodiment they were
trained on and to run stage 3 from them at their own preset (docs/base-model.md)."""

import json

import numpy as np
import pytest

from tests.cli.helpers import run_cli
from xr1cli.cli.demo import BASE_MODELS
from xr1cli.models.policy.config import PolicyConfig
from xr1cli.policy import Policy
from xr1cli.robots.interface import Observation
from xr1cli.train.checkpoint import WEIGHT_FILES

MODELS = sorted(BASE_MODELS.items())


@pytest.mark.parametrize(("uvmc", "base"), MODELS)
def test_the_base_model_is_weights_only_small_and_has_a_model_card(uvmc, base):
    files = {p.name for p in base.iterdir()}
    assert files == {*WEIGHT_FILES, "README.md"}  # no training_state: it cannot be resumed, only fine-tuned
    assert sum(p.stat().st_size for p in base.iterdir()) < 50e6
    config = json.loads((base / "config.json").read_text())
    assert config["stage"] == "stage2" and config["model"]["uvmc"] == uvmc
    card = (base / "README.md").read_text().lower()
    assert "held out" in card and "open_drawer on ur5e" in card
    assert not [d for d in config["data"]["dirs"] if "open_drawer" in d]  # the held-out pairing


@pytest.mark.parametrize(("uvmc", "base"), MODELS)
def test_the_base_model_predicts_a_chunk_for_every_embodiment_it_was_trained_on(uvmc, base):
    p = Policy.from_checkpoint(base)
    robots = json.loads((base / "config.json").read_text())["robots"]
    assert {"ur5e", "ur5e_dual", "agilex_dual"} <= set(robots)
    rng = np.random.default_rng(0)
    for name, layout in robots.items():
        arms = len(layout["arm_dofs"])
        images = {c: rng.integers(0, 256, (96, 96, 3), dtype=np.uint8) for c in layout["cameras"]}
        obs = Observation(images, rng.uniform(-1, 1, sum(layout["arm_dofs"])), rng.uniform(0, 1, arms), 0.0)
        chunk = p.predict_chunk(obs, "press the red button", name, seed=0)
        assert chunk.shape == (p.chunk, layout["action_dim"]) and np.isfinite(chunk).all()


@pytest.mark.slow
def test_demo_quick_fine_tunes_the_shipped_base_model(tmp_path):
    r = run_cli("demo", "--quick", "--out", str(tmp_path))  # the default: stage 3 of the shipped base
    assert r.code == 0, r.err
    config = json.loads((tmp_path / "finetune" / "config.json").read_text())
    assert config["init"]["from"] == str(BASE_MODELS["both"]) and config["train"]["steps"] == 20
    assert config["init"]["fresh_expert"] is True  # the base's backbone, a fresh expert (docs/base-model.md)
    # its preset (the base model's config.json also holds the fields of options removed since: same config)
    base = json.loads((BASE_MODELS["both"] / "config.json").read_text())["model"]
    assert PolicyConfig.from_dict(config["model"]) == PolicyConfig.from_dict(base)
    assert not (tmp_path / "codes").exists() and not (tmp_path / "pretrain").exists()
    assert "fine-tuned from" in (tmp_path / "summary.md").read_text()
    refused = run_cli("demo", "--quick", "--from-scratch", "--out", str(tmp_path))  # into the same folder
    assert refused.code != 0 and "another plan" in refused.err


def test_demo_refuses_a_base_model_of_the_other_method(tmp_path):
    r = run_cli("demo", "--uvmc", "none", "--base", str(BASE_MODELS["both"]), "--out", str(tmp_path))
    assert r.code != 0 and "trained with --uvmc both, not none" in r.err and not (tmp_path / "episodes").exists()
    r = run_cli("demo", "--from-scratch", "--base", str(BASE_MODELS["both"]), "--out", str(tmp_path))
    assert r.code == 2 and "exclude each other" in r.err and len(r.err.strip().splitlines()) == 1


def test_the_shipped_codes_are_active_and_not_collapsed(caplog, tmp_path):
    """The shipped xr1-sim-codes (alignment detached from the motion branch) quantize and do not collapse;
    a stage-1 run whose last batch used one entry per code position is named in one warning line."""
    import logging
    import shutil

    from xr1cli.train.codes import require_active_codebook

    codes = BASE_MODELS["both"].parent / "xr1-sim-codes"
    with caplog.at_level(logging.WARNING):
        assert require_active_codebook(codes).active
    assert not [r for r in caplog.records if "COLLAPSED" in r.getMessage()]
    collapsed = tmp_path / "codes"
    shutil.copytree(codes, collapsed)
    rows = [json.loads(line) for line in (codes / "metrics.jsonl").read_text().splitlines() if line.strip()]
    rows[-1] |= {"motion_usage": 13 / 128, "motion_perplexity": 13.0}
    (collapsed / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    with caplog.at_level(logging.WARNING):
        require_active_codebook(collapsed)
    (record,) = [r for r in caplog.records if "COLLAPSED" in r.getMessage()]
    assert "motion: COLLAPSED (13 entries for 13 code positions" in record.getMessage()

"""Policy presets: unique names, "did you mean", complete configs, and the paper's shapes on the meta device."""

import dataclasses

import pytest
import torch

from xr1cli.errors import CheckpointError, UsageError
from xr1cli.models.policy.config import PRESET_NAMES, PRESETS, PolicyConfig, get_policy_preset
from xr1cli.models.policy.model import XR1Policy


def test_preset_names_are_unique_and_unknown_names_suggest():
    assert len(set(PRESET_NAMES)) == len(PRESETS)
    assert {"tiny", "cpu", "paper", "xr1-light"} <= set(PRESET_NAMES)
    with pytest.raises(UsageError, match="Did you mean 'xr1-light'"):
        get_policy_preset("xr1-lite")


def test_config_round_trips_and_refuses_incomplete_configs():
    for p in PRESETS:
        assert PolicyConfig.from_dict(p.to_dict()) == p
    d = get_policy_preset("tiny").to_dict()
    del d["language"]["max_tokens"]
    with pytest.raises(CheckpointError, match="model.language.max_tokens"):
        PolicyConfig.from_dict(d)


def test_presets_are_frozen_and_validated():
    with pytest.raises(dataclasses.FrozenInstanceError):
        get_policy_preset("cpu").steps = 1  # type: ignore[misc]
    with pytest.raises(UsageError, match="unknown --uvmc mode 'all'"):
        dataclasses.replace(get_policy_preset("cpu"), uvmc="all").validate()


def _meta(name: str) -> XR1Policy:
    with torch.device("meta"):
        return XR1Policy(get_policy_preset(name), ["pick", "the", "cube"])


def test_paper_preset_has_table_7_shapes():
    m = _meta("paper")
    blocks = m.backbone.transformer.blocks
    assert len(blocks) == 18 and blocks[0].ln1.normalized_shape == (2048,) and blocks[0].attn.heads == 8
    assert len(m.expert.blocks) == 18 and m.expert.pos.shape == (1, 1 + 50, 1024) and m.expert.blocks[0].attn.heads == 8
    assert m.backbone.zmo.shape == (1, 13, 2048) and m.backbone.zvis.shape == (1, 3, 13, 2048)
    assert m.backbone.resampler.queries.shape == (1, 9, 2048)
    assert m.layer_map == list(range(18))  # expert layer j reads backbone layer j (pi0)
    n = sum(p.numel() for p in m.parameters())
    assert 2e9 < n < 4e9, n  # ~0.4B SigLIP + ~1.9B backbone + ~0.3B expert (no 257k-token Gemma vocabulary)


def test_xr1_light_preset_has_table_8_shapes():
    m = _meta("xr1-light")
    assert m.cfg.layout == "encoder-decoder"
    assert len(m.backbone.transformer.blocks) == 6 and m.backbone.transformer.blocks[0].attn.heads == 12
    assert len(m.expert.blocks) == 6 and m.expert.pos.shape[-1] == 768 and m.expert.blocks[0].attn.heads == 12
    n = sum(p.numel() for p in m.parameters())
    assert 1.5e8 < n < 3.5e8, n  # the paper: ~230M


def test_resnet_stem_gives_one_token_per_32_px_cell_and_needs_that_patch():
    cpu = get_policy_preset("cpu")
    image = dataclasses.replace(cpu.image, patch=32, tokens=9, pool="grid", stem="resnet")
    cfg = dataclasses.replace(cpu, image=image).validate()
    model = XR1Policy(cfg, ["press", "the", "button"])
    feats = model.backbone.image(torch.zeros(2, 3, 96, 96))
    assert feats.shape == (2, 9, cpu.image.encoder.width)  # 96 / 32 = 3 x 3 cells
    with pytest.raises(UsageError, match="resnet image stem needs patch 32"):
        dataclasses.replace(cfg, image=dataclasses.replace(image, patch=12)).validate()
    with pytest.raises(UsageError, match="unknown --action-head 'l2'"):
        dataclasses.replace(cfg, action_head="l2").validate()

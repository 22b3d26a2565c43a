"""Policy presets: unique names, "did you mean", complete configs, and the paper's shapes on the meta device."""

import dataclasses
import json
import re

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


def _base_config() -> dict:
    """The shipped base model's config.json: written by 0.1.0, it holds the removed options' fields."""
    from xr1cli.cli.demo import BASE_MODELS

    return json.loads((BASE_MODELS["both"] / "config.json").read_text())


def test_configs_with_the_removed_options_off_load_as_before():
    """actions / image.keypoints were removed (they did not help: docs/demo.md); older configs hold them, and with
    the values that meant "off" they load unchanged. The shipped bases also hold image_shift (an option again)."""
    model = _base_config()["model"]
    assert (model["actions"], model["image_shift"], model["image"]["keypoints"]) == ("absolute", 0, 0)
    cfg = PolicyConfig.from_dict(model)
    assert cfg.name == model["name"] and "actions" not in cfg.to_dict() and "keypoints" not in cfg.to_dict()["image"]
    assert cfg.image_shift == 0
    tiny = get_policy_preset("tiny")
    old = tiny.to_dict()
    old.update(actions="absolute")
    old["image"]["keypoints"] = 0
    assert PolicyConfig.from_dict(old) == tiny
    assert old["actions"] == "absolute" and old["image"]["keypoints"] == 0  # the caller's dict is left as it was
    old["image_shift"] = 4  # training-only augmentation: kept, so that a fine-tune of this checkpoint keeps it
    assert PolicyConfig.from_dict(old) == dataclasses.replace(tiny, image_shift=4)


@pytest.mark.parametrize(
    ("table", "key", "value", "named"),
    [
        (None, "actions", "relative", "--actions relative"),
        ("image", "keypoints", 16, "keypoint tokens (model.image.keypoints = 16)"),
    ],
)
def test_a_checkpoint_trained_with_a_removed_option_is_refused_in_one_line(tmp_path, table, key, value, named):
    from tests.cli.helpers import run_cli
    from xr1cli.policy import Policy

    config = _base_config()
    (config["model"] if table is None else config["model"][table])[key] = value
    with pytest.raises(CheckpointError, match="removed from xr1") as e:
        PolicyConfig.from_dict(config["model"], "ck")
    assert str(e.value).startswith(f"checkpoint ck was trained with {named}, an option removed from xr1")
    assert "\n" not in str(e.value) and "retrain" in str(e.value)
    ck = tmp_path / "old"  # enough of a checkpoint folder to be opened: the config is read before any weight
    ck.mkdir()
    (ck / "config.json").write_text(json.dumps(config))
    (ck / "model.safetensors").write_bytes(b"")
    with pytest.raises(CheckpointError, match="^" + re.escape(f"checkpoint {ck} was trained with {named}")):
        Policy.from_checkpoint(ck)
    r = run_cli("finetune", "--from", str(ck), "--data", str(tmp_path), "--out", str(tmp_path / "out"))
    assert r.code == 1 and f"was trained with {named}" in r.err and "Traceback" not in r.err
    assert len(r.err.strip().splitlines()) == 1

"""Options that make the cpu policy learn: conv image stem, grid pooling of image tokens, proprio noise, image
shifts."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from xr1cli.errors import UsageError
from xr1cli.models.policy.config import PolicyConfig, get_policy_preset
from xr1cli.models.presets import ViTConfig
from xr1cli.models.vision import ImageEncoder


def test_conv_stem_tokens_follow_the_patch_grid() -> None:
    torch.manual_seed(0)
    enc = ImageEncoder(32, 8, ViTConfig(16, 1, 2, 32), stem="conv")
    img = torch.zeros(1, 3, 32, 32)
    base = enc.stem(img)
    assert base.shape == (1, 16, 16)  # (32 / 8)^2 patches
    img[0, :, 0:8, 24:32] = 1.0  # light up patch (row 0, col 3) only
    changed = (enc.stem(img) - base).abs().sum(-1)[0]
    assert changed.argmax().item() == 3  # the most changed token is that patch's (row-major, like patchify)
    assert enc(img).shape == (1, 16, 16)


def test_stem_round_trips_and_old_configs_default_to_linear() -> None:
    cfg = get_policy_preset("tiny")
    conv = dataclasses.replace(cfg, image=dataclasses.replace(cfg.image, stem="conv")).validate()
    assert PolicyConfig.from_dict(conv.to_dict()).image.stem == "conv"
    old = cfg.to_dict()
    del old["image"]["stem"]
    assert PolicyConfig.from_dict(old).image.stem == "linear"


def test_conv_stem_needs_a_patch_divisible_by_4() -> None:
    cfg = get_policy_preset("tiny")
    bad = dataclasses.replace(cfg, image=dataclasses.replace(cfg.image, image_size=30, patch=6, stem="conv"))
    with pytest.raises(UsageError, match="divisible by 4"):
        bad.validate()


def test_grid_pool_keeps_where_an_object_is() -> None:
    """Fresh weights: a bright patch in a corner changes that corner's token most (a fresh Resampler cannot tell)."""
    from xr1cli.models.policy.backbone import GridPool

    torch.manual_seed(0)
    pool = GridPool(8, 16, tokens=4)
    feats = torch.zeros(1, 16, 8)  # a 4 x 4 patch grid
    base = pool(feats)
    feats[0, 15] = 5.0  # the bottom-right patch
    changed = (pool(feats) - base).abs().sum(-1)[0]
    assert changed.argmax().item() == 3 and changed[:3].max() < 1e-6


def test_grid_pool_needs_a_square_token_count() -> None:
    cfg = get_policy_preset("tiny")
    bad = dataclasses.replace(cfg, image=dataclasses.replace(cfg.image, pool="grid", tokens=10))
    with pytest.raises(UsageError, match="square"):
        bad.validate()


def _loss_batch(cfg: PolicyConfig, b: int) -> dict:
    """A training batch of the tiny preset: random camera images, zero state and actions, 7 valid dims."""
    s = cfg.image.image_size
    return {
        "image_t": torch.rand(b, 2, 3, s, s, generator=torch.Generator().manual_seed(1)) * 2 - 1,
        "camera_mask": torch.ones(b, 2, dtype=torch.bool),
        "instruction": ["press the red button"] * b,
        "state": torch.zeros(b, cfg.max_dim),
        "actions": torch.zeros(b, cfg.chunk, cfg.max_dim),
        "action_time_mask": torch.ones(b, cfg.chunk, dtype=torch.bool),
        "dim_mask": torch.arange(cfg.max_dim)[None].expand(b, -1) < 7,
        "state_mask": torch.arange(cfg.max_dim)[None].expand(b, -1) < 7,
        "has_actions": torch.ones(b, dtype=torch.bool),
    }


def _seen_in_training(configs: list[PolicyConfig], batch: dict, key: str) -> list[torch.Tensor]:
    """``batch[key]`` as the model's forward pass received it from PolicyLoss, once per config (step 3, seed 0)."""
    from xr1cli.models.policy.model import XR1Policy
    from xr1cli.train.distributed import DistInfo
    from xr1cli.train.loop import StepContext
    from xr1cli.train.stage2 import PolicyLoss

    seen: list[torch.Tensor] = []

    class Spy(XR1Policy):
        def forward(self, batch, noise, time, targets=None):  # type: ignore[no-untyped-def]
            seen.append(batch[key].clone())
            return super().forward(batch, noise, time, targets)

    ctx = StepContext(3, 0, len(batch["state"]), DistInfo(), torch.device("cpu"))
    for cfg in configs:
        PolicyLoss(None)(Spy(cfg, ["press"]), batch, ctx)
    return seen


def test_state_noise_perturbs_the_training_state_reproducibly() -> None:
    cfg = get_policy_preset("tiny")
    batch = _loss_batch(cfg, 2)
    configs = [dataclasses.replace(cfg, state_noise=noise) for noise in (0.0, 0.3, 0.3)]
    clean, noisy, again = _seen_in_training(configs, batch, "state")
    assert torch.equal(clean, batch["state"])
    assert torch.equal(noisy, again)  # drawn from (seed, step): a resumed run sees the same noise
    assert 0.1 < noisy[:, :7].std() < 0.6 and torch.equal(noisy[:, 7:], clean[:, 7:])  # padded dims stay zero


def test_image_shift_moves_the_training_images_reproducibly() -> None:
    cfg = get_policy_preset("tiny")
    batch = _loss_batch(cfg, 3)
    configs = [dataclasses.replace(cfg, image_shift=shift) for shift in (0, 4, 4)]
    clean, moved, again = _seen_in_training(configs, batch, "image_t")
    assert torch.equal(clean, batch["image_t"])
    assert torch.equal(moved, again)  # drawn from (seed, step): a resumed run sees the same shifts
    changed = (moved != clean).flatten(2).any(-1)  # (B, K): which images moved
    assert int(changed.sum()) >= 4  # a shift of (0, 0) leaves an image in place 1 time in 81

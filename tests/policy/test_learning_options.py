"""Options that make the cpu policy learn: conv image stem, grid pooling of image tokens, proprio noise."""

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


def test_state_noise_perturbs_the_training_state_reproducibly() -> None:
    from xr1cli.models.policy.model import XR1Policy
    from xr1cli.train.distributed import DistInfo
    from xr1cli.train.loop import StepContext
    from xr1cli.train.stage2 import PolicyLoss

    cfg = get_policy_preset("tiny")
    seen: list[torch.Tensor] = []

    class Spy(XR1Policy):
        def forward(self, batch, noise, time, targets=None):  # type: ignore[no-untyped-def]
            seen.append(batch["state"].clone())
            return super().forward(batch, noise, time, targets)

    b, s = 2, cfg.image.image_size
    batch = {
        "image_t": torch.zeros(b, 2, 3, s, s),
        "camera_mask": torch.ones(b, 2, dtype=torch.bool),
        "instruction": ["press the red button"] * b,
        "state": torch.zeros(b, cfg.max_dim),
        "actions": torch.zeros(b, cfg.chunk, cfg.max_dim),
        "action_time_mask": torch.ones(b, cfg.chunk, dtype=torch.bool),
        "dim_mask": torch.arange(cfg.max_dim)[None].expand(b, -1) < 7,
        "has_actions": torch.ones(b, dtype=torch.bool),
    }
    ctx = StepContext(3, 0, b, DistInfo(), torch.device("cpu"))
    for noise in (0.0, 0.3, 0.3):
        PolicyLoss(None)(Spy(dataclasses.replace(cfg, state_noise=noise), ["press"]), batch, ctx)
    clean, noisy, again = seen
    assert torch.equal(clean, batch["state"])
    assert torch.equal(noisy, again)  # drawn from (seed, step): a resumed run sees the same noise
    assert 0.1 < noisy[:, :7].std() < 0.6 and torch.equal(noisy[:, 7:], clean[:, 7:])  # padded dims stay zero


def test_keypoints_are_the_expected_coordinates_of_each_map() -> None:
    from xr1cli.models.policy.keypoints import KeypointToken

    kp = KeypointToken(2, 16)
    peak = torch.full((1, 2, 24, 24), -50.0)
    peak[0, 0, 6, 18] = 50.0  # map 0: one sharp cell (row 6, column 18); map 1: flat
    peak[0, 1] = 0.0

    class Fixed(torch.nn.Module):
        def forward(self, images: torch.Tensor) -> torch.Tensor:
            return peak

    kp.trunk = Fixed()
    with torch.no_grad():
        xy, sharpness = kp.coordinates(torch.zeros(1, 3, 96, 96))
    cell = torch.linspace(-1.0, 1.0, 24)
    assert torch.allclose(xy[0, 0], torch.stack([cell[18], cell[6]]), atol=1e-5)
    assert torch.allclose(xy[0, 1], torch.zeros(2), atol=1e-6)  # uniform: the centre
    assert sharpness[0, 0] > 0.99 and abs(float(sharpness[0, 1])) < 1e-5


def test_keypoint_token_follows_an_object_and_old_configs_have_none() -> None:
    from xr1cli.models.policy.backbone import ObservationBackbone

    cfg = get_policy_preset("tiny")
    cfg = dataclasses.replace(cfg, image=dataclasses.replace(cfg.image, keypoints=4)).validate()
    torch.manual_seed(0)
    bb = ObservationBackbone(cfg, ["press"])
    s = cfg.image.image_size
    images = -torch.ones(1, 1, 3, s, s)
    images[0, 0, 0, 2:6, 2:6] = 1.0  # a red square, top left
    moved = images.roll(shifts=(20, 20), dims=(3, 4))  # bottom right
    tok = [bb.keypoints(x[:, 0]) for x in (images, moved)]
    assert tok[0].shape == (1, 1, cfg.backbone.width)
    assert not torch.allclose(tok[0], tok[1], atol=1e-4)
    plain = ObservationBackbone(get_policy_preset("tiny"), ["press"])
    args = (torch.ones(1, 1, dtype=torch.bool), ["press"], torch.zeros(1, cfg.max_dim))
    assert bb(images, *args).valid.shape[1] == plain(images, *args).valid.shape[1] + 1  # one token per camera
    old = get_policy_preset("tiny").to_dict()
    del old["image"]["keypoints"]
    assert PolicyConfig.from_dict(old).image.keypoints == 0

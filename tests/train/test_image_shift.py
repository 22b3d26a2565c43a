"""`--image-shift PX`: training batches see each camera image moved by up to PX pixels, inference sees it as is
(what PolicyLoss does with it: tests/policy/test_learning_options.py)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from xr1cli.errors import UsageError
from xr1cli.models.policy.config import PolicyConfig, get_policy_preset
from xr1cli.train.augment import random_shift, shift_offsets


def _images(n: int = 4, size: int = 12) -> torch.Tensor:
    return torch.rand(n, 3, size, size, generator=torch.Generator().manual_seed(0))


def test_a_shift_moves_the_image_by_whole_pixels_and_repeats_its_border() -> None:
    images = _images()
    offsets = torch.tensor([[2, 2], [0, 2], [4, 1], [3, 4]])  # pad 2: (2, 2) keeps the image in place
    moved = random_shift(images, 2, offsets)
    assert torch.equal(moved[0], images[0])
    # offset x 0 = the image moved 2 px right: column j shows column j - 2, the first two repeat column 0
    assert torch.equal(moved[1][:, :, 2:], images[1][:, :, :-2])
    assert torch.equal(moved[1][:, :, 0], images[1][:, :, 0]) and torch.equal(moved[1][:, :, 1], images[1][:, :, 0])
    # offset x 4 = 2 px left, offset y 1 = 1 px down
    assert torch.equal(moved[2][:, 1:, :-2], images[2][:, :-1, 2:])
    assert torch.equal(random_shift(images, 0, offsets), images)


def test_offsets_cover_every_shift_and_repeat_with_the_seed() -> None:
    a = shift_offsets(2000, 3, torch.Generator().manual_seed(5))
    assert torch.equal(a, shift_offsets(2000, 3, torch.Generator().manual_seed(5)))
    assert set(a.flatten().tolist()) == set(range(7))


def test_the_shift_is_checked_and_old_configs_have_none() -> None:
    cfg = get_policy_preset("tiny")
    with pytest.raises(UsageError, match="--image-shift"):
        dataclasses.replace(cfg, image_shift=cfg.image.image_size).validate()
    old = cfg.to_dict()
    del old["image_shift"]
    assert PolicyConfig.from_dict(old).image_shift == 0

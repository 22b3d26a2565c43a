"""Relative action chunks (targets minus the current joints) and random-shift image augmentation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from xr1cli.data.stats import DatasetStats, Moments
from xr1cli.models.policy.config import PolicyConfig, get_policy_preset
from xr1cli.models.policy.language import build_vocabulary
from xr1cli.models.policy.model import XR1Policy
from xr1cli.train.distributed import DistInfo
from xr1cli.train.loop import StepContext
from xr1cli.train.stage2 import random_shift
from xr1cli.train.synthetic import synthetic_batch

NAMES = ("j0", "j1", "arm_gripper")


def _stats() -> DatasetStats:
    state = Moments.of(np.array([[0.0, 1.0, 0.0], [2.0, 3.0, 1.0]]))
    action = Moments.of(np.array([[1.0, 0.0, 0.0], [3.0, 4.0, 1.0]]))
    return DatasetStats({"bot": {"state": state, "action": action}})


def test_anchor_is_the_joint_state_in_action_units_and_zero_on_grippers() -> None:
    stats = _stats()
    state = np.array([[2.0, 1.0, 0.7]])
    anchor = stats.action_anchor("bot", NAMES, NAMES, state)
    expected = stats.normalize("bot", "action", state)
    np.testing.assert_allclose(anchor[0, :2], expected[0, :2])
    assert anchor[0, 2] == 0.0  # a gripper command is not a position the state reports
    # an action dim the state does not measure has no anchor; matching is by name, not position
    swapped = stats.action_anchor("bot", ("j1", "j0", "arm_gripper"), ("j0", "x", "arm_gripper"), state)
    m = stats.per_embodiment["bot"]["action"]
    assert swapped[0, 1] == 0.0  # "x": not measured
    assert swapped[0, 0] == pytest.approx((state[0, 1] - m.mean[0]) / m.std(stats.std_floor)[0])  # j0 is state[1]


def _pair() -> tuple[XR1Policy, XR1Policy]:
    cfg = get_policy_preset("tiny")
    vocab = build_vocabulary(["move the square right", "move the square left"])
    torch.manual_seed(0)
    absolute = XR1Policy(cfg, vocab)
    relative = XR1Policy(dataclasses.replace(cfg, actions="relative"), vocab)
    relative.load_state_dict(absolute.state_dict())
    return absolute.eval(), relative.eval()


def test_a_relative_policy_is_the_absolute_one_offset_by_the_anchor() -> None:
    absolute, relative = _pair()
    batch = synthetic_batch(4, 32)
    g = torch.Generator().manual_seed(1)
    batch["action_anchor"] = torch.randn(4, 32, generator=g) * batch["dim_mask"]
    noise, time = torch.randn(4, 50, 32, generator=g), torch.rand(4, generator=g)
    offset = dict(batch, actions=batch["actions"] - batch["action_anchor"][:, None, :])
    rel_loss = relative(batch, noise, time).terms["action"]
    abs_loss = absolute(offset, noise, time).terms["action"]
    assert torch.allclose(rel_loss[0], abs_loss[0]) and torch.equal(rel_loss[1], abs_loss[1])
    assert not torch.allclose(absolute(batch, noise, time).terms["action"][0], abs_loss[0])
    dims = batch["dim_mask"][:, None, :].float()
    expected = absolute.sample(batch, noise) + batch["action_anchor"][:, None, :] * dims
    assert torch.allclose(relative.sample(batch, noise), expected, atol=1e-6)


def test_old_configs_are_absolute_and_unknown_frames_are_refused() -> None:
    old = get_policy_preset("tiny").to_dict()
    del old["actions"], old["image_shift"]
    assert PolicyConfig.from_dict(old).actions == "absolute"
    assert PolicyConfig.from_dict(old).image_shift == 0
    with pytest.raises(Exception, match="Did you mean 'relative'"):
        dataclasses.replace(get_policy_preset("tiny"), actions="relativ").validate()


def test_random_shift_translates_each_image_reproducibly() -> None:
    b, k, h, w, pad = 3, 2, 12, 12, 2
    images = torch.arange(b * k * 3 * h * w, dtype=torch.float32).reshape(b, k, 3, h, w)
    ctx = StepContext(5, 0, b, DistInfo(), torch.device("cpu"))
    out = random_shift(images, pad, ctx)
    assert torch.equal(out, random_shift(images, pad, ctx))  # drawn from (seed, step): resume-safe
    moved = 0
    for i in range(b):
        for j in range(k):
            src, dst = images[i, j], out[i, j]
            # the centre (never from the replicated border) is the source moved by one (dy, dx) in [-pad, pad]
            hits = [
                (dy, dx)
                for dy in range(-pad, pad + 1)
                for dx in range(-pad, pad + 1)
                if torch.equal(dst[:, pad:-pad, pad:-pad], src[:, pad + dy : h - pad + dy, pad + dx : w - pad + dx])
            ]
            assert len(hits) == 1
            moved += hits[0] != (0, 0)
    assert moved >= 3  # 6 images, 1/25 chance each of no shift


def test_relative_actions_through_pretrain_finetune_and_the_inference_api(tmp_path, stage1, single) -> None:
    from tests.cli.helpers import run_cli
    from xr1cli.policy import Policy
    from xr1cli.robots.interface import Observation

    pre, fine = tmp_path / "pre", tmp_path / "fine"
    common = ("--steps", "2", "--no-progress")
    r = run_cli(
        "pretrain", "--codes", str(stage1), "--data", str(single), "--out", str(pre), "--preset", "tiny",
        "--actions", "relative", "--image-shift", "2", *common,
    )  # fmt: skip
    assert r.code == 0, r.err
    r = run_cli(
        "finetune", "--from", str(pre), "--data", str(single), "--out", str(fine), "--actions", "absolute", *common
    )
    assert r.code == 2 and "predicts relative actions" in r.err and "Traceback" not in r.err
    r = run_cli(
        "finetune", "--from", str(pre), "--data", str(single), "--out", str(fine), "--image-shift", "0", *common
    )
    assert r.code == 0, r.err
    p = Policy.from_checkpoint(fine)
    assert (p.model.cfg.actions, p.model.cfg.image_shift) == ("relative", 0)
    rng = np.random.default_rng(0)
    images = {c: rng.integers(0, 256, (96, 96, 3), dtype=np.uint8) for c in ("front", "wrist")}
    joints = rng.uniform(-1, 1, 6)
    obs = Observation(images, joints, np.array([0.5]), 0.0)
    batch = p.batch(obs, "press the red button", "ur5e")
    anchor = p.stats.normalize("ur5e", "action", np.append(joints, 0.5))[:6]
    np.testing.assert_allclose(batch["action_anchor"][0, :6].numpy(), anchor, rtol=1e-5, atol=1e-6)
    assert float(batch["action_anchor"][0, 6:].abs().max()) == 0.0
    assert p.predict_chunk(obs, "press the red button", "ur5e", seed=0).shape == (50, 7)

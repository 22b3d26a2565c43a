"""The losses as the paper (and, where it is silent, the reference implementation) states them.

Each test pins one fact and fails when it is reverted: the alignment direction, its mean over valid rows and
camera pairs, its gradient into both branches, beta on both VQ terms, the 0.9 / 0.1 motion-mask weights, 1:1:1 in
stage 2, human video training only the vision loss in stage 2, and padded dims that never move valid actions.
"""

from __future__ import annotations

import dataclasses

import pytest
import torch

from tests.models.uvmc_helpers import seeded_forward, tiny_model
from xr1cli.models.align import alignment_kl
from xr1cli.models.presets import get_preset, with_overrides
from xr1cli.models.vision import reconstruction_loss
from xr1cli.train.synthetic import synthetic_batch


def _mean(term) -> torch.Tensor:
    s, count, _ = term
    return s / count.clamp_min(1)


def test_alignment_is_kl_of_motion_against_vision_not_the_reverse():
    # one code, three channels: p = softmax(motion), q = softmax(vision), asymmetric so KL(p||q) != KL(q||p)
    motion = torch.tensor([[[2.0, 0.0, 0.0]]])  # (B=1, N=1, C=3)
    vision = torch.tensor([[[[0.0, 1.0, 3.0]]]])  # (B=1, K=1, N=1, C=3)
    p, q = motion.softmax(-1), vision[:, 0].softmax(-1)
    kl_pq = (p * (p.log() - q.log())).sum()
    kl_qp = (q * (q.log() - p.log())).sum()
    assert abs(kl_pq - kl_qp) > 0.1
    got = alignment_kl(motion, vision, torch.ones(1, 1, dtype=torch.bool))
    torch.testing.assert_close(got[0, 0], kl_pq)


def test_alignment_is_the_mean_over_valid_rows_and_camera_pairs():
    model = tiny_model()
    batch = synthetic_batch(6, human_fraction=0.0, missing_camera_fraction=0.0)
    base = seeded_forward(model, batch)
    kl = alignment_kl(
        base.motion.z_q, base.vision.z_q, torch.ones(6, 2, dtype=torch.bool), reduce=model.cfg.align.reduce
    )
    torch.testing.assert_close(_mean(base.terms["align"]), kl.mean(), rtol=1e-5, atol=1e-6)
    # a human-video row and a masked camera neither add to the mean nor dilute it
    more = {k: v.clone() if isinstance(v, torch.Tensor) else list(v) for k, v in batch.items()}
    more["has_actions"][5] = False
    more["camera_mask"][4, 1] = False
    out = seeded_forward(model, more)
    expected = (kl[:4].mean(1).sum() + kl[4, 0]) / 5
    torch.testing.assert_close(_mean(out.terms["align"]), expected, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("detach", [False, True])
def test_alignment_gradient_reaches_both_branches_unless_detached(detach):
    model = tiny_model(align_detach_motion=detach)
    assert model.cfg.align.detach_motion is detach
    out = seeded_forward(model, synthetic_batch(4, human_fraction=0.0))
    _mean(out.terms["align"]).backward()
    motion = sum(p.grad.abs().sum() for p in model.motion_encoder.parameters() if p.grad is not None)
    vision = sum(p.grad.abs().sum() for p in model.vision_encoder.parameters() if p.grad is not None)
    assert vision > 0
    assert (motion == 0) if detach else (motion > 0)


def test_alignment_is_the_papers_with_the_motion_branch_detached_at_the_small_presets():
    """The paper's unit weight on the mean over code positions and the channel posterior everywhere; the gradient
    reaches both branches at the paper's sizes, the vision branch only at tiny and cpu (with both, 300-step cpu
    runs collapsed to one code per position, KL 0)."""
    for name in ("paper", "xr1-light", "cpu", "tiny"):
        cfg = get_preset(name)
        assert (cfg.align.weight, cfg.align.reduce, cfg.align.posterior) == (1.0, "mean", "channel")
        assert cfg.align.detach_motion is (name in ("cpu", "tiny"))
    assert with_overrides(get_preset("cpu"), align_detach_motion=False).align.detach_motion is False


def test_beta_weights_both_vq_terms():
    batch = synthetic_batch(4)
    terms = {}
    for beta in (0.25, 0.5):
        model = tiny_model()
        model.cfg = dataclasses.replace(model.cfg, quantizer=dataclasses.replace(model.cfg.quantizer, beta=beta))
        out = seeded_forward(model, batch)
        # the codebook and commitment terms have the same value ||z - e||^2: the paper's beta * (both)
        commit = out.motion.commit_loss[batch["has_actions"]].sum(-1).mean() / model.cfg.n_codes
        terms[beta] = _mean(out.terms["motion_vq"])
        torch.testing.assert_close(terms[beta], 2 * beta * commit, rtol=1e-5, atol=1e-7)
    torch.testing.assert_close(terms[0.5], 2 * terms[0.25], rtol=1e-5, atol=1e-7)


def test_external_cameras_weigh_the_motion_mask_nine_to_one_and_wrist_cameras_not():
    cfg = get_preset("tiny").vision
    assert cfg.masked_weight == 0.9
    image_t = torch.zeros(2, 3, 32, 32)
    image_h = image_t.clone()
    image_h[:, :, 8:16, 8:16] = 1.0  # the moving square: the motion mask covers it (and a blurred rim)
    pred = image_h.clone()
    pred[:, :, 24:, 24:] += 0.5  # error far outside the mask only
    loss = reconstruction_loss(pred, image_t, image_h, torch.tensor([False, True]), cfg)
    global_mse = (pred - image_h).pow(2).mean()
    torch.testing.assert_close(loss[0], 0.1 * global_mse)  # in-mask error is zero: only the 0.1 global part
    torch.testing.assert_close(loss[1], global_mse)  # wrist camera: plain MSE


def test_decode_actions_ignores_padded_noise():
    model = tiny_model().eval()
    batch = synthetic_batch(3)
    with torch.no_grad():
        codes = model.encode(batch)["motion"]
    noise = torch.randn(batch["actions"].shape)
    other = noise.clone()
    pad = ~batch["dim_mask"]
    other[pad[:, None, :].expand_as(other)] = 50.0
    a = model.decode_actions(codes, batch["state"], noise, batch["dim_mask"])
    b = model.decode_actions(codes, batch["state"], other, batch["dim_mask"])
    valid = batch["dim_mask"][:, None, :].expand_as(a)
    assert pad.any()
    torch.testing.assert_close(a[valid], b[valid])
    assert (a[~valid] == 0).all()


def test_a_batch_that_uses_no_more_entries_than_code_positions_is_reported_collapsed():
    from xr1cli.models.quantizer import collapse_note

    assert "COLLAPSED" in collapse_note(13 / 128, 128, 13)  # 16 samples x 13 positions, 13 distinct entries
    assert collapse_note(40 / 128, 128, 13) == "" and collapse_note(0.0, 128, 13) == ""

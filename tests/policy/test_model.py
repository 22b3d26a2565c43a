"""The policy network: padded dims get no loss, latent tokens are one-way, the cached expert is the expert."""

import dataclasses

import torch

from xr1cli.models.policy.config import get_policy_preset
from xr1cli.models.policy.expert import init_from_motion_decoder
from xr1cli.models.policy.language import build_vocabulary
from xr1cli.models.policy.model import XR1Policy
from xr1cli.models.presets import get_preset
from xr1cli.models.uvmc import UVMCModel
from xr1cli.train.synthetic import synthetic_batch

VOCAB = build_vocabulary(["move the square right", "move the square left"])


def _policy(uvmc: str = "both", layout: str | None = None, seed: int = 0) -> XR1Policy:
    torch.manual_seed(seed)
    cfg = dataclasses.replace(get_policy_preset("tiny"), uvmc=uvmc)
    if layout:
        cfg = dataclasses.replace(cfg, layout=layout)
    return XR1Policy(cfg, VOCAB)


def _targets(b: int = 4, k: int = 2) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(3)
    return {"motion": torch.randn(b, 13, 16, generator=g), "vision": torch.randn(b, k, 13, 16, generator=g)}


def _loss(model, batch, noise, time, targets=None):
    out = model(batch, noise, time, targets)
    return sum(w * s / c.clamp_min(1) for s, c, w in out.terms.values()), out


def test_padded_action_dims_never_receive_loss_or_gradient():
    model = _policy()
    batch = synthetic_batch(4, 32)  # 7- and 14-dim embodiments padded to 32; some human-video rows
    noise, time = torch.randn(4, 50, 32), torch.rand(4)
    base, _ = _loss(model, batch, noise, time, _targets())
    pad = ~(batch["dim_mask"][:, None, :] & batch["action_time_mask"][:, :, None] & batch["has_actions"][:, None, None])
    assert pad.any()
    junk = dict(batch, actions=torch.where(pad, torch.randn(4, 50, 32) * 100, batch["actions"]))
    junk_noise = torch.where(batch["dim_mask"][:, None, :], noise, torch.randn(4, 50, 32) * 100)
    changed, _ = _loss(model, junk, junk_noise, time, _targets())
    assert torch.allclose(base, changed)
    actions = junk["actions"].clone().requires_grad_(True)
    loss, _ = _loss(model, dict(junk, actions=actions), noise, time, _targets())
    loss.backward()
    assert float(actions.grad[pad].abs().max()) == 0.0
    assert float(actions.grad[~pad].abs().max()) > 0.0


def test_latent_tokens_are_not_seen_by_the_observation_tokens():
    model = _policy().eval()
    batch = synthetic_batch(2, 32)
    out = model.backbone(batch["image_t"], batch["camera_mask"], batch["instruction"], batch["state"])
    with torch.no_grad():
        model.backbone.zmo.add_(1.0)
        model.backbone.zvis.add_(1.0)
    out2 = model.backbone(batch["image_t"], batch["camera_mask"], batch["instruction"], batch["state"])
    n_obs = out.motion.start
    assert torch.allclose(out.final[:, :n_obs], out2.final[:, :n_obs], atol=1e-6)
    assert not torch.allclose(out.final[:, n_obs:], out2.final[:, n_obs:])


def test_uvmc_none_has_no_latent_tokens_and_no_uvmc_loss():
    model = _policy("none")
    names = [n for n, _ in model.named_parameters()]
    assert not [n for n in names if "zmo" in n or "zvis" in n or "_head" in n]
    _, out = _loss(model, synthetic_batch(4, 32), torch.randn(4, 50, 32), torch.rand(4), _targets())
    assert set(out.terms) == {"action"}
    only_motion = _policy("motion-only")
    assert only_motion.backbone.zvis is None and only_motion.backbone.zmo is not None
    _, out = _loss(only_motion, synthetic_batch(4, 32), torch.randn(4, 50, 32), torch.rand(4), _targets())
    assert set(out.terms) == {"action", "uvmc_motion"}


def test_vision_targets_count_only_valid_cameras():
    model = _policy("vision-only")
    batch = synthetic_batch(4, 32)
    t = _targets()
    _, out = _loss(model, batch, torch.randn(4, 50, 32), torch.rand(4), t)
    t_junk = dict(t, vision=torch.where(batch["camera_mask"][:, :, None, None], t["vision"], 1e3))
    _, out2 = _loss(model, batch, torch.randn(4, 50, 32), torch.rand(4), t_junk)
    s, c, _ = out.terms["uvmc_vision"]
    assert int(c) == int(batch["camera_mask"].sum()) * 13 * 16
    assert torch.allclose(s, out2.terms["uvmc_vision"][0])


def test_cached_expert_equals_the_stage1_expert_forward():
    model = _policy(layout="encoder-decoder").eval()
    batch = synthetic_batch(2, 32)
    out, kv = model.prefix(batch)
    x, t = torch.randn(2, 50, 32), torch.rand(2)
    cached = model.expert.velocity(x, t, batch["state"], kv, out.valid)
    plain = model.expert(x, t, batch["state"], prefix=out.final, prefix_mask=out.valid)
    assert torch.allclose(cached, plain, atol=1e-5)


def test_expert_starts_from_the_motion_decoder():
    torch.manual_seed(0)
    s1 = UVMCModel(get_preset("tiny"))
    model = _policy()
    fresh = init_from_motion_decoder(model.expert, s1.state_dict(), 13)
    assert fresh and all(k.startswith(("prefix_kv.", "prefix_ln.")) for k in fresh)
    dec = s1.motion_decoder
    assert torch.equal(model.expert.blocks[0].mlp[0].weight, dec.blocks[0].mlp[0].weight)
    assert torch.equal(model.expert.pos, dec.pos[:, 13:])


def test_sampling_is_deterministic_and_zero_on_padded_dims():
    model = _policy().eval()
    batch = synthetic_batch(2, 32)
    noise = torch.randn(2, 50, 32)
    a, b = model.sample(batch, noise), model.sample(batch, noise.clone())
    assert torch.equal(a, b) and a.shape == (2, 50, 32)
    assert float(a[~batch["dim_mask"][:, None, :].expand_as(a)].abs().max()) == 0.0


def test_masked_camera_slots_change_nothing_so_inference_may_drop_them():
    model = _policy().eval()
    batch = synthetic_batch(2, 32, cameras=3, missing_camera_fraction=0.0)
    batch["camera_mask"][:, 2] = False
    batch["image_t"][:, 2] = 0.0
    short = dict(batch, image_t=batch["image_t"][:, :2], camera_mask=batch["camera_mask"][:, :2])
    noise = torch.randn(2, 50, 32)
    assert torch.allclose(model.sample(batch, noise), model.sample(short, noise), atol=1e-5)


def test_masked_camera_slots_are_not_encoded_and_change_nothing(monkeypatch):
    """Only present cameras go through the image encoder; the actions equal those of encoding every slot."""
    model = _policy().eval()
    batch = synthetic_batch(4, 32, cameras=3)
    batch["camera_mask"][:, 2] = False
    batch["camera_mask"][1, 1] = False
    noise = torch.randn(4, 50, 32)
    fast = model.sample(batch, noise)
    seen = []
    encode = model.backbone.image.forward
    monkeypatch.setattr(model.backbone.image, "forward", lambda x: seen.append(len(x)) or encode(x))
    model.sample(batch, noise)
    assert seen == [int(batch["camera_mask"].sum())]
    monkeypatch.setattr(torch.Tensor, "all", lambda self, *a, **k: torch.tensor(True))  # force: encode every slot
    full = model.sample(batch, noise)
    torch.testing.assert_close(fast, full, rtol=1e-5, atol=1e-5)


def test_regression_head_is_the_flow_expert_read_at_t1_from_zero_and_ignores_noise():
    flow = _policy().eval()
    reg = _policy().eval()
    reg.cfg = dataclasses.replace(reg.cfg, action_head="regression")
    reg.load_state_dict(flow.state_dict())
    batch = synthetic_batch(3, 32)
    a = reg.sample(batch, torch.randn(3, 50, 32))
    b = reg.sample(batch, torch.randn(3, 50, 32) * 5)
    assert torch.equal(a, b)  # deterministic: a flow head samples differently from different noise
    assert not torch.allclose(flow.sample(batch, torch.randn(3, 50, 32)), flow.sample(batch, torch.randn(3, 50, 32)))
    # one Euler step of the flow model from a zero start is the same read-out
    zero = torch.zeros(3, 50, 32)
    assert torch.allclose(a, flow.sample(batch, zero, steps=1), atol=1e-6)


def test_regression_head_trains_with_l1_on_valid_entries():
    model = _policy()
    model.cfg = dataclasses.replace(model.cfg, action_head="regression")
    batch = synthetic_batch(4, 32)
    err, count, _ = model(batch, torch.randn(4, 50, 32), torch.rand(4)).terms["action"]
    valid = batch["dim_mask"][:, None, :] & batch["action_time_mask"][:, :, None] & batch["has_actions"][:, None, None]
    with torch.no_grad():
        pred = model.sample(batch, torch.zeros(4, 50, 32))
    assert int(count) == int(valid.sum())
    assert torch.allclose(err, (pred - batch["actions"]).abs()[valid].sum(), rtol=1e-4)  # L1, not squared


def _rows(batch: dict, rows: slice) -> dict:
    return {k: v[rows] for k, v in batch.items()}


def test_a_camera_slot_no_sample_fills_is_left_out_and_changes_no_output():
    """The third slot of a two-camera robot holds only masked tokens: leaving it out of the sequence (the batch
    fills it nowhere) gives the same chunks and latent outputs as computing it (another sample fills it)."""
    model = _policy().eval()
    batch = synthetic_batch(4, 32, seed=1)
    batch["camera_mask"][:] = torch.tensor([True, False])
    batch["camera_mask"][3, 1] = True  # only the last sample fills slot 1
    noise = torch.randn(4, 50, 32, generator=torch.Generator().manual_seed(0))
    some, full = _rows(batch, slice(0, 3)), batch
    out_some, _ = model.prefix(some)
    out_full, _ = model.prefix(full)
    assert out_some.slots.tolist() == [0] and out_full.slots.tolist() == [0, 1]
    assert out_some.final.shape[1] < out_full.final.shape[1]
    zmo_some, zmo_full = out_some.final[:, out_some.motion], out_full.final[:3, out_full.motion]
    assert torch.allclose(zmo_some, zmo_full, atol=1e-5)
    assert torch.allclose(model.sample(some, noise[:3]), model.sample(full, noise)[:3], atol=1e-5)
    targets = _targets(3)
    targets["vision"][:, 1] = 1e3  # an unfilled slot's targets never count
    a = model(some, noise[:3], torch.full((3,), 0.5), targets).terms
    b = model(some, noise[:3], torch.full((3,), 0.5), _targets(3)).terms
    assert torch.equal(a["uvmc_vision"][0], b["uvmc_vision"][0])


def test_patch_embeddings_give_the_same_outputs_as_the_images():
    """What a frozen stem's cached patch embeddings feed the backbone (train/image_features.py) is what the
    backbone computes from the images."""
    model = _policy().eval()
    batch = synthetic_batch(4, 32, seed=2)
    b, k = batch["camera_mask"].shape
    with torch.no_grad():
        feats = model.backbone.image.patches(batch["image_t"].flatten(0, 1)).unflatten(0, (b, k))
    noise = torch.randn(4, 50, 32, generator=torch.Generator().manual_seed(0))
    encoded = {**batch, "image_features": feats}
    del encoded["image_t"]
    assert torch.allclose(model.sample(encoded, noise), model.sample(batch, noise), atol=1e-5)

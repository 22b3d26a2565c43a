"""Vector quantizer, flow matching, alignment posteriors."""

import torch

from xr1cli.models.align import alignment_kl
from xr1cli.models.flow import euler_sample, flow_loss_terms, sample_time, valid_action_mask
from xr1cli.models.quantizer import VectorQuantizer, code_statistics


def test_quantizer_picks_nearest_entry_and_passes_gradient_straight_through():
    torch.manual_seed(0)
    vq = VectorQuantizer(8, 4)
    z = torch.randn(5, 3, 4, requires_grad=True)
    q = vq(z)
    brute = torch.cdist(z.detach().reshape(-1, 4), vq.codebook.weight.detach()).argmin(-1).reshape(5, 3)
    assert torch.equal(q.indices, brute)
    assert torch.allclose(q.z_q, vq.codebook.weight[q.indices])
    (q.z_q * torch.arange(4.0)).sum().backward()
    assert torch.allclose(z.grad, torch.arange(4.0).expand(5, 3, 4))  # identity gradient
    assert vq.codebook.weight.grad is None  # only the codebook/commitment losses move the codebook


def test_codebook_loss_moves_entries_commitment_moves_encoder():
    vq = VectorQuantizer(4, 2)
    z = torch.randn(6, 2, requires_grad=True)
    q = vq(z)
    q.codebook_loss.sum().backward()
    assert z.grad is None and vq.codebook.weight.grad.abs().sum() > 0
    vq.zero_grad()
    q = vq(z)
    q.commit_loss.sum().backward()
    assert z.grad.abs().sum() > 0 and vq.codebook.weight.grad is None


def test_usage_perplexity_and_reseeding_dead_codes():
    vq = VectorQuantizer(4, 2)
    with torch.no_grad():
        vq.codebook.weight.copy_(torch.tensor([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [50.0, 50.0]]))
    z = torch.tensor([[0.1, 0.0], [9.9, 0.0], [0.0, 9.8], [0.2, 0.1]])
    q = vq(z)
    usage, ppl = code_statistics(q.indices, torch.ones(4, dtype=torch.bool), 4)
    assert usage == 0.75
    assert abs(ppl - torch.exp(-(0.5 * torch.log(torch.tensor(0.5)) + 2 * 0.25 * torch.log(torch.tensor(0.25))))) < 1e-5
    n = vq.reseed_dead(z, torch.tensor([False, False, False, True]), torch.Generator().manual_seed(0))
    assert n == 1  # entry 3 was never hit
    assert torch.allclose(vq.codebook.weight[3], z[3]) and vq.hits.sum() == 0


def test_time_is_beta_distributed_in_the_openpi_range():
    torch.manual_seed(0)
    t = sample_time(20000)
    assert t.min() >= 0.001 and t.max() <= 1.0
    # Beta(1.5, 1): mean 0.6, P(x < 0.5) = 0.5 ** 1.5
    assert abs(t.mean() - (0.6 * 0.999 + 0.001)) < 0.01
    assert abs((t < 0.5 * 0.999 + 0.001).float().mean() - 0.5**1.5) < 0.015


def test_euler_integration_with_the_exact_velocity_recovers_the_data():
    a = torch.randn(3, 50, 4)
    out = euler_sample(lambda x, t: (x - a) / t[:, None, None], torch.randn(3, 50, 4), steps=10)
    assert torch.allclose(out, a, atol=1e-5)


def test_a_guide_of_weight_one_is_kept_and_of_weight_zero_is_ignored():
    a, noise, known = torch.randn(2, 50, 4), torch.randn(2, 50, 4), torch.randn(2, 50, 4)
    weights = torch.zeros(2, 50, 1)
    weights[:, :15] = 1.0
    velocity = lambda x, t: (x - a) / t[:, None, None]  # noqa: E731 - the exact velocity towards a
    out = euler_sample(velocity, noise, steps=10, guide=(known, weights))
    assert torch.allclose(out[:, :15], known[:, :15], atol=1e-6)
    assert torch.allclose(out[:, 15:], a[:, 15:], atol=1e-5)  # this velocity ignores the context
    free = euler_sample(velocity, noise, steps=10, guide=(known, torch.zeros(2, 50, 1)))
    assert torch.equal(free, euler_sample(velocity, noise, steps=10))


def test_padded_action_dims_and_times_receive_no_loss():
    torch.manual_seed(0)
    b, t, d = 3, 50, 8
    head = torch.nn.Linear(d, d)
    actions = torch.randn(b, t, d)
    time_mask = torch.ones(b, t, dtype=torch.bool)
    time_mask[0, 30:] = False
    dim_mask = torch.zeros(b, d, dtype=torch.bool)
    dim_mask[:, :5] = True
    has = torch.tensor([True, True, False])
    valid = valid_action_mask(time_mask, dim_mask, has)
    noise, tt = torch.randn(b, t, d), sample_time(b)
    s, n = flow_loss_terms(lambda x, _t: head(x), actions, valid, noise, tt)
    assert n == 30 * 5 + 50 * 5
    s.backward()
    assert head.weight.grad[5:].abs().sum() == 0 and head.bias.grad[5:].abs().sum() == 0  # padded output dims
    assert head.weight.grad[:5].abs().sum() > 0
    garbage = actions.clone()
    garbage[:, :, 5:] = 1e3  # padded dims: whatever they hold, the loss is the same
    garbage[0, 30:] = -1e3  # past the episode end
    garbage[2] = 7.0  # a human-video sample
    s2, _ = flow_loss_terms(lambda x, _t: head(x), garbage, valid, noise, tt)
    assert torch.allclose(s, s2)


def test_alignment_kl_is_zero_for_equal_codes_and_masked_pairs():
    m = torch.randn(2, 13, 8)
    v = torch.stack([m, torch.randn(2, 13, 8)], dim=1)  # camera 0 = motion codes, camera 1 different
    kl = alignment_kl(m, v, torch.ones(2, 2, dtype=torch.bool), "channel")
    assert torch.allclose(kl[:, 0], torch.zeros(2), atol=1e-5) and (kl[:, 1] > 0).all()
    for kind in ("channel", "distance"):
        kl = alignment_kl(m, v, torch.tensor([[True, False], [True, False]]), kind, torch.randn(16, 8))
        assert (kl[:, 1] == 0).all()


def test_the_distance_alignment_is_the_cross_entropy_of_the_motion_entry():
    """The target is the entry the motion code was quantized to (one-hot), not its soft posterior."""
    g = torch.Generator().manual_seed(0)
    m, v, book = torch.randn(2, 13, 8, generator=g), torch.randn(2, 1, 13, 8, generator=g), torch.randn(16, 8)
    kl = alignment_kl(m, v, torch.ones(2, 1, dtype=torch.bool), "distance", book, temperature=0.5)
    entry = torch.cdist(m, book).argmin(-1)  # (2, 13)
    log_q = torch.log_softmax(-torch.cdist(v[:, 0], book).pow(2) / (8 * 0.5), -1)
    expected = -log_q.gather(-1, entry[..., None])[..., 0].sum(-1)
    torch.testing.assert_close(kl[:, 0], expected, rtol=1e-4, atol=1e-4)
